"""General arms against Pieper's closed form (tests/oracle_pieper.py): random 3R arms with twists
that are not multiples of 90°, offsets, limits (some wider than 360°), and random 2R planar arms."""

import numpy as np
import pytest

from coopws.model.robot_files import load_robot, parse_robot
from coopws.numerics import start
from coopws.numerics.kernels import kernel_tier, tiered
from coopws.numerics.solve import Solver
from coopws.numerics.systems import ik_system

from . import oracle_pieper as oracle
from . import oracle_pieper_batch as pieper_batch
from .support import (
    arm_toml,
    compare,
    draw_points,
    per_target,
    pieper_counts,
    planar_toml,
    random_arm,
    random_limits,
    same_endpoint_sets,
)

POINTS_PER_ARM = 1000


def test_a_position_arms_probe_points_are_uniform_in_its_box():
    """The start's probe targets: the points its generator draws first, uniform in the arm's box
    (the file's box, else ±reach), as a study samples them."""
    robot = load_robot("puma3")
    probes = ik_system(robot).probe(np.random.default_rng(3), 40)
    box = robot.box()
    expected = np.random.default_rng(3).uniform(box[:, 0], box[:, 1], (40, 3))
    assert probes.shape == (40, 3) and np.array_equal(probes, expected)
    assert box[0, 1] >= 0.9  # the PUMA's reach, not a unit cube


def test_a_position_arms_start_keeps_the_point_of_the_fewest_steps(monkeypatch):
    """A random 3R arm: of six points p*, the start keeps the one whose paths to probe points took
    the fewest steps; at 2000 other points of its box the paths from it take fewer steps than
    from the first, and end at the same solutions."""
    rng = np.random.default_rng(21)
    robot = parse_robot(arm_toml(random_arm(rng), "random3r-start"), "random3r-start.toml")
    system = tiered(ik_system(robot), kernel_tier())[0]
    box = robot.box()
    points = np.random.default_rng(5).uniform(box[:, 0], box[:, 1], (2000, 3))
    chosen = start.start_solution(system, use_cache=False)
    costs = chosen.stats["start_candidate_costs"]
    assert len(costs) == start.START_CANDIDATES
    monkeypatch.setattr(start, "START_CANDIDATES", 1)
    first = start.start_solution(system, use_cache=False)
    assert first.stats["start_candidate_costs"] == costs[:1] and first.count == chosen.count == 4
    assert not np.array_equal(chosen.p_star, first.p_star)  # this arm's first point is not its best
    best, plain = (Solver(system, start=s).solve(points) for s in (chosen, first))
    assert best.steps.mean() < 0.9 * plain.steps.mean()
    assert same_endpoint_sets(best, plain)


@pytest.mark.slow
@pytest.mark.parametrize("index", range(22))
def test_random_3r_arm_equals_pieper(index):
    rng = np.random.default_rng(1000 + index)
    degenerate = {20: "a1=0", 21: "alpha1=0"}.get(index)
    arm = random_arm(rng, degenerate)
    robot = parse_robot(arm_toml(arm, f"random3r-{index}"), f"random3r-{index}.toml")
    points = draw_points(rng, arm, oracle.fk, [r[4:6] for r in arm["rows"]], POINTS_PER_ARM, 3)
    mismatches, explained, counts = compare(robot, arm, points, pieper_counts, oracle.fk)
    assert (counts.m[: POINTS_PER_ARM // 2] >= 1).mean() >= 0.999  # FK of in-limit configurations
    assert mismatches <= POINTS_PER_ARM * 1e-3
    assert explained == mismatches


@pytest.mark.slow
@pytest.mark.parametrize("index", range(5))
def test_random_planar_arm_equals_closed_form(index):
    rng = np.random.default_rng(2000 + index)
    links = [
        (float(rng.uniform(0.2, 1.5)), float(rng.uniform(-180, 180)), *random_limits(rng))
        for _ in range(2)
    ]
    arm = {"links": links}
    robot = parse_robot(planar_toml(arm, f"random2r-{index}"), f"random2r-{index}.toml")
    points = draw_points(rng, arm, oracle.planar_fk, [l[2:4] for l in links], POINTS_PER_ARM, 2)
    mismatches, explained, counts = compare(
        robot, arm, points, per_target(oracle.planar_ik), oracle.planar_fk
    )
    assert (counts.m[: POINTS_PER_ARM // 2] >= 1).mean() >= 0.999  # FK of in-limit configurations
    assert mismatches <= POINTS_PER_ARM * 1e-3
    assert explained == mismatches


@pytest.mark.parametrize("degenerate", [None, "a1=0", "alpha1=0"])
def test_the_batched_pieper_oracle_is_the_loop_oracle(degenerate):
    """The same solutions (to 1e-10 after wrapping), counts and flags at every target, on random
    arms of each kind of Pieper reduction, half the targets reached."""
    rng = np.random.default_rng({None: 51, "a1=0": 52, "alpha1=0": 53}[degenerate])
    for _ in range(3):
        arm = random_arm(rng, degenerate)
        points = draw_points(rng, arm, oracle.fk, [r[4:6] for r in arm["rows"]], 200, 3)
        q, keep, m, explained = pieper_batch.ik3(arm, points)
        assert (m[:100] >= 1).mean() >= 0.9
        for t, p in enumerate(points):
            sols, m_loop, flags = oracle.ik3(arm, p)
            assert (m[t], explained[t]) == (m_loop, any(flags.values()))
            assert keep[t].sum() == len(sols)
            if sols:
                gap = np.angle(np.exp(1j * (q[t][keep[t]] - np.array(sols))))
                assert np.abs(gap).max() <= 1e-10
