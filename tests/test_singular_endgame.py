"""The singular endgame (README, "Where paths head for a singular solution"): targets drawn on a
wrist singularity by the oracle's own FK (θ5 = 0: joints 4 and 6 turn about one axis, a curve of
configurations), where the paths that head for the curve stall at t ≈ 1. Without the endgame
nearly every such UR target has failed paths; with it they end SINGULAR, and the geometry says
where: on the singular set sin θ5 = 0. Near the singularity (θ5 = 10^-5) the targets are regular:
nothing fails and the counts are the closed form's."""

from __future__ import annotations

import numpy as np
import pytest

from coopws import api
from coopws.numerics import endgame as endgame_module
from coopws.numerics import solve as solve_module
from coopws.numerics.endgame import STALLED, settle
from coopws.numerics.pose_systems import pose_system
from coopws.numerics.solve import solver_for
from coopws.numerics.tracker import ReturnCode

from . import oracle_pose as oracle
from .oracle_pose import flagged_counts, pose_rows

TARGETS = 150
S5 = 9  # the unknowns are c1, s1, ..., c6, s6


def wrist_targets(name, n, theta5, seed=5):
    """n (7,) pose rows of FK at random in-limit configurations with θ5 set, and the FK frames."""
    rows, conv, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / f"{name}.toml")
    assert rows[4]["min_deg"] < 0 < rows[4]["max_deg"]
    q = oracle.random_in_limit_configurations(rows, n, np.random.default_rng(seed))
    q[:, 4] = theta5
    frames = oracle.dh_fk(rows, q, conv, tool)
    return pose_rows(frames), frames


@pytest.mark.parametrize("name, without", [("ur10-pose", 0.5), ("irb120-pose", 0.1)])
def test_paths_to_a_wrist_singularity_end_singular_on_it(name, without, monkeypatch):
    solver = solver_for(pose_system(api.load_robot(name)))
    rows, _ = wrist_targets(name, TARGETS, 0.0)
    result = solver.solve(rows)
    with monkeypatch.context() as m:
        m.setattr(solve_module, "singular_endgame", lambda s, x, c, t, p, o: (x, c, t * np.nan, t))
        bare = solver.solve(rows)
    # the rule matters here (UR10: 97 % of the targets with failed paths, IRB 120: 20 %) ...
    assert np.count_nonzero(bare.failed) >= without * TARGETS
    # ... and with it nearly nothing fails
    assert np.count_nonzero(result.failed) <= 0.02 * TARGETS, result.code_counts()
    ended = (result.codes == ReturnCode.SINGULAR) & np.isin(bare.codes, STALLED)
    assert ended.sum() >= TARGETS // 3
    # on the singular set itself: sin θ5 = 0 (complex points of the curve included)
    assert np.abs(result.x[..., S5][ended]).max() <= 1e-6
    assert np.all(result.residual[ended] <= 1e-9)


def test_the_shared_kernels_settle_with_the_arms_own_equations(monkeypatch):
    """A solver on the shared kernels settles its stalled paths with the arm's own equations (the
    same, with exact zeros: 20 times cheaper to evaluate than the shared form's)."""
    own = pose_system(api.load_robot("ur10-pose"))
    solver = solve_module._prepared(own, 0, "shared")
    assert solver.system is own.shared()
    settled_with, settle = [], endgame_module.settle

    def recorded(system, *args):
        settled_with.append(system)
        return settle(system, *args)

    monkeypatch.setattr(endgame_module, "settle", recorded)
    rows, _ = wrist_targets("ur10-pose", 20, 0.0)
    result = solver.solve(rows)
    assert settled_with and all(system is own for system in settled_with)
    assert np.count_nonzero(result.failed) <= 1, result.code_counts()


@pytest.mark.parametrize("name", ["ur10-pose", "irb120-pose"])
def test_near_a_wrist_singularity_nothing_fails_and_counts_are_the_closed_forms(name):
    rows, frames = wrist_targets(name, TARGETS, 1e-5)
    counts = api.solve_poses(name, rows).counts
    assert counts.failed.sum() == 0
    expected, flags = flagged_counts(name, frames)
    mismatched = np.flatnonzero(counts.m != expected)
    assert all(flags[mismatched]), mismatched
    assert len(mismatched) <= 0.02 * TARGETS


def test_a_regular_endpoint_settles_at_itself_as_a_success():
    """The rank test: a generic target's regular endpoints are regular solutions, not singular."""
    name = "ur10-pose"
    rows, conv, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / f"{name}.toml")
    system = pose_system(api.load_robot(name))
    solver = solver_for(system)
    targets, _ = oracle.random_targets(rows, conv, tool, 5, np.random.default_rng(2))
    params = pose_rows(targets)
    result = solver.solve(params)
    checked = 0
    for t, s in zip(*np.nonzero(result.codes == ReturnCode.SUCCESS)):
        point, code, residual, _ = settle(system, result.x[t, s], params[t], solver.options)
        assert code == ReturnCode.SUCCESS and np.abs(point - result.x[t, s]).max() <= 1e-9
        assert residual <= 1e-12
        checked += 1
    assert checked >= 10
