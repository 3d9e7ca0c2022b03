"""One post-failure result type (counts.result.PostFailure) for both methods."""

import numpy as np

from coopws import api
from coopws.counts.result import PostFailure


def _pairs(res, t):
    return sorted(
        (tuple(np.round(np.degrees(p.q1), 6)), tuple(np.round(np.degrees(p.q2), 6)))
        for p in res.pairs(t)
        if p.within_limits
    )


def test_both_methods_give_the_same_answer_in_one_type():
    """planar2 at Q = (1, 1), robot 2 at Tx(2)·Rz(180°) holding the tip: 2 held, 4 pairs (see
    test_robot2_base_pose_is_tx_delta_then_rz_psi), whichever method finds them."""
    points = [[1.0, 1.0], [0.3, -1.2]]
    grasp = api.Grasp(2.0, 1.0, "2", 180.0)
    dec = api.solve_post_failure("planar2", points, grasp, "decomposed", solve_all_real=True)
    cou = api.solve_post_failure("planar2", points, grasp, "coupled")
    assert isinstance(dec, PostFailure) and isinstance(cou, PostFailure)
    assert (int(dec.m_f[0]), int(dec.n_pairs[0])) == (2, 4)
    for t in range(len(points)):
        assert (dec.m_f[t], dec.n_pairs[t]) == (cou.m_f[t], cou.n_pairs[t])
        assert _pairs(dec, t) == _pairs(cou, t) and len(_pairs(dec, t)) == dec.n_pairs[t]
        held = [[(tuple(np.round(c.q1, 9)), c.held) for c in r.robot1(t)] for r in (dec, cou)]
        assert held[0] == held[1] and sum(h for _, h in held[0]) == dec.m_f[t]
        for p in dec.pairs(t) + cou.pairs(t):  # the grasp point is robot 1's P(a) = robot 2's tip
            assert np.allclose(p.grasp, api.load_robot("planar2").fk(p.q1), atol=1e-9)
    assert dec.paths(0) > 0 and cou.paths(0) > 0


def test_a_configuration_held_by_one_helper_configuration_is_held():
    """Held: robot 2 has at least one in-limit configuration at the grasp point (m2 >= 1). Robot 2
    at Tx(1)·Rz(0°) holds robot 1's tip at Q = (1, 0) + 1.5·(cos 100°, sin 100°): in robot 2's
    frame elbow ±acos(1/8) = ±82.8°, shoulder 100° ∓ 41.4° = 58.6° (in the ±120° limits) or
    141.4° (beyond them): one configuration. Robot 1 reaches Q (|Q| = 1.652) in two, both in its
    limits, each held once: m_f = n_pairs = 2."""
    phi, half = np.radians(100.0), np.arccos(0.75)  # the elbow's half angle at r = 1.5
    Q = np.array([1.0 + 1.5 * np.cos(phi), 1.5 * np.sin(phi)])
    planar = api.load_robot("planar2")
    one = np.array([[phi - half, 2 * half]])  # robot 2's in-limit configuration, in its frame
    np.testing.assert_allclose(planar.fk(one)[0] + [1.0, 0.0], Q, atol=1e-12)
    assert np.degrees(phi + half) > 120.0  # its other one is beyond joint 1's limit
    grasp = api.Grasp(1.0, 1.0, "2", 0.0)
    for method in ("decomposed", "coupled"):
        res = api.solve_post_failure(planar, [Q], grasp, method)
        assert res.failed.tolist() == [0]
        assert (res.m1.tolist(), res.m_f.tolist(), res.n_pairs.tolist()) == ([2], [2], [2])
        configurations = res.robot1(0)
        assert len(configurations) == 2, method
        assert all(c.within_limits and c.held for c in configurations), method
        q2 = [p.q2 for p in res.pairs(0) if p.within_limits]
        np.testing.assert_allclose(q2, [one[0], one[0]], atol=1e-9)


def test_a_grasp_on_the_failed_axis_holds_nothing_by_either_method():
    """README, "Conventions": robot 2 holding robot 1's elbow, P(0) of segment 2, on the failed
    joint 2's axis, leaves the forearm free to swing: m_f = n_pairs = 0 by both methods at
    Q = (1, 1) and (1.2, 0.5), though robot 2 at Tx(2)·Rz(180°) holds the tip (a = 1) at (1, 1)
    in 2 configurations, 4 pairs, and its coupled endpoints at the elbow include in-limit pairs."""
    planar = api.load_robot("planar2")
    points = [[1.0, 1.0], [1.2, 0.5]]
    for method in ("decomposed", "coupled"):
        tip = api.solve_post_failure(planar, points[:1], api.Grasp(2.0, 1.0, "2"), method)
        assert (int(tip.m_f[0]), int(tip.n_pairs[0])) == (2, 4), method
        on_axis = api.solve_post_failure(planar, points, api.Grasp(2.0, 0.0, "2"), method)
        assert on_axis.m_f.tolist() == [0, 0] and on_axis.n_pairs.tolist() == [0, 0], method
        assert not any(p.within_limits for t in (0, 1) for p in on_axis.pairs(t)), method
    c = on_axis.counts
    assert (c.real & (c.weight1 * c.weight2 > 0))[1].any()  # what the rule leaves uncounted


def test_every_listed_pair_holds_robot_1_at_its_grasp_point():
    """A pair is robot 1's configuration with one of robot 2's at that configuration's grasp
    point: planar2 (unit links) at Q = (-1, 0.5) has one configuration in its ±120° limits and
    one out (robot 2 solved only at the first), robot 2 at Tx(0.5)·Rz(180°) holding the forearm's
    middle; every pair's tips, by hand, meet at its P(0.5)."""

    def point(q, a=1.0):
        elbow = np.array([np.cos(q[0]), np.sin(q[0])])
        return elbow + a * np.array([np.cos(q[0] + q[1]), np.sin(q[0] + q[1])])

    res = api.solve_post_failure("planar2", [[-1.0, 0.5]], api.Grasp(0.5, 0.5, "2", 180.0))
    assert res.m1.tolist() == [1] and [c.within_limits for c in res.robot1(0)].count(False) == 1
    pairs = res.pairs(0)
    assert pairs and res.n_pairs[0] == sum(p.within_limits for p in pairs) > 0
    for p in pairs:
        np.testing.assert_allclose(point(p.q1), [-1.0, 0.5], atol=1e-9)
        np.testing.assert_allclose(p.grasp, point(p.q1, 0.5), atol=1e-9)
        np.testing.assert_allclose([0.5, 0.0] - point(p.q2), p.grasp, atol=1e-9)  # Rz(180°)
