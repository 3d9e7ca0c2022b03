"""What the coupled post-failure system of two pose arms costs at its first use (README, "Pose arms
after a failure"): its generated kernels' size beside the pose system's, and the wall time of
compiling them, with the helper process of a first use and in one process alone, each in a fresh
cache (nothing reused).

``PYTHONPATH=. .venv/bin/python -m benchmarks.coupled_pose [ROBOT1 ROBOT2 SEGMENT]`` (default
``ur5-pose ur5-pose 3``, ψ = 180°, φ = 0°); COMPILE=0 stops after the code's size. Not part of
``make bench``: it compiles for minutes.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from coopws import api
from coopws.numerics.codegen import kernel_source
from coopws.numerics.coupled_pose import coupled_pose_system
from coopws.numerics.pose_systems import pose_system

ROOT = Path(__file__).resolve().parent.parent
# the first use's way (a helper process compiles half: ``first_use.prepare_first_use``), or
# one process
FIRST_USE = (
    "from coopws import api; from coopws.numerics.solve import solver_for;"
    "from coopws.numerics.coupled_pose import coupled_pose_system as c;"
    "solver_for(c(api.load_robot('{0}'), '{2}', api.load_robot('{1}'), 180.0, 0.0))"
)
ALONE = (
    "from coopws import api; from coopws.numerics.kernels import kernels_for;"
    "from coopws.numerics.coupled_pose import coupled_pose_system as c;"
    "kernels_for(c(api.load_robot('{0}'), '{2}', api.load_robot('{1}'), 180.0, 0.0))"
)


def _statements(source: str) -> int:
    return sum(1 for line in source.splitlines() if line.startswith("    "))


def main(argv: list[str]) -> None:
    name1, name2, segment = (argv + ["ur5-pose", "ur5-pose", "3"][len(argv) :])[:3]
    robot1, robot2 = api.load_robot(name1), api.load_robot(name2)
    began = time.perf_counter()
    system = coupled_pose_system(robot1, segment, robot2, 180.0, 0.0)
    source = kernel_source(system)
    pose = kernel_source(pose_system(robot1))
    print(
        f"{system.name}: {system.n} unknowns, kernels generated in "
        f"{time.perf_counter() - began:.1f} s: {_statements(source):,} statements "
        f"({len(source) / 1e6:.2f} MB) against the {name1} pose system's {_statements(pose):,} "
        f"({len(pose) / 1e6:.2f} MB)",
        flush=True,
    )
    if os.environ.get("COMPILE", "1") == "0":
        return
    for label, code in (("first use (start solve included)", FIRST_USE), ("one process", ALONE)):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, COOPWS_CACHE=cache, PYTHONPATH=str(ROOT))
            began = time.perf_counter()
            subprocess.run(
                [sys.executable, "-c", code.format(name1, name2, segment)],
                env=env,
                check=True,
                stderr=subprocess.DEVNULL,
            )
            print(f"{label}: {time.perf_counter() - began:.0f} s wall", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
