"""Post-failure counts of pose arms, by decomposition (README, "Pose arms after a failure").

Joint k of robot 1 swings freely; robot 2 clamps the socket on segment k (``model.socket``) with
its tool frame = socket · Rx(180°). Per in-limit robot-1 configuration θ at the pose (Q, R):
m2(θ) = robot 2's in-limit configurations at the mated socket frame, in its own root frame; m_f =
#{θ : m2 >= 1} and n_pairs = Σ_θ m2, as for position arms (``counts.postfailure``).
"""

from __future__ import annotations

import numpy as np

from ..model.placement import frames_to_local, placed, pose_matrix
from ..model.poses import pose_errors, poses_from, rotation_matrices
from ..model.reach_bound import unreachable_poses
from ..model.robots import Robot
from ..model.socket import MATE, socket_frames
from ..numerics.solve import Solver
from .multiplicity import IKCounts, pose_counts
from .postfailure import (
    Grasp,
    PostFailureCounts,
    held_solutions,
    one_grasp_counts,
    robot2_at_targets,
)


def pose_decomposed(
    robot1: Robot,
    ik1: IKCounts,
    grasp: Grasp,
    solver2: Solver,
    robot2: Robot,
    solve_mask: np.ndarray | None = None,
) -> PostFailureCounts:
    """m_f and n_pairs from robot 1's pose-IK solutions ``ik1`` for one grasp, robot 2 (its pose
    solver ``solver2``) solved at the mated socket frames of ``solve_mask`` (default: the in-limit
    robot-1 solutions), batched in one solve."""
    segment = grasp.on(robot1)
    sockets = socket_frames(robot1, segment, grasp.a, grasp.roll, robot1.body_frames(ik1.q))
    solved = held_solutions(robot1, ik1, grasp, solve_mask)
    targets = np.zeros((0, 7))
    if solved.any():
        local = frames_to_local(sockets[solved] @ MATE, pose_matrix(grasp.delta, grasp.yaw2_deg))
        targets = poses_from(local[:, :3, 3], local[:, :3, :3], "socket")
    out = robot2_at_targets(
        targets,
        ~unreachable_poses(robot2, targets[:, :3], rotation_matrices(targets)),
        solved[None],
        solver2,
        lambda result, rows: pose_counts(result, robot2, rows)[0],
    )
    return one_grasp_counts(ik1, sockets[..., :3, 3], solved, out, sockets)


def mating_residual(
    robot2: Robot, grasp: Grasp, q2: np.ndarray, socket: np.ndarray
) -> tuple[float, float]:
    """(metres, radians): robot 2's tool frame at q2 (``Robot.fk_pose`` of robot 2 placed at
    Tx(δ)·Rz(ψ)) against the mated socket frame socket · Rx(180°), in the world."""
    tool = placed(robot2, grasp.delta, grasp.yaw2_deg).fk_pose(np.asarray(q2)[None])
    mated = socket @ MATE
    row = poses_from(mated[None, :3, 3], mated[None, :3, :3], "socket")
    position, orientation = pose_errors(tool, row)
    return float(position[0]), float(orientation[0])
