import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coopws.errors import InputError
from coopws.model.robot_files import load_robot, parse_robot

PUMA_STANDARD = """
name = "puma3-standard"
convention = "standard"
source = "the paper's PUMA rewritten in standard DH"
[[joints]]
alpha_deg = -90.0
a = 0.0
d = 0.0
min_deg = -160.0
max_deg = 160.0
[[joints]]
alpha_deg = 0.0
a = 0.4318
d = 0.2435
min_deg = -225.0
max_deg = 45.0
[[joints]]
alpha_deg = 90.0
a = -0.0203
d = -0.0934
min_deg = -45.0
max_deg = 225.0
[tool]
alpha_deg = 0.0
a = 0.0
d = 0.4331
"""


def test_puma_standard_and_modified_dh_agree():
    modified = load_robot("puma3")
    standard = parse_robot(PUMA_STANDARD, "puma_std.toml")
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (500, 3))
    np.testing.assert_allclose(modified.fk(q), standard.fk(q), atol=1e-14)
    np.testing.assert_allclose(modified.joint_points(q), standard.joint_points(q), atol=1e-14)
    for robot in (modified, standard):
        assert [s.label for s in robot.segments()] == ["2", "3", "tool"]
        np.testing.assert_allclose(
            [s.length for s in robot.segments()], [0.4957252, 0.0955806, 0.4331], atol=1e-6
        )
    for label in ("2", "3", "tool"):
        for a in (0.0, 0.3, 1.0):
            np.testing.assert_allclose(
                modified.grasp_point(modified.segment(label), a, modified.body_frames(q)),
                standard.grasp_point(standard.segment(label), a, standard.body_frames(q)),
                atol=1e-14,
            )


def test_puma_forward_kinematics_known_pose():
    puma = load_robot("puma3")
    np.testing.assert_allclose(
        puma.fk(np.zeros(3)), [0.4318 - 0.0203, 0.2435 - 0.0934, 0.4331], atol=1e-15
    )
    np.testing.assert_allclose(puma.joint_points(np.zeros(3))[2], [0.4318, 0.2435, 0.0], atol=1e-15)
    frames = puma.body_frames(np.zeros(3))
    np.testing.assert_allclose(
        puma.grasp_point(puma.segment("3"), 1.0, frames),
        [0.4318 - 0.0203, 0.2435 - 0.0934, 0.0],
        atol=1e-15,
    )
    q = np.random.default_rng(1).uniform(-np.pi, np.pi, (200000, 3))
    assert (
        np.linalg.norm(puma.fk(q), axis=1).max() < 0.8783
    )  # reach 0.878 m, inside the paper's box


def test_planar_forward_kinematics():
    arm = load_robot("planar2")
    np.testing.assert_allclose(arm.fk(np.radians([0.0, 90.0])), [1.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(arm.fk(np.radians([90.0, 0.0])), [0.0, 2.0], atol=1e-15)
    assert arm.joint_points(np.radians([30.0, 0.0])).shape == (2, 2)
    assert [s.label for s in arm.segments()] == ["1", "2"]


def test_grasp_on_the_failed_axis_holds_nothing():
    puma = load_robot("puma3")
    assert puma.holds_nothing(puma.segment("3"), 0.0)
    assert not puma.holds_nothing(puma.segment("3"), 0.5)
    with pytest.raises(InputError, match="no graspable segment"):
        puma.segment("1")


GOOD_JOINT = "[[joints]]\nalpha_deg = 0.0\na = 1.0\nd = 0.0\nmin_deg = -90.0\nmax_deg = 90.0\n"


@pytest.mark.parametrize(
    "text, needle",
    [
        ('convention = "standard"\n' + GOOD_JOINT + "colour = 1\n", "field colour"),
        (
            'convention = "standard"\n' + GOOD_JOINT.replace("a = 1.0", 'a = "one"'),
            "joint 1, field a",
        ),
        (
            'convention = "standard"\n'
            + GOOD_JOINT
            + GOOD_JOINT.replace("min_deg = -90.0", "min_deg = 100.0"),
            "joint 2, field min_deg",
        ),
        (
            'convention = "standard"\nplanar = true\n'
            + GOOD_JOINT.replace("alpha_deg = 0.0", "alpha_deg = 90.0"),
            "joint 1, field alpha_deg",
        ),
        (
            'convention = "standard"\nplanar = true\n' + GOOD_JOINT.replace("d = 0.0", "d = 0.1"),
            "joint 1, field d",
        ),
        ('convention = "standard"\n', "joints"),
        ('convention = "craig"\n' + GOOD_JOINT, "convention"),
        ('convention = "standard"\n' + GOOD_JOINT.replace("max_deg = 90.0\n", ""), "field max_deg"),
        ("convention = [\n", "not valid TOML"),
    ],
)
def test_bad_robot_files_name_file_row_and_field(text, needle):
    with pytest.raises(InputError) as err:
        parse_robot(text, "bad.toml")
    message = str(err.value)
    assert message.startswith("bad.toml")
    assert needle in message
    assert "\n" not in message


def test_degenerate_chains_are_refused():
    three_parallel = 'convention = "standard"\n' + GOOD_JOINT * 3
    with pytest.raises(InputError, match="degenerate chain"):
        parse_robot(three_parallel, "parallel.toml")


def test_twists_of_any_value_solve(tmp_path):
    """The report that opened "Any arm": twists of −60°, 15° and 80° crashed the kernel
    generator."""
    rows = "".join(
        f"[[joints]]\nalpha_deg = {t}\na = 0.3\nd = 0.1\nmin_deg = -170.0\nmax_deg = 170.0\n"
        for t in (-60.0, 15.0, 80.0)
    )
    arm = tmp_path / "myarm.toml"
    arm.write_text('convention = "standard"\n' + rows)
    robot = load_robot(arm)
    point = robot.fk(np.radians([30.0, -40.0, 50.0]))
    proc = subprocess.run(
        [sys.executable, "-m", "coopws.cli.main", "solve", str(arm), *map(str, point), "--json"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    record = json.loads(proc.stdout)
    assert record["m"] >= 1 and record["failed_paths"] == 0
    for config in record["configurations"]:
        if config["within_limits"]:
            np.testing.assert_allclose(robot.fk(np.radians(config["joints_deg"])), point, atol=1e-9)


def test_the_box_comes_from_the_robot_file_never_from_its_name():
    """The paper's arms declare the paper's boxes; any other arm gets ±reach, rounded up to 1 mm. A
    user's arm called planar2 with half-length links does not inherit ±2; a box that cuts the
    workspace is refused."""

    assert load_robot("planar2").box().tolist() == [[-2.0, 2.0]] * 2
    assert load_robot("ur5").box().tolist() == [[-0.922, 0.922]] * 3  # reach bound 0.92131
    text = (
        Path(__file__).resolve().parent.parent / "coopws" / "data" / "robots" / "planar2.toml"
    ).read_text()
    half = text.replace("a = 1.0", "a = 0.5")
    no_box = "\n".join(line for line in half.splitlines() if not line.startswith("box ="))
    assert parse_robot(no_box, "mine.toml").box().tolist() == [[-1.0, 1.0]] * 2
    assert parse_robot(half, "mine.toml").box().tolist() == [[-2.0, 2.0]] * 2  # declared: kept
    cut = no_box.replace("planar = true", "planar = true\nbox = [[-0.5, 0.5], [-1.0, 1.0]]")
    with pytest.raises(
        InputError,
        match=r"mine.toml: box: does not hold the workspace: the arm reaches x in \[-0.7",
    ):
        parse_robot(cut, "mine.toml")
    with pytest.raises(InputError, match="must be 2 pairs"):
        parse_robot(no_box.replace("planar = true", "planar = true\nbox = [[-1, 1]]"), "mine.toml")


def test_declared_segments_are_written_in_dh_frame_k():
    """README, "Robot-file reference": [[segments]] endpoints are in DH frame k. UR5 (standard DH)
    at q = 0, by hand from UR's table: frame 1 at (0, 0, d1) with z1 = −y, frames 2 and 3 a2 and
    a2 + a3 along x, so the upper arm lies 0.13585 m and the forearm 0.01615 m out along −y and the
    last chord ends at the task point. PUMA (modified DH): frame 2 is joint 2's frame moved
    d2 = 0.2435 along z2 = +y, so a chord from its origin along x2 ends at joint 3's origin."""
    ur5 = load_robot("ur5")
    d1, frames = 0.089159, ur5.body_frames(np.zeros(3))
    ends = {
        "1": ([0.0, 0.0, d1], [0.0, -0.13585, d1]),
        "2": ([0.0, -0.13585, d1], [-0.425, -0.13585, d1]),
        "3": ([-0.425, -0.01615, d1], [-0.81725, -0.01615, d1]),
        "tool": ([-0.81725, -0.01615, d1], [-0.81725, -0.10915, d1]),
    }
    for label, (start, end) in ends.items():
        segment = ur5.segment(label)
        np.testing.assert_allclose(ur5.grasp_point(segment, 0.0, frames), start, atol=1e-12)
        np.testing.assert_allclose(ur5.grasp_point(segment, 1.0, frames), end, atol=1e-12)
    text = (Path(__file__).resolve().parents[1] / "coopws/data/robots/puma3.toml").read_text()
    puma = parse_robot(
        text + '\n[[segments]]\nlabel = "upper-arm"\nbody = 2\n'
        "start = [0.0, 0.0, 0.0]\nend = [0.4318, 0.0, 0.0]\n",
        "puma-declared.toml",
    )
    frames = puma.body_frames(np.zeros(3))
    segment = puma.segment("upper-arm")
    np.testing.assert_allclose(puma.grasp_point(segment, 0.0, frames), [0, 0.2435, 0], atol=1e-12)
    np.testing.assert_allclose(
        puma.grasp_point(segment, 1.0, frames), [0.4318, 0.2435, 0], atol=1e-12
    )


def test_a_box_cut_on_one_side_only_is_refused():
    """The declared box must hold the workspace on both sides of every axis."""

    def arm(box):
        return f'convention = "standard"\nplanar = true\nbox = {box}\n' + GOOD_JOINT * 2

    assert parse_robot(arm("[[-2.0, 2.0], [-2.0, 2.0]]"), "ok.toml").n == 2
    for box in ("[[-0.5, 2.0], [-2.0, 2.0]]", "[[-2.0, 2.0], [-2.0, 0.5]]"):
        with pytest.raises(InputError, match="does not hold the workspace"):
            parse_robot(arm(box), "cut.toml")


def test_equal_limits_are_a_range_of_zero_not_an_error():
    """min_deg = max_deg is allowed (only min above max is refused): a joint with no travel."""
    text = 'convention = "standard"\n' + GOOD_JOINT.replace(
        "min_deg = -90.0\nmax_deg = 90.0", "min_deg = 30.0\nmax_deg = 30.0"
    ).replace("alpha_deg = 0.0", "alpha_deg = 90.0")
    text += GOOD_JOINT + GOOD_JOINT.replace("d = 0.0", "d = 0.2")
    robot = parse_robot(text, "fixed-joint.toml")
    assert (robot.joints[0].min_deg, robot.joints[0].max_deg) == (30.0, 30.0)


def test_the_reach_bounds_every_configuration_and_counts_the_base_offset():
    """reach() is an upper bound on |task point| over the joint box (sampled), tight for planar2
    (two 1 m links: 2 m); an arm placed at (0.5, 0.2) reaches |(0.5, 0.2)| + 2 m, attained
    stretched straight away from the root."""
    from coopws.model.robot_files import builtin_names
    from coopws.model.robots import translation

    for name in ("planar2", "puma3", "ur5", "ur5-pose", "irb120-pose"):
        assert name in builtin_names()
        robot = load_robot(name)
        lo, hi = robot.joint_box.T
        q = np.random.default_rng(3).uniform(lo, hi, (20_000, robot.n))
        assert np.linalg.norm(robot.fk(q), axis=1).max() <= robot.reach() + 1e-12, name
    assert load_robot("planar2").reach() == pytest.approx(2.0, abs=1e-12)
    moved = load_robot("planar2").placed(translation(0.5, 0.2, 0.0))
    far = math.hypot(0.5, 0.2) + 2.0
    assert moved.reach() == pytest.approx(far, abs=1e-12)
    stretched = moved.fk(np.array([math.atan2(0.2, 0.5), 0.0]))
    assert np.linalg.norm(stretched) == pytest.approx(far, abs=1e-12)


def test_a_built_in_robot_is_parsed_once_and_a_robot_file_at_every_load(tmp_path):
    """Built-in robots cannot change while coopws runs; a user's file can, between two loads."""
    assert load_robot("ur5-pose") is load_robot("ur5-pose")
    arm = tmp_path / "arm.toml"
    arm.write_text(PUMA_STANDARD)
    first = load_robot(arm)
    arm.write_text(PUMA_STANDARD.replace("a = 0.4318", "a = 0.5"))
    assert load_robot(arm).fk(np.zeros(3))[0] != first.fk(np.zeros(3))[0]
