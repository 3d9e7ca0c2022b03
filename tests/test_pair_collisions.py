"""Collision-free pairs after a failure (README, "Collisions"): robot 1 against a helper robot 2,
the grasp contact, box obstacles, the counts and records, bad input, and the pair verdicts
against a second library (python-fcl on trimesh's hulls posed by yourdfpy: oracle_collisions)."""

import json

import numpy as np
import pytest

from coopws import api

from .oracle_collisions import Scene, pair_agreement
from .support import run

pytest.importorskip("pinocchio")
pytest.importorskip("fcl")
pytest.importorskip("yourdfpy")

UR5 = api.load_robot("ur5")
CONTACT_TOL = 1e-3  # metres: where two libraries may disagree (hull round-off, GJK tolerances)
UP = np.radians([0.0, -90.0, 0.0])  # robot 1 pointing straight up: its elbow at z = 0.514 m
FOREARM_GRASP = api.Grasp(delta=0.7, a=0.5, segment="3")  # robot 1's body 3, robot 2 at 0.7 m
# robot 2 (at x = 0.7 m, facing robot 1) reaching back low: its forearm runs from
# (0.31, -0.09, 0.23) to (-0.08, -0.15, 0.23), through robot 1's upper arm at y = -0.136 m
THROUGH = np.radians([-170.0, -20.0, 20.0])
ELBOW_BOX = api.Box((0.0, -0.08, 0.514), (0.2, 0.2, 0.2), 30.0)  # centre, size: m; yaw: degrees


def test_a_helper_forearm_through_robot_1s_upper_arm_collides():
    free, first = api.pair_collision_free(UR5, UP, THROUGH, FOREARM_GRASP)
    assert free.tolist() == [False]
    assert first == [("robot1/upper_arm_link", "robot2/forearm_link")]
    # the same angles with robot 2 out of reach, and each arm alone: free
    far = api.Grasp(delta=2.0, a=0.5, segment="3")
    assert api.pair_collision_free(UR5, UP, THROUGH, far)[0].tolist() == [True]
    assert api.collision_free(UR5, [UP, THROUGH])[0].tolist() == [True, True]


def test_the_grasp_contact_alone_is_not_a_collision():
    # a pair where robot 2's tool point is at P(a) on robot 1's forearm, free by coopws
    res = api.solve_post_failure(UR5, [[0.3, 0.3, 0.5]], FOREARM_GRASP, collisions=True)
    free_pairs = [p for p in res.pairs(0) if p.collision_free]
    assert free_pairs
    pair = free_pairs[0]
    tool2 = UR5.fk(pair.q2[None])[0] @ np.diag([-1.0, -1.0, 1.0]).T + [0.7, 0.0, 0.0]
    assert np.linalg.norm(tool2 - pair.grasp) < 1e-6
    # it touches there: with the grasp said to be on the upper arm (body 2), robot 1's forearm
    # against robot 2's last body counts, and the pair collides
    on_upper_arm = api.Grasp(delta=0.7, a=0.5, segment="2")
    free, first = api.pair_collision_free(UR5, pair.q1, pair.q2, on_upper_arm)
    assert free.tolist() == [False]
    assert first[0][0] in {f"robot1/{link}" for link in ("forearm_link", "wrist_1_link")}
    assert first[0][1].startswith("robot2/")


def test_a_box_around_the_elbow_collides_and_without_it_the_arm_is_free():
    assert api.collision_free(UR5, [UP])[0].tolist() == [True]
    free, first = api.collision_free(UR5, [UP], obstacles=[ELBOW_BOX])
    assert free.tolist() == [False] and first[0][1] == "obstacle 1"
    moved = api.Box((1.0, 1.0, 1.0), ELBOW_BOX.size, ELBOW_BOX.yaw_deg)
    assert api.collision_free(UR5, [UP], obstacles=[moved])[0].tolist() == [True]
    # robot 2 meets a box too: both arms straight up, the box around robot 2's elbow only
    box2 = api.Box((0.7, 0.08, 0.514), (0.2, 0.2, 0.2), 30.0)  # robot 2 is turned by ψ = 180°
    grasp = FOREARM_GRASP
    assert api.pair_collision_free(UR5, UP, UP, grasp)[0].tolist() == [True]
    free, first = api.pair_collision_free(UR5, UP, UP, grasp, obstacles=[box2])
    assert free.tolist() == [False] and first[0][1] == "obstacle 1"
    assert first[0][0].startswith("robot2/")


def test_the_free_counts_count_the_free_pairs():
    res = api.solve_post_failure(
        UR5, [[0.3, 0.3, 0.5]], FOREARM_GRASP, floor_z=0.0, solve_all_real=True
    )
    inside = [p for p in res.pairs(0) if p.within_limits]
    assert all(p.collision_free is not None for p in inside)
    assert all(p.collision_free is None for p in res.pairs(0) if not p.within_limits)
    free = [p for p in inside if p.collision_free]
    assert res.free.n_pairs_free[0] == len(free)
    assert res.free.m_f_free[0] == len({tuple(np.round(p.q1, 9)) for p in free})
    assert 0 < res.free.n_pairs_free[0] < res.n_pairs[0]  # both kinds here
    assert res.free.m_f_free[0] <= res.m_f[0]


def test_solve_json_carries_the_pair_verdicts():
    proc = run(
        "solve", "ur5", 0.3, 0.3, 0.5, "--delta", 0.7, "--a", 0.5, "--segment", 3,
        "--floor-z", 0.0, "--obstacle", 0.2, 0.4, 0.2, 0.1, 0.1, 0.4, 0.0, "--json",
    )  # fmt: skip
    record = json.loads(proc.stdout)
    inside = [c for c in record["configurations"] if c["within_limits"]]
    assert record["n_pairs_free"] == sum(c["collision_free"] for c in inside)
    assert record["m_f_free"] <= record["m_f"]
    hit = [c for c in inside if not c["collision_free"]]
    assert hit and all(len(c["first_collision"]) == 2 for c in hit)
    assert all(c["first_collision"] is None for c in inside if c["collision_free"])
    assert record["collision_model"].startswith("robot 1: ur5_robot.urdf")


def test_the_single_arm_solve_takes_obstacles():
    plain = json.loads(run("solve", "ur5", 0.4, 0.2, 0.3, "--collisions", "--json").stdout)
    boxed = json.loads(
        run("solve", "ur5", 0.4, 0.2, 0.3, "--obstacle", 0.4, 0.2, 0.3, 0.3, 0.3, 0.3, 0.0,
            "--json").stdout
    )  # fmt: skip
    assert boxed["m_free"] == 0 < plain["m_free"]  # the box around the target: every posture hits
    hit = [c["first_collision"] for c in boxed["configurations"] if c["within_limits"]]
    assert all(pair[1] == "obstacle 1" for pair in hit)


def test_an_arm_without_a_collision_model_after_a_failure_says_so():
    proc = run(
        "solve", "puma3", 0.4, 0.2, 0.3, "--delta", 0.9, "--a", 0.5, "--segment", 3,
        "--collisions", "--json",
    )  # fmt: skip
    record = json.loads(proc.stdout)
    assert record["m_f_free"] is None and record["n_pairs_free"] is None
    assert "no collision model" in proc.stderr
    assert all(c["collision_free"] is None for c in record["configurations"])


def test_robot_2s_yaw_turns_its_base_counterclockwise():
    """Robot 2's base is Tx(δ)·Rz(ψ), ψ counterclockwise about z (ψ = 180° cannot tell the sign):
    at ψ = ±60° the pair verdicts are python-fcl's (oracle_collisions.Scene), at seeded
    configurations where the two turns disagree, clear of contact in both."""
    rng = np.random.default_rng(3)
    grasp = {psi: api.Grasp(delta=0.6, a=0.5, segment="3", yaw2_deg=psi) for psi in (60.0, -60.0)}
    scenes = {psi: Scene(helper=(0.6, psi)) for psi in grasp}
    found = 0
    for _ in range(200):
        q1, q2 = rng.uniform(-np.pi, np.pi, (2, 3))
        verdicts = {psi: s.free(q1, q2) for psi, s in scenes.items()}
        if verdicts[60.0] == verdicts[-60.0]:
            continue
        if min(s.contact_gap(q1, q2) for s in scenes.values()) <= CONTACT_TOL:
            continue
        for psi in grasp:
            ours = api.pair_collision_free(UR5, q1, q2, grasp[psi])[0]
            assert ours.tolist() == [verdicts[psi]], (psi, q1, q2)
        found += 1
        if found == 3:
            break
    assert found == 3


def test_an_environment_seen_from_robot_2_moves_its_boxes_not_its_floor():
    """``seen_from(δ, ψ)``: the world in the root frame of an arm at Tx(δ)·Rz(ψ) (a study checks
    robot 2 alone in it): a box's centre c maps to Rz(-ψ)·(c - (δ, 0, 0)), its yaw to yaw - ψ;
    its size and the floor's height stay."""
    world = api.Environment(0.1, (api.Box((1.0, 0.0, 0.2), (0.1, 0.2, 0.3), 30.0),))
    local = world.seen_from(0.7, 90.0)
    assert local.floor_z == 0.1
    (box,) = local.boxes
    assert np.allclose(box.centre, (0.0, -0.3, 0.2), atol=1e-12)
    assert box.size == (0.1, 0.2, 0.3) and box.yaw_deg == pytest.approx(-60.0)


@pytest.mark.slow
def test_the_pair_verdicts_agree_with_python_fcl_on_random_configurations():
    figures = pair_agreement(10_000)
    assert 0.05 < figures["free"] < 0.95 and figures["between"] > 0.05  # all kinds are common
    assert figures["share"] >= 0.999, figures["gaps"]
    assert all(g <= CONTACT_TOL for g in figures["gaps"]), figures["gaps"]


GOOD = ["0.2", "0.4", "0.2", "0.1", "0.1", "0.4", "0.0"]


def exit_status(argv) -> int:
    """``coopws`` run in this process: its exit status (argparse's own errors exit)."""
    from coopws.cli.main import main

    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize(
    "values, field",
    [
        (GOOD[:3] + ["0.1", "-0.1", "0.4", "0.0"], "--obstacle 1: size"),
        (GOOD[:3] + ["0.1", "0", "0.4", "0.0"], "--obstacle 1: size"),
        (GOOD[:3] + ["0.1", "inf", "0.4", "0.0"], "--obstacle 1: size"),
        (["nan"] + GOOD[1:], "--obstacle 1: centre"),
        (GOOD[:6] + ["inf"], "--obstacle 1: yaw"),
        (GOOD[:5], "--obstacle"),  # too few values
    ],
)
def test_a_bad_obstacle_is_refused(values, field, capsys):
    failure = ["--delta", "0.7", "--a", "0.5", "--segment", "3"]
    for extra in ([], failure):
        argv = ["solve", "ur5", "0.4", "0.2", "0.3", *extra, "--obstacle", *values, "--json"]
        assert exit_status(argv) == 2
        out, err = capsys.readouterr()
        assert out == "" and field in err and len(err.strip().splitlines()) == 1, err
    with pytest.raises(api.InputError, match=field.removeprefix("--")):
        api.collision_free(UR5, [UP], obstacles=[[float(v) for v in values]])
