"""Collision-free counts of pose arms after a failure (README, "Collisions"): the socket's grasp
contact, hand-made UR5 cases, the records, an arm without a model, bad input, and the socket-pair
verdicts against a second library (python-fcl on trimesh's hulls posed by yourdfpy:
oracle_collisions.PoseScene)."""

import json
from importlib import resources

import numpy as np
import pytest

from coopws import api
from coopws.model.collision import holding_bodies

from .oracle_collisions import pose_pair_agreement
from .support import run

pytest.importorskip("pinocchio")
pytest.importorskip("fcl")
pytest.importorskip("yourdfpy")

UR5 = api.load_robot("ur5-pose")
UR10 = api.load_robot("ur10-pose")
CONTACT_TOL = 1e-3  # metres: where two libraries may disagree (hull round-off, GJK tolerances)
POSE = [0.3, 0.2, 0.4, 0.0, 1.0, 0.0, 0.0]  # x, y, z, qw, qx, qy, qz: the README's example
FOREARM = api.Grasp(delta=0.8, a=0.5, segment="3", robot2=UR10, roll_deg=0.0)
# the position arms' hand-made pair (tests/test_pair_collisions.py) with the wrists at 0: robot 1
# straight up, robot 2 (a UR5 at x = 0.7 m facing robot 1) reaching back low, its forearm through
# robot 1's upper arm at y = -0.136 m
UP = np.radians([0.0, -90.0, 0.0, 0.0, 0.0, 0.0])
THROUGH = np.radians([-170.0, -20.0, 20.0, 0.0, 0.0, 0.0])
UR5_HELPER = api.Grasp(delta=0.7, a=0.5, segment="3", roll_deg=0.0)


@pytest.fixture(scope="module")
def held():
    """The README's pose held on the forearm by a UR10, with collisions checked (no floor)."""
    return api.solve_pose_failure(UR5, [POSE], FOREARM, collisions=True)


def free_socket_pair(res):
    """A collision-free in-limit posture pair of target 0."""
    return next(p for p in res.posture_pairs(0) if p.collision_free)


def test_the_socket_is_robot_2s_last_two_bodies_a_point_grasp_its_last():
    assert holding_bodies(UR5) == {5, 6}
    assert holding_bodies(api.load_robot("ur5")) == {3}


def test_the_socket_contact_alone_is_not_a_collision(held):
    pair = free_socket_pair(held)
    # it is a socket pair: robot 2's flange on robot 1's forearm at P(a)
    tool2 = api.load_robot("ur10-pose").fk_pose(pair.q2[None])[0]
    flange = np.array([[-1.0, 0, 0, 0.8], [0, -1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]]) @ tool2
    segment = UR5.segment("3")
    point = UR5.grasp_point(segment, 0.5, UR5.body_frames(pair.q1[None]))[0]
    assert np.linalg.norm(flange[:3, 3] - point) < 1e-6
    # and it touches there: with the socket said to be on the upper arm (body 2), robot 1's
    # forearm against robot 2's wrist 2 and flange counts, and the pair collides
    on_upper_arm = api.Grasp(delta=0.8, a=0.5, segment="2", robot2=UR10, roll_deg=0.0)
    free, first = api.pair_collision_free(UR5, pair.q1, pair.q2, on_upper_arm)
    assert free.tolist() == [False]
    assert first[0][0] == "robot1/forearm_link"
    assert first[0][1] in {"robot2/wrist_2_link", "robot2/wrist_3_link", "robot2/ee_link"}


def test_a_helper_forearm_through_robot_1s_upper_arm_collides():
    free, first = api.pair_collision_free(UR5, UP, THROUGH, UR5_HELPER)
    assert free.tolist() == [False]
    assert first == [("robot1/upper_arm_link", "robot2/forearm_link")]
    far = api.Grasp(delta=2.0, a=0.5, segment="3", roll_deg=0.0)
    assert api.pair_collision_free(UR5, UP, THROUGH, far)[0].tolist() == [True]
    assert api.collision_free(UR5, [UP, THROUGH])[0].tolist() == [True, True]


def test_a_floor_above_the_elbow_collides_and_without_it_the_pair_is_free(held):
    pair = free_socket_pair(held)
    # segment 3 starts at the elbow, on joint 3's axis
    elbow = UR5.grasp_point(UR5.segment("3"), 0.0, UR5.body_frames(pair.q1[None]))[0]
    floor = float(elbow[2]) + 0.02
    free, first = api.pair_collision_free(UR5, pair.q1, pair.q2, FOREARM, floor_z=floor)
    assert free.tolist() == [False] and first[0][1] == "floor"
    assert api.pair_collision_free(UR5, pair.q1, pair.q2, FOREARM)[0].tolist() == [True]


def test_the_free_counts_count_the_free_socket_pairs(held):
    pairs = [p for p in held.posture_pairs(0) if p.w1 * p.w2 > 0]
    assert pairs and all(p.collision_free is not None for p in pairs)
    free = [p for p in pairs if p.collision_free]
    assert held.free.n_pairs_free[0] == sum(p.w1 * p.w2 for p in free)
    robot1 = {tuple(np.round(p.q1, 9)): p.w1 for p in free}
    assert held.free.m_f_free[0] == sum(robot1.values())
    assert 0 < held.free.n_pairs_free[0] < held.n_pairs[0]  # both kinds here
    assert held.m_f[0] == api.solve_pose_failure(UR5, [POSE], FOREARM).m_f[0]  # m_f unchanged


def test_solve_json_carries_the_socket_pair_verdicts():
    proc = run(
        "solve", "ur5-pose", *POSE[:3], "--quat", *POSE[3:], "--delta", 0.8, "--a", 0.5,
        "--segment", 3, "--roll", 0, "--robot2", "ur10-pose", "--floor-z", 0.0, "--json",
    )  # fmt: skip
    record = json.loads(proc.stdout)
    inside = [c for c in record["configurations"] if c["within_limits"]]
    free = [c for c in inside if c["collision_free"]]
    assert record["n_pairs_free"] == sum(c["configurations1"] * c["configurations2"] for c in free)
    assert 0 < record["m_f_free"] <= record["m_f"]
    hit = [c for c in inside if not c["collision_free"]]
    assert hit and all(len(c["first_collision"]) == 2 for c in hit)
    assert any(c["first_collision"][1] == "floor" for c in hit)
    assert all(c["first_collision"] is None for c in free)
    outside = [c for c in record["configurations"] if not c["within_limits"]]
    assert all(c["collision_free"] is None for c in outside)
    assert record["collision_model"].startswith("robot 1: ur5_robot.urdf")


def test_a_pose_arm_without_a_collision_model_says_so(tmp_path):
    # ur5-pose without its [visual] URDF: the same kinematics (and kernels), no geometry
    text = resources.files("coopws.data.robots").joinpath("ur5-pose.toml").read_text()
    bare = tmp_path / "ur5-bare.toml"
    bare.write_text(text.split("[visual]")[0].replace('name = "ur5-pose"', 'name = "ur5-bare"'))
    proc = run(
        "solve", bare, *POSE[:3], "--quat", *POSE[3:], "--delta", 0.8, "--a", 0.5,
        "--segment", 3, "--robot2", "ur10-pose", "--collisions", "--json",
    )  # fmt: skip
    record = json.loads(proc.stdout)
    assert record["m_f_free"] is None and record["n_pairs_free"] is None
    assert record["m_f"] > 0
    assert "no collision model" in proc.stderr
    assert all(c["collision_free"] is None for c in record["configurations"])


@pytest.mark.parametrize(
    "extra, field",
    [
        (["--floor-z", "nan"], "--floor-z"),
        (["--obstacle", "0.2", "0.4", "0.2", "0.1", "-0.1", "0.4", "0"], "--obstacle 1: size"),
        (["--obstacle", "0.2", "0.4", "inf", "0.1", "0.1", "0.4", "0"], "--obstacle 1: centre"),
    ],
)
def test_bad_collision_input_is_one_line_exit_2(extra, field):
    proc = run(
        "solve", "ur5-pose", *POSE[:3], "--quat", *POSE[3:], "--delta", 0.8, "--a", 0.5,
        "--segment", 3, *extra, "--json", check=False,
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stdout == ""
    assert field in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_the_socket_pair_verdicts_agree_with_python_fcl():
    figures = pose_pair_agreement(16)
    print(f"pose pairs {figures['pairs']}, disagreements' contact gaps (m): {figures['gaps']}")
    assert figures["pairs"] >= 300
    assert figures["free"] > 0.01 and figures["between"] > 0.1  # both kinds are common
    assert all(g <= CONTACT_TOL for g in figures["gaps"]), figures["gaps"]


def test_a_negative_capsule_radius_on_a_pose_arm_is_refused(tmp_path):
    text = resources.files("coopws.data.robots").joinpath("ur5-pose.toml").read_text()
    arm = tmp_path / "ur5-capsules.toml"
    arm.write_text(text.split("[visual]")[0] + "\n[collision]\nradius = -0.04\n")
    proc = run(
        "solve", arm, *POSE[:3], "--quat", *POSE[3:], "--delta", 0.8, "--a", 0.5,
        "--segment", 3, "--collisions", "--json", check=False,
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stdout == ""
    assert "field radius" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
