import json
import os
import subprocess
import sys
import textwrap
from functools import partial
from pathlib import Path

import numba
import numpy as np
import pytest
import sympy as sp

from coopws import api
from coopws.counts.multiplicity import ik_counts
from coopws.model.robot_files import load_robot, parse_robot
from coopws.numerics.solve import Solver
from coopws.numerics.start import (
    TOTAL_DEGREE_OPTIONS,
    distinct,
    solve_total_degree,
    start_solution,
)
from coopws.numerics.systems import coupled_system, ik_system
from coopws.numerics.tracker import ReturnCode, TrackerOptions

from . import oracles
from .support import arm_toml, random_arm

PLANAR, PUMA = load_robot("planar2"), load_robot("puma3")


@pytest.mark.parametrize(
    "system, expected",
    [
        (ik_system(PLANAR), (2, 16)),
        (ik_system(PUMA), (4, 144)),
        (coupled_system(PLANAR, "2", PLANAR, 180.0), (4, 0)),
        (coupled_system(PUMA, "3", PUMA, 0.0), (16, 0)),
    ],
    ids=["planar-ik", "puma-ik", "planar-coupled", "puma-coupled-seg3"],
)
def test_start_solve_counts_and_second_independent_solve(system, expected):
    """(solutions, total-degree paths): the IK systems start by a total-degree run, the coupled
    ones from their witness by monodromy loops; either way an independent total-degree run (other
    gamma, other patch; 20,736 paths for the PUMA pair) at the same p* finds the same set."""
    start = start_solution(system, seed=0, use_cache=False)
    assert (start.count, start.stats["paths"]) == expected
    if system.witness is None:  # the total-degree run alone found them all
        assert start.stats["nonsingular_solutions"] == expected[0]
    else:
        assert start.stats["witness"] == 1 and start.stats["monodromy_added"] == expected[0] - 1
        assert "witness_short_of" not in start.stats  # the loops alone found them
    again, stats = solve_total_degree(
        system, start.p_star, np.random.default_rng(12345), TOTAL_DEGREE_OPTIONS
    )
    assert again.shape[0] == expected[0]
    merged = np.vstack([start.solutions, again])
    assert distinct(merged).size == expected[0]


def _oracle_m(robot, points, oracle):
    q, margin = oracle(points)
    limits = [[j.min_deg, j.max_deg] for j in robot.joints]
    exists = ~np.isnan(q[..., 0])
    inside = exists & oracles.in_limits(np.nan_to_num(q), limits)
    # distance of each oracle solution to the nearest joint limit (radians)
    lim = np.radians(limits)
    d = np.abs(((np.nan_to_num(q)[..., None] - lim[None, None]) + np.pi) % (2 * np.pi) - np.pi).min(
        axis=(-1, -2)
    )
    near_limit = np.where(exists, d, np.inf).min(axis=1)
    return inside.sum(axis=1), margin, near_limit


@pytest.mark.parametrize(
    "robot, half, oracle",
    [(PLANAR, 2.0, oracles.planar2), (PUMA, 0.9, oracles.puma3)],
    ids=["planar2", "puma3"],
)
def test_multiplicity_matches_closed_form_on_uniform_samples(robot, half, oracle):
    points = np.random.default_rng(2024).uniform(-half, half, (10_000, robot.dim))
    sol = api.solve_points(robot, points)
    m_oracle, margin, near_limit = _oracle_m(robot, points, oracle)
    mismatch = np.flatnonzero(sol.counts.m != m_oracle)
    assert mismatch.size <= 1  # >= 99.99 %
    for t in mismatch:  # every mismatch explained: at a limit or a singular configuration
        assert margin[t] < 1e-6 or near_limit[t] < 1e-6, (points[t], sol.counts.m[t], m_oracle[t])
    # FK residual of every real configuration
    real = sol.counts.real
    targets = np.broadcast_to(points[:, None, :], real.shape + (robot.dim,))[real]
    assert np.abs(robot.fk(sol.counts.q[real]) - targets).max() <= 1e-9
    assert sol.counts.failed.sum() == 0


def test_oracle_is_not_trivially_agreeing():
    """The comparison above can fail: a perturbed arm gives different counts."""
    points = np.random.default_rng(5).uniform(-0.9, 0.9, (2000, 3))
    m_oracle, _, _ = _oracle_m(PUMA, points, oracles.puma3)
    assert 0 < m_oracle.mean() < 4
    shifted = api.solve_points(PUMA, points + np.array([0.05, 0.0, 0.0])).counts.m
    assert np.count_nonzero(shifted != m_oracle) > 50


# the PUMA's segment 2 at an asymmetric yaw, the system of test_mistakes' PUMA case (one compile)
@pytest.mark.parametrize(
    "robot, half, segment, delta, a, yaw",
    [
        (PLANAR, 2.0, "2", 1.606, 0.406, 180.0),
        (PLANAR, 2.0, "1", 1.87, 1.0, 180.0),
        (PUMA, 0.9, "3", 0.9, 0.5, 180.0),
        (PUMA, 0.9, "tool", 0.6, 0.3, 180.0),
        (PUMA, 0.9, "2", 0.84, 0.9, 37.0),
    ],
)
def test_coupled_equals_decomposed(robot, half, segment, delta, a, yaw):
    points = np.random.default_rng(7).uniform(-half, half, (1000, robot.dim))
    grasp = api.Grasp(delta, a, segment, yaw2_deg=yaw)
    dec = api.solve_post_failure(robot, points, grasp, method="decomposed")
    cou = api.solve_post_failure(robot, points, grasp, method="coupled")
    ok = (dec.failed == 0) & (cou.failed == 0)
    assert ok.mean() > 0.995
    np.testing.assert_array_equal(dec.n_pairs[ok], cou.n_pairs[ok])
    np.testing.assert_array_equal(dec.m_f[ok], cou.m_f[ok])
    assert dec.n_pairs.sum() > 0 and dec.m_f.sum() > 0


def test_serial_and_parallel_give_identical_results():
    points = np.random.default_rng(11).uniform(-0.9, 0.9, (3000, 3))
    solver = Solver(ik_system(PUMA), seed=0)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        serial = solver.solve(points)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        parallel = solver.solve(points)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(serial.x, parallel.x)
    np.testing.assert_array_equal(serial.codes, parallel.codes)


@pytest.mark.parametrize(
    "robot, q_deg", [(PLANAR, [0.0, 90.0]), (PUMA, [0.0, -90.0, 90.0]), (PUMA, [90.0, 0.0, 0.0])]
)
def test_configurations_with_exact_zero_coordinates_are_found(robot, q_deg):
    q = np.radians(q_deg)
    point = robot.fk(q)
    sol = api.solve_points(robot, point[None])
    found = sol.counts.q[0][sol.counts.real[0]]
    assert np.abs(found - q).max(axis=1).min() < 1e-9


def test_failed_and_singular_paths_are_counted_apart_not_dropped():
    """The planar origin is a genuinely singular target (l1 = l2: a circle of solutions with q2 =
    180°, the double root c2 = -1 on the inner workspace boundary): its paths end SINGULAR, reported
    as singular, not as solver failures. On the PUMA's z axis (x = y = 0) there is no finite
    solution: every path ends AT_INFINITY, neither failed nor singular (tests/test_endgame.py).
    Paths cut short (max_steps) are failures. Targets not all SUCCESS are retried first; every path
    is reported."""
    sol = api.solve_points(PLANAR, [[0.0, 0.0], [1.0, 1.0]])
    assert sol.counts.singular[0] == 2 and sol.counts.failed[0] == 0 and sol.counts.m[0] == 0
    assert sol.counts.singular[1] == sol.counts.failed[1] == 0 and sol.counts.m[1] == 2
    assert sol.result.retried.tolist() == [True, False] == sol.counts.retried.tolist()
    assert (sol.result.codes[0] == ReturnCode.SINGULAR).all()
    puma = api.solve_points(PUMA, [[0.0, 0.0, -0.5]])
    codes = puma.result.codes[0]
    assert (codes == ReturnCode.AT_INFINITY).all() and puma.counts.no_finite[0]
    assert puma.counts.failed[0] == puma.counts.singular[0] == 0 and puma.result.retried[0]
    assert puma.result.x.shape[1] == codes.size == 4  # every path is reported, failed or not
    short = Solver(ik_system(PUMA), options=TrackerOptions(max_steps=1))
    short = short.solve([[0.4, 0.2, 0.3]], retry=False)
    codes = short.codes[0]
    assert (
        short.failed[0]
        == np.count_nonzero((codes != ReturnCode.SUCCESS) & (codes != ReturnCode.SINGULAR))
        == 4
    )
    assert short.singular[0] == 0 and not short.no_finite[0]


def test_presets_agree():
    points = np.random.default_rng(9).uniform(-0.9, 0.9, (2000, 3))
    reference = api.solve_points(PUMA, points).counts.m
    for name in ("fast", "conservative"):
        solver = Solver(ik_system(PUMA), options=TrackerOptions.preset(name))
        np.testing.assert_array_equal(ik_counts(solver.solve(points), PUMA).m, reference)


def test_second_run_compiles_nothing_and_a_first_use_splits_its_compilation(tmp_path):
    """Every cache empty (numba's too): a first use compiles the parameter homotopy's kernels (some
    of them) and the scalar tracker of the total-degree run in this process, the lane tracker in
    the helper process (here it comes from the cache: this process waits for it), the total-degree
    kernels in whichever process gets to each first; a second run compiles nothing."""
    script = textwrap.dedent("""
        import json, numpy as np
        from coopws import api
        from coopws.counts import multiplicity
        from coopws.numerics import solve, tracker
        from coopws.numerics.kernels import kernels_for
        from coopws.numerics.systems import ik_system
        robot = api.load_robot("planar2")
        api.solve_points(robot, [[1.0, 1.0]])
        from coopws.numerics import lanes
        k = kernels_for(ik_system(robot))
        groups = {
            "aside": [lanes.track_lanes_range, lanes.track_lanes, lanes.refine_lanes_range],
            "here": [tracker.track_range, *k.param.steps.lanes],
            "rest": [tracker.refine_range, multiplicity._imag_and_modulus,
                     multiplicity._representatives, solve._mark_duplicates, *k.param.steps[:3],
                     *k.total_degree.steps[:3]],
        }
        print(json.dumps({g: [sum(f.stats.cache_misses.values()) for f in fns]
                          for g, fns in groups.items()}))
    """)
    cache = tmp_path / "cache"
    env = {**os.environ, "COOPWS_CACHE": str(cache), "NUMBA_CACHE_DIR": str(cache / "numba")}
    first, second = (
        json.loads(
            subprocess.run(
                [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
            ).stdout.splitlines()[-1]
        )
        for _ in range(2)
    )
    assert all(v == 0 for misses in second.values() for v in misses)
    assert first["aside"] == [0] * 3
    assert first["here"][0] > 0 and sum(first["here"][1:]) > 0


def test_make_install_compiles_the_shared_trackers_into_numbas_cache(tmp_path):
    """``make install`` runs ``compile_trackers``; after it, a new process finds the lane tracker
    and the scalar tracker in numba's cache and compiles neither."""
    makefile = (Path(__file__).parent.parent / "Makefile").read_text()
    assert "compile_trackers()" in makefile.split("install: $(STAMP)")[0]
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    run = partial(subprocess.run, env=env, capture_output=True, text=True, check=True)
    run([sys.executable, "-c", "from coopws.numerics import tracking; tracking.compile_trackers()"])
    script = textwrap.dedent("""
        import json
        from coopws.numerics import lanes, tracker
        tracker.track_range.compile(tracker.TRACK_RANGE_SIG)
        functions = [lanes.track_lanes_range, lanes.track_lanes, tracker.track_range]
        print(json.dumps([(sum(f.stats.cache_misses.values()), sum(f.stats.cache_hits.values()))
                          for f in functions]))
    """)
    stats = json.loads(run([sys.executable, "-c", script]).stdout.splitlines()[-1])
    assert all(misses == 0 and hits > 0 for misses, hits in stats)


def test_a_witness_start_that_falls_short_is_completed_by_a_total_degree_run(monkeypatch):
    """Monodromy loops that stop early (here: none at all) leave fewer solutions than robot 1's
    IK count times robot 2's; the start solve then runs the total degree at the same p*."""
    from coopws.numerics import start

    def no_loops(system, p_star, solutions, rng, *limits):
        return solutions, {"monodromy_loops": 0, "monodromy_added": 0}

    monkeypatch.setattr(start, "monodromy_complete", no_loops)
    found = start_solution(coupled_system(PLANAR, "2", PLANAR, 180.0), seed=0, use_cache=False)
    assert found.count == 4 and found.stats["witness_short_of"] == 4


def _random_pair(seed):
    rng = np.random.default_rng(seed)
    return tuple(parse_robot(arm_toml(random_arm(rng), f"r{k}"), f"r{k}.toml") for k in (1, 2))


@pytest.mark.parametrize(
    "pair, yaw", [("planar", 180.0), (4, 37.0), (9, -60.0)], ids=["planar2", "random-4", "random-9"]
)
def test_the_coupled_witness_solves_the_system_of_any_arm_pair(pair, yaw):
    """Random 3R arms (arbitrary twists, offsets) and the planar arm, every segment: the witness
    is a point of the system at a complex parameter point, and regular there."""
    robot1, robot2 = (PLANAR, PLANAR) if pair == "planar" else _random_pair(pair)
    for segment in robot1.segments():
        system = coupled_system(robot1, segment.label, robot2, yaw)
        p, x = system.witness(np.random.default_rng(1))
        assert np.abs(p.imag).max() > 1e-3  # generic: complex
        symbols = system.unknowns + system.params
        F = sp.lambdify(symbols, list(system.equations))
        J = sp.lambdify(symbols, sp.Matrix(system.equations).jacobian(system.unknowns))
        assert np.abs(F(*x, *p)).max() < 1e-9, segment.label
        sigma = np.linalg.svd(np.array(J(*x, *p), dtype=complex), compute_uv=False)
        assert sigma[-1] > 1e-6 * sigma[0], segment.label
