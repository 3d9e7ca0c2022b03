"""Pose arms after a failure (README, "Pose arms after a failure") against an oracle that shares
no code with coopws: robot 1's closed-form IK at the pose (``tests/oracle_pose.py``), the socket
frame and robot 2's base written there in numpy from the oracle's own DH frames, then robot 2's
closed-form IK at the mated socket frame; over every pose at once by ``tests/oracle_pose_batch.py``,
checked here against the loop oracle. POSE_ORACLE_POSES=3000 runs the issue's scale
(BENCHMARKS.md)."""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import replace

import numpy as np
import pytest

from coopws import api
from coopws.errors import InputError
from coopws.model.robots import Segment
from coopws.model.socket import socket_local

from . import oracle_pose as oracle
from .oracle_pose import (
    DELTA,
    FLIP,
    NEAR_LIMIT,
    NEAR_SINGULAR,
    arm,
    base2,
    limit_distance,
    oracle_solutions,
    pose_rows,
    sockets,
    targets,
)
from .oracle_pose_batch import composed_counts, in_limit_counts, solutions_batch
from .support import run_cli

# per robot pair, half FK of in-limit configurations, half box × SO(3); the scale: 3000
POSES = int(os.environ.get("POSE_ORACLE_POSES", "300"))


def flagged(q, sigma, rows) -> bool:
    """Solutions near a singular configuration or a joint limit (where counts may differ)."""
    return bool((len(q) and sigma.min() < NEAR_SINGULAR) or limit_distance(q, rows) < NEAR_LIMIT)


def expected(arm1, arm2, solutions1, case):
    """The oracle's (m_f, n_pairs, flagged) at one pose from robot 1's solutions there."""
    q1, sigma1 = solutions1
    segment, a, roll, yaw = case
    m_f = n_pairs = 0
    flag = flagged(q1, sigma1, arm1[1])
    if not len(q1):
        return m_f, n_pairs, flag
    frames, nothing = sockets(arm1, q1, int(segment), a, roll)
    targets = np.linalg.inv(base2(DELTA, yaw)) @ frames @ FLIP
    for q, target, held_nothing in zip(q1, targets, nothing):
        w1 = oracle.in_limit_count(q, arm1[1])
        if w1 == 0 or held_nothing:
            continue
        q2, sigma2 = oracle_solutions(arm2[0], *arm2[1:], target)
        m2 = oracle.in_limit_count(q2, arm2[1]) if len(q2) else 0
        m_f, n_pairs = m_f + w1 * (m2 >= 1), n_pairs + w1 * m2
        flag = flag or flagged(q2, sigma2, arm2[1])
    return m_f, n_pairs, flag


def coopws_flag(res, t, arm1, arm2) -> bool:
    """coopws's own solutions at target t near a singular configuration or a limit."""
    pairs = res.posture_pairs(t)
    for (_, rows, conv, tool), q in ((arm1, [p.q1 for p in pairs]), (arm2, [p.q2 for p in pairs])):
        if q:
            jacobians = oracle.geometric_jacobian(rows, conv, tool, np.array(q))
            if flagged(np.array(q), np.linalg.svd(jacobians, compute_uv=False)[:, -1], rows):
                return True
    return False


def mating_gaps(res, arm1, arm2, case, poses):
    """Per pair listed at ``poses``: (socket vs the oracle's socket, robot 2's FK vs the mated
    socket), the max of |Δp| (metres) and max |ΔR| entry."""
    segment, a, roll, yaw = case
    pairs = [p for t in poses for p in res.posture_pairs(t)]
    if not pairs:
        return np.zeros(1), np.zeros(1), 0
    q1, q2 = np.array([p.q1 for p in pairs]), np.array([p.q2 for p in pairs])
    ours, _ = sockets(arm1, q1, int(segment), a, roll)
    tool2 = base2(DELTA, yaw) @ oracle.dh_fk(arm2[1], q2, arm2[2], arm2[3])
    theirs = np.array([p.socket for p in pairs])
    return (
        np.abs(theirs - ours).max(axis=(1, 2)),
        np.abs(tool2 - ours @ FLIP).max(axis=(1, 2)),
        len(pairs),
    )


CASES = [
    (segment, a, roll, yaw)
    for segment in ("2", "3")
    for a in (0.0, 0.5, 1.0)
    for roll in (0.0, 90.0)
    for yaw in (180.0, 0.0)
]


PAIRS = [("ur5-pose", "ur10-pose"), ("irb120-pose", "ur5-pose")]


@pytest.mark.slow
@pytest.mark.parametrize("name1, name2", PAIRS)
def test_counts_match_the_composed_closed_forms(name1, name2):
    arm1, arm2 = arm(name1), arm(name2)
    T = targets(name1, POSES)
    rows = pose_rows(T)
    started = time.time()
    solutions1 = solutions_batch(arm1, T)
    mismatches, failed, held, oracle_seconds = [], [], 0, time.time() - started
    robot2 = api.load_robot(name2)
    for case in CASES:
        segment, a, roll, yaw = case
        res = api.solve_pose_failure(name1, rows, api.Grasp(DELTA, a, segment, yaw, robot2, roll))
        failed += [(case, t, int(res.failed[t])) for t in np.flatnonzero(res.failed)]
        held += int((res.m_f > 0).sum())
        began = time.time()
        m_f, n_pairs = composed_counts(arm1, arm2, solutions1, case, DELTA)
        oracle_seconds += time.time() - began
        for t in np.flatnonzero((res.m_f != m_f) | (res.n_pairs != n_pairs)):
            # the flags: the loop oracle's at this pose, and coopws's own solutions there
            loop = expected(arm1, arm2, oracle_solutions(name1, *arm1[1:], T[t]), case)
            flag = loop[2] or coopws_flag(res, t, arm1, arm2)
            mismatches.append(
                (case, t, int(res.m_f[t]), m_f[t], int(res.n_pairs[t]), n_pairs[t], flag)
            )
        socket_gap, mate_gap, listed = mating_gaps(res, arm1, arm2, case, range(min(POSES, 100)))
        assert max(socket_gap.max(), mate_gap.max()) <= 1e-9, (case, listed)
    compared = POSES * len(CASES)
    print(
        f"{name1} + {name2}: {POSES} poses × {len(CASES)} cases = {compared} checks, "
        f"{len(mismatches)} mismatches ({100 * (1 - len(mismatches) / compared):.3f} % agree; "
        f"flagged {sum(m[-1] for m in mismatches)}), {held} held; "
        f"{time.time() - started:.0f} s, the oracle {oracle_seconds:.0f} s: {mismatches}; "
        f"failed paths (case, pose, paths): {failed}"
    )
    assert not failed, failed
    assert all(m[-1] for m in mismatches), mismatches
    assert len(mismatches) <= compared // 1000, mismatches
    assert held >= compared // 20  # the helper holds often enough for the comparison to bite


@pytest.mark.slow
def test_the_vectorised_oracle_is_the_loop_oracle():
    for name in ("ur5-pose", "ur10-pose", "irb120-pose", "puma560-pose"):
        T = targets(name, 150)
        q, keep = solutions_batch(arm(name), T)
        for t in range(T.shape[0]):
            loop, _ = oracle_solutions(name, *arm(name)[1:], T[t])
            ours = q[t][keep[t]]
            assert len(ours) == len(loop), (name, t)
            if len(loop):  # the same solutions (modulo 2π), with the same in-limit counts
                gap = np.abs(oracle.wrap(loop[:, None] - ours[None])).max(axis=-1)
                assert gap.min(axis=1).max() < 1e-8, (name, t)
                assert in_limit_counts(ours, arm(name)[1]).sum() == oracle.in_limit_count(
                    loop, arm(name)[1]
                )
    for name1, name2 in PAIRS:
        arm1, arm2 = arm(name1), arm(name2)
        T = targets(name1, 8)
        solutions1 = solutions_batch(arm1, T)
        for case in CASES:
            m_f, n_pairs = composed_counts(arm1, arm2, solutions1, case, DELTA)
            for t in range(T.shape[0]):
                loop = expected(arm1, arm2, oracle_solutions(name1, *arm1[1:], T[t]), case)
                assert (m_f[t], n_pairs[t]) == loop[:2], (name1, case, t)


def test_the_socket_rule_on_both_branches():
    ur5 = api.load_robot("ur5-pose")
    # segment 3 runs along −x of body 3, across joint 3's z axis: z0 = x × z = +y
    crossing = socket_local(ur5, ur5.segment("3"), 0.5, 0.0)
    assert np.allclose(crossing[:3, :3], [[-1, 0, 0], [0, 0, 1], [0, 1, 0]], atol=1e-15)
    assert np.allclose(crossing[:3, 3], [-0.39225 / 2, 0, 0])
    rolled = socket_local(ur5, ur5.segment("3"), 0.5, 90.0)  # y → z0, z → −y0
    assert np.allclose(rolled[:3, :3], [[-1, 0, 0], [0, 1, 0], [0, 0, -1]], atol=1e-15)
    # segment 4 runs along joint 4's axis: the body axis most perpendicular to x (x), kept
    along = socket_local(ur5, ur5.segment("4"), 1.0, 0.0)
    assert np.allclose(along[:3, :3], [[0, 0, 1], [0, -1, 0], [1, 0, 0]], atol=1e-15)
    # a chord tilted off every body axis but parallel to the joint's: z0 orthogonalised against x
    tilted = Segment("t", 4, (0.0, 0.0, 0.0), (0.0, 0.0, 0.1))
    skew = api.load_robot("ur5-pose")
    x = np.array([0.48, 0.6, 0.64])
    joints = list(skew.joints)
    joints[3] = replace(joints[3], axis=tuple(x))
    frame = socket_local(replace(skew, joints=tuple(joints)), replace(tilted, end=tuple(x)), 1, 0)
    assert np.allclose(frame[:3, 0], x) and abs(frame[:3, 2] @ x) < 1e-15
    normal = np.array([1.0, 0, 0]) - 0.48 * x  # e_x, the least aligned with x, minus its x part
    assert np.allclose(frame[:3, 2], normal / np.linalg.norm(normal))
    for f in (crossing, rolled, along, frame):
        assert np.allclose(f[:3, :3].T @ f[:3, :3], np.eye(3)) and np.linalg.det(f[:3, :3]) > 0
    with pytest.raises(InputError, match="segment"):
        socket_local(ur5, Segment("z", 3, (0.1, 0, 0), (0.1, 0, 0)), 0.5, 0.0)


def test_a_grasp_on_the_failed_axis_holds_nothing():
    ur5 = api.load_robot("ur5-pose")
    T = ur5.fk_pose(np.array([[0.3, -1.1, 1.4, -0.6, 1.2, 0.4]]))
    res = api.solve_pose_failure(ur5, pose_rows(T), api.Grasp(DELTA, 0.0, "3", roll_deg=0.0))
    assert res.m1[0] > 0 and (res.m_f[0], res.n_pairs[0]) == (0, 0)
    assert res.posture_pairs(0) == []


def test_the_cli_lists_pairs_sockets_and_mating_residuals(tmp_path):
    irb = api.load_robot("irb120-pose")
    T = irb.fk_pose(np.array([[0.4, 0.3, -0.5, 0.7, 0.9, -1.2]]))
    (row,) = pose_rows(T)
    case = ["--delta", "0.8", "--a", "0.5", "--segment", "3", "--roll", "90"]
    out = run_cli(
        "solve",
        "irb120-pose",
        *map(str, row[:3]),
        "--quat",
        *map(str, row[3:]),
        *case,
        "--robot2",
        "ur5-pose",
        "--yaw2",
        "0",
        "--json",
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    record = json.loads(out.stdout)
    grasp = api.Grasp(0.8, 0.5, "3", 0.0, api.load_robot("ur5-pose"), 90.0)
    res = api.solve_pose_failure(irb, row[None], grasp, solve_all_real=True)
    assert (record["m_f"], record["n_pairs"]) == (int(res.m_f[0]), int(res.n_pairs[0]))
    assert record["m_f"] > 0 and record["failed_paths"] == 0 and record["robot2"] == "ur5-pose"
    pairs = record["configurations"]
    inside = [p for p in pairs if p["within_limits"]]
    assert sum(p["configurations1"] * p["configurations2"] for p in inside) == record["n_pairs"]
    assert max(p["mating_position_residual_m"] for p in pairs) <= 1e-9
    assert max(p["mating_orientation_residual_rad"] for p in pairs) <= 1e-9
    # the listed socket is this file's socket at the listed robot-1 angles
    q1 = np.radians([p["joints_deg"] for p in pairs])
    ours, _ = sockets(arm("irb120-pose"), q1, 3, 0.5, 90.0)
    listed = np.array([[p["socket"][k] for k in ("x", "y", "z")] for p in pairs])
    assert np.abs(listed - ours[:, :3, 3]).max() <= 1e-9
    # every in-limit representative: pairs(t) counts n_pairs and carries the same sockets
    every = [p for p in res.pairs(0) if p.within_limits]
    assert len(every) == record["n_pairs"] and all(p.socket is not None for p in every)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "robot, extra, field",
    [
        ("ur5-pose", ["--roll", "nan"], "--roll"),
        ("ur5-pose", ["--robot2", "ur5"], "--robot2"),
        ("ur5-pose", ["--method", "coupled", "--floor-z", "0"], "--method"),
        ("ur5-pose", ["--segment", "7"], "--segment"),
        ("puma3", ["--roll", "10"], "--roll"),
    ],
)
def test_bad_failure_input_is_one_line_exit_2(tmp_path, robot, extra, field):
    target = ["0.3", "0.2", "0.4"] + (["--quat", "0", "1", "0", "0"] if "pose" in robot else [])
    case = {"--delta": "0.8", "--a": "0.5", "--segment": "3"}
    for i in range(0, len(extra), 2):
        case[extra[i]] = extra[i + 1]
    args = [v for kv in case.items() for v in kv]
    out = run_cli("solve", robot, *target, *args, cwd=tmp_path)
    assert out.returncode == 2 and out.stdout == "", out
    assert len(out.stderr.strip().splitlines()) == 1 and field in out.stderr, out.stderr
    assert list(tmp_path.iterdir()) == []


def test_grasp_fields_are_checked_once():
    with pytest.raises(InputError, match="roll"):
        api.Grasp(DELTA, 0.5, "3", roll_deg=math.inf)
    with pytest.raises(InputError, match="robot2"):
        api.solve_pose_failure(
            "ur5-pose",
            [[0.3, 0.2, 0.4, 0, 1, 0, 0]],
            api.Grasp(DELTA, 0.5, "3", 180.0, api.load_robot("puma3")),
        )
    with pytest.raises(InputError, match="segment"):  # the PUMA's joint 1 has no segment
        api.solve_pose_failure(
            "puma560-pose", [[0.3, 0.2, 0.4, 0, 1, 0, 0]], api.Grasp(DELTA, 0.5, "1")
        )
    with pytest.raises(InputError, match="roll"):
        api.solve_post_failure("puma3", [[0.4, 0.2, 0.3]], api.Grasp(DELTA, 0.5, "3", roll_deg=0.0))
    with pytest.raises(InputError, match="pose arm"):
        api.solve_post_failure("ur5-pose", [[0.4, 0.2, 0.3]], api.Grasp(DELTA, 0.5, "3"))


def test_a_grasp_on_the_failed_axis_holds_nothing_where_off_it_holds():
    """README, "Pose arms after a failure": the socket at P(0) of segment 3 sits on joint 3's
    axis, so robot 1 still swings about it: nothing is held (m_f = n_pairs = 0, no pairs listed),
    though the same helper holds every configuration at P(0.5) (the README's pose, a UR10)."""
    ur5, ur10 = api.load_robot("ur5-pose"), api.load_robot("ur10-pose")
    pose = [[0.3, 0.2, 0.4, 0.0, 1.0, 0.0, 0.0]]
    off = api.solve_pose_failure(ur5, pose, api.Grasp(0.8, 0.5, "3", 180.0, ur10, 0.0))
    assert off.m_f[0] == off.m1[0] > 0 and off.n_pairs[0] > 0
    on = api.solve_pose_failure(ur5, pose, api.Grasp(0.8, 0.0, "3", 180.0, ur10, 0.0))
    assert on.m1[0] == off.m1[0] and (on.m_f[0], on.n_pairs[0]) == (0, 0)
    assert on.posture_pairs(0) == []


def test_the_cli_lists_a_pair_within_limits_only_where_both_arms_are(tmp_path):
    """A listed pair is ``within_limits`` iff both its configuration counts are positive: an
    IRB 120 held by another at δ = 0.5 m has pairs with robot 1 in its limits and robot 2 out of
    its, and the reverse (decomposed solves every real robot-1 solution)."""
    irb = api.load_robot("irb120-pose")
    (row,) = pose_rows(irb.fk_pose(np.array([[0.4, 0.3, -0.5, 0.7, 0.9, -1.2]])))
    out = run_cli(
        "solve", "irb120-pose", *map(str, row[:3]), "--quat", *map(str, row[3:]),
        "--delta", "0.5", "--a", "0.5", "--segment", "3", "--roll", "90", "--json",
        cwd=tmp_path,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    pairs = json.loads(out.stdout)["configurations"]
    counts = [(p["configurations1"] > 0, p["configurations2"] > 0) for p in pairs]
    assert (True, False) in counts and (False, True) in counts and (True, True) in counts
    assert [p["within_limits"] for p in pairs] == [w1 and w2 for w1, w2 in counts]
