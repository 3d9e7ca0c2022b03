import importlib
import json
import os
import subprocess
import sys
import textwrap
import time
import types
from dataclasses import replace
from functools import partial
from pathlib import Path

import numba
import numpy as np
import pytest
import sympy as sp

from coopws import api
from coopws.counts.multiplicity import ik_counts
from coopws.model.robot_files import load_robot, parse_robot
from coopws.numerics import solve
from coopws.numerics.solve import Solver, mark_duplicates
from coopws.numerics.start import (
    TOTAL_DEGREE_OPTIONS,
    distinct,
    solve_total_degree,
    start_solution,
    total_degree_starts,
)
from coopws.numerics.systems import coupled_system, ik_system
from coopws.numerics.tracker import (
    ReturnCode,
    TrackerOptions,
    _endpoint_code,
    _next_step,
    _step_bounds,
)

from . import oracles
from .support import arm_toml, random_arm

PLANAR, PUMA = load_robot("planar2"), load_robot("puma3")


GENERAL_3R = parse_robot(arm_toml(random_arm(np.random.default_rng(31)), "g3r"), "g3r.toml")


@pytest.mark.parametrize(
    "system, expected",
    [
        (ik_system(PLANAR), (2, 0)),
        (ik_system(PUMA), (4, 0)),
        (ik_system(GENERAL_3R), (4, 0)),
        (coupled_system(PLANAR, "2", PLANAR, 180.0), (4, 0)),
        (coupled_system(PUMA, "3", PUMA, 0.0), (16, 0)),
    ],
    ids=["planar-ik", "puma-ik", "general-3r-ik", "planar-coupled", "puma-coupled-seg3"],
)
def test_start_solve_counts_and_second_independent_solve(system, expected):
    """(solutions, total-degree paths): the IK systems start from a sampled configuration grown by
    monodromy loops to their root bound, the coupled ones from their witness; either way an
    independent total-degree run (20,736 paths for the PUMA pair) at the same p* finds the same
    set."""
    start = start_solution(system, seed=0, use_cache=False)
    assert (start.count, start.stats["paths"]) == expected
    if system.witness is None:  # the loops reached the bound: no total-degree run
        assert start.stats["sampled"] == 1 and start.count == system.root_bound
    else:
        assert start.stats["witness"] == 1
        assert "witness_short_of" not in start.stats  # the loops alone found them
    assert start.stats["monodromy_added"] == expected[0] - 1
    assert distinct(start.solutions).size == start.count  # no point twice
    again, stats = solve_total_degree(
        system, start.p_star, np.random.default_rng(12345), TOTAL_DEGREE_OPTIONS
    )
    assert again.shape[0] == expected[0]
    merged = np.vstack([start.solutions, again])
    assert distinct(merged).size == expected[0]


@pytest.mark.parametrize("tier, paths", [("own", 144), ("shared", 216)])
def test_a_sampled_start_below_its_root_bound_is_completed_by_a_total_degree_run(tier, paths):
    """A bound above the arm's count (5 for a 3-joint arm, whose most is 4) is never reached: the
    loops stop quiet and the total-degree run (144 paths; 216 for the shared form's full support)
    adds nothing the loops missed."""
    own = ik_system(PUMA)
    system = replace(own if tier == "own" else own.shared(), root_bound=5)
    start = start_solution(system, seed=0, use_cache=False)
    assert start.count == 4 and start.stats["paths"] == paths and start.stats["sampled"] == 1
    assert start.stats["nonsingular_solutions"] == 4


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
    of them) in this process, the lane tracker in the helper process (here it comes from the cache:
    this process waits for it), and neither the scalar tracker nor a total-degree kernel (the start
    reaches its root bound by monodromy); a second run compiles nothing."""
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
            "here": list(k.param.steps.lanes),
            "rest": [tracker.refine_range, multiplicity._imag_and_modulus,
                     multiplicity._representatives, solve._mark_duplicates, *k.param.steps[:3],
                     *k.total_degree.steps[:3]],
        }
        misses = {g: [sum(f.stats.cache_misses.values()) for f in fns]
                  for g, fns in groups.items()}
        unused = [tracker.track_range, *k.total_degree.steps[:3]]
        print(json.dumps({**misses, "compiled_unused": [len(f.signatures) for f in unused]}))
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
    assert sum(first["here"]) > 0 and first["compiled_unused"] == [0] * 4


def test_a_process_with_the_lane_tracker_loaded_compiles_a_first_use_without_a_helper(
    tmp_path, monkeypatch
):
    """Where the lane tracker is loaded (a study, a server, this test run), a first use starts no
    helper process: the kernels compile here when first needed, and the arm answers."""
    from coopws.numerics import first_use

    importlib.import_module("coopws.numerics.lanes")
    monkeypatch.setenv("COOPWS_CACHE", str(tmp_path))
    spawned = []
    monkeypatch.setattr(first_use.subprocess, "Popen", lambda *args, **kwargs: spawned.append(args))
    robot = load_robot("planar2")
    first_use.prepare_first_use(ik_system(robot))
    assert spawned == []
    points = np.random.default_rng(7).uniform(-2.0, 2.0, (200, 2))
    result = Solver(ik_system(robot)).solve(points)
    np.testing.assert_array_equal(
        ik_counts(result, robot).m, _oracle_m(robot, points, oracles.planar2)[0]
    )
    assert spawned == []


def _lane_kernels_stub():
    """What ``prepare_first_use`` reads of ``kernels_for``'s answer: a homotopy with lane steps."""
    return types.SimpleNamespace(param=types.SimpleNamespace(steps=types.SimpleNamespace(lanes=1)))


def test_a_first_uses_helper_starts_on_the_lane_tracker_before_the_kernel_module_is_written(
    tmp_path, monkeypatch
):
    """The helper process is started before this process generates the kernel module (about a
    second of sympy it spends on the lane tracker), and told once the module is there."""
    from coopws.numerics import first_use

    monkeypatch.setenv("COOPWS_CACHE", str(tmp_path))
    monkeypatch.setattr(first_use, "LANE_TRACKER", "a module this process has not loaded")
    probe, draft = tmp_path / "probe.txt", tmp_path / "probe.draft"
    # written whole, then renamed: this process stops the helper once the probe exists
    monkeypatch.setattr(
        first_use,
        "_COMPILE_FOR_START",
        "import os, sys; before = os.path.exists(sys.argv[1]); print('lanes', flush=True); "
        "line = sys.stdin.readline().strip(); "
        f"open({str(draft)!r}, 'w').write(f'{{before}} {{line}} {{os.path.exists(sys.argv[1])}}'); "
        f"os.replace({str(draft)!r}, {str(probe)!r})",
    )

    def kernels_for(system):
        deadline = time.monotonic() + 60
        while not probe.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        return _lane_kernels_stub()

    monkeypatch.setattr(first_use, "kernels_for", kernels_for)
    monkeypatch.setattr(first_use, "compile_aside", lambda *args, **kwargs: None)
    first_use.prepare_first_use(ik_system(load_robot("planar2")))
    assert probe.read_text() == "False written True"


def test_a_helper_that_stops_early_is_reported_and_the_first_use_goes_on(
    tmp_path, monkeypatch, capsys
):
    """A helper that exits before it is told the module is written (the line to it meets a closed
    pipe, now and when its stdin is closed): one line on stderr, and this process compiles on."""
    from coopws.numerics import first_use

    monkeypatch.setenv("COOPWS_CACHE", str(tmp_path))
    monkeypatch.setattr(first_use, "LANE_TRACKER", "a module this process has not loaded")
    monkeypatch.setattr(first_use, "_COMPILE_FOR_START", "import sys; sys.exit(3)")
    monkeypatch.setattr(first_use, "write_kernels", lambda system: time.sleep(1.0))
    compiled = []
    monkeypatch.setattr(
        first_use,
        "kernels_for",
        lambda system: compiled.append(system) or _lane_kernels_stub(),
    )
    monkeypatch.setattr(first_use, "compile_aside", lambda *args, **kwargs: None)
    first_use.prepare_first_use(ik_system(load_robot("planar2")))
    assert len(compiled) == 1
    assert capsys.readouterr().err == "coopws: the compiling helper process stopped early\n"


def test_make_install_compiles_the_trackers_and_the_kernels_any_position_arm_shares(monkeypatch):
    """``make install`` runs ``compile_at_install``: the trackers (below) and the shared kernels of
    exactly the structures a random 3-joint arm's and a random planar 2-joint arm's shared forms
    have, so that either answers its first use at once."""
    from coopws.numerics import first_use
    from coopws.numerics.structure import split

    from .support import planar_toml, random_limits

    makefile = (Path(__file__).parent.parent / "Makefile").read_text()
    assert "compile_at_install()" in makefile.split("install: $(STAMP)")[0]
    compiled = []
    monkeypatch.setattr(first_use, "compile_trackers", lambda: compiled.append("trackers"))
    monkeypatch.setattr(first_use, "kernels_for", lambda system: compiled.append(system))
    status = [0]

    def beside(command):  # the kernels' process, run here so that the stand-ins see its calls
        exec(command[-1])
        return types.SimpleNamespace(wait=lambda: status[0])

    monkeypatch.setattr(first_use.subprocess, "Popen", beside)
    first_use.compile_at_install()
    rng = np.random.default_rng(31)
    planar = {"links": [(float(rng.uniform(0.3, 1.2)), 0.0, *random_limits(rng)) for _ in "ab"]}
    arms = [
        parse_robot(arm_toml(random_arm(rng), "install-3r"), "install-3r.toml"),
        parse_robot(planar_toml(planar, "install-2r"), "install-2r.toml"),
    ]
    assert compiled[-1] == "trackers"
    assert [split(system).structure.digest for system in compiled[:-1]] == [
        split(ik_system(arm).shared()).structure.digest for arm in arms
    ]
    status[0] = 1  # a failed compile fails the install
    with pytest.raises(RuntimeError, match="shared kernels failed"):
        first_use.compile_at_install()


def test_make_install_compiles_the_shared_trackers_into_numbas_cache(tmp_path):
    """After ``compile_trackers`` (``make install``), a new process finds the lane tracker and the
    scalar tracker in numba's cache and compiles neither."""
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


# ---- duplicates, the far rule, retry rounds: the solver's bookkeeping on hand-built paths ----
def _planar_solutions(point):
    """(c1, s1, c2, s2) of the planar arm's two elbows at ``point`` (tests/oracles.py)."""
    q, _ = oracles.planar2(np.array([point], dtype=float))
    q = q[0]
    return np.column_stack([np.cos(q[:, 0]), np.sin(q[:, 0]), np.cos(q[:, 1]), np.sin(q[:, 1])])


def test_duplicates_are_within_an_absolute_and_relative_tolerance_of_earlier_successes():
    """max_k |x_ik - x_jk| <= 1e-7 (1 + max_k |x_jk|): absolute near 0, relative far out; the
    first of two equal endpoints stays SUCCESS, and an endpoint equal only to a failed path's end is
    no duplicate."""
    ok, bad = ReturnCode.SUCCESS, ReturnCode.MIN_STEP
    x = np.zeros((5, 3, 1), complex)
    x[0, :, 0] = [0.0, 5e-8, 1.0]  # near 0: 5e-8 <= 1e-7 (1 + 5e-8)
    x[1, :, 0] = [0.0, 2e-7, 1.0]
    x[2, :, 0] = [1e3, 1e3 + 5e-5, 1.0]  # 5e-5 <= 1e-7 (1 + 1000)
    x[3, :, 0] = [1e3, 1e3 + 2e-4, 1.0]
    x[4, :, 0] = [0.5, 0.5, 0.5]  # path 0 failed there
    codes = np.full((5, 3), ok, dtype=np.int64)
    codes[4, 0] = bad
    mark_duplicates(x, codes)
    dup = ReturnCode.DUPLICATE
    assert codes.tolist() == [
        [ok, dup, ok],
        [ok, ok, ok],
        [ok, dup, ok],
        [ok, ok, ok],
        [bad, ok, dup],
    ]


def test_a_duplicate_agrees_in_every_coordinate_and_nan_is_never_one():
    ok, dup = ReturnCode.SUCCESS, ReturnCode.DUPLICATE
    x = np.array(
        [
            [[1.0, 0.0, 0.0], [1.0, 0.0, 0.5]],  # equal but for the last coordinate
            [[0.3, np.nan, 0.0], [0.3, np.nan, 0.0]],
            [[0.2, 0.4, 0.6], [0.2, 0.4, 0.6 + 1e-9]],
        ],
        complex,
    )
    codes = np.full((3, 2), ok, dtype=np.int64)
    mark_duplicates(x, codes)
    assert codes.tolist() == [[ok, ok], [ok, ok], [ok, dup]]
    huge = np.array([[[1e160, 0, 0], [-1e160, 5e159, 1]], [[1e160, 0, 0], [1e160, 0, 0]]], complex)
    codes = np.full((2, 2), ok, dtype=np.int64)
    mark_duplicates(huge, codes)  # squares of these overflow: the moduli decide
    assert codes.tolist() == [[ok, ok], [ok, dup]]


def test_a_stall_late_and_far_beside_finite_endpoints_is_far_away_else_a_failure():
    """FAR_AWAY: MIN_STEP or MAX_STEPS, at t >= 0.9, with |x| >= 1e4, at a target with a SUCCESS
    path; short of any one condition the path keeps its failure code. AT_INFINITY: DIVERGED at
    t = 1 beyond max_norm (1e8), with or without finite endpoints beside it."""
    solver = Solver(ik_system(PLANAR))
    ok, mins, maxs, div = (
        ReturnCode.SUCCESS,
        ReturnCode.MIN_STEP,
        ReturnCode.MAX_STEPS,
        ReturnCode.DIVERGED,
    )
    cases = [  # (code of path 0, code, t and |x| of path 1, expected code of path 1)
        (ok, mins, 0.95, 1e5, ReturnCode.FAR_AWAY),
        (ok, maxs, 0.9, 1e4, ReturnCode.FAR_AWAY),  # both bounds included
        (ok, mins, 0.85, 1e5, mins),
        (ok, maxs, 0.95, 5e3, maxs),
        (mins, mins, 0.95, 1e5, mins),  # no finite endpoint beside it
        (ok, div, 0.95, 1e5, div),
        (ok, div, 1.0, 2e8, ReturnCode.AT_INFINITY),
        (div, div, 1.0, 2e8, ReturnCode.AT_INFINITY),
        (ok, div, 0.95, 2e8, div),  # short of t = 1
        (ok, div, 1.0, 1e5, div),  # within max_norm
    ]
    x = np.zeros((len(cases), 2, 4), complex)
    info = np.zeros((len(cases), 2, 5))
    for row, (code0, code1, t, norm, _) in enumerate(cases):
        x[row, 0] = _planar_solutions([1.0, 1.0])[0]
        x[row, 1] = [norm, 1.0, 1.0, 1.0]
        info[row, 0] = [code0, 10, 1.0 if code0 == ok else t, 1e-15, 1.0]
        info[row, 1] = [code1, 10, t, np.inf, np.inf]

    def fake_track(homotopy, starts, data, options):
        return x.copy(), info.copy()

    params = np.tile([1.0, 1.0], (len(cases), 1))
    with pytest.MonkeyPatch.context() as m:
        m.setattr(solve, "track", fake_track)
        _, codes, _ = solver._track(
            solver.start.p_star, solver.start.solutions, params, solver.options
        )
    assert codes[:, 1].tolist() == [int(c[-1]) for c in cases]


class _Scripted(Solver):
    """The planar solver whose tracking rounds return the given (x, codes, t) in turn, and which
    records the options and targets of each round."""

    def __init__(self, rounds):
        super().__init__(ik_system(PLANAR))
        self.rounds, self.seen = list(rounds), []

    def retry_start(self, round_=1):
        return self.start.p_star, self.start.solutions

    def _track(self, p_start, starts, params, options):
        x, codes, t = self.rounds.pop(0)
        self.seen.append((options, np.asarray(params).shape[0]))
        codes = np.asarray(codes, dtype=np.int64)
        info = np.zeros(codes.shape + (5,))
        info[..., 0], info[..., 1], info[..., 2] = codes, 7, t
        info[..., 3], info[..., 4] = 1e-15, 1.0
        return np.array(x, dtype=complex), codes.copy(), info


def test_retry_rounds_keep_the_better_result_each_tighter_than_the_last():
    """Only targets with a failed path are retried; a round's result replaces the kept one only
    with fewer failed paths; round 2 runs from round 1's tolerances tightened again."""
    ok, bad = ReturnCode.SUCCESS, ReturnCode.MAX_STEPS
    good = _planar_solutions([1.0, 1.0])
    first_x = np.stack([good, good + 1.0])
    rounds = [
        (first_x, [[ok, bad], [ok, ok]], 0.5),  # target 0 has one failure
        (first_x[:1] + 3.0, [[bad, bad]], 0.5),  # round 1: worse, not taken
        (good[None], [[ok, ok]], 1.0),  # round 2: all found
    ]
    solver = _Scripted(rounds)
    result = solver.solve([[1.0, 1.0], [0.5, 1.5]])
    assert result.codes.tolist() == [[ok, ok], [ok, ok]]
    np.testing.assert_array_equal(result.x[0], good)
    np.testing.assert_array_equal(result.x[1], first_x[1])
    assert result.retried.tolist() == [True, False] and result.failed.tolist() == [0, 0]
    base = solver.options
    assert solver.seen == [(base, 2), (base.tighter(), 1), (base.tighter().tighter(), 1)]


def test_a_path_the_endgame_settles_on_another_paths_end_is_a_duplicate():
    """A late stall that the singular endgame brings to a solution another path reached is marked
    DUPLICATE (a failure), not counted a second time."""
    ok, stall = ReturnCode.SUCCESS, ReturnCode.MIN_STEP
    good = _planar_solutions([1.0, 1.0])
    x = np.stack([good[0], good[0] + 1e-6])[None]
    rounds = [(x, [[ok, stall]], 1.0 - 1e-8)] * 3
    result = _Scripted(rounds).solve([[1.0, 1.0]])
    assert result.codes.tolist() == [[ok, ReturnCode.DUPLICATE]]
    np.testing.assert_allclose(result.x[0, 1], good[0], atol=1e-12)
    assert result.failed.tolist() == [1]


# ---- the tracker's rules, called as the compiled code calls them -------------------------------
def _code(residual, xnorm, cond, **change):
    info = np.zeros(5)
    _endpoint_code(residual, xnorm, cond, TrackerOptions(**change).as_array(), info)
    np.testing.assert_array_equal(info[3:], [residual, cond])
    return ReturnCode(int(info[0]))


def test_an_endpoint_is_judged_singular_then_by_residual_with_the_far_scaling():
    """Non-finite or |x| > max_norm: DIVERGED; cond > cond_max max(1, |x| / far_norm)^2:
    SINGULAR (checked before the residual); residual > residual_tol max(1, |x|): RESIDUAL."""
    ok, sing, res, div = (
        ReturnCode.SUCCESS,
        ReturnCode.SINGULAR,
        ReturnCode.RESIDUAL,
        ReturnCode.DIVERGED,
    )
    assert _code(1e-12, 0.5, 1e3) == ok
    assert _code(np.nan, 0.5, 1e3) == div and _code(1e-12, 2e8, 1e3) == div
    assert _code(1e-12, 1e8, 1e3) == ok  # |x| = max_norm is not beyond it
    # near: the plain bound (|x| / far_norm < 1 does not lower it)
    assert _code(1e-12, 50.0, 5e9) == ok and _code(1e-12, 50.0, 2e10) == sing
    # |x| = 10 far_norm: the bound 100 cond_max
    assert _code(1e-12, 1e3, 5e11) == ok and _code(1e-12, 1e3, 2e12) == sing
    assert _code(1e-12, 1e3, 5e11, far_norm=1e3) == sing
    # the residual bound: residual_tol below |x| = 1, relative above
    assert _code(5e-10, 0.5, 1.0) == ok and _code(2e-9, 0.5, 1.0) == res
    assert _code(5e-7, 1e3, 1.0) == ok and _code(2e-6, 1e3, 1.0) == res
    assert _code(1.0, 1.0, 1e11) == sing  # singular and a large residual: SINGULAR


def test_the_next_step_follows_the_first_correction_clamped():
    """h · 0.9 (predictor_tol / first)^(1/5), clamped to [0.5, max_growth] (to [0.5, 1] right
    after a rejection), then to max_step."""
    opts = TrackerOptions().as_array()
    bounds = _step_bounds(opts)

    def step(h, ratio, rejected=False, o=opts):
        first = 1e-2 / ratio if ratio != np.inf else 0.0
        return _next_step(h, first, rejected, o, _step_bounds(o))

    assert step(0.1, np.inf) == pytest.approx(0.2) and step(0.1, np.inf, True) == pytest.approx(0.1)
    assert step(0.1, 1e6) == pytest.approx(0.2) and step(0.1, 1e-6) == pytest.approx(0.05)
    assert step(0.1, 1.0) == pytest.approx(0.09)
    assert step(0.1, (0.6 / 0.9) ** 5) == pytest.approx(0.06)  # inside the clamp
    assert step(0.1, (1.8 / 0.9) ** 5) == pytest.approx(0.18)
    assert step(0.1, (1.8 / 0.9) ** 5, True) == pytest.approx(0.1)
    assert step(0.1, (0.45 / 0.9) ** 5) == pytest.approx(0.05)  # clamped below
    assert step(0.8, np.inf) == pytest.approx(1.0)  # max_step
    wide = TrackerOptions(max_growth=4.0, max_step=0.3).as_array()
    assert step(0.1, np.inf, o=wide) == pytest.approx(0.3)
    assert step(0.05, (3.6 / 0.9) ** 5, o=wide) == pytest.approx(0.18)
    low, high, stay = bounds  # the clamp's ratios, a hair outside the clamp's own edges
    assert 0.9 * low**0.2 == pytest.approx(0.5) and 0.9 * high**0.2 == pytest.approx(2.0)
    assert 0.9 * stay**0.2 == pytest.approx(1.0) and low < (0.5 / 0.9) ** 5 < high


def test_the_retry_setting_and_the_presets():
    """tighter(): predictor, corrector tolerances and the first step x0.1, max_step x0.5, max_steps
    x4, nothing else; "fast" is looser than the default, "conservative" tighter."""
    base = TrackerOptions(predictor_tol=2e-2, corrector_tol=4e-5, initial_step=0.4, max_step=0.8)
    t = base.tighter()
    assert (t.predictor_tol, t.corrector_tol, t.initial_step, t.max_step, t.max_steps) == (
        pytest.approx(2e-3),
        pytest.approx(4e-6),
        pytest.approx(0.04),
        pytest.approx(0.4),
        1600,
    )
    tightened = ("predictor_tol", "corrector_tol", "initial_step", "max_step", "max_steps")
    assert replace(t, **{k: getattr(base, k) for k in tightened}) == base
    default, fast = TrackerOptions.preset("default"), TrackerOptions.preset("fast")
    conservative = TrackerOptions.preset("conservative")
    assert default == TrackerOptions()
    for key in ("predictor_tol", "corrector_tol"):
        assert getattr(fast, key) > getattr(default, key) > getattr(conservative, key)
    assert conservative.max_step < default.max_step and conservative.max_steps > default.max_steps


def test_distinct_keeps_first_occurrences_within_a_relative_and_absolute_tolerance():
    """Points closer than tol (1 + max_k |p_k|) to a kept one are dropped, the first kept."""
    points = np.array([[0.0], [5e-7], [2e-6], [1e3], [1e3 + 5e-4], [1e3 + 2e-3], [2e-6 + 1e-7]])
    assert distinct(points).tolist() == [0, 2, 3, 5]
    assert distinct(points, tol=1e-9).tolist() == [0, 1, 2, 3, 4, 5, 6]
    assert distinct(np.zeros((0, 2))).tolist() == []


def test_total_degree_starts_solve_the_start_system_on_the_patch():
    """One start per root-of-unity tuple: x_i^d_i = x0^d_i, r·(x, x0) = 1, all distinct."""
    r = np.array([0.3 + 0.2j, -0.7 + 0.1j, 0.4 - 0.9j, 1.1 + 0.5j])
    starts = total_degree_starts((2, 3, 1), r)
    assert starts.shape == (6, 4)
    x, x0 = starts[:, :3], starts[:, 3:]
    np.testing.assert_allclose(x ** np.array([2, 3, 1]), x0 ** np.array([2, 3, 1]), atol=1e-12)
    np.testing.assert_allclose(starts @ r, 1.0, atol=1e-12)
    assert distinct(starts / x0).size == 6


def test_monodromy_stops_after_quiet_loops_in_a_row_find_nothing_new(monkeypatch):
    """Loops add solutions as scripted (loop 1 and 3 one each): the count of quiet loops restarts
    after a find, so with 3 quiet loops it stops after loop 6; max_loops stops it sooner."""
    from coopws.numerics import start

    found = {1: [[2.0]], 3: [[3.0]], 5: []}

    class Counter:
        loop = 0

    def fake_refine(homotopy, x, p, options):
        Counter.loop += 1
        new = np.array(found.get(Counter.loop, []), dtype=complex).reshape(-1, 1)
        x = np.vstack([x, new])
        return x, np.zeros((x.shape[0], 5))

    def fake_track(homotopy, x, data, options):
        return x[None], np.zeros((1, x.shape[0], 5))

    monkeypatch.setattr(start, "_refine_at", fake_refine)
    monkeypatch.setattr(start, "track", fake_track)
    monkeypatch.setattr(start, "kernels_for", lambda system: type("K", (), {"param": None}))
    monkeypatch.setattr(start, "generic_params", lambda system, rng: np.zeros(1))
    one = np.array([[1.0 + 0j]])
    solutions, stats = start.monodromy_complete(None, np.zeros(1), one, None, 3, 30)
    assert sorted(solutions[:, 0].real) == [1.0, 2.0, 3.0]
    assert stats == {"monodromy_loops": 6, "monodromy_added": 2}
    Counter.loop = 0
    solutions, stats = start.monodromy_complete(None, np.zeros(1), one, None, 3, 2)
    assert stats == {"monodromy_loops": 2, "monodromy_added": 1}
    Counter.loop = 0  # a root bound of 2: complete after loop 1's find
    solutions, stats = start.monodromy_complete(None, np.zeros(1), one, None, 3, 30, 2)
    assert stats == {"monodromy_loops": 1, "monodromy_added": 1}


def test_start_caches_are_keyed_by_system_and_seed():
    """Another seed or another system is another start file (two seeds never share a p*)."""
    from coopws.numerics.start import start_path

    planar, puma = ik_system(PLANAR), ik_system(PUMA)
    paths = {start_path(s, seed) for s in (planar, puma) for seed in (0, 1)}
    assert len(paths) == 4
    a, b = start_solution(planar, 0), start_solution(planar, 1)
    assert np.abs(a.p_star - b.p_star).max() > 1e-3 and a.count == b.count == 2


def test_a_two_joint_arm_with_an_axis_off_z_has_no_root_bound():
    """Two joints fitted to (x, y) with a tilted axis (an arm built in code: a file's 2-joint arm
    must be planar) have more than a planar arm's 2 solutions (4 here): its start runs the
    total-degree homotopy, not loops that would stop at 2."""
    tilted_joint = replace(PLANAR.joints[0], axis=(0.0, 0.5, 3**0.5 / 2))
    tilted = replace(PLANAR, joints=(tilted_joint, *PLANAR.joints[1:]))
    assert ik_system(PLANAR).root_bound == 2 and ik_system(tilted).root_bound is None
    start = start_solution(ik_system(tilted), seed=0, use_cache=False)
    assert start.stats["paths"] == 16 and "sampled" not in start.stats and start.count == 4
