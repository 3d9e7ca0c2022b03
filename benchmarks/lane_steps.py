"""Wall µs per call of each lane step of a pose arm's parameter homotopy (one lane block of LANES
paths, called from Python in a loop, the block's copy subtracted): where a step of the tracker
spends its time. A step is three velocities (RK4's later stages), a Newton step and chords.

``PYTHONPATH=. .venv/bin/python -m benchmarks.lane_steps [ROBOT]`` (default ur5-pose).
"""

from __future__ import annotations

import sys
import time

import numpy as np

CALLS = 20_000


def main(name: str = "ur5-pose") -> None:
    from coopws import api
    from coopws.numerics.kernel_runtime import LANES, lane_layout
    from coopws.numerics.pose_systems import pose_system
    from coopws.numerics.solve import Solver
    from tests import oracle_pose as oracle

    system = pose_system(api.load_robot(name))
    solver = Solver(system, seed=0)
    homotopy = solver.kernels.param
    rows, conv, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / f"{name}.toml")
    q = oracle.random_in_limit_configurations(rows, LANES, np.random.default_rng(1))
    targets = oracle.pose_rows(oracle.dh_fk(rows, q, conv, tool))
    data = homotopy.rows(np.hstack([np.broadcast_to(solver.start.p_star, targets.shape), targets]))
    x, t, row_data, _, _, _, mask, size = lane_layout(system.n, data.shape[1])
    block = np.zeros(2 * size * LANES)

    def put(row, values):
        block[2 * row * LANES : (2 * row + 1) * LANES] = values.real
        block[(2 * row + 1) * LANES : (2 * row + 2) * LANES] = values.imag

    for k in range(system.n):
        put(x + k, np.full(LANES, solver.start.solutions[0, k]))
    put(t, np.full(LANES, 0.3 + 0j))
    for k in range(data.shape[1]):
        put(row_data + k, data[:, k])
    put(mask, np.ones(LANES, complex))
    scratch = block.copy()
    for step in ("velocity", "newton", "chord", "endpoint"):
        function = getattr(homotopy.steps.lanes, step)
        function(scratch)
        began = time.perf_counter()
        for _ in range(CALLS):
            scratch[:] = block
            function(scratch)
        total = time.perf_counter() - began
        began = time.perf_counter()
        for _ in range(CALLS):
            scratch[:] = block
        copies = time.perf_counter() - began
        us = 1e6 * (total - copies) / CALLS
        print(
            f"{name} lane {step}: {us:.2f} µs per call of {LANES} paths",
            f"({us / LANES:.2f} per path)",
        )


if __name__ == "__main__":
    main(*sys.argv[1:])
