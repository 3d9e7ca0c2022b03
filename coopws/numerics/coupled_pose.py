"""The coupled post-failure system of two pose arms, numerically: robot 2's mated socket goal
(the frame its tool must reach, in its root frame) at robot 1's (c, s), the full check of an
endpoint (both tool frames), and the witness: every solution at a generic point
(``systems.coupled_pose_system``; README, "Pose arms after a failure").

The witness: a random complex target pose and δ, a; robot 1's pose IK there and robot 2's at each of
its solutions' socket goals (each arm's own solver, a parameter homotopy to complex targets) give
every solution, 8 × 8 = 64 for a pair of UR arms (the factors' counts).
"""

from __future__ import annotations

import numpy as np

from ..model.robots import Robot, Segment
from ..model.socket import MATE, socket_local
from .chains import pose_row, pose_witness, reaches_target, tool_frames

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


def base_inverse(delta, yaw2_deg: float) -> list[list]:
    """(Tx(δ)·Rz(ψ))⁻¹ = Rz(−ψ)·Tx(−δ), top three rows; δ a number, array or sympy symbol."""
    psi = np.radians(yaw2_deg)
    c, s = snapped([np.cos(psi), np.sin(psi)])
    return [[c, s, 0.0, -c * delta], [-s, c, 0.0, s * delta], [0.0, 0.0, 1.0, 0.0]]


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
    socket = body @ mated  # (..., 3, 4)
    inverse = np.stack(
        [
            np.stack([np.broadcast_to(np.asarray(e, dtype=complex), lead) for e in row], -1)
            for row in base_inverse(np.asarray(delta, dtype=complex), yaw2_deg)
        ],
        -2,
    )
    goal = inverse[..., :3] @ socket
    goal[..., 3] += inverse[..., 3]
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


def coupled_pose_witness(robot1, segment, robot2, roll_deg, yaw2_deg, rng: np.random.Generator):
    """(p, x): a generic complex parameter point (target pose, δ, a) and every solution there
    (k1·k2, 24), by decomposition: robot 1's pose solutions at p, robot 2's at each one's socket
    goal. All of them, not one to grow by monodromy: robot 1's wrist flips share a socket, and the
    loops do not mix the halves (they stop at 32 of a UR pair's 64)."""
    from .solve import solver_for  # the witness solves both arms' pose IK; solve imports systems
    from .systems import pose_system

    solver1, solver2 = solver_for(pose_system(robot1)), solver_for(pose_system(robot2))
    for _ in range(ATTEMPTS):
        target, _ = pose_witness(tuple(robot1.z_chain()), rng)
        first = solver1.solve(target[None], retry=False)
        delta = rng.uniform(0.5, 1.0) + 0.2j * rng.standard_normal()
        a = rng.uniform(0.2, 0.8) + 0.2j * rng.standard_normal()
        x1 = first.x[0]
        goals = socket_goal(robot1, segment, roll_deg, yaw2_deg, x1, delta, a)
        second = solver2.solve(np.stack([pose_row(goal, rng) for goal in goals]), retry=False)
        if np.all(first.codes == 0) and np.all(second.codes == 0):
            x = np.concatenate(
                [np.repeat(x1, second.x.shape[1], axis=0), second.x.reshape(-1, x1.shape[1])],
                axis=1,
            )
            return np.concatenate([target, [delta, a]]), x
    raise RuntimeError(f"coupled pose system: no regular point ({robot1.name}, {robot2.name})")
