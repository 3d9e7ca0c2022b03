"""The coupled post-failure system of two pose arms (``coupled_pose_system``; README, "Pose arms
after a failure"), and what it needs numerically: robot 2's mated socket goal (the frame its tool
must reach, in its root frame) at robot 1's (c, s), the full check of an endpoint (both tool
frames), and the witness: every solution at a generic point.

The witness: a random complex target pose and δ, a; robot 1's pose IK there and robot 2's at each of
its solutions' socket goals (each arm's own solver, a parameter homotopy to complex targets) give
every solution, 8 × 8 = 64 for a pair of UR arms (the factors' counts).
"""

from __future__ import annotations

from functools import cache, partial

import numpy as np
import sympy as sp

from ..model.placement import base_pose
from ..model.robots import Robot, Segment
from ..model.socket import MATE, socket_local
from .chains import pose_row, pose_witness, reaches_target, tool_frames
from .kernels import kernel_tier, kernels_for, tiered
from .pose_systems import (
    POSE_INITIAL_STEP,
    QUATERNION,
    QUATERNION_PARAMS,
    _check_pose_arm,
    _frame_residuals,
    _matmul,
    pose_residuals,
    pose_system,
    split_chain,
)
from .start import start_solution
from .systems import PolynomialSystem, _cs_symbols, _interleave
from .tracker import ReturnCode, TrackerOptions
from .tracking import track

ATTEMPTS = 10  # fresh points until every path of both arms ends regular
SNAP = 1e-12  # cos 90°-style residue of the fixed numbers: exactly 0


def snapped(m: np.ndarray) -> np.ndarray:
    """``m`` with entries within SNAP of 0 set to 0 (they would be terms of their own)."""
    m = np.array(m, dtype=float)
    m[np.abs(m) <= SNAP] = 0.0
    return m


def mated_local(robot1: Robot, segment: Segment, roll_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """The mated socket in body k's frame, socket(a) · Rx(180°) = L + a·[0 | chord]: L (4, 4) at
    a = 0, and the chord (3,) that a moves the point along."""
    return (
        snapped(socket_local(robot1, segment, 0.0, roll_deg) @ MATE),
        snapped(np.subtract(segment.end, segment.start)),
    )


def base_inverse(yaw2_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """``base_pose(δ, ψ)``⁻¹ = [Rz(−ψ) | δ·o]: Rz(−ψ) (3, 3) (its residue snapped to 0) and the
    offset per metre of δ, o = −Rz(−ψ)·(1, 0, 0)."""
    rotation = snapped(np.array(base_pose(0.0, yaw2_deg))[:3, :3]).T
    return rotation, -rotation[:, 0]


def socket_goal(robot1, segment, roll_deg, yaw2_deg, x1, delta, a) -> np.ndarray:
    """(..., 3, 4) complex: robot 2's tool frame that mates the socket, in robot 2's root frame, at
    robot 1's (c, s) x1 (..., 12) and δ, a (...)."""
    x1 = np.asarray(x1, dtype=complex)
    lead = x1.shape[:-1]
    rotated, _, _ = robot1.frames_cs(
        list(np.moveaxis(x1[..., 0::2], -1, 0)), list(np.moveaxis(x1[..., 1::2], -1, 0))
    )
    body = np.stack(
        [
            np.stack([np.broadcast_to(e, lead) for e in row], -1)
            for row in rotated[segment.body - 1][:3]
        ],
        -2,
    )
    local, chord = mated_local(robot1, segment, roll_deg)
    mated = np.broadcast_to(local.astype(complex), lead + (4, 4)).copy()
    mated[..., :3, 3] += np.asarray(a, dtype=complex)[..., None] * chord
    rotation, offset = base_inverse(yaw2_deg)
    goal = rotation @ (body @ mated)  # (..., 3, 4)
    goal[..., 3] += np.asarray(delta, dtype=complex)[..., None] * offset
    return goal


def reaches_both(robot1, segment, robot2, roll_deg, yaw2_deg, x, params, tol: float = 1e-6):
    """(T, S) bool: endpoint x[t, s] (T, S, 24) puts robot 1's tool at the target params[t, :7]
    and robot 2's tool frame on the mated socket goal at δ, a = params[t, 7:9] (each entry within
    tol · max(1, |frame|))."""
    params = np.asarray(params)
    first = reaches_target(tuple(robot1.z_chain()), x[..., :12], params[:, :7], tol)
    lead = x.shape[:-1]
    delta = np.broadcast_to(params[:, 7, None], lead)
    a = np.broadcast_to(params[:, 8, None], lead)
    goal = socket_goal(robot1, segment, roll_deg, yaw2_deg, x[..., :12], delta, a)
    frames = tool_frames(tuple(robot2.z_chain()), x[..., 12:])
    scale = np.maximum(1.0, np.abs(frames).max(axis=(-2, -1)))
    return first & (np.abs(frames - goal).max(axis=(-2, -1)) <= tol * scale)


def _solutions_at(system, targets: np.ndarray) -> np.ndarray | None:
    """Every start solution of ``system`` tracked to each complex target row (K, p): (K, S, n), or
    None where a path does not end at a regular solution of the target's problem."""
    system = tiered(system, kernel_tier())[0]  # the same solutions from either tier's kernels
    start = start_solution(system)
    data = np.hstack([np.broadcast_to(start.p_star, targets.shape), targets])
    x, info = track(kernels_for(system).param, start.solutions, data, TrackerOptions())
    good = (info[..., 0] == ReturnCode.SUCCESS) & system.verify(x, targets)
    return x if good.all() else None


def coupled_pose_witness(
    robot1, segment, robot2, roll_deg, yaw2_deg, pose1, pose2, rng: np.random.Generator
):
    """(p, x): a generic complex parameter point (target pose, δ, a) and every solution there
    (k1·k2, 24), by decomposition: robot 1's pose solutions at p (its pose system ``pose1``),
    robot 2's (``pose2``) at each one's socket goal. All of them, not one to grow by monodromy:
    robot 1's wrist flips share a socket, and the loops do not mix the halves (they stop at 32 of
    a UR pair's 64)."""
    for _ in range(ATTEMPTS):
        target, _ = pose_witness(tuple(robot1.z_chain()), rng)
        first = _solutions_at(pose1, target[None])
        delta = rng.uniform(0.5, 1.0) + 0.2j * rng.standard_normal()
        a = rng.uniform(0.2, 0.8) + 0.2j * rng.standard_normal()
        if first is None:
            continue
        x1 = first[0]
        goals = socket_goal(robot1, segment, roll_deg, yaw2_deg, x1, delta, a)
        second = _solutions_at(pose2, np.stack([pose_row(goal, rng) for goal in goals]))
        if second is not None:
            x = np.concatenate(
                [np.repeat(x1, second.shape[1], axis=0), second.reshape(-1, x1.shape[1])],
                axis=1,
            )
            return np.concatenate([target, [delta, a]]), x
    raise RuntimeError(f"coupled pose system: no regular point ({robot1.name}, {robot2.name})")


@cache
def coupled_pose_system(
    robot1: Robot, segment_label: str, robot2: Robot, yaw2_deg: float, roll_deg: float
) -> PolynomialSystem:
    """The coupled post-failure system of two pose arms: robot 1's tool at the target pose (as in
    ``pose_system``) and robot 2's tool frame, its base at Tx(δ)·Rz(ψ), on robot 1's socket at P(a)
    on ``segment_label`` rolled by φ = ``roll_deg``, mated by Rx(180°) (``model.socket``): six
    equations each, then c² + s² = 1 for all twelve joints. Unknowns: robot 1's (c, s) pairs,
    then robot 2's; parameters the target (x, y, z, qw, qx, qy, qz), δ and a. The chains' numbers
    in robot 1's pose and robot 2's tool frame are coefficients; robot 1's body frame at the
    socket, the socket's and ψ's numbers are written in, so every failure case (and every arm
    pair) is a program of its own. Its witness (``coupled_pose_witness``) gives
    every solution at its p*: robot 1's pose solutions times robot 2's (``factors``)."""
    _check_pose_arm(robot1)
    _check_pose_arm(robot2)
    segment = robot1.segment(segment_label)
    c1, s1 = _cs_symbols(1, 6)
    c2, s2 = _cs_symbols(7, 6)
    target = sp.symbols("x y z", seq=True)
    quat = sp.symbols(" ".join(QUATERNION), seq=True)
    delta, a = sp.symbols("delta a")
    A1, B1_inv, coefficients1 = split_chain(robot1, c1, s1)
    A2, B2_inv, coefficients2 = split_chain(robot2, c2, s2, first=len(coefficients1))
    body = robot1.frames_cs(c1, s1)[0][segment.body - 1]
    local, chord = mated_local(robot1, segment, roll_deg)
    mated = [[float(v) for v in row] for row in local]
    for i in range(3):
        if chord[i]:
            mated[i][3] += a * float(chord[i])
    socket = _matmul(body, mated)
    rotation, offset = base_inverse(yaw2_deg)
    inverse = [[*rotation[i], offset[i] * delta] for i in range(3)]
    goal = [
        [
            sum(inverse[i][k] * socket[k][j] for k in range(3) if inverse[i][k] != 0)
            for j in range(4)
        ]
        for i in range(3)
    ]
    for i in range(3):
        goal[i][3] += inverse[i][3]
    rhs = [
        [sum(goal[i][k] * B2_inv[k][j] for k in range(4) if B2_inv[k][j] != 0) for j in range(4)]
        for i in range(3)
    ]
    equations = pose_residuals(A1, B1_inv, target, quat) + _frame_residuals(A2, rhs)
    factors = (pose_system(robot1), pose_system(robot2))
    equations += [sj**2 + cj**2 - 1 for cj, sj in zip(c1 + c2, s1 + s2)]
    return PolynomialSystem(
        f"coupled-pose:{robot1.name}:{segment.label}:{robot2.name}:yaw{yaw2_deg:g}:roll{roll_deg:g}",
        tuple(equations),
        _interleave(c1, s1) + _interleave(c2, s2),
        tuple(target) + tuple(quat) + (delta, a),
        coefficients1 + coefficients2,
        partial(coupled_pose_witness, robot1, segment, robot2, roll_deg, yaw2_deg, *factors),
        partial(reaches_both, robot1, segment, robot2, roll_deg, yaw2_deg),
        factors,
        initial_step=POSE_INITIAL_STEP,
        even_params=QUATERNION_PARAMS,
    )
