"""Tests that kill mistakes the rest of the suite let through (issue 19, item 9).

Each test here was seen to fail with its mistake applied to the product code (named in its
docstring) and to pass without it. A new rule gets such a test.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from coopws import api
from coopws.counts.measures import convergence, estimate, wcap_values
from coopws.counts.multiplicity import all_representatives, realness, representatives
from coopws.report.figures import omega_contour, omega_grid

COOPWS = str(Path(sys.executable).with_name("coopws"))
PLANAR, PUMA = api.load_robot("planar2"), api.load_robot("puma3")


def _reachable_targets(robot, count: int, seed: int) -> np.ndarray:
    """Targets with solutions: the task points of in-limit configurations drawn uniformly."""
    lim = robot.limits_rad
    q = np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], (count, robot.n))
    return robot.fk(q)


# Mistake: robot 2 yawed by Rz(-ψ) in the coupled system. At ψ = 0° or 180° sin ψ = 0 hides it.
# One asymmetric yaw for the PUMA (each yaw and segment is a structure to compile), on the system
# of test_solver's segment-2 case; two for the planar.
@pytest.mark.parametrize(
    "robot, segment, delta, a, yaw",
    [
        (PLANAR, "2", 1.606, 0.406, 37.0),
        (PLANAR, "2", 1.606, 0.406, -110.0),
        pytest.param(PUMA, "2", 0.84, 0.9, 37.0, marks=pytest.mark.slow),
    ],
    ids=["planar-37", "planar-minus110", "puma-37"],
)
def test_coupled_equals_decomposed_at_an_asymmetric_yaw(robot, segment, delta, a, yaw):
    points = _reachable_targets(robot, 300, seed=19)
    grasp = api.Grasp(delta, a, segment, yaw2_deg=yaw)
    dec = api.solve_post_failure(robot, points, grasp, method="decomposed")
    cou = api.solve_post_failure(robot, points, grasp, method="coupled")
    ok = (dec.failed == 0) & (cou.failed == 0)
    assert ok.mean() > 0.98
    # most targets held, so a wrong placement of robot 2 shows on many of them
    assert (dec.n_pairs[ok] > 0).mean() > 0.3
    np.testing.assert_array_equal(dec.n_pairs[ok], cou.n_pairs[ok])
    np.testing.assert_array_equal(dec.m_f[ok], cou.m_f[ok])


# Mistake: the real-solution tolerance loosened (README, Conventions: 1e-8·max(1, |x|∞)). Just
# outside the reach the nearest complex solution has |Im| ≈ 6e-5, so 1e-4 would count it real.
# At 90° the inner circle's second configuration has q1 = 150°, beyond joint 1's limit.
@pytest.mark.parametrize("angle_deg, inner", [(0.0, 2), (37.0, 2), (90.0, 1)])
def test_points_1e9_inside_and_outside_the_planar_reach(angle_deg, inner):
    direction = np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))])
    radii = [2.0 - 1e-9, 2.0 + 1e-9, 1.0 + 1e-9, 1.0 - 1e-9]
    counts = api.solve_points(PLANAR, [r * direction for r in radii]).counts
    assert (counts.failed == 0).all()
    # outer circle: the reach; inner circle r = 1: |q2| = 120°, the elbow's limit
    assert counts.m.tolist() == [2, 0, inner, 0]
    assert counts.n_real.tolist() == [2, 0, 2, 2]


# Mistake: open instead of closed joint limits (q in (min, max) instead of [min, max]).
def test_a_configuration_exactly_on_a_joint_limit_counts():
    lo, hi = PLANAR.limits_rad.T
    q = np.array([[hi[0], 0.5], [lo[0], -0.7], [0.3, hi[1]], [-0.4, lo[1]]])
    counts = api.solve_points(PLANAR, PLANAR.fk(q)).counts
    # the other solution of each target lies beyond a limit: one configuration each
    assert counts.m.tolist() == [1, 1, 1, 1]
    assert counts.n_real.tolist() == [2, 2, 2, 2]


def test_the_limit_rule_is_closed_in_both_counters():
    """The compiled counter (``representatives``) and the listing (``all_representatives``)."""
    lo, hi = PLANAR.limits_rad.T
    q = np.array([[[lo[0], hi[1]], [hi[0], lo[1]]]])
    weight, first = representatives(q, PLANAR)
    assert weight.tolist() == [[1, 1]]
    np.testing.assert_array_equal(first, q)
    for config in q[0]:
        [(rep, inside)] = all_representatives(config, PLANAR)
        assert inside and (rep == config).all()


# Mistake: the Sobol standard error without its 1/√R (README, Conventions, "Measures").
def test_sobol_estimate_is_the_spread_of_the_replicate_means():
    rng = np.random.default_rng(2)
    R, per = 8, 50
    values = rng.integers(0, 5, (R * per, 3)).astype(float)
    replicate = np.repeat(np.arange(R), per)
    rng.shuffle(replicate)  # labels, not positions
    means = np.array([values[replicate == r].mean(axis=0) for r in range(R)])
    value, se = estimate(values, 16.0, replicate)
    np.testing.assert_allclose(value, 16.0 * means.mean(axis=0), rtol=1e-13)
    np.testing.assert_allclose(se, 16.0 * means.std(axis=0, ddof=1) / np.sqrt(R), rtol=1e-12)


# Mistake: λ and 1 - λ swapped in the page's Ω grid (README, Conventions:
# Ω_λ = (1 - λ)|Wf| + λ(|W1| - |W∩|)); at λ = 1/2 the two agree, so λ = 1/3 here.
TINY = """\
name = "tiny-omega"
robot1 = "planar2"
box = [[-2, 2], [-2, 2]]
samples = 600
seed = 3
delta = { start = 0.276, stop = 2.936, num = 3 }
a = [0.076, 0.406, 0.736]
segments = ["2"]
yaw2_deg = [180.0, 37.0]
lam = ["1/3"]
"""


@pytest.fixture(scope="module")
def tiny_tables(tmp_path_factory):
    """The wf, wcap and omega tables of a tiny planar study, read from its parquet files."""
    tmp = tmp_path_factory.mktemp("tiny-omega")
    (tmp / "tiny.toml").write_text(TINY)
    subprocess.run(
        [COOPWS, "precompute", str(tmp / "tiny.toml"), "--out", str(tmp / "ds"), "--quiet"],
        check=True,
        capture_output=True,
    )
    [directory] = (tmp / "ds").iterdir()
    return {
        name: pd.read_parquet(directory / f"{name}.parquet") for name in ("wf", "wcap", "omega")
    }


@pytest.mark.parametrize("count, column", [("held", "wf"), ("pairs", "wf_pairs")])
@pytest.mark.parametrize("yaw", [180.0, 37.0])
def test_the_pages_omega_grid_is_the_stored_omega(tiny_tables, count, column, yaw):
    wf, wcap, omega = tiny_tables["wf"], tiny_tables["wcap"], tiny_tables["omega"]
    lam = 1 / 3
    deltas, avals, Z = omega_grid(wf, wcap, lam, count, "2", yaw)
    stored = omega[(omega["count"] == count) & (omega["segment"] == "2") & (omega["yaw2"] == yaw)]
    stored = stored.pivot(index="a", columns="delta", values="omega").loc[avals, deltas]
    np.testing.assert_allclose(Z, stored.to_numpy(), rtol=1e-12, atol=1e-12)
    # by hand, from the two terms' own tables
    part = wf[(wf["segment"] == "2") & (wf["yaw2"] == yaw)].set_index(["a", "delta"])[column]
    gap = wcap[wcap["yaw2"] == yaw].set_index("delta")["W1_minus_wcap"]
    for i, a in enumerate(avals):
        for j, d in enumerate(deltas):
            assert Z[i, j] == pytest.approx((1 - lam) * part[(a, d)] + lam * gap[d], abs=1e-12)
    assert np.ptp(Z) > 0  # a constant grid would compare nothing
    # the z baked into the page before the slider script runs
    fig = omega_contour(wf, wcap, omega, lam, count, "2", yaw, "Ω")
    np.testing.assert_allclose(np.array(fig.data[0].z), stored.to_numpy(), atol=1e-9)


# Mistake: the realness threshold without its max(1, |x|∞) (README, Conventions: real when
# max |Im x_i| <= 1e-8·max(1, |x|∞)), or with the max dropped below 1. Hand-made endpoints, one on
# each side of the threshold where |x|∞ = 100 (relative: 1e-6) and where |x|∞ = 0.5 (absolute:
# 1e-8); a NaN endpoint is not real.
def test_the_realness_threshold_is_relative_above_one_and_absolute_below():
    x = np.array(
        [
            [
                [100.0 + 5e-7j, 0.1],
                [100.0 + 2e-6j, 0.1],
                [0.5 + 5e-9j, 0.2],
                [0.5, 0.2 + 2e-8j],
                [np.nan + 0j, 0.1],
            ]
        ]
    )
    real, imag = realness(x)
    assert real.tolist() == [[True, False, True, False, False]]
    np.testing.assert_array_equal(imag[0, :4], [5e-7, 2e-6, 5e-9, 2e-8])  # raw, kept for recounts


# Mistake: W∩'s area integrand taken over W2 alone (or W1 ∪ W2). README, Conventions: |W∩| = ∫
# over W1 ∩ W2 of m1; its area and ∫ min(m1, m2) beside it. By hand on four samples, two cells.
def test_the_wcap_integrands_by_hand():
    m1 = np.array([2, 0, 1, 3])
    m2 = np.array([[0, 2], [2, 2], [1, 0], [4, 1]])
    cap = wcap_values(m1, m2)
    assert cap["wcap"].tolist() == [[0, 2], [0, 0], [1, 0], [3, 3]]
    assert cap["wcap_area"].tolist() == [[0, 1], [0, 0], [1, 0], [1, 1]]
    assert cap["wcap_min"].tolist() == [[0, 2], [0, 0], [1, 0], [3, 1]]
    value, se = estimate(cap["wcap_area"], 16.0)
    np.testing.assert_allclose(value, [8.0, 8.0], rtol=1e-15)  # 16 · 2/4 in both cells


# Mistake: robot 2's reach bound tightened (``_robot2_at_grasps`` tracks only the grasp points
# within ``robot2.reach()``, a rigorous bound, so none within it may be skipped). Robot 1 (planar2,
# unit links) at Q = (1.5, 0): elbow angles ±acos(1/8) = ±82.8°, shoulder ∓41.4°, both in the
# ±120° limits. Robot 2, yawed 180° at δ = 3.5 - 1e-9, grasps the tip (segment 2, a = 1) at
# (2 - 1e-9, 0) in its own frame: stretched, its two configurations |q2| ≈ 6e-5 rad in the
# limits. At δ = 3.5 + 1e-9 the tip is beyond robot 2's reach: nothing held.
def test_robot2_holds_a_grasp_point_just_inside_its_reach():
    q = np.array([[-np.arccos(0.75), np.arccos(0.125)], [np.arccos(0.75), -np.arccos(0.125)]])
    np.testing.assert_allclose(PLANAR.fk(q), [[1.5, 0.0], [1.5, 0.0]], atol=1e-12)
    inside = api.solve_post_failure(PLANAR, [[1.5, 0.0]], api.Grasp(3.5 - 1e-9, 1.0, "2"))
    outside = api.solve_post_failure(PLANAR, [[1.5, 0.0]], api.Grasp(3.5 + 1e-9, 1.0, "2"))
    assert inside.failed.tolist() == [0] and outside.failed.tolist() == [0]
    assert inside.m1.tolist() == [2]
    assert (inside.m_f.tolist(), inside.n_pairs.tolist()) == ([2], [4])
    assert (outside.m_f.tolist(), outside.n_pairs.tolist()) == ([0], [0])


# Mistake: the Sobol convergence rows labelled by the samples per replicate instead of the
# samples used (n · R), or the MC rows off their first-n samples. README, Conventions: |W| =
# |S|·mean m, SE |S|·std/√N (Sobol: the spread of the R replicate means), here by numpy directly.
def test_the_convergence_rows_use_the_first_n_samples_of_each_replicate():
    rng = np.random.default_rng(5)
    R, per = 4, 300
    m1 = rng.integers(0, 3, R * per)
    replicate = np.repeat(np.arange(R), per)
    ns, value, se = convergence(m1, 16.0, replicate, points=3)
    assert ns.tolist() == [400, 692, 1200]  # 100, 173 and 300 of each of the 4 replicates
    for n, v, s in zip(ns, value, se):
        means = m1.reshape(R, per)[:, : n // R].mean(axis=1)
        assert v == pytest.approx(16.0 * means.mean(), rel=1e-13)
        assert s == pytest.approx(16.0 * means.std(ddof=1) / np.sqrt(R), rel=1e-12)
    ns, value, se = convergence(m1, 16.0, points=3)
    assert ns.tolist() == [100, 346, 1200]
    for n, v, s in zip(ns, value, se):
        assert v == pytest.approx(16.0 * m1[:n].mean(), rel=1e-13)
        assert s == pytest.approx(16.0 * m1[:n].std(ddof=1) / np.sqrt(n), rel=1e-12)
