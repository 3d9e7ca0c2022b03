"""The singular endgame (README, "Where paths head for a singular solution"): targets drawn on a
wrist singularity by the oracle's own FK (θ5 = 0: joints 4 and 6 turn about one axis, a curve of
configurations), where the paths that head for the curve stall at t ≈ 1. Without the endgame
nearly every such UR target has failed paths; with it they end SINGULAR, and the geometry says
where: on the singular set sin θ5 = 0."""

from __future__ import annotations

import numpy as np
import pytest

from coopws import api
from coopws.numerics.endgame import settles_singular
from coopws.numerics.solve import solver_for
from coopws.numerics.systems import pose_system
from coopws.numerics.tracker import ReturnCode

from . import oracle_pose as oracle
from .oracle_pose import pose_rows

TARGETS = 150
S5 = 9  # the unknowns are c1, s1, ..., c6, s6


def wrist_singular_targets(name, n, seed=5):
    """n (7,) pose rows of FK at random in-limit configurations with θ5 = 0, and the arm's rows."""
    rows, conv, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / f"{name}.toml")
    assert rows[4]["min_deg"] < 0 < rows[4]["max_deg"]
    q = oracle.random_in_limit_configurations(rows, n, np.random.default_rng(seed))
    q[:, 4] = 0.0
    return pose_rows(oracle.dh_fk(rows, q, conv, tool))


@pytest.mark.parametrize("name", ["ur10-pose", "irb120-pose"])
def test_paths_to_a_wrist_singularity_end_singular_on_it(name):
    system = pose_system(api.load_robot(name))
    solver = solver_for(system)
    rows = wrist_singular_targets(name, TARGETS)
    result = solver.solve(rows)
    # without the endgame: 97 % of the UR10's targets (and 20 % of the IRB 120's) have failed paths
    assert np.count_nonzero(result.failed) <= 0.02 * TARGETS, result.code_counts()
    tracked = solver._track(solver.start.p_star, solver.start.solutions, rows, solver.options)[1]
    ended_by_endgame = (result.codes == ReturnCode.SINGULAR) & (tracked != ReturnCode.SINGULAR)
    assert ended_by_endgame.sum() >= TARGETS // 3
    # the singular set itself: sin θ5 = 0 (complex points of the curve included)
    assert np.abs(result.x[..., S5][ended_by_endgame]).max() <= 1e-6
    assert np.all(result.residual[result.codes == ReturnCode.SUCCESS] <= 1e-9)


def test_a_regular_endpoint_does_not_settle_singular():
    """The rank test: a generic target's regular endpoints are solutions but not singular."""
    name = "ur10-pose"
    rows, conv, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / f"{name}.toml")
    system = pose_system(api.load_robot(name))
    solver = solver_for(system)
    targets, _ = oracle.random_targets(rows, conv, tool, 5, np.random.default_rng(2))
    params = pose_rows(targets)
    result = solver.solve(params)
    checked = 0
    for t, s in zip(*np.nonzero(result.codes == ReturnCode.SUCCESS)):
        point, singular = settles_singular(system, result.x[t, s], params[t], solver.options)
        assert not singular and np.abs(point - result.x[t, s]).max() <= 1e-9
        checked += 1
    assert checked >= 10
