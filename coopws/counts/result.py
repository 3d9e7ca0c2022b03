"""One post-failure answer for both methods: the counts, robot 1's configurations and the pairs.

``api.solve_post_failure`` returns a ``PostFailure`` whether the decomposed method (robot-1 IK, then
robot-2 IK at each grasp point) or the coupled system found it, and so does
``api.solve_pose_failure`` (pose arms: robot 2 at each socket frame, or the coupled pose system);
the CLI, the API and the viewer only present it. Per target t: ``m_f``, ``n_pairs`` (README,
Conventions: "The two counts"), robot 1's configurations at Q each marked held or not
(``robot1(t)``), and every real (robot 1, robot 2) configuration pair with its grasp point
(``pairs(t)``; a pose arm's with its socket frame too; ``posture_pairs(t)``: each pair once
modulo 2π).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..model.robots import Robot
from .collisions import PairFreeCounts
from .multiplicity import IKCounts, all_representatives, configurations
from .postfailure import CoupledCounts, Grasp, PostFailureCounts

SAME_Q_TOL = 1e-7  # radians: a robot-1 configuration of a coupled pair is one of robot 1's own


class Robot1Configuration(NamedTuple):
    """One of robot 1's configurations at Q (one per in-limit representative of a real solution)."""

    q1: np.ndarray  # (n1,) joint angles, radians
    within_limits: bool
    held: (
        bool  # within limits and robot 2 holds it at the grasp point in some in-limit configuration
    )
    max_imag: float  # the raw max |Im| of the solution


class ConfigurationPair(NamedTuple):
    """A real (robot 1, robot 2) configuration pair: robot 2 grasps P(a) on robot 1's segment."""

    q1: np.ndarray  # (n1,) radians
    in1: bool  # robot 1 within its limits
    q2: np.ndarray  # (n2,) radians
    in2: bool  # robot 2 within its limits
    grasp: np.ndarray  # (dim,) the grasp point P(a) in world coordinates, metres
    within_limits: bool  # both within limits (and the grasp holds the failed joint)
    max_imag: float  # the raw max |Im| of the solutions behind the pair
    m2: int | None  # robot 2's in-limit configurations at this P (decomposed method only)
    socket: np.ndarray | None = None  # (4, 4) a pose arm's socket frame in the world
    collision_free: bool | None = None  # None: not checked (not asked, or out of the limits)
    first_collision: tuple[str, str] | None = None  # the first colliding pair of names


class PosturePair(NamedTuple):
    """A real (robot 1, robot 2) solution pair counted once modulo 2π: each
    arm's angles in its first in-limit representative (wrapped where it has none) and how many
    in-limit configurations it stands for; the pair stands for w1·w2 configuration pairs."""

    q1: np.ndarray  # (n1,) radians
    w1: int  # robot 1's in-limit representatives (0: outside its limits)
    q2: np.ndarray  # (n2,) radians
    w2: int
    socket: np.ndarray | None  # (4, 4) a pose arm's socket frame in the world
    max_imag: float
    collision_free: bool | None = None  # None: not checked (not asked, or out of the limits)
    first_collision: tuple[str, str] | None = None  # the first colliding pair of names


@dataclass
class PostFailure:
    """m_f and n_pairs at T targets Q for one grasp, and the configurations behind them.

    ``m_f``, ``n_pairs``, ``failed``, ``singular``, ``paths`` (T,) int: the counts, the failed
    paths, the paths that ended at a singular solution and the paths tracked, per target; ``m1``,
    ``n_real`` (T,): robot 1's in-limit configurations and real solutions at Q. ``counts``: the
    method's own arrays (``PostFailureCounts`` or ``CoupledCounts``). With collisions asked for,
    ``free`` (m_f_free, n_pairs_free and the pairs' verdicts; None when an arm has no collision
    model) and ``collision_model`` (what was checked, or why nothing was).
    """

    method: str
    robot1_model: Robot
    robot2_model: Robot
    grasp: Grasp
    ik1: IKCounts
    counts: PostFailureCounts | CoupledCounts
    free: PairFreeCounts | None = None
    collision_model: str | None = None

    @property
    def m_f(self) -> np.ndarray:
        """(T,) held robot-1 configurations."""
        return self.counts.m_f

    @property
    def n_pairs(self) -> np.ndarray:
        """(T,) in-limit (robot 1, robot 2) configuration pairs."""
        return self.counts.n_pairs

    @property
    def failed(self) -> np.ndarray:
        """(T,) failed paths."""
        return self.counts.failed

    @property
    def singular(self) -> np.ndarray:
        """(T,) paths that ended at a singular solution."""
        return self.counts.singular

    @property
    def m1(self) -> np.ndarray:
        """(T,) robot 1's in-limit configurations at Q."""
        return self.ik1.m

    @property
    def n_real(self) -> np.ndarray:
        """(T,) robot 1's real solutions at Q."""
        return self.ik1.n_real

    def paths(self, t: int) -> int:
        """The paths tracked for target t (robot 1's and robot 2's, or the coupled system's)."""
        c = self.counts
        if self.method == "coupled":
            return int(c.real.shape[1])
        robot2_paths = c.ik2.q.shape[1] if c.ik2 is not None else 0
        return int(c.ik1.q.shape[1]) + int(np.count_nonzero(c.solved[t])) * robot2_paths

    def pairs(self, t: int) -> list[ConfigurationPair]:
        """Every real (robot 1, robot 2) configuration pair at target t, one per joint-limit
        representative of each arm."""
        if self.method == "coupled":
            return _coupled_pairs(self, t)
        c, r1 = self.counts, self.robot1_model
        return [
            ConfigurationPair(
                p.q1,
                p.in1,
                p.q2,
                p.in2,
                c.grasp[t, p.s],
                bool(p.in1 and p.in2),
                float(max(c.ik1.max_imag[t, p.s], c.ik2.max_imag[p.r, p.s2])),
                int(c.m2[t, p.s]),
                None if c.sockets is None else c.sockets[t, p.s],
                *self._verdict(p.r, p.s2),
            )
            for p in c.pairs(t, r1, self.robot2_model)
        ]

    def _verdict(self, r: int, s2: int) -> tuple:
        """(collision_free, first_collision) of the pair behind row r, robot-2 solution s2."""
        if self.free is None:
            return None, None
        return self.free.free[r, s2], self.free.first[r, s2]

    def posture_pairs(self, t: int) -> list[PosturePair]:
        """Every real (robot 1, robot 2) solution pair at target t, once modulo 2π (the decomposed
        method's, or the coupled system's real endpoints): Σ w1·w2 over the pairs with w1·w2 > 0
        is ``n_pairs`` (none where the grasp holds nothing)."""
        c = self.counts
        if self.method == "coupled":
            if self.robot1_model.holds_nothing(self.grasp.on(self.robot1_model), self.grasp.a):
                return []  # a grasp on the failed joint's axis holds nothing, as decomposed
            return [
                PosturePair(
                    c.q1[t, s],
                    int(c.weight1[t, s]),
                    c.q2[t, s],
                    int(c.weight2[t, s]),
                    None if c.sockets is None else c.sockets[t, s],
                    float(c.max_imag[t, s]),
                )
                for s in np.flatnonzero(c.real[t])
            ]
        out = []
        for s in np.flatnonzero(c.ik1.real[t] & c.solved[t]):
            r = c.ik2_row[t, s]
            for s2 in np.flatnonzero(c.ik2.real[r]):
                out.append(
                    PosturePair(
                        c.ik1.q[t, s],
                        int(c.ik1.weight[t, s]),
                        c.ik2.q[r, s2],
                        int(c.ik2.weight[r, s2]),
                        None if c.sockets is None else c.sockets[t, s],
                        float(max(c.ik1.max_imag[t, s], c.ik2.max_imag[r, s2])),
                        *self._verdict(r, s2),
                    )
                )
        return out

    def robot1(self, t: int) -> list[Robot1Configuration]:
        """Robot 1's configurations at target t, each marked held or not."""
        if self.method == "coupled":
            held_q = [p.q1 for p in self.pairs(t) if p.within_limits]

            def held(s, q1, in1):
                """Held: robot 1's part of an in-limit coupled pair."""
                return any(np.allclose(q1, other, atol=SAME_Q_TOL) for other in held_q)
        else:

            def held(s, q1, in1):
                """Held: within limits and robot 2 reaches its grasp point within its limits."""
                return bool(in1 and self.counts.m2[t, s] >= 1)

        return [
            Robot1Configuration(q1, in1, held(s, q1, in1), float(self.ik1.max_imag[t, s]))
            for s, q1, in1 in configurations(self.ik1, t, self.robot1_model)
        ]


def _coupled_pairs(result: PostFailure, t: int) -> list[ConfigurationPair]:
    """The pairs of the coupled system's real endpoints at target t; the grasp point from robot 1's
    configuration."""
    c, r1, r2, grasp = result.counts, result.robot1_model, result.robot2_model, result.grasp
    segment = grasp.on(r1)
    holds = not r1.holds_nothing(segment, grasp.a)
    out = []
    for s in np.flatnonzero(c.real[t]):
        for q1, in1 in all_representatives(c.q1[t, s], r1):
            point = r1.grasp_point(segment, grasp.a, r1.body_frames(np.asarray(q1)[None]))[0]
            for q2, in2 in all_representatives(c.q2[t, s], r2):
                inside = bool(in1 and in2 and holds)
                out.append(
                    ConfigurationPair(
                        q1, in1, q2, in2, point, inside, float(c.max_imag[t, s]), None
                    )
                )
    return out
