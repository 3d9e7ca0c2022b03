"""How paths end where the IK has no finite solution, or only far ones, against closed forms.

On the z axis x = y = 0 of an arm with a shoulder offset d (the UR5, d = d4; the PUMA, d = d2 - d3)
the first joint's equations x = c1 R - d s1, y = s1 R + d c1 give x^2 + y^2 = R^2 + d^2, and with
u = c1 + i s1, v = c1 - i s1: x + i y = u (R + i d), x - i y = v (R - i d), u v = 1. At x = y = 0,
u v (R^2 + d^2) = 0 contradicts u v = 1: no finite solution, every path goes to infinity. A distance
rho off the axis, R = ±sqrt(rho^2 - d^2) and |c1| ~ d / rho: finite, complex (rho < d), huge near
the axis. Points beyond the arm's reach have no real solution; their complex solutions are far
(|x| ~ |p|^2) but regular. Everything here is written from these formulas, not from coopws.
"""

import json

import numpy as np
import pytest

from coopws import api
from coopws.cli.main import main
from coopws.counts.multiplicity import beyond_reach
from coopws.numerics.endgame import singular_endgame
from coopws.numerics.solve import Solver, SolveResult
from coopws.numerics.systems import ik_system
from coopws.numerics.tracker import ReturnCode, TrackerOptions, _at_infinity, _growth

from . import oracles

# the arms' published figures: lateral (shoulder) offset d, shoulder height h, upper arm L1,
# forearm L2
ARMS = {
    "ur5": {"d": 0.10915, "h": 0.089159, "L1": 0.425, "L2": 0.39225},
    "puma3": {
        "d": oracles.PUMA_D,
        "h": 0.0,
        "L1": oracles.PUMA_A2,
        "L2": float(np.hypot(oracles.PUMA_A3, oracles.PUMA_D4)),
    },
}


def first_joint(point, d):
    """(c1, s1) of both branches R = ±sqrt(rho^2 - d^2), complex; None where there is none
    (x = y = 0)."""
    x, y = complex(point[0]), complex(point[1])
    if x == 0 and y == 0:
        return None
    out = []
    for sign in (1.0, -1.0):
        R = sign * np.sqrt(complex(x * x + y * y - d * d))
        # (R + i d)(R - i d) = x^2 + y^2: the factor that cancels comes from the other one
        a, b = R + 1j * d, R - 1j * d
        if abs(a) < abs(b):
            a = (x * x + y * y) / b
        else:
            b = (x * x + y * y) / a
        u, v = (x + 1j * y) / a, (x - 1j * y) / b
        assert abs(u * v - 1.0) < 1e-6
        out.append(((u + v) / 2, (u - v) / 2j))
    return out


def real_solutions(name, point) -> int:
    """Real solutions of the shoulder-offset arm: R = ±sqrt(rho^2 - d^2) real, then a 2-link arm
    (L1, L2) reaching (R, z - h) in the vertical plane: two elbows inside its annulus."""
    arm = ARMS[name]
    rho2 = point[0] ** 2 + point[1] ** 2
    if rho2 <= arm["d"] ** 2:
        return 0
    reach = np.hypot(np.sqrt(rho2 - arm["d"] ** 2), point[2] - arm["h"])
    return 4 if abs(arm["L1"] - arm["L2"]) < reach < arm["L1"] + arm["L2"] else 0


def expected_m(name, point) -> int:
    """m from the closed form: the UR5's ±360° joints give 2^3 configurations per real solution; the
    PUMA's limits from tests/oracles.py (its own trigonometric IK)."""
    if name == "ur5":
        return 8 * real_solutions(name, point)
    q, _ = oracles.puma3(np.asarray([point], dtype=float))
    inside = oracles.in_limits(q[0], oracles.LIMITS_DEG["puma3"])
    return int(inside.sum())


def _finite_norm(name, point) -> float:
    """The smallest max(|Re|, |Im|) of c1, s1 over the finite solutions (inf: none)."""
    sols = first_joint(point, ARMS[name]["d"])
    if sols is None:
        return np.inf
    return min(max(abs(z.real), abs(z.imag)) for pair in sols for z in pair)


Z_VALUES = (-0.5, -0.1, 0.0, 0.2, 0.3, 0.5)


@pytest.mark.parametrize("name", ["ur5", "puma3"])
def test_z_axis_has_no_finite_solution_and_no_failed_path(name):
    """Every path on the z axis ends AT_INFINITY (the growth test): m = 0, no failed path."""
    points = [[0.0, 0.0, z] for z in Z_VALUES]
    for p in points:
        assert first_joint(p, ARMS[name]["d"]) is None and expected_m(name, p) == 0
    sol = api.solve_points(name, points)
    assert (sol.result.codes == ReturnCode.AT_INFINITY).all(), sol.result.code_counts()
    assert sol.result.no_finite.all() and sol.counts.no_finite.all()
    assert sol.counts.m.tolist() == [0] * len(points)
    assert sol.counts.failed.tolist() == [0] * len(points)
    assert sol.counts.singular.tolist() == [0] * len(points)


@pytest.mark.parametrize(
    "name, point",
    [("puma3", [0.0, -1.1102230246251565e-16, -0.7425]), ("ur5", [0.0, 0.0, 0.5839333333333333])],
)
def test_the_studies_z_axis_points_have_no_failed_path(name, point):
    """A point of each paper-scale study's map on the z axis, solved with the studies' seed: one of
    its paths reached t = 1 in about 20 steps at |x| ~ 2e8, beyond max_norm (DIVERGED, four failed
    paths on the map) where its growth test had too little history; no finite solution is that far
    (the PUMA's is 1e-16 off the axis: |c1| ~ d / rho ~ 1e15)."""
    assert expected_m(name, point) == 0 and _finite_norm(name, point) > 1e14
    sol = api.solve_points(name, [point], seed=1)
    assert (sol.result.codes == ReturnCode.AT_INFINITY).all(), sol.result.code_counts()
    assert sol.counts.no_finite.all() and sol.counts.failed.tolist() == [0]
    assert sol.counts.m.tolist() == [0]


@pytest.mark.parametrize("name", ["ur5", "puma3"])
@pytest.mark.parametrize("offset", [1e-9, 1e-3, 0.05, 0.3])
def test_near_the_z_axis_m_and_class_follow_the_closed_form(name, offset):
    """1e-9 off the axis the finite solutions have |c1| ~ d / rho ~ 1e8 (about max_norm): beyond
    what double precision tracks (the paths stall near 3e5), so no finite solution, m = 0. Farther
    off they are finite and found: m from the closed form (0 inside the cylinder rho < d, where they
    are complex), no failed path. (Between 1e4 and 1e6 either may happen: 1e-6 off the axis,
    |c1| ~ 1e5, the paths still reach them.)"""
    points = [[offset * np.cos(a), offset * np.sin(a), z] for a, z in ((0.0, 0.3), (2.0, -0.2))]
    sol = api.solve_points(name, points)
    for t, p in enumerate(points):
        assert sol.counts.m[t] == expected_m(name, p), (p, sol.result.code_counts())
        assert sol.counts.failed[t] == 0 and sol.counts.singular[t] == 0
        far, near = _finite_norm(name, p) > 1e6, _finite_norm(name, p) < 1e4
        assert far or near
        assert bool(sol.counts.no_finite[t]) == far
        if not sol.counts.no_finite[t]:
            assert (sol.result.codes[t] == ReturnCode.SUCCESS).all()
            # the found c1, s1 are the closed form's (both branches, up to order)
            found = sorted(np.abs(sol.result.x[t, :, :2]).max(axis=1))
            pairs = first_joint(p, ARMS[name]["d"])
            norms = sorted(max(abs(c), abs(s)) for c, s in pairs)
            assert np.allclose(found[0], norms[0], rtol=1e-6) and np.allclose(
                found[-1], norms[-1], rtol=1e-6
            )


@pytest.mark.parametrize(
    "change",
    [
        {"growth_norm": 1e12},  # the norm never reaches the bound
        {"growth_decades": 40},  # more decades than double precision has
        {"growth_tol": -1.0},  # no two rates agree
    ],
)
def test_the_growth_test_needs_each_of_its_conditions(change):
    """Without any one condition of the growth test the z-axis paths stay failures (counted)."""
    solver = Solver(ik_system(api.load_robot("puma3")), options=TrackerOptions(**change))
    result = solver.solve([[0.0, 0.0, 0.3]], retry=False)
    assert not (result.codes == ReturnCode.AT_INFINITY).any(), result.code_counts()
    assert result.failed.tolist() == [4] and not result.no_finite.any()


def test_a_path_cut_short_is_a_failure_not_at_infinity():
    """Paths stopped by max_steps at a regular target did not grow: MAX_STEPS, failures."""
    solver = Solver(ik_system(api.load_robot("puma3")), options=TrackerOptions(max_steps=1))
    result = solver.solve([[0.4, 0.2, 0.3]], retry=False)
    assert (result.codes == ReturnCode.MAX_STEPS).all()
    assert result.failed.tolist() == [4] and not result.no_finite.any()


def _result(codes) -> SolveResult:
    codes = np.asarray(codes, dtype=np.int64)
    T, S = codes.shape
    zeros = np.zeros((T, S))
    return SolveResult(np.zeros((T, S, 2), complex), codes, zeros, zeros, zeros, np.zeros(T, bool))


def test_a_path_at_infinity_beside_finite_endpoints_is_a_failure():
    """Only a target whose every path went to infinity has no finite solution; one such path among
    finite endpoints is a failed path."""
    inf, ok, sing = ReturnCode.AT_INFINITY, ReturnCode.SUCCESS, ReturnCode.SINGULAR
    result = _result([[inf, inf, inf, inf], [inf, ok, ok, ok], [inf, inf, sing, ok]])
    assert result.no_finite.tolist() == [True, False, False]
    assert result.failed.tolist() == [0, 1, 2] and result.singular.tolist() == [0, 0, 1]


def test_far_away_paths_and_empty_targets_are_not_failures():
    """FAR_AWAY is neither a failure nor singular; a target with no paths at all is not one
    without finite solutions."""
    far, ok, sing = ReturnCode.FAR_AWAY, ReturnCode.SUCCESS, ReturnCode.SINGULAR
    result = _result([[far, ok, far, ok], [far, far, sing, ReturnCode.MIN_STEP]])
    assert result.failed.tolist() == [0, 1] and result.singular.tolist() == [0, 1]
    assert result.no_finite.tolist() == [False, False]
    empty = _result(np.zeros((2, 0), dtype=np.int64))
    assert empty.no_finite.tolist() == [False, False] and empty.failed.tolist() == [0, 0]


def test_a_target_with_a_path_at_infinity_is_retried():
    """A diverging path at a target with finite solutions is retried from the second start, like
    every failure (here the first pass's path 0 is made to end AT_INFINITY)."""

    class OneDiverges(Solver):
        first = True

        def _track(self, p_start, starts, params, options):
            x, codes, info = super()._track(p_start, starts, params, options)
            if OneDiverges.first:
                OneDiverges.first = False
                codes[:, 0] = ReturnCode.AT_INFINITY
            return x, codes, info

    solver = OneDiverges(ik_system(api.load_robot("puma3")))
    result = solver.solve([[0.4, 0.2, 0.3]])
    assert result.retried.tolist() == [True]
    assert (result.codes == ReturnCode.SUCCESS).all() and result.failed.tolist() == [0]


def _history(ts, norm):
    """The growth test's history along accepted steps at ``ts`` with |x| = norm(1 - t)."""
    opts = TrackerOptions().as_array()
    state = (1.0, 1.0, 0.0, 1.0, 0.0)
    states = []
    for t in ts:
        state = _growth(t, norm(1.0 - t), *state, opts)
        states.append(state)
    return states, opts


def test_the_growth_test_checkpoints_and_counts_agreeing_rates():
    """A checkpoint is the first step with 1 - t <= 0.6 (1 - t at the last one); its rate is
    log(n / n_c) / log(s_c / s); agreeing rates (within growth_tol) extend the run, another
    rate starts a new one at the last checkpoint."""
    states, opts = _history([0.3, 0.4], lambda s: s**-2)
    assert states[0] == (1.0, 1.0, 0.0, 1.0, 0.0)  # 0.7 > 0.6: no checkpoint
    s, n, rate, s_run, streak = states[1]
    assert (s, n, s_run, streak) == (pytest.approx(0.6), pytest.approx(0.6**-2), 1.0, 0.0)
    assert rate == pytest.approx(2.0)
    ts = 1.0 - 0.5 ** np.arange(1, 14)  # s halves: every step a checkpoint
    states, opts = _history(ts, lambda s: 3.0 * s**-2)
    assert [st[4] for st in states[:4]] == [0.0, 0.0, 1.0, 2.0]  # 3 s^-2: n_c = 1 bends the first
    assert all(st[2] == pytest.approx(2.0) for st in states[1:])
    s, n, _, s_run, streak = states[-1]
    assert s_run == pytest.approx(0.5) and streak == 11.0
    assert (
        _at_infinity(int(ReturnCode.MIN_STEP), s, n, s_run, streak, opts) == ReturnCode.AT_INFINITY
    )
    # the rate changes (growth from 2 to 3): the run restarts at the checkpoint before
    bent = [s**-2 if s > 2**-6 else 2**12 * (s * 2**6) ** -3 for s in 0.5 ** np.arange(1, 14)]
    states, _ = _history(ts, lambda s: bent[int(round(-np.log2(s))) - 1])
    assert states[6][4] == 0.0 and states[6][3] == pytest.approx(2**-6)
    assert states[7][4] == 1.0 and states[7][2] == pytest.approx(3.0)
    # from 2 to 2.15: within growth_tol = 0.1 of 2, relatively: the run goes on
    bent = [s**-2 if s > 2**-6 else 2**12 * (s * 2**6) ** -2.15 for s in 0.5 ** np.arange(1, 14)]
    states, _ = _history(ts, lambda s: bent[int(round(-np.log2(s))) - 1])
    assert states[6][4] == 6.0 and states[6][2] == pytest.approx(2.15)


def test_at_infinity_needs_a_failure_a_long_enough_run_and_a_large_norm():
    """AT_INFINITY only for MIN_STEP, MAX_STEPS, DIVERGED in affine tracking, with an agreeing
    streak, a run of at least growth_decades decades of 1 - t, and |x| >= growth_norm."""
    opts = TrackerOptions().as_array()
    inf = int(ReturnCode.AT_INFINITY)
    for code in (ReturnCode.MIN_STEP, ReturnCode.MAX_STEPS, ReturnCode.DIVERGED):
        assert _at_infinity(int(code), 1e-3, 1e2, 1e-1, 1.0, opts) == inf
    assert _at_infinity(int(ReturnCode.SINGULAR), 1e-3, 1e2, 1e-1, 1.0, opts) == ReturnCode.SINGULAR
    assert _at_infinity(2, 1e-3, 1e2, 0.99e-1, 1.0, opts) == 2  # short of 2 decades
    assert _at_infinity(2, 1e-3, 0.99e2, 1e-1, 1.0, opts) == 2  # below growth_norm
    assert _at_infinity(2, 1e-3, 1e2, 1e-1, 0.0, opts) == 2  # no agreement yet
    projective = TrackerOptions(homogeneous_index=0).as_array()
    assert _at_infinity(2, 1e-3, 1e2, 1e-1, 1.0, projective) == 2


def test_only_late_stalls_go_through_the_endgame():
    """A stalled path (MIN_STEP, MAX_STEPS, RESIDUAL) within LATE of t = 1 settles; one stalled
    earlier, or a path that ended otherwise, keeps its code and point."""
    system = ik_system(api.load_robot("planar2"))
    q = np.radians([30.0, 60.0])  # the planar arm's regular configuration (1 + cos 30°, ...)
    exact = np.array([np.cos(q[0]), np.sin(q[0]), np.cos(q[1]), np.sin(q[1])])
    point = np.array([np.cos(q[0]) + np.cos(q.sum()), np.sin(q[0]) + np.sin(q.sum())])
    kinds = [
        (ReturnCode.MIN_STEP, 1.0 - 1e-7, ReturnCode.SUCCESS),
        (ReturnCode.MAX_STEPS, 1.0 - 1e-6, ReturnCode.SUCCESS),
        (ReturnCode.RESIDUAL, 1.0, ReturnCode.SUCCESS),
        (ReturnCode.MIN_STEP, 1.0 - 1e-5, ReturnCode.MIN_STEP),
        (ReturnCode.DIVERGED, 1.0 - 1e-7, ReturnCode.DIVERGED),
    ]
    x = np.tile(exact + 1e-4, (1, len(kinds), 1)).astype(complex)
    codes = np.array([[k for k, _, _ in kinds]], dtype=np.int64)
    t = np.array([[v for _, v, _ in kinds]])
    x2, codes2, residual, cond = singular_endgame(
        system, x, codes, t, point[None], TrackerOptions()
    )
    assert codes2[0].tolist() == [int(e) for _, _, e in kinds]
    settled = codes2[0] == ReturnCode.SUCCESS
    np.testing.assert_allclose(x2[0, settled], np.tile(exact, (3, 1)), atol=1e-12)
    np.testing.assert_array_equal(x2[0, ~settled], x[0, ~settled])
    assert np.isnan(residual[0, ~settled]).all() and (residual[0, settled] < 1e-12).all()


# ---- points far beyond reach -------------------------------------------------------------------
@pytest.mark.parametrize("name", ["planar2", "puma3", "ur5"])
@pytest.mark.parametrize("factor", [10.0, 1000.0])
def test_far_points_are_beyond_reach_with_m_zero_and_regular_endpoints(name, factor):
    """At 10x and 1000x the reach: beyond_reach, m = 0, and every path ends at a regular (complex)
    endpoint: none singular, none failed (the condition number grows as |x|^2 there)."""
    robot = api.load_robot(name)
    reach = robot.reach()
    # the reach bound holds: FK at random joint angles never goes beyond it
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (20000, robot.n))
    assert np.linalg.norm(robot.fk(q), axis=1).max() <= reach
    directions = np.random.default_rng(1).standard_normal((3, robot.dim))
    points = factor * reach * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    sol = api.solve_points(robot, points)
    assert beyond_reach(robot, points).all()
    assert sol.counts.m.tolist() == [0, 0, 0] and sol.counts.n_real.tolist() == [0, 0, 0]
    assert sol.counts.singular.tolist() == [0, 0, 0] and sol.counts.failed.tolist() == [0, 0, 0]
    assert (sol.result.codes == ReturnCode.SUCCESS).all(), sol.result.code_counts()
    # the endpoints really are far: |x| grows as |p|^2 (here c2 ~ |p|^2 / (2 L1 L2) and its like)
    assert np.abs(sol.result.x).max() > 0.1 * (factor * reach) ** 2


def test_beyond_reach_is_the_reach_bound():
    robot = api.load_robot("puma3")
    reach = robot.reach()
    points = [[0.5 * reach, 0, 0], [0, 0, 0.999 * reach], [0, 1.001 * reach, 0], [0, 0, 0]]
    assert beyond_reach(robot, points).tolist() == [False, False, True, False]


def test_cli_solve_reports_beyond_reach_and_no_finite_solution(capsys):
    """`coopws solve --json` says beyond_reach (m = 0, no singular path) and no_finite_solution."""
    assert main(["solve", "ur5", "400", "100", "500", "--json"]) == 0
    far = json.loads(capsys.readouterr().out)
    assert far["beyond_reach"] is True and far["m"] == 0 and far["singular_paths"] == 0
    assert far["failed_paths"] == 0 and far["no_finite_solution"] is False
    assert main(["solve", "ur5", "0", "0", "0.3", "--json"]) == 0
    axis = json.loads(capsys.readouterr().out)
    assert axis["no_finite_solution"] is True and axis["beyond_reach"] is False
    assert axis["m"] == 0 and axis["failed_paths"] == 0
    assert main(["solve", "ur5", "0.3", "0.1", "0.2"]) == 0
    text = capsys.readouterr().out
    assert "beyond_reach=False" in text and "no_finite_solution=False" in text
