"""The pure half of `coopws view` of a pose arm after a failure: the posture pairs of
`coopws solve ... --delta --a --segment --roll --json` at one pose, with their socket frames and
robot 2's tool frames, and the panel's text about them. Nothing here knows viser.

Each pair is a real (robot 1, robot 2) solution pair once modulo 2π (``PostFailure.posture_pairs``),
robot 2 solved at every real robot-1 solution's mated socket frame, as `coopws solve` lists them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..counts.postfailure import Grasp
from ..model.placement import placed
from ..model.robots import Robot
from .scene import Configuration, _angles, checks, table_row


@dataclass
class PosePair(Configuration):
    """A posture pair: both arms' angles, the configurations each stands for (its in-limit
    representatives: 0 outside the limits), the socket frame, robot 2's tool frame and how far
    it lies from the mated socket frame."""

    socket: np.ndarray | None = None  # (4, 4) in the world
    tool2: np.ndarray | None = None  # (4, 4) robot 2's tool frame in the world, by its FK
    configurations1: int = 0
    configurations2: int = 0
    mating_position: float = 0.0  # metres
    mating_orientation: float = 0.0  # radians


@dataclass
class PoseFailureSolution:
    """Everything the viewer shows at one pose after a failure: the pairs and the counts."""

    pose: np.ndarray  # (7,) x, y, z, qw, qx, qy, qz
    grasp: Grasp  # robot 2 resolved (``grasp.robot2``), its roll given
    configurations: list[PosePair]
    m: int  # robot 1's in-limit configurations at the pose
    postures: int  # robot 1's postures (once modulo 2π)
    n_real: int  # robot 1's real solutions
    failed: int  # failed paths, both arms'
    m_f: int
    n_pairs: int
    seconds: float = 0.0

    @property
    def point(self) -> np.ndarray:
        """The target position (3,)."""
        return self.pose[:3]


def solve_pose_failure_at(
    robot1: Robot, pose, grasp: Grasp, seed: int = 0, environment=None
) -> PoseFailureSolution:
    """The posture pairs at one pose row for ``grasp`` (``api.solve_pose_failure``), each with
    robot 2's tool frame by forward kinematics, its mating residual (as `coopws solve`) and its
    collision verdict in ``environment`` (an ``Environment``; None: not checked)."""
    from .. import api
    from ..counts.posefailure import mating_residual

    start = time.perf_counter()
    res = api.solve_pose_failure(
        robot1, [pose], grasp, seed, solve_all_real=True, **checks(environment)
    )
    pairs = res.posture_pairs(0)
    robot2 = res.robot2_model
    tools = placed(robot2, grasp.delta, grasp.yaw2_deg).fk_pose(
        np.array([p.q2 for p in pairs], dtype=float).reshape(len(pairs), robot2.n)
    )
    configs = []
    for p, tool in zip(pairs, tools):
        position, orientation = mating_residual(robot2, grasp, p.q2, p.socket)
        configs.append(
            PosePair(
                p.q1,
                p.w1 > 0,
                p.q2,
                p.w2 > 0,
                p.socket[:3, 3].copy(),
                collision_free=p.collision_free,
                first_collision=p.first_collision,
                socket=p.socket,
                tool2=tool,
                configurations1=p.w1,
                configurations2=p.w2,
                mating_position=position,
                mating_orientation=orientation,
            )
        )
    ik1 = res.ik1
    return PoseFailureSolution(
        np.asarray(pose, dtype=float),
        grasp,
        configs,
        int(ik1.m[0]),
        int(ik1.postures[0]),
        int(ik1.n_real[0]),
        int(res.failed[0]),
        int(res.m_f[0]),
        int(res.n_pairs[0]),
        time.perf_counter() - start,
    )


def failure_lines(robot2: Robot, solution: PoseFailureSolution) -> list[str]:
    """The panel's counts after the failure: the grasp, m_f and n_pairs."""
    g = solution.grasp
    return [
        f"segment {g.segment}, a = {g.a:.3f}, roll φ = {g.roll:.1f}°, δ = {g.delta:.3f}, "
        f"robot 2 {robot2.name} at ψ = {g.yaw2_deg:g}°: m_f = **{solution.m_f}** held, "
        f"n_pairs = **{solution.n_pairs}**",
    ]


def pair_table(robot1: Robot, robot2: Robot, solution: PoseFailureSolution, selected: int):
    """The panel's table: one row per posture pair."""
    if not solution.configurations:
        return [
            "_no (robot 1, robot 2) pair at this pose: robot 2 reaches none of the sockets, or "
            "the grasp point lies on the failed joint's axis (it holds nothing)_"
        ]
    lines = [
        "| # | robot 1 (deg) | robot 2 (deg) | configurations | mating residual (m, rad) | |",
        "|---|---|---|---|---|---|",
    ]
    lim1, lim2 = (np.degrees(r.limits_rad).tolist() for r in (robot1, robot2))
    for i, c in enumerate(solution.configurations):
        cells = (
            _angles(c.q1, lim1),
            _angles(c.q2, lim2),
            f"{c.configurations1} × {c.configurations2}",
            f"{c.mating_position:.1e}, {c.mating_orientation:.1e}",
        )
        lines.append(table_row(i, selected, c, *cells))
    return lines + [
        "",
        "✗: joint outside its limits; configurations: each arm's in-limit representatives of the "
        "pair (their products sum to n_pairs over the pairs in limits)",
    ]
