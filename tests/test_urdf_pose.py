"""URDF pose arms (``task = "pose"`` in a URDF robot TOML: six study joints, ``tip``, ``tip_point``
and ``tip_rpy_deg``) against Pinocchio loading the same URDF (an FK that shares no code with
coopws's), Hawkins' closed-form UR IK (``tests/oracle_pose.py``), and a Franka Panda with one joint
held."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopws import api
from coopws.model.robot_files import load_robot, parse_robot

from . import oracle_pose as oracle
from .oracle_pose import NEAR_LIMIT, NEAR_SINGULAR, limit_distance, pose_rows
from .support import run_cli

pin = pytest.importorskip("pinocchio")
ERD = "cmeel.prefix/share/example-robot-data/robots"
UR5_URDF = f"{ERD}/ur_description/urdf/ur5_robot.urdf"
PANDA_URDF = f"{ERD}/panda_description/urdf/panda.urdf"
UR5_LIMITS = np.full((6, 2), [-2 * math.pi, 2 * math.pi])  # UR's spec: ±360° on every joint
PANDA_HOLD_DEG = 45.0
PANDA = f"""name = "panda-pose"
task = "pose"
urdf_package = "example-robot-data"
urdf = "{PANDA_URDF}"
joints = ["panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4", "panda_joint5",
          "panda_joint6"]
tip = "panda_link8"
tip_point = [0.0, 0.0, 0.1034]   # panda_hand_tcp: the hand's -45° yaw, then 0.1034 m along z
tip_rpy_deg = [0.0, 0.0, -45.0]
hold = {{ panda_joint7 = {PANDA_HOLD_DEG} }}
"""

UR5_POSE = f"""name = "ur5-tool"
task = "pose"
urdf_package = "example-robot-data"
urdf = "{UR5_URDF}"
joints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
          "wrist_2_joint", "wrist_3_joint"]
tip = "wrist_3_link"
tip_rpy_deg = [-90.0, 0.0, 0.0]
"""
SIX = '"wrist_2_joint", "wrist_3_joint"]'


def _pinocchio(rel: str):
    """Pinocchio's model and data of a URDF among example-robot-data's files (located by
    importlib.metadata, not by coopws)."""
    import importlib.metadata

    dist = importlib.metadata.distribution("example-robot-data")
    model = pin.buildModelFromUrdf(str(dist.locate_file(rel)))
    return model, model.createData()


def pin_frames(rel: str, frame: str, q: np.ndarray, tail=()) -> np.ndarray:
    """(N, 4, 4) Pinocchio's placement of ``frame`` at the study angles q (N, 6) followed by the
    held values ``tail`` (radians) and zeros."""
    model, data = _pinocchio(rel)
    fid = model.getFrameId(frame)
    out = []
    for qi in np.atleast_2d(q):
        full = np.zeros(model.nq)
        full[: 6 + len(tail)] = np.concatenate([qi, tail])
        pin.framesForwardKinematics(model, data, full)
        out.append(data.oMf[fid].homogeneous.copy())
    return np.array(out)


def residuals(found: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(N,) max of the position error (m) and the rotation angle of Tᵀ·target (rad)."""
    position = np.linalg.norm(found[:, :3, 3] - targets[:, :3, 3], axis=1)
    relative = np.einsum("nji,njk->nik", found[:, :3, :3], targets[:, :3, :3])
    cos = (np.trace(relative, axis1=1, axis2=2) - 1) / 2
    skew = relative - np.swapaxes(relative, 1, 2)
    sin = np.linalg.norm(skew[:, [2, 0, 1], [1, 2, 0]], axis=1) / 2  # arccos loses digits near 0
    return np.maximum(position, np.arctan2(sin, cos))


def nearest_gap(found: np.ndarray, q: np.ndarray) -> float:
    """The largest joint difference modulo 2π of the found configuration nearest to q."""
    if not len(found):
        return math.inf
    return float(np.abs(np.angle(np.exp(1j * (found - q)))).max(axis=1).min())


def test_ur5_urdf_pose_tool_frame_is_pinocchios_tool0():
    robot = load_robot("ur5-urdf-pose")
    assert robot.task == "pose" and robot.n == 6
    q = np.random.default_rng(21).uniform(-2 * math.pi, 2 * math.pi, (200, 6))
    np.testing.assert_allclose(robot.fk_pose(q), pin_frames(UR5_URDF, "tool0", q), atol=1e-9)
    # a tool turned about all three axes: Pinocchio's own URDF rpy (Rz(Y)·Ry(P)·Rx(R)) composed
    rpy, offset = [30.0, -50.0, 70.0], [0.01, 0.0823, -0.02]
    text = UR5_POSE.replace("[-90.0, 0.0, 0.0]", str(rpy)) + f"tip_point = {offset}\n"
    turned = parse_robot(text, "turned.toml")
    tool = pin.SE3(pin.rpy.rpyToMatrix(*np.radians(rpy)), np.array(offset)).homogeneous
    expected = pin_frames(UR5_URDF, "wrist_3_link", q) @ tool
    np.testing.assert_allclose(turned.fk_pose(q), expected, atol=1e-9)


def test_coopws_robots_lists_ur5_urdf_pose_as_a_pose_arm():
    line = next(
        row for row in run_cli("robots").stdout.splitlines() if row.startswith("ur5-urdf-pose\t")
    )
    assert "\tpose, 6 joints, URDF" in line and "example-robot-data" in line, line


@pytest.mark.slow
def test_ur5_urdf_pose_finds_every_generating_configuration():
    """200 poses by Pinocchio's FK of random in-limit configurations: each generating configuration
    is found, m equals Hawkins' closed form (the URDF's base_link is UR's DH base turned 180° about
    z), every counted configuration reaches its target by Pinocchio's FK, no path fails."""
    rng = np.random.default_rng(2112)
    q = rng.uniform(UR5_LIMITS[:, 0], UR5_LIMITS[:, 1], (200, 6))
    T = pin_frames(UR5_URDF, "tool0", q)
    sol = api.solve_poses("ur5-urdf-pose", pose_rows(T))
    assert sol.counts.failed.sum() == 0
    rows = oracle.ur_rows(*oracle.UR["ur5-pose"])
    in_dh = np.diag([-1.0, -1.0, 1.0, 1.0]) @ T  # the target in UR's DH base
    mismatches = []
    for t in range(len(q)):
        found = sol.counts.q[t][sol.counts.real[t]]
        assert nearest_gap(found, q[t]) <= 1e-6, t
        closed, sigma = oracle.ur_ik(*oracle.UR["ur5-pose"], in_dh[t])
        expected = oracle.in_limit_count(closed, rows)
        if int(sol.counts.m[t]) != expected:
            flagged = sigma.min() < NEAR_SINGULAR or limit_distance(closed, rows) < NEAR_LIMIT
            mismatches.append((t, int(sol.counts.m[t]), expected, bool(flagged)))
    assert all(flagged for *_, flagged in mismatches) and len(mismatches) <= 1, mismatches
    t_idx, s_idx = np.nonzero(sol.counts.real)
    reached = pin_frames(UR5_URDF, "tool0", sol.counts.q[t_idx, s_idx])
    assert residuals(reached, T[t_idx]).max() <= 1e-9


@pytest.mark.slow
def test_a_panda_with_joint_7_held_is_a_pose_arm_end_to_end(tmp_path):
    path = tmp_path / "panda-pose.toml"
    path.write_text(PANDA)
    robot = load_robot(str(path))
    assert robot.task == "pose" and robot.held == (("panda_joint7", PANDA_HOLD_DEG),)
    tail = [math.radians(PANDA_HOLD_DEG)]
    rng = np.random.default_rng(7)
    lo, hi = robot.limits_rad.T
    q = rng.uniform(lo, hi, (8, 6))
    T = pin_frames(PANDA_URDF, "panda_hand_tcp", q, tail)
    np.testing.assert_allclose(robot.fk_pose(q), T, atol=1e-12)
    sol = api.solve_poses(robot, pose_rows(T))
    assert sol.counts.failed.sum() == 0 and (sol.counts.m >= 1).all()
    for t in range(len(q)):
        found = sol.counts.q[t][sol.counts.weight[t] > 0]
        assert nearest_gap(found, q[t]) <= 1e-6, t
    t_idx, s_idx = np.nonzero(sol.counts.real)
    reached = pin_frames(PANDA_URDF, "panda_hand_tcp", sol.counts.q[t_idx, s_idx], tail)
    assert residuals(reached, T[t_idx]).max() <= 1e-9


@pytest.mark.parametrize(
    "old, new, field, value",
    [
        (SIX, '"wrist_2_joint"]', "joints", "'wrist_2_joint']"),  # 5 study joints
        (SIX, '"wrist_2_joint", "wrist_3_joint", "ee_fixed_joint"]', "joints", "'ee_fixed_joint'"),
        ("[-90.0, 0.0, 0.0]", "[nan, 0.0, 0.0]", "tip_rpy_deg", "nan"),
        ("[-90.0, 0.0, 0.0]", "[-90.0, 0.0]", "tip_rpy_deg", "[-90.0, 0.0]"),
        ("[-90.0, 0.0, 0.0]", '"x"', "tip_rpy_deg", "'x'"),
        ('task = "pose"', 'task = "poses"', "task", "'poses'"),
        # a position arm (3 joints) has no orientation
        ('task = "pose"\n', "", "tip_rpy_deg", "[-90.0, 0.0, 0.0]"),
    ],
)
def test_bad_urdf_pose_files_name_the_field_and_value(old, new, field, value):
    text = UR5_POSE.replace(old, new)
    if not new:
        text = text.replace(', "wrist_1_joint",\n          "wrist_2_joint", "wrist_3_joint"]', "]")
    assert text != UR5_POSE
    with pytest.raises(api.InputError) as refused:
        parse_robot(text, "bad.toml")
    message = str(refused.value)
    assert f"bad.toml: {field}:" in message and value in message and "\n" not in message, message


def test_a_bad_urdf_pose_file_is_one_line_exit_2_and_nothing_written(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(UR5_POSE.replace(SIX, '"wrist_2_joint"]'))
    out = run_cli("solve", str(path), "0.3", "0.2", "0.4", "--quat", "1", "0", "0", "0")
    assert out.returncode == 2 and out.stdout == "", out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "joints" in out.stderr, out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_the_pose_fields_leave_position_urdf_arms_alone():
    good = parse_robot(UR5_POSE, "good.toml")
    assert good.task == "pose" and good.tip_point == (0.0, 0.0, 0.0)
    ur5 = load_robot("ur5-urdf")
    assert ur5.task == "position" and ur5.n == 3
