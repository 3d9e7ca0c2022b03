"""Collision-free counts (README, "Collisions"): hand-made UR5 cases, capsules, bad input, and the
verdicts against a second library (python-fcl on trimesh's convex hulls, posed by yourdfpy)."""

import json
import math

import numpy as np
import pytest

from coopws import api
from coopws.model.collision import NoCollisionModel, collision_model
from coopws.model.meshes import urdf_file

from .oracle_collisions import Scene
from .support import run

pytest.importorskip("pinocchio")
pytest.importorskip("fcl")
pytest.importorskip("yourdfpy")

UR5 = api.load_robot("ur5")
CONTACT_TOL = 1e-3  # metres: where two libraries may disagree (hull round-off, GJK tolerances)


def test_a_straight_arm_is_free_and_the_floor_below_it_does_not_count_the_base():
    up = np.array([[0.0, -math.pi / 2, 0.0]])  # the arm pointing straight up
    assert api.collision_free(UR5, up)[0].tolist() == [True]
    assert api.collision_free(UR5, up, floor_z=0.0)[0].tolist() == [True]  # base on the floor


def test_the_elbow_below_the_floor_collides_and_without_the_floor_it_does_not():
    # θ2 turning the straight arm down until the elbow (joint 3's origin) is 0.2 m below the base
    for theta2 in np.linspace(0.0, 1.5, 151):
        q = np.array([[0.0, theta2, 0.0]])
        elbow_z = UR5.joint_points(q)[0, 2, 2]
        if elbow_z < -0.2:
            break
    assert elbow_z < -0.2
    free, first = api.collision_free(UR5, q)
    assert free.tolist() == [True], first
    free, first = api.collision_free(UR5, q, floor_z=elbow_z + 0.05)
    assert free.tolist() == [False] and "floor" in first[0]
    assert api.collision_free(UR5, q, floor_z=-1.0)[0].tolist() == [True]  # below every link


def test_a_folded_arm_whose_wrist_hits_the_shoulder_collides():
    folded = np.array([[0.0, -1.27, 2.8]])  # the forearm folded back over the upper arm
    free, first = api.collision_free(UR5, folded)
    assert free.tolist() == [False]
    assert first == [("shoulder_link", "wrist_2_link")]


def test_m_free_counts_the_free_in_limit_configurations():
    sol = api.solve_points(UR5, [[0.4, 0.2, 0.3]], floor_z=0.0)
    free = sol.free.free[0][sol.counts.weight[0] > 0].astype(bool)
    assert sol.free.m_free[0] == (sol.counts.weight[0][sol.counts.weight[0] > 0] * free).sum()
    assert 0 < sol.free.m_free[0] < sol.counts.m[0]  # this point has both kinds
    assert sol.collision_model.startswith("ur5_robot.urdf collision meshes (convex hulls)")


def test_solve_json_carries_the_verdicts(tmp_path):
    proc = run("solve", "ur5", 0.4, 0.2, 0.3, "--floor-z", 0.0, "--json")
    record = json.loads(proc.stdout)
    inside = [c for c in record["configurations"] if c["within_limits"]]
    assert record["m_free"] == sum(c["collision_free"] for c in inside)
    hit = [c for c in inside if not c["collision_free"]]
    assert hit and all(len(c["first_collision"]) == 2 for c in hit)
    assert all(c["first_collision"] is None for c in inside if c["collision_free"])


def test_an_arm_without_a_collision_model_says_so():
    proc = run("solve", "puma3", 0.4, 0.2, 0.3, "--collisions", "--json")
    record = json.loads(proc.stdout)
    assert record["m_free"] is None and record["collision_model"].startswith("none:")
    assert "no collision model" in proc.stderr
    with pytest.raises(NoCollisionModel):
        collision_model(api.load_robot("puma3"))


CAPSULE_ARM = """name = "capsule3"
convention = "standard"
[[joints]]
alpha_deg = 90.0
a = 0.0
d = 0.3
min_deg = -180.0
max_deg = 180.0
[[joints]]
alpha_deg = 0.0
a = 0.4
d = 0.0
min_deg = -180.0
max_deg = 180.0
[[joints]]
alpha_deg = 0.0
a = 0.4
d = 0.0
min_deg = -180.0
max_deg = 180.0
[collision]
radius = {radius}
"""


def test_capsules_hit_the_floor_and_fold_onto_the_first_link(tmp_path):
    path = tmp_path / "capsule3.toml"
    path.write_text(CAPSULE_ARM.format(radius=0.05))
    arm = api.load_robot(path)
    assert api.collision_free(arm, [[0.0, math.pi / 2, 0.0]], floor_z=0.0)[0].tolist() == [True]
    down = [[0.0, -0.5, -0.6]]  # the elbow at 0.108 m, the tip at -0.248 m
    assert arm.fk(np.array(down))[0, 2] < -0.2
    free, first = api.collision_free(arm, down, floor_z=0.0)
    assert free.tolist() == [False] and first[0] == ("segment 3", "floor")
    assert api.collision_free(arm, down)[0].tolist() == [True]
    # the upper arm straight up, the forearm folded back down onto the column's top (segment 1)
    folded = np.array([[0.0, math.pi / 2, math.pi - 0.1]])
    assert np.linalg.norm(arm.fk(folded)[0] - [0.0, 0.0, 0.3]) < 0.05
    free, first = api.collision_free(arm, folded)
    assert free.tolist() == [False] and first[0] == ("segment 1", "segment 3")


@pytest.mark.parametrize(
    "radius, field", [("-0.05", "collision, field radius"), ("nan", "collision, field radius")]
)
def test_a_bad_capsule_radius_is_refused(tmp_path, radius, field):
    path = tmp_path / "capsule3.toml"
    path.write_text(CAPSULE_ARM.format(radius=radius))
    proc = run("solve", path, 0.3, 0.2, 0.4, "--collisions", check=False)
    assert proc.returncode == 2 and proc.stdout == ""
    assert field in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_a_non_finite_floor_is_refused():
    proc = run("solve", "ur5", 0.4, 0.2, 0.3, "--floor-z", "inf", check=False)
    assert proc.returncode == 2 and proc.stdout == "" and "--floor-z" in proc.stderr
    with pytest.raises(api.InputError, match="floor_z"):
        api.collision_free(UR5, [[0.0, 0.0, 0.0]], floor_z=float("nan"))


def test_a_mesh_that_does_not_load_is_refused(tmp_path):
    urdf = urdf_file(UR5.visual, "ur5").read_text()
    # a plain file: its package:// meshes resolve nowhere beside it
    (tmp_path / "ur5.urdf").write_text(urdf)
    text = (  # the UR5's DH rows, with this URDF as its [visual]
        'name = "ur5-lost"\nconvention = "standard"\n'
        + "".join(
            f"[[joints]]\nalpha_deg = {a}\na = {l}\nd = {d}\nmin_deg = -360.0\nmax_deg = 360.0\n"
            for a, l, d in ((90.0, 0.0, 0.089159), (0.0, -0.425, 0.0), (0.0, -0.39225, 0.0))
        )
        + '[visual]\nurdf = "ur5.urdf"\n'
        + 'joints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]\n'
        + "base_rpy_deg = [0.0, 0.0, 180.0]\n"
    )
    (tmp_path / "lost.toml").write_text(text)
    proc = run("solve", tmp_path / "lost.toml", 0.4, 0.2, 0.3, "--floor-z", 0.0, check=False)
    assert proc.returncode == 2 and proc.stdout == ""
    assert "ur5-lost visual: urdf" in proc.stderr and "do not load" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


# ---- a second opinion: python-fcl on trimesh's hulls, posed by yourdfpy (oracle_collisions) ------


def agreement(n: int, seed: int = 7, floor_z: float = 0.0):
    """At n random configurations: the share of agreeing verdicts, the contact gaps of the
    disagreements, and the share that coopws finds free."""
    q = np.random.default_rng(seed).uniform(-math.pi, math.pi, (n, 3))
    ours, _ = api.collision_free(UR5, q, floor_z=floor_z)
    other = Scene(floor_z)
    theirs = np.array([other.free(qi) for qi in q])
    differ = np.flatnonzero(ours != theirs)
    return 1.0 - differ.size / n, [other.contact_gap(q[i]) for i in differ], ours.mean()


@pytest.mark.slow
def test_the_verdicts_agree_with_python_fcl_on_random_configurations():
    share, gaps, free = agreement(2000)
    assert 0.2 < free < 0.8  # both kinds are common: the comparison tests something
    assert share >= 0.999, gaps
    assert all(g <= CONTACT_TOL for g in gaps), gaps


@pytest.mark.parametrize(
    "edit, value",
    [
        (lambda srdf: srdf.replace('link1="forearm_link"', 'link1="fore_arm"', 1), "fore_arm"),
        (lambda srdf: srdf.replace("</robot>", ""), "does not parse"),
    ],
)
def test_an_srdf_naming_a_link_the_urdf_lacks_is_refused(tmp_path, edit, value):
    """The UR5's own description package, its SRDF edited: a disabled pair naming no link of the
    URDF (a typo would leave that pair unchecked), or an SRDF that does not parse."""
    original = urdf_file(UR5.visual, "ur5").parent.parent
    package = tmp_path / "example-robot-data" / "robots" / original.name
    (package / "urdf").mkdir(parents=True)
    (package / "srdf").mkdir()
    (package / "meshes").symlink_to(original / "meshes")
    (package / "urdf" / "ur5_robot.urdf").write_text(
        (original / "urdf" / "ur5_robot.urdf").read_text()
    )
    srdf = (original / "srdf" / "ur5.srdf").read_text()
    assert 'link1="forearm_link"' in srdf
    (package / "srdf" / "ur5.srdf").write_text(edit(srdf))
    text = (
        'name = "ur5-typo"\nconvention = "standard"\n'
        + "".join(
            f"[[joints]]\nalpha_deg = {a}\na = {l}\nd = {d}\nmin_deg = -360.0\nmax_deg = 360.0\n"
            for a, l, d in ((90.0, 0.0, 0.089159), (0.0, -0.425, 0.0), (0.0, -0.39225, 0.0))
        )
        + f'[visual]\nurdf = "{package / "urdf" / "ur5_robot.urdf"}"\n'
        + 'joints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]\n'
        + "base_rpy_deg = [0.0, 0.0, 180.0]\n"
    )
    (tmp_path / "typo.toml").write_text(text)
    proc = run("solve", tmp_path / "typo.toml", 0.4, 0.2, 0.3, "--floor-z", 0.0, check=False)
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    assert "srdf" in proc.stderr and value in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_only_the_in_limit_configurations_are_checked():
    """``free_counts`` checks the real solutions with an in-limit representative (weight > 0):
    elsewhere (out of the limits, not real, a target with m = 0) the verdict is None, not
    checked. Hand-made counts: the straight arm (free) and the folded one (colliding), the
    folded one out of the limits at target 0; target 1 holds only out-of-limit solutions."""
    from coopws.counts.collisions import free_counts
    from coopws.counts.multiplicity import IKCounts

    up, folded = [0.0, -math.pi / 2, 0.0], [0.0, -1.27, 2.8]
    q = np.array([[up, folded, up], [folded, up, up]])
    real = np.array([[True, True, False], [True, True, False]])
    weight = np.array([[1, 0, 0], [0, 0, 0]])
    zero = np.zeros(2, dtype=np.int64)
    counts = IKCounts(
        weight.sum(axis=1),
        real.sum(axis=1),
        (real & (weight == 0)).sum(axis=1),
        zero,
        q,
        real,
        weight,
        np.zeros((2, 3)),
        zero,
        np.zeros(2, dtype=bool),
    )
    out = free_counts(UR5, counts)
    assert out.m_free.tolist() == [1, 0]
    assert out.free.tolist() == [[True, None, None], [None, None, None]]
    assert out.first.tolist() == [[None, None, None], [None, None, None]]
    weight[0, 1] = 1  # the folded one in the limits: checked, colliding
    out = free_counts(UR5, counts)
    assert out.m_free.tolist() == [1, 0] and out.free[0].tolist() == [True, False, None]
    assert out.first[0, 1] == ("shoulder_link", "wrist_2_link")
