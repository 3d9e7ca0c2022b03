"""URDF input: the same arm written as a DH table and as a URDF gives the same system, m and
segments; post-failure counts of URDF and mixed pairs against the closed-form composition; bad URDF
input."""

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from coopws import api
from coopws.errors import InputError
from coopws.model.robot_files import load_robot, parse_robot
from coopws.numerics.systems import ik_system
from coopws.study.config import parse_study
from coopws.study.dataset import load_dataset
from coopws.study.run import precompute

from . import oracle_pieper as oracle
from . import oracle_pieper_batch as pieper_batch
from .support import PUMA_ARM, arm_toml, draw_points, random_arm

HALF_PI_7 = "1.5707963"  # how URDF files round π/2
PUMA_URDF = f"""<?xml version="1.0"?>
<robot name="puma560-wrist">
  <link name="base"/><link name="link1"/><link name="link2"/><link name="link3"/>
  <link name="wrist"/><link name="hand"/>
  <joint name="waist" type="revolute"><parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="{math.radians(-160)!r}" upper="{math.radians(160)!r}"
      effort="1" velocity="1"/></joint>
  <joint name="shoulder" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0" rpy="-{HALF_PI_7} 0 0"/><axis xyz="0 0 1"/>
    <limit lower="{math.radians(-225)!r}" upper="{math.radians(45)!r}"
      effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="link2"/><child link="link3"/>
    <origin xyz="0.4318 0 0.2435" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="{math.radians(-45)!r}" upper="{math.radians(225)!r}"
      effort="1" velocity="1"/></joint>
  <joint name="forearm" type="fixed"><parent link="link3"/><child link="wrist"/>
    <origin xyz="-0.0203 0 -0.0934" rpy="{HALF_PI_7} 0 0"/></joint>
  <joint name="wrist_roll" type="continuous"><parent link="wrist"/><child link="hand"/>
    <origin xyz="0 0 0.4331" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
</robot>
"""
PUMA_TOML = """name = "puma-urdf"
urdf = "puma.urdf"
joints = ["waist", "shoulder", "elbow"]
tip = "wrist"
tip_point = [0.0, 0.0, 0.4331]
source = "the paper's PUMA written as a URDF, joint origins at the chain points"
"""


@pytest.fixture
def puma_files(tmp_path):
    (tmp_path / "puma.urdf").write_text(PUMA_URDF)
    (tmp_path / "puma.toml").write_text(PUMA_TOML)
    return tmp_path


def test_urdf_puma_is_the_dh_puma(puma_files):
    urdf, dh = load_robot(puma_files / "puma.toml"), load_robot("puma3")
    # 1.5707963 is taken as 90°: the same polynomials, so the same kernels and start solutions
    assert ik_system(urdf).digest == ik_system(dh).digest
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (1000, 3))
    np.testing.assert_allclose(urdf.fk(q), dh.fk(q), atol=1e-14)
    assert (
        [s.label for s in urdf.segments()] == [s.label for s in dh.segments()] == ["2", "3", "tool"]
    )
    for su, sd in zip(urdf.segments(), dh.segments()):
        for a in (0.0, 0.5, 1.0):
            np.testing.assert_allclose(
                urdf.grasp_point(su, a, urdf.body_frames(q)),
                dh.grasp_point(sd, a, dh.body_frames(q)),
                atol=1e-14,
            )
    np.testing.assert_allclose(urdf.limits_rad, dh.limits_rad, atol=1e-12)
    pts = np.random.default_rng(1).uniform(-0.9, 0.9, (10_000, 3))
    pts[:5000] = dh.fk(
        np.random.default_rng(2).uniform(dh.limits_rad[:, 0], dh.limits_rad[:, 1], (5000, 3))
    )
    np.testing.assert_array_equal(
        api.solve_points(urdf, pts).counts.m, api.solve_points(dh, pts).counts.m
    )


def general_urdf(arm) -> str:
    """A random modified-DH arm as a URDF whose joint origins sit at the chain points A_k: joint k's
    origin is Rz(offset_{k-1}) Tz(d_{k-1}) Rx(α_{k-1}) Tx(a_{k-1}) in the previous link (the offset
    θ = q + offset turns the next origin), and a fixed joint at A_4 carries the tool."""
    rows = arm["rows"] + [arm["tool"][:2] + (0.0, 0.0, 0.0, 0.0)]
    joints, prev_d, prev_off = [], 0.0, 0.0
    for k, (alpha, a, d, offset, lo, hi) in enumerate(rows, start=1):
        parent, child = (
            ("base" if k == 1 else f"link{k - 1}"),
            ("tcp_base" if k == 4 else f"link{k}"),
        )
        c, s = math.cos(math.radians(prev_off)), math.sin(math.radians(prev_off))
        origin = (
            f'<origin xyz="{a * c!r} {a * s!r} {prev_d!r}" '
            f'rpy="{math.radians(alpha)!r} 0 {math.radians(prev_off)!r}"/>'
        )
        if k == 4:
            joints.append(
                f'<joint name="tool" type="fixed"><parent link="{parent}"/>'
                f'<child link="{child}"/>{origin}</joint>'
            )
            break
        joints.append(
            f'<joint name="j{k}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/>{origin}<axis xyz="0 0 1"/>'
            f'<limit lower="{math.radians(lo)!r}" upper="{math.radians(hi)!r}" effort="1" '
            'velocity="1"/></joint>'
        )
        prev_d, prev_off = d, offset
    links = "".join(f'<link name="{n}"/>' for n in ["base", "link1", "link2", "link3", "tcp_base"])
    return f'<robot name="general">{links}{"".join(joints)}</robot>'


def test_general_dh_arm_equals_its_urdf(tmp_path):
    rng = np.random.default_rng(5)
    arm = random_arm(rng)
    dh = parse_robot(arm_toml(arm, "general-dh"), "general.toml")
    (tmp_path / "general.urdf").write_text(general_urdf(arm))
    (tmp_path / "general.toml").write_text(
        'name = "general-urdf"\nurdf = "general.urdf"\njoints = ["j1", "j2", "j3"]\n'
        f'tip = "tcp_base"\ntip_point = [0.0, 0.0, {arm["tool"][2]!r}]\n'
    )
    urdf = load_robot(tmp_path / "general.toml")
    q = rng.uniform(-np.pi, np.pi, (500, 3))
    np.testing.assert_allclose(urdf.fk(q), dh.fk(q), atol=1e-12)
    np.testing.assert_allclose(urdf.fk(q), np.array([oracle.fk(arm, qi) for qi in q]), atol=1e-12)
    points = draw_points(rng, arm, oracle.fk, [r[4:6] for r in arm["rows"]], 2000, 3)
    np.testing.assert_array_equal(
        api.solve_points(urdf, points).counts.m, api.solve_points(dh, points).counts.m
    )


# ---- post-failure counts against the closed-form composition -----------------------------------
def check_post_failure(robot1, robot2, arm1, arm2, cases, n_points, seed):
    rng = np.random.default_rng(seed)
    total = mismatched = 0
    for label, a, delta, yaw in cases:
        pts = draw_points(rng, arm1, oracle.fk, [r[4:6] for r in arm1["rows"]], n_points, 3)
        pf = api.solve_post_failure(robot1, pts, api.Grasp(delta, a, label, yaw, robot2))
        assert pf.failed.sum() == 0
        m_f, n_pairs, explained = (
            v[:, 0] for v in pieper_batch.composed_counts(arm1, arm2, [(label, a, delta, yaw)], pts)
        )
        differ = (pf.m_f != m_f) | (pf.n_pairs != n_pairs)
        assert not (differ & ~explained).any(), (
            f"unexplained mismatch at {pts[differ & ~explained][:3].tolist()} "
            f"({label}, a={a}, δ={delta}, ψ={yaw})"
        )
        mismatched += differ.sum()
        total += len(pts)
        if robot1.holds_nothing(robot1.segment(label), a):
            assert pf.n_pairs.sum() == 0
        else:
            assert pf.m_f.sum() > 0  # the case must hold something
    assert mismatched <= 1e-3 * total


@pytest.mark.slow
def test_mixed_pair_general_arm_helping_the_puma():
    helper_arm = random_arm(np.random.default_rng(1001))
    helper = parse_robot(arm_toml(helper_arm, "helper3r"), "helper3r.toml")
    cases = [
        ("2", 0.5, 0.6, 180.0),
        ("3", 1.0, 0.5, 0.0),
        ("tool", 0.3, 0.4, 37.0),
        ("2", 0.0, 0.5, 180.0),
    ]
    check_post_failure(load_robot("puma3"), helper, PUMA_ARM, helper_arm, cases, 600, 12)


@pytest.mark.slow
def test_urdf_arm_post_failure_equals_composition(tmp_path):
    arm = random_arm(np.random.default_rng(5))
    (tmp_path / "general.urdf").write_text(general_urdf(arm))
    (tmp_path / "general.toml").write_text(
        'name = "general-urdf"\nurdf = "general.urdf"\njoints = ["j1", "j2", "j3"]\n'
        f'tip = "tcp_base"\ntip_point = [0.0, 0.0, {arm["tool"][2]!r}]\n'
    )
    robot = load_robot(tmp_path / "general.toml")
    assert [s.label for s in robot.segments()] == [
        s.label for s in parse_robot(arm_toml(arm, "g"), "g.toml").segments()
    ]
    reach = robot.reach()
    cases = [
        ("2", 1.0, 0.6 * reach, 180.0),
        ("3", 0.5, 0.6 * reach, 180.0),
        ("tool", 1.0, 0.1 * reach, 0.0),
    ]
    check_post_failure(robot, robot, arm, arm, cases, 600, 13)


@pytest.mark.slow
def test_urdf_study_on_dask_workers_without_the_files(tmp_path):
    (tmp_path / "puma.urdf").write_text(PUMA_URDF)
    (tmp_path / "puma.toml").write_text(PUMA_TOML)
    config = {
        "name": "urdf-dask",
        "robot1": "puma.toml",
        "samples": 600,
        "seed": 3,
        "chunk_size": 200,
        "delta": [0.5, 0.9],
        "a": [0.5],
        "segments": ["3"],
        "lam": [0.5],
        "maps": {"resolution": 2, "slices": []},
    }
    study = parse_study(config, str(tmp_path / "study.toml"), tmp_path)
    (tmp_path / "puma.urdf").unlink()  # the workers get the resolved model, never the files
    (tmp_path / "puma.toml").unlink()
    serial = load_dataset(precompute(study, tmp_path / "serial", quiet=True)).tables
    cluster = load_dataset(
        precompute(study, tmp_path / "cluster", workers=2, scheduler="local", quiet=True)
    ).tables
    for name, frame in serial.items():
        assert frame.equals(cluster[name]), name
    assert serial["wcap"]["W1"].iloc[0] > 0


# ---- bad input ---------------------------------------------------------------------------------
def write(tmp_path, toml, urdf=PUMA_URDF):
    (tmp_path / "arm.urdf").write_text(urdf)
    (tmp_path / "arm.toml").write_text(toml)
    return tmp_path / "arm.toml"


BASE = (
    'urdf = "arm.urdf"\njoints = ["waist", "shoulder", "elbow"]\n'
    'tip = "wrist"\ntip_point = [0.0, 0.0, 0.4331]\n'
)


@pytest.mark.parametrize(
    "toml, urdf, needle",
    [
        (BASE, "<robot name='x'><link", "not a readable URDF"),
        (BASE.replace('"elbow"]', '"knee"]'), PUMA_URDF, "knee"),
        (BASE.replace('tip = "wrist"', 'tip = "tcp"'), PUMA_URDF, "tip"),
        (BASE.replace('"waist", "shoulder"', '"shoulder", "waist"'), PUMA_URDF, "path order"),
        (
            BASE.replace(
                '["waist", "shoulder", "elbow"]', '["waist", "shoulder", "elbow", "wrist_roll"]'
            ),
            PUMA_URDF,
            "2 (planar) or 3",
        ),
        (BASE.replace('["waist", "shoulder", "elbow"]', '["waist"]'), PUMA_URDF, "2 (planar) or 3"),
        (
            BASE.replace('tip = "wrist"', 'tip = "link3"').replace(
                "tip_point = [0.0, 0.0, 0.4331]\n", ""
            ),
            PUMA_URDF,
            "degenerate chain",
        ),
        (
            BASE.replace('["waist", "shoulder", "elbow"]', '["shoulder", "elbow"]'),
            PUMA_URDF,
            "parallel to the root z axis",
        ),
        (BASE + "hold = { elbow = 10.0 }\n", PUMA_URDF, "hold"),
        (BASE + "hold = { nowhere = 10.0 }\n", PUMA_URDF, "hold"),
        (BASE.replace("0.4331]", "nan]"), PUMA_URDF, "tip_point"),
        (BASE + "limits = { elbow = [10.0, -10.0] }\n", PUMA_URDF, "limits.elbow"),
        (BASE + "limits = { wrist_roll = [-10.0, 10.0] }\n", PUMA_URDF, "not one of the study"),
        (
            BASE.replace('["waist", "shoulder", "elbow"]', '["waist", "waist", "elbow"]'),
            PUMA_URDF,
            "distinct joints",
        ),
        (
            BASE,
            PUMA_URDF.replace(
                f'lower="{math.radians(-225)!r}" upper="{math.radians(45)!r}"',
                f'lower="{math.radians(45)!r}" upper="{math.radians(-225)!r}"',
            ),
            "shoulder limits: lower exceeds upper",
        ),
        (
            BASE
            + '[[segments]]\nlabel = "x"\nbody = 4\n'
            + "start = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\n",
            PUMA_URDF,
            "segments[1], field body",
        ),
        (
            BASE + '[[segments]]\nlabel = "x"\nbody = 2\nstart = [0.0, 0.0, 0.0]\n',
            PUMA_URDF,
            "segments[1], field end",
        ),
        (BASE.replace('urdf = "arm.urdf"', 'urdf = "missing.urdf"'), PUMA_URDF, "urdf"),
        (
            BASE.replace(
                'urdf = "arm.urdf"', 'urdf = "arm.urdf"\nurdf_package = "no_such_package_xyz"'
            ),
            PUMA_URDF,
            "urdf_package",
        ),
        (
            BASE,
            PUMA_URDF.replace(
                'type="revolute"><parent link="link2"/>', 'type="prismatic"><parent link="link2"/>'
            ),
            "prismatic",
        ),
    ],
)
def test_bad_urdf_input_is_one_line(tmp_path, toml, urdf, needle):
    path = write(tmp_path, toml, urdf)
    with pytest.raises(InputError) as err:
        load_robot(path)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_urdf_cli_errors_exit_2_without_traceback(tmp_path):
    path = write(tmp_path, BASE, "<robot name='x'><link")
    xacro = tmp_path / "arm.urdf.xacro"
    xacro.write_text("<robot/>")
    for robot in (path, xacro):
        proc = subprocess.run(
            [sys.executable, "-m", "coopws.cli.main", "solve", str(robot), "0.3", "0.2", "0.1"],
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_urdf_given_directly(tmp_path):
    (tmp_path / "puma.urdf").write_text(PUMA_URDF.replace('type="continuous"', 'type="fixed"'))
    robot = load_robot(tmp_path / "puma.urdf")
    assert robot.name == "puma560-wrist" and robot.n == 3
    np.testing.assert_allclose(
        robot.fk(np.zeros(3)), load_robot("puma3").fk(np.zeros(3)), atol=1e-14
    )
    # joints written in another order than the chain's: the deepest revolute joint still ends the
    # chain
    text = PUMA_URDF.replace('type="continuous"', 'type="fixed"')
    elbow = text[text.index('  <joint name="elbow"') : text.index('  <joint name="forearm"')]
    (tmp_path / "shuffled.urdf").write_text(
        text.replace(elbow, "").replace('  <joint name="waist"', elbow + '  <joint name="waist"')
    )
    shuffled = load_robot(tmp_path / "shuffled.urdf")
    assert [j.name for j in shuffled.joints] == ["waist", "shoulder", "elbow"]
    q = np.random.default_rng(8).uniform(-np.pi, np.pi, (50, 3))
    np.testing.assert_allclose(shuffled.fk(q), robot.fk(q), atol=1e-14)
    two_leaves = PUMA_URDF.replace('type="continuous"', 'type="fixed"').replace(
        "</robot>",
        '<link name="camera"/><joint name="cam" type="fixed"><parent link="wrist"/>'
        '<child link="camera"/>'
        '<origin xyz="0 0.1 0"/></joint></robot>',
    )
    (tmp_path / "two.urdf").write_text(two_leaves)
    with pytest.raises(InputError, match="several leaf links"):
        load_robot(tmp_path / "two.urdf")


def test_declared_segments_replace_the_derived_ones(tmp_path):
    toml = BASE + textwrap.dedent("""
        [[segments]]
        label = "upper-arm"
        body = 2
        start = [0.0, 0.0, 0.0]
        end = [0.4318, 0.0, 0.2435]
        """)
    robot = load_robot(write(tmp_path, toml))
    assert [s.label for s in robot.segments()] == ["upper-arm"]
    puma = load_robot("puma3")
    q = np.random.default_rng(4).uniform(-np.pi, np.pi, (50, 3))
    np.testing.assert_allclose(
        robot.grasp_point(robot.segment("upper-arm"), 0.7, robot.body_frames(q)),
        puma.grasp_point(puma.segment("2"), 0.7, puma.body_frames(q)),
        atol=1e-14,
    )


def test_continuous_joint_counts_one_configuration_per_solution(tmp_path):
    urdf = PUMA_URDF.replace('name="waist" type="revolute"', 'name="waist" type="continuous"')
    robot = load_robot(write(tmp_path, BASE, urdf))
    assert robot.joints[0].continuous
    puma = load_robot("puma3")
    q = np.array([[np.pi, -0.5, 0.3], [-np.pi, -0.5, 0.3], [0.1, -0.5, 0.3]])
    m = api.solve_points(robot, puma.fk(q)).counts.m
    assert (m >= 1).all()
    assert api.solve_points(robot, puma.fk(q)).counts.weight.max() == 1


def test_coopws_robots_reports_a_continuous_joint_without_limits(tmp_path):
    """``coopws robots``: a continuous joint has no limits (``limits_deg`` null, ``continuous``
    true, "limits continuous" in the text); the limited joints keep theirs."""
    from coopws.cli.robots_verb import describe, describe_text

    urdf = PUMA_URDF.replace('name="waist" type="revolute"', 'name="waist" type="continuous"')
    d = describe(load_robot(write(tmp_path, BASE, urdf)))
    waist, shoulder = d["joints"][0], d["joints"][1]
    assert waist["continuous"] is True and waist["limits_deg"] is None
    assert shoulder["continuous"] is False and len(shoulder["limits_deg"]) == 2
    text = describe_text(d)
    assert "1 waist: axis [0, 0, 1], origin [0, 0, 0] m, limits continuous," in text
    assert "limits continuous" not in text.split("2 shoulder")[1].splitlines()[0]


def test_study_finds_robot_files_beside_it(puma_files):
    config = {
        "name": "beside",
        "robot1": "puma.toml",
        "samples": 10,
        "delta": [0.5],
        "a": [0.5],
        "lam": [0.5],
        "segments": ["3"],
        "maps": {"resolution": 2, "slices": []},
    }
    study = parse_study(config, str(puma_files / "s.toml"), puma_files)
    assert study.r1.name == "puma-urdf"
    assert study.robot1 == "puma-urdf"  # a file arm is named by its name, not its path


def test_example_arms_of_the_readme():
    examples = Path(__file__).resolve().parents[1] / "precompute" / "arms"
    puma, by_toml, direct = (
        load_robot("puma3"),
        load_robot(examples / "puma-urdf.toml"),
        load_robot(examples / "puma560.urdf"),
    )
    q = np.random.default_rng(6).uniform(-np.pi, np.pi, (200, 3))
    for robot in (by_toml, direct):
        np.testing.assert_allclose(robot.fk(q), puma.fk(q), atol=1e-14)
        assert [s.label for s in robot.segments()] == ["2", "3", "tool"]
    general = load_robot(examples / "general3r.toml")
    point = general.fk(np.radians([20.0, -60.0, 120.0]))
    assert api.solve_points(general, [point]).counts.m[0] >= 1


HELD_URDF = """<robot name="held">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/>
  <link name="l5"/><link name="tcp"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.3"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l2"/><child link="l3"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="twist" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l4"/><child link="l5"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="3" effort="1" velocity="1"/></joint>
  <joint name="tip" type="fixed"><parent link="l5"/><child link="tcp"/>
    <origin xyz="0.3 0 0"/></joint>
</robot>
"""


def test_held_joints_are_degrees_or_metres_and_limits_are_degrees(tmp_path):
    """README, "URDF sub-chain": a held revolute joint's ``hold`` is degrees, a held prismatic
    one's metres; ``limits`` overrides are degrees (min <= max, so equal is allowed), the others are
    the URDF's radians converted. The task point against the URDF's chain written by hand."""
    (tmp_path / "held.urdf").write_text(HELD_URDF)
    (tmp_path / "held.toml").write_text(
        'urdf = "held.urdf"\njoints = ["j1", "j2", "j3"]\ntip = "tcp"\n'
        "hold = { slide = 0.05, twist = 30.0 }\n"
        "limits = { j2 = [-30.0, 120.0], j3 = [45.0, 45.0] }\n"
    )
    robot = load_robot(tmp_path / "held.toml")
    assert robot.held == (("slide", 0.05), ("twist", 30.0))
    limits = [(j.min_deg, j.max_deg) for j in robot.joints]
    np.testing.assert_allclose(limits, [np.degrees([-2, 2]), [-30, 120], [45, 45]], atol=1e-12)

    def turn(axis, angle):
        c, s = math.cos(angle), math.sin(angle)
        i, j = [(1, 2), (2, 0), (0, 1)]["xyz".index(axis)]
        out = np.eye(4)
        out[i, i] = out[j, j] = c
        out[i, j], out[j, i] = -s, s
        return out

    def move(x=0.0, z=0.0):
        out = np.eye(4)
        out[0, 3], out[2, 3] = x, z
        return out

    q = np.random.default_rng(9).uniform(-np.pi, np.pi, (20, 3))
    expected = [
        (
            turn("z", q1)
            @ move(z=0.3)
            @ move(x=0.05)  # slide held at 0.05 m along x
            @ turn("y", q2)
            @ move(x=0.4)
            @ turn("z", math.radians(30.0))  # twist held at 30°
            @ move(z=0.1)
            @ turn("y", q3)
            @ move(x=0.3)
        )[:3, 3]
        for q1, q2, q3 in q
    ]
    np.testing.assert_allclose(robot.fk(q), expected, atol=1e-12)
