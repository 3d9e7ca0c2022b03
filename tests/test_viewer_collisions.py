"""`coopws view --collisions` / `--floor-z`: the scene marks exactly the configurations (pairs) that
`coopws solve` says collide, in their own colour, with the first colliding pair's two links red;
position and pose arms; without the checks nothing changes colour."""

import numpy as np
import pytest

from coopws.counts.postfailure import Grasp
from coopws.model.collision import Environment
from coopws.model.robot_files import load_robot
from coopws.viewer import app as viewer
from coopws.viewer.collisions import COLLIDING, HIT_RGB, IN_LIMITS, OUTSIDE
from coopws.viewer.pose import PoseViewerApp

from .support import solve_json, ur_pose

pytest.importorskip("pinocchio")

FLOOR = Environment(floor_z=0.0)
UR5_POINT = (0.4, 0.2, 0.3)  # the README's example: on a floor at z = 0 some postures hit it
UR_Q = (0.3, -1.0, 1.2, -0.5, 0.8, 0.4)
POSE_CASE = ["--delta", 0.8, "--a", 0.5, "--segment", 3, "--roll", 0, "--robot2", "ur10-pose"]
# the bodies of the UR links, by hand: the position arm's wrist links ride on body 3
UR_LINKS = ("base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link")
POSE_BODY = {**{link: k for k, link in enumerate(UR_LINKS)}, "wrist_2_link": 5}
POSE_BODY |= {"wrist_3_link": 6, "ee_link": 6}
POSITION_BODY = {link: min(k, 3) for link, k in POSE_BODY.items()}


def expected_hits(first, bodies_of, segments, arm: int) -> np.ndarray:
    """Which drawn pieces (one per grasp segment, ``segments``' bodies) of arm ``arm`` lie on a
    body of the first colliding pair ``first`` (names ``link``, ``robot1/link``, ``robot2/link``,
    ``floor``)."""
    if first is None:
        return np.zeros(len(segments), dtype=bool)
    mine = set()
    for name in first:
        who, _, link = name.rpartition("/")
        if link in bodies_of and (who or "robot1") == f"robot{arm + 1}":
            mine.add(bodies_of[link])
    return np.isin(segments, sorted(mine))


def assert_marks_match(app, entries, robots, bodies_of):
    """The configurations' verdicts are the record's; the colliding ones, and only they, in
    COLLIDING with their first pair's links in HIT_RGB."""
    arr = app.arrays
    inside = [e["within_limits"] for e in entries]
    assert [c.collision_free for c in app.solution.configurations] == [
        e["collision_free"] for e in entries
    ]
    colliding = np.array([e["collision_free"] is False for e in entries])
    assert colliding.any() and (~colliding & np.array(inside)).any()  # both kinds here
    np.testing.assert_array_equal(arr.colliding, colliding)
    for i, e in enumerate(entries):
        hits = [
            expected_hits(e["first_collision"], bodies_of, [s.body for s in r.segments()], w)
            for w, r in enumerate(robots)
        ]
        np.testing.assert_array_equal(arr.hit[i], np.concatenate(hits))
        for w in range(len(robots)):
            rgb = arr.link_rgb[i][arr.link_arm == w]
            if colliding[i]:
                want = np.where(hits[w][:, None], HIT_RGB, COLLIDING[w])
            else:
                assert not hits[w].any()
                want = np.broadcast_to(IN_LIMITS[w] if inside[i] else OUTSIDE[w], rgb.shape)
            np.testing.assert_array_equal(rgb, want)


def drawn_colours(app) -> set:
    """The colours of the selected configuration's sticks and mesh segments."""
    out = set()
    for name in ("/arms/links", "/arms/segments"):
        if name in app.nodes:
            out |= {tuple(c) for c in np.asarray(app.nodes[name].batched_colors).reshape(-1, 3)}
    return out


def test_a_position_arm_on_a_floor_marks_the_configurations_that_hit_it(capsys):
    record = solve_json(capsys, "ur5", *UR5_POINT, "--floor-z", 0.0)
    ur5 = load_robot("ur5")
    with viewer.ViewerApp("ur5", UR5_POINT, port=0, environment=FLOOR) as app:
        assert_marks_match(app, record["configurations"], [ur5], POSITION_BODY)
        hit = int(np.flatnonzero(app.arrays.colliding)[0])
        app.select(hit)
        assert HIT_RGB in drawn_colours(app) and "collides:" in app.gui_panel.content
        assert app.gui_config.value.endswith("collides")
        free = int(np.flatnonzero(~app.arrays.colliding)[0])
        app.select(free)
        assert HIT_RGB not in drawn_colours(app)


def test_a_pose_arm_after_a_failure_marks_the_colliding_pairs(capsys):
    pose = ur_pose(UR_Q)
    args = ["ur5-pose", *pose[:3], "--quat", *pose[3:], *POSE_CASE, "--floor-z", 0.0]
    record = solve_json(capsys, *args)
    grasp = Grasp(0.8, 0.5, "3", roll_deg=0.0)
    robots = [load_robot("ur5-pose"), load_robot("ur10-pose")]
    with PoseViewerApp("ur5-pose", pose, grasp, "ur10-pose", port=0, environment=FLOOR) as app:
        assert_marks_match(app, record["configurations"], robots, POSE_BODY)
        between = next(
            i
            for i, e in enumerate(record["configurations"])
            if e["first_collision"]
            and e["first_collision"][1].startswith("robot2/")
            and e["first_collision"][0].startswith("robot1/")
        )
        assert app.arrays.hit[between][app.arrays.link_arm == 0].any()
        assert app.arrays.hit[between][app.arrays.link_arm == 1].any()
        app.select(between)
        assert HIT_RGB in drawn_colours(app)


def test_without_the_checks_nothing_is_marked():
    with viewer.ViewerApp("ur5", UR5_POINT, port=0) as app:
        assert all(c.collision_free is None for c in app.solution.configurations)
        assert not app.arrays.colliding.any() and not app.arrays.hit.any()
        assert not {COLLIDING[0], HIT_RGB} & drawn_colours(app)
        assert "collides" not in app.gui_panel.content


@pytest.mark.parametrize(
    "extra, field",
    [
        (["--obstacle", "0.2", "0.4", "0.2", "0.1", "0", "0.4", "0"], "--obstacle 1: size"),
        (["--floor-z", "inf"], "--floor-z"),
    ],
)
def test_bad_collision_input_at_start_is_one_line_and_exit_2(capsys, extra, field):
    from coopws.cli import main as cli

    try:
        status = cli.main(["view", "ur5", *map(str, UR5_POINT), "--port", "0", *extra])
    except SystemExit as exc:  # argparse's own errors exit
        status = exc.code
    out, err = capsys.readouterr()
    assert status == 2 and out == "" and field in err and len(err.strip().splitlines()) == 1, err


def test_the_command_line_asks_for_the_checks_by_any_of_its_options():
    from coopws.cli.main import build_parser
    from coopws.cli.options import checked_environment

    def environment(*extra):
        return checked_environment(
            build_parser().parse_args(["view", "ur5", "0", "0", "0", *extra])
        )

    assert environment() is None
    assert environment("--collisions") == Environment()
    assert environment("--floor-z", "0.1") == Environment(0.1)
    assert len(environment("--obstacle", *"0 0 0 1 1 1 0".split()).boxes) == 1


def test_a_urdf_arm_colours_its_drawn_pieces_by_their_bodies():
    """ur5-urdf's drawing has a piece more than its grasp segments (the base's, from the URDF
    root to joint 1): each piece is coloured by its own body. No solve: the configurations are
    given, their verdicts ``api.collision_free``'s on a floor at z = 0."""
    from coopws import api
    from coopws.viewer.scene import Configuration, PointSolution, scene_arrays

    robot = load_robot("ur5-urdf")
    # straight up (free), level (the wrist on the floor), elbow at 90° (free), folded (self)
    q = np.radians([[0.0, -90.0, 0.0], [0.0, 0.0, 0.0], [0.0, -90.0, 90.0], [0.0, -90.0, 160.0]])
    free, first = api.collision_free(robot, q, floor_z=0.0)
    assert free.tolist() == [True, False, True, False]
    configs = [
        Configuration(qk, True, collision_free=bool(f), first_collision=p)
        for qk, f, p in zip(q, free, first)
    ]
    arr = scene_arrays(robot, PointSolution(np.zeros(3), None, configs, 4, 4, 0))
    assert arr.links.shape[:2] == arr.link_rgb.shape[:2] == arr.hit.shape == (4, 5)
    np.testing.assert_array_equal(arr.colliding, ~free)
    bodies = [0, 1, 2, 3, 3]  # the base's piece, then segments 1, 2, 3 and the tool's
    for i, pair in enumerate(first):
        want = np.isin(bodies, [POSITION_BODY[n] for n in (pair or ()) if n in POSITION_BODY])
        np.testing.assert_array_equal(arr.hit[i], want)
        rgb = arr.link_rgb[i]
        assert (rgb[want] == HIT_RGB).all() and not (rgb[~want] == HIT_RGB).all(axis=1).any()
    assert arr.hit[3].tolist() == [False, True, False, True, True]  # shoulder × wrist 2
