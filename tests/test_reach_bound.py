"""The reach sphere and the pose test of ``model.reach_bound``: never violated by the oracle's own
forward kinematics (random DH arms of both conventions, the built-in arms, a URDF arm through
Pinocchio), tight for the UR5, its culled poses without a real IK solution (the pose solve and the
closed forms agree), and a reach map and a pose study's chunk with the culling equal to those
without."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pandas as pd
import pytest

from coopws.counts import posefailure
from coopws.counts.multiplicity import pose_counts
from coopws.model.reach_bound import pose_bound, reach_sphere, unreachable_poses
from coopws.model.robot_files import builtin_names, load_robot, parse_robot
from coopws.numerics.pose_systems import pose_system
from coopws.numerics.solve import solver_for
from coopws.study import pose_study, reach
from coopws.study.pose_config import parse_pose_study
from coopws.study.reach import ReachConfig, reach_map

from . import oracle_pose as oracle

UR5 = oracle.UR["ur5-pose"]
CONFIGURATIONS = 10_000


def random_dh(rng, joints: int, convention: str) -> tuple[list[dict], dict, str]:
    """(rows, tool, robot TOML) of an arm with arbitrary twists, offsets, lengths and a tool row."""
    rows = [
        {
            "alpha_deg": float(rng.uniform(-180, 180)),
            "a": float(rng.uniform(-0.5, 0.5)),
            "d": float(rng.uniform(-0.4, 0.4)),
            "offset_deg": float(rng.uniform(-180, 180)),
            "min_deg": -180.0,
            "max_deg": 180.0,
        }
        for _ in range(joints)
    ]
    tool = {k: float(rng.uniform(-0.3, 0.3)) for k in ("a", "d")}
    tool |= {k: float(rng.uniform(-180, 180)) for k in ("alpha_deg", "theta_deg")}
    lines = ['name = "random"', f'convention = "{convention}"']
    lines += ['task = "pose"'] if joints == 6 else []
    for row in rows:
        lines += ["[[joints]]"] + [f"{k} = {v!r}" for k, v in row.items()]
    lines += ["[tool]"] + [f"{k} = {v!r}" for k, v in tool.items()]
    return rows, tool, "\n".join(lines) + "\n"


def assert_bound_holds(robot, frames: np.ndarray) -> None:
    """No tool frame (N, 4, 4) of the oracle's FK leaves the sphere or fails the pose test."""
    sphere = reach_sphere(robot)
    distance = np.linalg.norm(frames[:, :3, 3] - sphere.centre, axis=1)
    assert distance.max() <= sphere.radius, (distance.max(), sphere.radius)
    assert sphere.radius <= robot.reach() * (1 + 1e-8)  # never looser than the chord sum
    if robot.task == "pose":
        assert not unreachable_poses(robot, frames[:, :3, 3], frames[:, :3, :3]).any()


@pytest.mark.parametrize("convention", ["standard", "modified"])
@pytest.mark.parametrize("joints", [3, 6])
@pytest.mark.parametrize("seed", range(4))
def test_no_configuration_of_a_random_arm_leaves_the_bound(convention, joints, seed):
    rng = np.random.default_rng([seed, joints])
    rows, tool, text = random_dh(rng, joints, convention)
    robot = parse_robot(text, "random.toml")
    q = rng.uniform(-math.pi, math.pi, (CONFIGURATIONS, joints))
    frames = oracle.dh_fk(rows, q, convention, tool)
    # stretched configurations probe the bound where it is nearly met
    assert_bound_holds(robot, frames)


@pytest.mark.parametrize("name", [n for n in builtin_names() if "-urdf" not in n])
def test_no_configuration_of_a_builtin_dh_arm_leaves_the_bound(name):
    rows, convention, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / f"{name}.toml")
    q = np.random.default_rng(5).uniform(-math.pi, math.pi, (CONFIGURATIONS, len(rows)))
    frames = oracle.dh_fk(rows, q, convention, tool)
    if name == "planar2":  # the planar arm's frames: its task point is the xy of the tool origin
        frames[:, 2, 3] = 0.0
    assert_bound_holds(load_robot(name), frames)


@pytest.mark.parametrize("name", ["ur5-urdf", "ur10-urdf"])
def test_no_configuration_of_a_urdf_arm_leaves_the_bound(name):
    pin = pytest.importorskip("pinocchio")
    from coopws.model.urdf_files import packaged_file

    robot = load_robot(name)
    with open(oracle.BUILTIN_ROBOTS / f"{name}.toml", "rb") as f:
        spec = tomllib.load(f)
    model = pin.buildModelFromUrdf(str(packaged_file(spec["urdf_package"], spec["urdf"], name)))
    data, tip = model.createData(), model.getFrameId(spec["tip"])
    slots = [model.joints[model.getJointId(j)].idx_q for j in spec["joints"]]

    def task_point(q3):
        q = np.zeros(model.nq)
        q[slots] = q3
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[tip].translation.copy()

    # Pinocchio's root frame is the robot's: the same task point at q = 0
    np.testing.assert_allclose(task_point(np.zeros(3)), robot.fk(np.zeros(3)), atol=1e-9)
    q = np.random.default_rng(7).uniform(-math.pi, math.pi, (3000, 3))
    points = np.array([task_point(qi) for qi in q])
    sphere = reach_sphere(robot)
    assert np.linalg.norm(points - sphere.centre, axis=1).max() <= sphere.radius
    assert sphere.radius < robot.reach()


def test_the_ur5_bounds_are_tight_where_the_chord_sum_is_not():
    robot = load_robot("ur5-pose")
    rows, convention, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / "ur5-pose.toml")
    sphere = reach_sphere(robot)
    assert robot.reach() == pytest.approx(1.1925, abs=1e-4)  # the loose bound, unchanged
    assert sphere.radius < 0.951
    np.testing.assert_allclose(sphere.centre, [0.0, 0.0, UR5[0]], atol=1e-9)  # the shoulder
    q = np.random.default_rng(2).uniform(-math.pi, math.pi, (200_000, 6))
    sampled = np.linalg.norm(
        oracle.dh_fk(rows, q, convention, tool)[:, :3, 3] - sphere.centre, axis=1
    )
    assert sampled.max() >= sphere.radius - 2e-3
    # the wrist (axes 5 and 6 meet d6 behind the flange): the longest reach of the arm before it,
    # |a2| + |a3| + d5 in the arm's plane and the offset d4 across it
    d1, a2, a3, d4, d5, d6 = UR5
    bound = pose_bound(robot)
    wrist = np.flatnonzero(np.abs(bound.tool_points[:, 2] + d6) < 1e-9)
    assert wrist.size
    assert bound.radii[wrist].min() == pytest.approx(math.hypot(-a2 - a3 + d5, d4), abs=1e-6)


@pytest.mark.parametrize("name", ["ur5-pose", "irb120-pose"])
def test_culled_poses_have_no_real_solution(name):
    robot = load_robot(name)
    rows, convention, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / f"{name}.toml")
    frames = oracle.random_pose_box(robot.box(), 4000, np.random.default_rng(3))
    culled = unreachable_poses(robot, frames[:, :3, 3], frames[:, :3, :3])
    sphere = reach_sphere(robot)
    inside = np.linalg.norm(frames[:, :3, 3] - sphere.centre, axis=1) <= sphere.radius
    # the pose test culls more than the sphere: poses whose position is within reach
    assert (culled & inside).sum() >= 20
    pick = np.concatenate([np.flatnonzero(culled & inside)[:30], np.flatnonzero(culled)[:10]])
    targets = oracle.pose_rows(frames[pick])
    counts, _ = pose_counts(solver_for(pose_system(robot), 0).solve(targets), robot, targets)
    assert counts.failed.sum() == 0
    assert (counts.n_real == 0).all(), counts.n_real
    for T in frames[pick]:
        assert len(oracle.oracle_solutions(name, rows, convention, tool, T)[0]) == 0


def test_a_map_with_culling_equals_the_map_without(tmp_path, monkeypatch):
    config = ReachConfig(load_robot("ur5-pose"), 0.25, 8, seed=4)
    culled = reach_map(config, tmp_path / "culled", quiet=True)
    monkeypatch.setattr(reach, "unreachable_poses", keep_every_pose)
    every = reach_map(config, tmp_path / "every", quiet=True)
    tables = [pd.read_parquet(d / "reach.parquet") for d in (culled, every)]
    # a failed path at a culled pose is not tracked any more: the only column that may differ
    assert (tables[0].pop("failed_paths") <= tables[1].pop("failed_paths")).all()
    pd.testing.assert_frame_equal(*tables)
    a, b = (json.loads((d / "metadata.json").read_text())["figures"] for d in (culled, every))
    assert a.pop("poses_culled") > 0 and b.pop("poses_culled") == 0
    assert a.pop("paths") < b.pop("paths")
    assert a.pop("failed_paths") <= b.pop("failed_paths")
    assert a == b


def keep_every_pose(robot, positions, rotations):
    return np.zeros(len(positions), bool)


def test_a_pose_study_chunk_with_culling_equals_the_chunk_without(monkeypatch):
    config = parse_pose_study(
        {
            "kind": "pose-failure",
            "name": "cull",
            "robot1": "ur5-pose",
            "robot2": ["ur5-pose", "ur10-pose"],
            "samples": 60,
            "seed": 2,
            "delta": [0.6, 1.4],
            "a": [0.5],
            "segments": ["2", "3"],
            "roll_deg": [0.0],
            "lam": [0.0],
        }
    )
    rows, _ = pose_study.sample_poses(config)
    culled = pose_study.compute_chunk(config, rows)
    for module in (pose_study, posefailure):
        monkeypatch.setattr(module, "unreachable_poses", keep_every_pose)
    every = pose_study.compute_chunk(config, rows)
    assert culled.pop("paths")[0] < every.pop("paths")[0]
    culled.pop("seconds"), every.pop("seconds")
    for key in ("failed1", "failed2", "failed_f"):  # a failed path at a culled pose is not tracked
        assert (culled.pop(key) <= every.pop(key)).all()
    assert culled.keys() == every.keys()
    for key, values in culled.items():
        np.testing.assert_array_equal(values, every[key], err_msg=key)
    assert culled["m1"].min() == 0 and culled["m_f"].max() > 0
