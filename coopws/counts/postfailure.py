# size: the grasp, both methods' counts and the cells' batched decomposition, one vocabulary
"""Post-failure multiplicities: joint k of robot 1 swings freely, robot 2 holds segment k at P(a).

Robot 2's base is T_base2 = Tx(δ)·Rz(ψ). For every in-limit robot-1 configuration θ at Q:
m2(P_θ(a)) = robot 2's in-limit configurations at the grasp point. Two counts (README, Conventions):
m_f = #{θ : m2(P_θ) >= 1} (held configurations), n_pairs = Σ_θ m2(P_θ) (arm pairs).
Computed two ways that must agree: by decomposition (robot-1 IK, then robot-2 IK at each
grasp point) and through the coupled system of the paper.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from ..errors import InputError, finite
from ..model.placement import pose_matrix, to_local
from ..model.robots import Robot, Segment
from ..numerics.solve import Solver, SolveResult
from ..numerics.tracker import ReturnCode
from .multiplicity import (
    IKCounts,
    all_representatives,
    ik_counts,
    joint_angles,
    realness,
    representatives,
)

SAME_CONFIGURATION_TOL = 1e-6


@dataclass(frozen=True)
class Grasp:
    """A failure case and the grasp that holds it: robot 2, its base at Tx(δ)·Rz(ψ)
    (``model.placement``), grasps robot 1's ``segment`` (on the failed joint's body) at P(a),
    a ∈ [0, 1]; δ in metres, ψ in degrees. ``robot2``: the helper's model, resolved from a name
    or file where the input enters (CLI options, study config); None: robot 1's own model.
    ``roll_deg``: a pose arm's socket roll φ about the segment (``model.socket``; None: 0°), never
    a position arm's. Checked here: the numbers once built, the arms by ``check``; ``make`` names
    the fields as the caller's input does."""

    delta: float
    a: float
    segment: str
    yaw2_deg: float = 180.0
    robot2: Robot | None = None
    roll_deg: float | None = None

    def __post_init__(self):
        for name, value in (("delta", self.delta), ("a", self.a), ("yaw2", self.yaw2_deg)):
            finite(value, name)
        if self.roll_deg is not None:
            object.__setattr__(self, "roll_deg", finite(self.roll_deg, "roll"))
        if self.robot2 is not None and not isinstance(self.robot2, Robot):
            raise TypeError(f"Grasp.robot2 is a Robot (load_robot resolves {self.robot2!r})")
        if not 0.0 <= self.a <= 1.0:
            raise InputError("a", self.a, "must lie in [0, 1]")
        object.__setattr__(self, "delta", float(self.delta))
        object.__setattr__(self, "a", float(self.a))
        object.__setattr__(self, "yaw2_deg", float(self.yaw2_deg))
        object.__setattr__(self, "segment", str(self.segment))

    @classmethod
    def make(
        cls,
        delta,
        a,
        segment,
        yaw2_deg=180.0,
        robot2=None,
        where=lambda field: field,
        roll_deg=None,
    ) -> Grasp:
        """A Grasp whose errors name the field by ``where(field)`` (e.g. ``--a`` on the command
        line)."""
        try:
            return cls(delta, a, segment, yaw2_deg, robot2, roll_deg)
        except InputError as exc:
            raise InputError(where(exc.where), exc.value, exc.problem) from None

    @property
    def roll(self) -> float:
        """The socket roll φ in degrees (0 when not given)."""
        return 0.0 if self.roll_deg is None else self.roll_deg

    def on(self, robot1: Robot) -> Segment:
        """The grasped segment of robot 1 (InputError when robot 1 has no such segment)."""
        return robot1.segment(self.segment)

    def check(self, robot1: Robot) -> Segment:
        """The grasped segment, once the grasp fits the arms: robot 2 works in robot 1's space
        and task (a pose arm's helper is a pose arm), and a roll goes with a pose arm only."""
        robot2 = self.robot2 if self.robot2 is not None else robot1
        if robot2.dim != robot1.dim:
            raise InputError(
                "robot2",
                robot2.name,
                f"works in {robot2.dim}D, robot 1 ({robot1.name}) in {robot1.dim}D",
            )
        if robot2.task != robot1.task:
            raise InputError(
                "robot2",
                robot2.name,
                f"is a {robot2.task} arm ({robot2.n} joints); robot 1 ({robot1.name}) is a "
                f"{robot1.task} arm: the helper must be one too",
            )
        if robot1.task != "pose" and self.roll_deg is not None:
            raise InputError(
                "roll", self.roll_deg, f"{robot1.name} is a position arm: its grasp has no roll"
            )
        return self.on(robot1)


@dataclass
class PostFailureCounts:
    """The decomposed method's arrays at T targets (S1 robot-1 solutions per target); presented by
    ``counts.result.PostFailure``."""

    m_f: np.ndarray  # (T,) held robot-1 configurations
    n_pairs: np.ndarray  # (T,) in-limit (robot 1, robot 2) configuration pairs
    paths: int  # robot-1 and robot-2 paths this method tracked
    failed: np.ndarray  # (T,) failed paths (robot 1's and robot 2's)
    singular: np.ndarray  # (T,) paths that ended at a singular solution (robot 1's and robot 2's)
    retried: int  # targets re-solved from the second start (robot 1's and robot 2's)
    m2: (
        np.ndarray
    )  # (T, S1) robot 2's in-limit configurations at each robot-1 solution's grasp point
    grasp: np.ndarray  # (T, S1, dim) grasp points in world coordinates
    solved: np.ndarray  # (T, S1) bool: robot 2 was solved at this grasp point
    ik1: IKCounts  # robot 1's solutions at Q
    ik2: (
        IKCounts | None
    )  # robot 2's solutions at the solved grasp points (flattened, in ``solved`` order)
    sockets: np.ndarray | None = None  # (T, S1, 4, 4) a pose arm's socket frames in the world

    @cached_property
    def ik2_row(self) -> np.ndarray:
        """(T, S1): the row of ``ik2`` that holds robot 2's solutions at each solved grasp point."""
        return np.cumsum(self.solved.ravel()).reshape(self.solved.shape) - 1

    def pairs(self, t: int, robot1: Robot, robot2: Robot) -> Iterator[Pair]:
        """Every (robot 1, robot 2) configuration pair at target t: the real robot-1 solutions
        robot 2 was solved for, times robot 2's real solutions there, one per joint-limit
        representative (``PostFailure.pairs`` presents them)."""
        for s in np.flatnonzero(self.ik1.real[t] & self.solved[t]):
            r = self.ik2_row[t, s]
            for s2 in np.flatnonzero(self.ik2.real[r]):
                for q1, in1 in all_representatives(self.ik1.q[t, s], robot1):
                    for q2, in2 in all_representatives(self.ik2.q[r, s2], robot2):
                        yield Pair(s, r, s2, q1, in1, q2, in2)


class Pair(NamedTuple):
    """A (robot 1, robot 2) configuration pair of ``PostFailureCounts.pairs``: indices, angles."""

    s: int  # robot 1's solution (its grasp point) at the target
    r: int  # the row of ``ik2``
    s2: int  # robot 2's solution in that row
    q1: np.ndarray  # radians
    in1: bool
    q2: np.ndarray
    in2: bool


def decomposed(
    robot1: Robot,
    ik1: IKCounts,
    grasp: Grasp,
    solver2: Solver,
    robot2: Robot,
    solve_mask: np.ndarray | None = None,
    frames1: np.ndarray | None = None,
) -> PostFailureCounts:
    """m_f and n_pairs from robot-1 solutions ``ik1`` (reused across every grasp) for one grasp.

    Robot 2 (``robot2``, its solver ``solver2``) is solved at the grasp points of ``solve_mask``
    (default: the in-limit robot-1 solutions, all that the counts need). ``frames1``: robot 1's body
    frames at ``ik1.q``, when the caller already has them (a study reuses them for every cell).
    """
    frames = frames1 if frames1 is not None else robot1.body_frames(ik1.q)
    points = robot1.grasp_point(grasp.on(robot1), grasp.a, frames)
    solved = held_solutions(robot1, ik1, grasp, solve_mask)
    out = _robot2_at_grasps(points[None], solved[None], [grasp], solver2, robot2)
    return one_grasp_counts(ik1, points, solved, out)


def held_solutions(
    robot1: Robot, ik1: IKCounts, grasp: Grasp, solve_mask: np.ndarray | None = None
) -> np.ndarray:
    """(T, S1) bool: the robot-1 solutions robot 2 is solved at: ``solve_mask`` (default the
    in-limit ones), none where the grasp holds nothing."""
    solved = (ik1.weight > 0) if solve_mask is None else solve_mask
    if robot1.holds_nothing(grasp.on(robot1), grasp.a):
        return np.zeros_like(solved)
    return solved


def one_grasp_counts(
    ik1: IKCounts,
    points: np.ndarray,
    solved: np.ndarray,
    robot2_out: tuple,
    sockets: np.ndarray | None = None,
) -> PostFailureCounts:
    """The counts of one grasp from robot 1's solutions and ``robot2_at_targets``'s answer for it
    (C = 1); ``sockets``: a pose arm's socket frames."""
    m2, failed2, singular2, retried2, paths, ik2 = robot2_out
    m_f, n_pairs = _pair_counts(ik1.weight, m2)
    return PostFailureCounts(
        m_f[0],
        n_pairs[0],
        ik1.weight.size + paths,
        ik1.failed + failed2[0],
        ik1.singular + singular2[0],
        int(ik1.retried.sum()) + retried2,
        m2[0],
        points,
        solved,
        ik1,
        ik2,
        sockets,
    )


@dataclass
class CellCounts:
    """m_f, n_pairs and robot 2's path counts of C grasps by one helper at T targets."""

    m_f: np.ndarray  # (C, T)
    n_pairs: np.ndarray  # (C, T)
    failed: np.ndarray  # (C, T) robot 2's failed paths
    singular: np.ndarray  # (C, T) robot 2's paths that ended at a singular solution
    retried: int  # robot-2 targets re-solved from the second start
    paths: int  # robot-2 paths tracked
    solved: np.ndarray | None = None  # (C, T, S1) bool: robot 2 solved at this grasp point
    ik2: IKCounts | None = None  # robot 2's solutions there, in ``solved`` order (when kept)


def cell_points(robot1: Robot, frames1: np.ndarray, grasps: list[Grasp]) -> np.ndarray:
    """(C, T, S1, dim) each grasp's point P(a) at every robot-1 solution, from robot 1's body frames
    (T, S1, n, 3, 4) at them."""
    return np.stack([robot1.grasp_point(g.on(robot1), g.a, frames1) for g in grasps])


def decomposed_cells(
    robot1: Robot,
    ik1: IKCounts,
    grasps: list[Grasp],
    solver2: Solver,
    robot2: Robot,
    points: np.ndarray | None = None,
    keep_counts: bool = False,
) -> CellCounts:
    """``decomposed`` for many grasps by one helper, with one robot-2 solve for all. ``points``: the
    grasps' ``cell_points``, when the caller has them (a study's are the same for every δ and ψ);
    ``keep_counts``: keep robot 2's solutions (``solved``, ``ik2``) for the collision checks."""
    if points is None:
        points = cell_points(robot1, robot1.body_frames(ik1.q), grasps)
    held = ik1.weight > 0
    solved = np.stack([held & (not robot1.holds_nothing(g.on(robot1), g.a)) for g in grasps])
    m2, failed2, singular2, retried2, paths, ik2 = _robot2_at_grasps(
        points, solved, grasps, solver2, robot2, keep_counts
    )
    m_f, n_pairs = _pair_counts(ik1.weight, m2)
    kept = (solved, ik2) if keep_counts else (None, None)
    return CellCounts(m_f, n_pairs, failed2, singular2, retried2, paths, *kept)


def _robot2_at_grasps(
    points: np.ndarray,
    solved: np.ndarray,
    grasps: list[Grasp],
    solver2: Solver,
    robot2: Robot,
    keep_counts: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int, IKCounts | None]:
    """Robot 2's IK at the grasp points (C, T, S1, dim) of the C grasps where ``solved``
    (``robot2_at_targets``)."""
    cell = np.nonzero(solved)[0]
    poses = np.stack([pose_matrix(g.delta, g.yaw2_deg) for g in grasps])[cell]  # (K, 4, 4)
    local = to_local(points[solved], poses)
    return robot2_at_targets(
        local,
        np.linalg.norm(local, axis=1) <= robot2.reach() * (1 + 1e-9),
        solved,
        solver2,
        lambda result, _: ik_counts(result, robot2),
        keep_counts,
    )


def robot2_at_targets(
    targets: np.ndarray,
    reachable: np.ndarray,
    solved: np.ndarray,
    solver2: Solver,
    count,
    keep_counts: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int, IKCounts | None]:
    """Robot 2's IK at its targets in its own root frame (K, p), one per True of ``solved``
    (C, T, S1), in order: m2 (C, T, S1), failed and singular paths (C, T), targets retried, paths
    tracked, and (if ``keep_counts``) robot 2's counts at the solved targets (in ``solved``
    order). Only the ``reachable`` targets (K,) are tracked: beyond robot 2's rigorous reach bound
    there is no real solution. ``count(result, targets)``: robot 2's IKCounts of its solve."""
    m2 = np.zeros(solved.shape, dtype=np.int64)
    failed = np.zeros(solved.shape[:2], dtype=np.int64)
    singular = np.zeros(solved.shape[:2], dtype=np.int64)
    if not solved.any():
        return m2, failed, singular, 0, 0, None
    cell, target = np.nonzero(solved)[:2]
    result = solver2.solve(targets[reachable])
    counts = count(result, targets[reachable])
    m2[solved] = _spread(counts.m, reachable, 0)
    np.add.at(failed, (cell[reachable], target[reachable]), counts.failed)
    np.add.at(singular, (cell[reachable], target[reachable]), counts.singular)
    return (
        m2,
        failed,
        singular,
        int(result.retried.sum()),
        result.paths,
        scatter_counts(counts, reachable) if keep_counts else None,
    )


def _pair_counts(weight1: np.ndarray, m2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """m_f = Σ_θ w(θ)·[m2 >= 1] and n_pairs = Σ_θ w(θ)·m2, over robot 1's solutions (last axis)."""
    return (weight1 * (m2 >= 1)).sum(axis=-1), (weight1 * m2).sum(axis=-1)


def _spread(values: np.ndarray, rows: np.ndarray, fill) -> np.ndarray:
    """``values`` of the selected ``rows`` (a mask) in an array over every row, ``fill``
    elsewhere."""
    out = np.full((rows.size,) + values.shape[1:], fill, dtype=values.dtype)
    out[rows] = values
    return out


def scatter_counts(counts: IKCounts, rows: np.ndarray) -> IKCounts:
    """IK counts for every row, with the rows that were not solved empty (m = 0)."""
    return IKCounts(
        _spread(counts.m, rows, 0),
        _spread(counts.n_real, rows, 0),
        _spread(counts.out_of_limits, rows, 0),
        _spread(counts.failed, rows, 0),
        _spread(counts.q, rows, np.nan),
        _spread(counts.real, rows, False),
        _spread(counts.weight, rows, 0),
        _spread(counts.max_imag, rows, np.inf),
        _spread(counts.singular, rows, 0),
        _spread(counts.retried, rows, False),
    )


@dataclass
class CoupledCounts:
    """The coupled system's counts and endpoints at T targets (S paths per target); presented by
    ``counts.result.PostFailure``."""

    m_f: np.ndarray  # (T,)
    n_pairs: np.ndarray  # (T,)
    paths: int
    failed: np.ndarray  # (T,)
    singular: np.ndarray  # (T,) paths that ended at a singular solution
    q1: np.ndarray  # (T, S, n1) radians
    q2: np.ndarray  # (T, S, n2)
    real: np.ndarray  # (T, S)
    weight1: np.ndarray  # (T, S)
    weight2: np.ndarray  # (T, S)
    max_imag: np.ndarray  # (T, S) raw, to recount with another threshold
    sockets: np.ndarray | None = None  # (T, S, 4, 4) a pose arm's socket frames in the world


def coupled(
    robot1: Robot, robot2: Robot, result: SolveResult, holds_nothing: bool = False
) -> CoupledCounts:
    """m_f and n_pairs from the coupled system's endpoints (unknowns: robot 1's pairs, then robot
    2's)."""
    real, imag = realness(result.x)
    real &= result.codes == ReturnCode.SUCCESS
    q1_raw = joint_angles(result.x, robot1)
    q2_raw = joint_angles(result.x, robot2, first=robot1.n)
    w1, q1 = representatives(q1_raw, robot1)
    w2, q2 = representatives(q2_raw, robot2)
    w1, w2 = np.where(real, w1, 0), np.where(real, w2, 0)
    # a grasp on the failed joint's axis holds nothing: no pair counts, whatever the limits say
    pair = ((w1 * w2) > 0) & (not holds_nothing)
    n_pairs = np.where(pair, w1 * w2, 0).sum(axis=1)
    # m_f: distinct robot-1 configurations among the in-limit pairs
    x1 = result.x[..., : 2 * robot1.n]
    counted = np.zeros_like(pair)
    for j in range(x1.shape[1]):
        seen = np.zeros(pair.shape[0], dtype=bool)
        if j:
            diff = np.abs(x1[:, :j] - x1[:, j : j + 1]).max(axis=2)
            seen = ((diff <= SAME_CONFIGURATION_TOL) & counted[:, :j]).any(axis=1)
        counted[:, j] = pair[:, j] & ~seen
    m_f = (w1 * counted).sum(axis=1)
    return CoupledCounts(
        m_f, n_pairs, result.paths, result.failed, result.singular, q1, q2, real, w1, w2, imag
    )
