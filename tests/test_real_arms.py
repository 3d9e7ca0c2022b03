"""Built-in real arms: our DH files against the manufacturers' published figures, against Pieper's
closed form, and against a third party's URDF (example-robot-data, the optional extra coopws[arms])
in a common base frame; a built-in arm whose extra is missing is refused in one line."""

import re
import subprocess
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from coopws import api
from coopws.errors import InputError
from coopws.model.robot_files import builtin_names, load_robot, parse_robot

from . import oracle_pieper as oracle
from .support import ORACLE_ARMS, compare, draw_points, per_target, run

# UR's URDFs have base_link = UR's base frame turned 180° about z (their fixed joint base_link →
# base): the common base frame maps a DH point p to URDF coordinates by this fixed transform,
# applied explicitly.
DH_TO_URDF = np.diag([-1.0, -1.0, 1.0])
# Limits that break the arms' symmetry, written into both files: with UR's ±360° every solution has
# 8 representatives, so m alone could not see a reversed axis; with these it does.
SKEWED = [(-200.0, 100.0), (-150.0, 30.0), (-20.0, 170.0)]
URDF_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]


def test_coopws_robots_lists_the_real_arms_with_their_source():
    lines = {line.split("\t")[0]: line for line in run("robots").stdout.splitlines()}
    assert {"planar2", "puma3", "ur5", "ur10", "irb120", "ur5-urdf", "ur10-urdf"} <= set(lines)
    for name in ("ur5", "ur10", "irb120", "ur5-urdf", "ur10-urdf"):
        assert load_robot(name).source.replace("\n", " ") in lines[name]
    assert (
        "Universal Robots" in lines["ur5"]
        and "ABB" in lines["irb120"]
        and "example-robot-data" in lines["ur5-urdf"]
    )


def test_irb120_matches_abbs_published_figures():
    arm = load_robot("irb120")
    # calibration position (all axes 0): tool0 at (374, 0, 630) mm, the flange 72 mm past the wrist
    # centre
    np.testing.assert_allclose(arm.fk(np.zeros(3)), [0.302, 0.0, 0.630], atol=1e-12)
    # reach at the wrist centre 580 mm: the farthest wrist centre from axis 1 over the arm's
    # configurations
    q = np.radians(
        np.stack(
            np.meshgrid(0.0, np.linspace(-110, 110, 441), np.linspace(-110, 70, 361)), -1
        ).reshape(-1, 3)
    )
    assert np.hypot(*arm.fk(q)[:, :2].T).max() == pytest.approx(
        0.270 + np.hypot(0.070, 0.302), abs=1e-6
    )
    assert 0.270 + np.hypot(0.070, 0.302) == pytest.approx(0.580, abs=1e-3)
    # ABB's directions: axis 2 positive moves the wrist forward, axis 3 positive lowers it
    assert arm.fk(np.radians([0, 10, 0]))[0] > 0.302 and arm.fk(np.radians([0, 0, 10]))[2] < 0.630


def test_ur_zero_pose_matches_urs_published_dh():
    # UR's DH at θ = 0: the arm stretched along −x of the base, frame 4's origin d4 along −y
    np.testing.assert_allclose(
        load_robot("ur5").fk(np.zeros(3)), [-0.81725, -0.10915, 0.089159], atol=1e-12
    )
    np.testing.assert_allclose(
        load_robot("ur10").fk(np.zeros(3)), [-1.1843, -0.163941, 0.1273], atol=1e-12
    )


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(ORACLE_ARMS))
def test_real_arm_equals_pieper(name):
    arm, robot = ORACLE_ARMS[name], load_robot(name)
    rng = np.random.default_rng(3)
    q = rng.uniform(-np.pi, np.pi, (200, 3))
    np.testing.assert_allclose(robot.fk(q), [oracle.fk(arm, qi) for qi in q], atol=1e-12)
    points = draw_points(rng, arm, oracle.fk, [r[4:6] for r in arm["rows"]], 1000, 3)
    mismatches, explained, counts = compare(robot, arm, points, per_target(oracle.ik3), oracle.fk)
    assert (counts.m[:500] >= 1).all()
    assert mismatches <= 1 and explained == mismatches


def skewed_dh(name: str) -> str:
    text = (
        resources.files("coopws.data.robots").joinpath(f"{name}.toml").read_text(encoding="utf-8")
    )
    limits = iter(SKEWED)
    return re.sub(
        r"min_deg = .*\nmax_deg = .*",
        lambda _: "min_deg = {}\nmax_deg = {}".format(*next(limits)),
        text,
    )


def urdf_toml(n: str, limits) -> str:
    table = ", ".join(f"{j} = [{lo}, {hi}]" for j, (lo, hi) in zip(URDF_JOINTS, limits))
    return (
        f'name = "ur{n}-erd"\nurdf_package = "example-robot-data"\n'
        'urdf = "cmeel.prefix/share/example-robot-data/robots/ur_description/'
        f'urdf/ur{n}_robot.urdf"\n'
        f'joints = {URDF_JOINTS!r}\ntip = "wrist_2_link"\nlimits = {{ {table} }}\n'
    ).replace("'", '"')


def cross_points(rng, robot, n=10_000):
    """Half FK of in-limit configurations, half uniform in the reach box (DH coordinates)."""
    lim = robot.limits_rad
    points = rng.uniform(-1, 1, (n, 3)) * robot.reach()
    points[: n // 2] = robot.fk(rng.uniform(lim[:, 0], lim[:, 1], (n // 2, 3)))
    return points


@pytest.mark.slow
@pytest.mark.parametrize("n", ["5", "10"])
def test_ur_dh_file_equals_example_robot_data_urdf(n):
    pytest.importorskip("yourdfpy")
    dh, urdf = load_robot(f"ur{n}"), load_robot(f"ur{n}-urdf")
    rng = np.random.default_rng(int(n))
    q = rng.uniform(-2 * np.pi, 2 * np.pi, (10_000, 3))
    np.testing.assert_allclose(
        urdf.fk(q), dh.fk(q) @ DH_TO_URDF, atol=1e-12
    )  # same angles, no offsets
    np.testing.assert_allclose(
        urdf.limits_rad, dh.limits_rad, atol=1e-9
    )  # the URDF's ±2π, 11 digits
    # segments: 1, 3 and tool are the URDF's own chords; 2 runs from the URDF's upper-arm origin
    # parallel to the DH link, ending on the elbow axis
    frames_dh, frames_urdf = dh.body_frames(q[:100]), urdf.body_frames(q[:100])
    for label in ("1", "3", "tool"):
        for a in (0.0, 0.5, 1.0):
            np.testing.assert_allclose(
                urdf.grasp_point(urdf.segment(label), a, frames_urdf),
                dh.grasp_point(dh.segment(label), a, frames_dh) @ DH_TO_URDF,
                atol=1e-12,
            )
    upper = dh.grasp_point(dh.segment("2"), np.array([[0.0], [1.0]]), frames_dh)
    np.testing.assert_allclose(
        upper[0], urdf.grasp_point(urdf.segment("1"), 1.0, frames_urdf) @ DH_TO_URDF, atol=1e-12
    )
    elbow_point, elbow_axis = zip(*(dh.joint_axis(3, qi) for qi in q[:100]))
    off_axis = np.cross(upper[1] - np.array(elbow_point), np.array(elbow_axis))
    assert np.abs(off_axis).max() < 1e-12
    for limits, dh_arm in (
        (None, dh),
        (SKEWED, parse_robot(skewed_dh(f"ur{n}"), f"ur{n}-skewed.toml")),
    ):
        urdf_arm = urdf if limits is None else parse_robot(urdf_toml(n, limits), f"ur{n}-erd.toml")
        points = cross_points(rng, dh_arm)
        m_dh = api.solve_points(dh_arm, points).counts.m
        m_urdf = api.solve_points(urdf_arm, points @ DH_TO_URDF).counts.m
        print(
            f"ur{n} limits {limits or 'spec ±360°'}: "
            f"m equal on {(m_dh == m_urdf).sum()} / {len(points)} points, "
            f"m values {sorted(set(m_dh.tolist()))}"
        )
        np.testing.assert_array_equal(m_dh, m_urdf)
        assert (m_dh[:5000] >= 1).mean() >= 0.999  # FK of in-limit configurations
    assert len(set(m_dh.tolist())) > 3  # the skewed limits separate the configurations


@pytest.mark.slow
def test_a_reversed_axis_changes_m_under_skewed_limits():
    """The cross-check's power: the UR5 with joint 2's axis reversed (α1 = −90°) has the same reach
    but a different m, so the comparison above would catch such an error."""
    good = parse_robot(skewed_dh("ur5"), "ur5-skewed.toml")
    bad = parse_robot(
        skewed_dh("ur5").replace("alpha_deg = 90.0", "alpha_deg = -90.0", 1), "ur5-reversed.toml"
    )
    points = cross_points(np.random.default_rng(9), good, 2000)
    differ = api.solve_points(good, points).counts.m != api.solve_points(bad, points).counts.m
    assert differ.mean() > 0.1


MISSING_EXTRA = """
import importlib.metadata as md, sys
real = md.distribution
def hidden(name):
    if name == "example-robot-data":
        raise md.PackageNotFoundError(name)
    return real(name)
md.distribution = hidden
from coopws.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("name", ["ur5-urdf", "ur10-urdf"])
def test_builtin_arm_without_its_extra_is_one_line_exit_2(name):
    assert name in builtin_names()
    proc = subprocess.run(
        [sys.executable, "-c", MISSING_EXTRA, "solve", name, "0.3", "0.2", "0.1"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert (
        "urdf_package" in proc.stderr
        and "example-robot-data" in proc.stderr
        and "coopws[arms]" in proc.stderr
    )
    listing = subprocess.run(
        [sys.executable, "-c", MISSING_EXTRA, "robots"], capture_output=True, text=True
    )
    assert listing.returncode == 0
    line = next(x for x in listing.stdout.splitlines() if x.startswith(name + "\t"))
    assert "unavailable" in line and "coopws[arms]" in line


@pytest.mark.parametrize(
    "urdf, needle",
    [
        ("cmeel.prefix/share/example-robot-data/robots/no_such.urdf", "urdf"),
        ("../../../../etc/hostname", "urdf"),
    ],
)
def test_distribution_path_must_be_one_of_its_files(urdf, needle):
    text = urdf_toml("5", SKEWED).replace(
        "cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf", urdf
    )
    with pytest.raises(InputError) as err:
        parse_robot(text, "bad.toml")
    assert str(err.value).startswith(f"bad.toml: {needle}") and "not among the files" in str(
        err.value
    )
    assert "\n" not in str(err.value)


# ROS-Industrial's IRB 120 (tests/data/irb120_3_58.urdf): base_link is our DH base frame, the same
# zero and joint directions; the wrist centre is the joint_5 origin (link_5's, joints 4 and 5 held
# at 0 leave it fixed). The limits are ABB's degrees: the URDF rounds them to 5 digits in radians
# (3e-6 rad off).
IRB120_URDF = (
    'name = "irb120-rosi"\nurdf = "irb120_3_58.urdf"\n'
    'joints = ["joint_1", "joint_2", "joint_3"]\ntip = "link_5"\n'
)
ABB_LIMITS = (
    "limits = { joint_1 = [-165.0, 165.0], joint_2 = [-110.0, 110.0], joint_3 = [-110.0, 70.0] }\n"
)


@pytest.mark.slow
def test_irb120_dh_file_equals_ros_industrial_urdf():
    pytest.importorskip("yourdfpy")
    data = Path(__file__).parent / "data"
    dh = load_robot("irb120")
    urdf = parse_robot(IRB120_URDF + ABB_LIMITS, "irb120-rosi.toml", data)
    as_published = parse_robot(IRB120_URDF, "irb120-rosi.toml", data)
    np.testing.assert_allclose(as_published.limits_rad, dh.limits_rad, atol=1e-5)
    rng = np.random.default_rng(120)
    q = rng.uniform(-np.pi, np.pi, (10_000, 3))
    np.testing.assert_allclose(
        urdf.fk(q), dh.fk(q), atol=1e-12
    )  # the same angles: no offsets, no sign flips
    points = cross_points(rng, dh)
    m_dh, m_urdf = api.solve_points(dh, points).counts.m, api.solve_points(urdf, points).counts.m
    print(
        f"irb120: m equal on {(m_dh == m_urdf).sum()} / {len(points)} points, "
        f"m values {sorted(set(m_dh.tolist()))}"
    )
    np.testing.assert_array_equal(m_dh, m_urdf)
    assert (m_dh[:5000] >= 1).mean() >= 0.999 and len(set(m_dh.tolist())) >= 3
