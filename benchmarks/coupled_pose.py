"""What a coupled post-failure system of two pose arms would cost, measured before deciding whether
to offer it (README, "Pose arms after a failure"): the system of robot 1's pose at the target and
robot 2's tool frame mated with robot 1's socket, 24 unknowns (both arms' (c, s) pairs), its
generated kernels' size beside the pose system's, and the wall time numba takes to compile its
parameter homotopy (in a fresh cache, so nothing is reused).

``PYTHONPATH=. .venv/bin/python -m benchmarks.coupled_pose [ROBOT1 ROBOT2 SEGMENT]`` (default
``ur5-pose ur5-pose 3``); COMPILE=0 stops after the code's size. Not part of ``make bench``: the
compile alone runs for many minutes.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import sympy as sp

from coopws import api
from coopws.model.socket import MATE, socket_local
from coopws.numerics.codegen import kernel_source
from coopws.numerics.systems import (
    ORIENTATION_COMBINATIONS,
    PolynomialSystem,
    _cs_symbols,
    _interleave,
    pose_residuals,
    pose_system,
    split_chain,
)

ROOT = Path(__file__).resolve().parent.parent


def _renamed(rows, coefficients, first: int):
    """Robot 2's chain with its coefficient symbols numbered on from robot 1's."""
    names = {k: f"k_{first + i}" for i, (k, _) in enumerate(coefficients)}
    swap = {sp.Symbol(k, real=True): sp.Symbol(v, real=True) for k, v in names.items()}
    rows = [[sp.sympify(e).xreplace(swap) for e in row] for row in rows]
    return rows, tuple((names[k], v) for k, v in coefficients)


def coupled_pose_system(robot1, robot2, segment_label: str, yaw2_deg: float = 180.0):
    """Robot 1's tool at the target (x, y, z, quaternion) and robot 2's tool frame, its base at
    Tx(δ)·Rz(ψ), equal to robot 1's socket at P(a) (roll 0) mated by Rx(180°); c² + s² = 1 for
    all twelve joints. Parameters: the target, δ, a."""
    segment = robot1.segment(segment_label)
    c1, s1 = _cs_symbols(1, 6)
    c2, s2 = _cs_symbols(7, 6)
    target = sp.symbols("x y z", seq=True)
    quat = sp.symbols("qw qx qy qz", seq=True)
    delta, a = sp.symbols("delta a")
    A1, B1_inv, coefficients1 = split_chain(robot1, c1, s1)
    equations = pose_residuals(A1, B1_inv, target, quat)
    body = robot1.frames_cs(c1, s1)[0][segment.body - 1]
    local = socket_local(robot1, segment, 0.0, 0.0) @ MATE
    chord = np.subtract(segment.end, segment.start)
    mated = [[sp.nsimplify(0) + float(local[i][j]) for j in range(4)] for i in range(4)]
    for i in range(3):
        mated[i][3] = float(local[i][3]) + a * float(chord[i])
    socket = [[sum(body[i][k] * mated[k][j] for k in range(4)) for j in range(4)] for i in range(3)]
    cy, sy = np.cos(np.radians(yaw2_deg)), np.sin(np.radians(yaw2_deg))
    # robot 2's base inverse: Rz(−ψ)·Tx(−δ)
    base_inv = [[cy, sy, 0, -cy * delta], [-sy, cy, 0, sy * delta], [0, 0, 1, 0]]
    goal = [
        [
            sum(base_inv[i][k] * socket[k][j] for k in range(3)) + (base_inv[i][3] if j == 3 else 0)
            for j in range(4)
        ]
        for i in range(3)
    ]
    A2, B2_inv, coefficients2 = split_chain(robot2, c2, s2)
    A2, _ = _renamed(A2, coefficients2, len(coefficients1))
    B2_inv, coefficients2 = _renamed(B2_inv, coefficients2, len(coefficients1))
    rhs = [[sum(goal[i][k] * B2_inv[k][j] for k in range(4)) for j in range(4)] for i in range(3)]
    entries = [[A2[i][j] - rhs[i][j] for j in range(4)] for i in range(3)]
    equations += [entries[i][3] for i in range(3)]
    equations += [
        sum(sp.nsimplify(w) * entries[i][j] for (i, j), w in row)
        for row in ORIENTATION_COMBINATIONS
    ]
    equations += [cj**2 + sj**2 - 1 for cj, sj in zip(c1 + c2, s1 + s2)]
    return PolynomialSystem(
        f"coupled-pose:{robot1.name}:{segment.label}:{robot2.name}:yaw{yaw2_deg:g}",
        tuple(equations),
        _interleave(c1, s1) + _interleave(c2, s2),
        tuple(target) + tuple(quat) + (delta, a),
        coefficients1 + coefficients2,
    )


def _statements(source: str) -> int:
    return sum(1 for line in source.splitlines() if line.startswith("    "))


def main(argv: list[str]) -> None:
    name1, name2, segment = (argv + ["ur5-pose", "ur5-pose", "3"][len(argv) :])[:3]
    robot1, robot2 = api.load_robot(name1), api.load_robot(name2)
    began = time.perf_counter()
    system = coupled_pose_system(robot1, robot2, segment)
    built = time.perf_counter() - began
    source = kernel_source(system)
    generated = time.perf_counter() - began - built
    pose = kernel_source(pose_system(robot1))
    print(
        f"{system.name}: {system.n} unknowns; system built in {built:.1f} s, kernels generated in "
        f"{generated:.1f} s: {_statements(source):,} statements ({len(source) / 1e6:.1f} MB) "
        f"against the {name1} pose system's {_statements(pose):,} ({len(pose) / 1e6:.1f} MB)",
        flush=True,
    )
    if os.environ.get("COMPILE", "1") == "0":
        return
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, COOPWS_CACHE=cache, PYTHONPATH=str(ROOT))
        code = (
            "import sys, time; sys.argv = ['x'];"
            "from benchmarks.coupled_pose import coupled_pose_system;"
            "from coopws import api; from coopws.numerics.kernels import kernels_for;"
            f"s = coupled_pose_system(api.load_robot('{name1}'), api.load_robot('{name2}'),"
            f" '{segment}'); t = time.perf_counter(); kernels_for(s);"
            "print(f'compiled in {time.perf_counter() - t:.0f} s')"
        )
        began = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], env=env, check=True)
        print(f"the compile's process: {time.perf_counter() - began:.0f} s wall", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
