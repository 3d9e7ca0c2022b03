"""The coupled post-failure system of two pose arms (README, "Pose arms after a failure"): its start
is complete (robot 1's pose solutions times robot 2's), and its counts equal the closed-form
composition (``tests/oracle_pose_batch.py``, no coopws code) and the decomposed method's."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import sympy as sp

from coopws import api
from coopws.numerics.coupled_pose import coupled_pose_system
from coopws.numerics.kernels import kernel_tier, tiered
from coopws.numerics.start import start_solution

from .oracle_pose import DELTA, arm, pose_rows, targets
from .oracle_pose_batch import composed_counts, solutions_batch
from .support import run_cli

# one failure case per pair (each case is a program of its own: 30 s of compiling on 2 cores)
CASES = [
    ("ur5-pose", "ur10-pose", ("3", 0.5, 90.0, 180.0), 150),
    ("irb120-pose", "ur5-pose", ("2", 1.0, 0.0, 0.0), 100),
]


def system_of(name1, name2, case):
    segment, _, roll, yaw = case
    return coupled_pose_system(api.load_robot(name1), segment, api.load_robot(name2), yaw, roll)


@pytest.mark.slow
@pytest.mark.parametrize("name1, name2, case, poses", CASES)
def test_coupled_counts_are_the_composed_closed_forms(name1, name2, case, poses):
    segment, a, roll, yaw = case
    T = targets(name1, poses)
    grasp = api.Grasp(DELTA, a, segment, yaw, api.load_robot(name2), roll)
    coupled = api.solve_pose_failure(name1, pose_rows(T), grasp, method="coupled")
    decomposed = api.solve_pose_failure(name1, pose_rows(T), grasp)
    m_f, n_pairs = composed_counts(
        arm(name1), arm(name2), solutions_batch(arm(name1), T), case, DELTA
    )
    assert coupled.failed.sum() == 0
    assert np.array_equal(coupled.m_f, m_f) and np.array_equal(coupled.n_pairs, n_pairs)
    assert np.array_equal(coupled.m_f, decomposed.m_f)
    assert (m_f > 0).sum() >= poses // 4  # the helper holds often enough for this to bite
    # a = 0: the socket on the failed joint's axis holds nothing, and no pair is listed
    on_axis = api.solve_pose_failure(
        name1, pose_rows(T[:20]), replace(grasp, a=0.0), method="coupled"
    )
    assert not on_axis.m_f.any() and not on_axis.n_pairs.any()
    assert all(on_axis.posture_pairs(t) == [] for t in range(20))
    # its start: as many distinct solutions at p* as robot 1's times robot 2's, each one solving
    # the system's own equations (evaluated here by sympy, not by the kernels)
    system = system_of(name1, name2, case)
    start = start_solution(system)
    factors = [start_solution(tiered(f, kernel_tier())[0]).count for f in system.factors]
    assert start.count == factors[0] * factors[1]
    values = dict(system.coefficients)
    symbols = {str(v): v for e in system.equations for v in e.free_symbols}
    coefficients = [symbols[k] for k in values if k in symbols]
    equations = sp.lambdify(
        [system.unknowns, system.params, coefficients], list(system.equations), "numpy"
    )
    numbers = [values[str(k)] for k in coefficients]
    for x in start.solutions:
        assert np.abs(equations(x, start.p_star, numbers)).max() <= 1e-9
    gaps = np.abs(start.solutions[:, None] - start.solutions[None]).max(axis=2)
    assert gaps[~np.eye(start.count, dtype=bool)].min() >= 1e-6
    # its paths start as its factors' do (test_pose: the pose systems' smaller first step)
    assert {system.initial_step} == {f.initial_step for f in system.factors}


@pytest.mark.slow
def test_a_written_system_short_of_its_count_is_an_error_not_a_total_degree_run():
    """Grown from one solution the loops stop at half of a UR pair's 64 (robot 1's wrist flips
    share a socket); a written system has no total-degree kernels to fall back on."""
    system = system_of(*CASES[0][:3])
    full = system.witness

    def one(rng):
        p, x = full(rng)
        return p, x[:1]

    with pytest.raises(RuntimeError, match="start solutions of 64"):
        start_solution(replace(system, witness=one), use_cache=False)


@pytest.mark.slow
def test_the_cli_solves_a_pose_failure_coupled(tmp_path):
    args = ["0.3", "0.2", "0.4", "--quat", "0", "1", "0", "0", "--delta", "0.8", "--a", "0.5"]
    args += ["--segment", "3", "--roll", "90", "--robot2", "ur10-pose", "--json"]
    records = []
    for method in ("coupled", "decomposed"):
        out = run_cli("solve", "ur5-pose", *args, "--method", method, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        records.append(json.loads(out.stdout))
    coupled, decomposed = records
    assert coupled["method"] == "coupled" and coupled["paths"] == 64
    assert (
        (coupled["m_f"], coupled["n_pairs"]) == (decomposed["m_f"], decomposed["n_pairs"]) != (0, 0)
    )
    pairs = [p for p in coupled["configurations"] if p["within_limits"]]
    assert sum(p["configurations1"] * p["configurations2"] for p in pairs) == coupled["n_pairs"]
    for p in pairs:
        assert p["mating_position_residual_m"] <= 1e-9
        assert p["mating_orientation_residual_rad"] <= 1e-9
    assert list(tmp_path.iterdir()) == []
