"""From endpoints to configurations: realness, joint angles, the joint-limit rule, m(x).

Conventions (README, Conventions): an endpoint is real when max |Im x_i| <= 1e-8 · max(1, |x|∞)
after refinement; q_j = atan2(s_j, c_j) - offset_j; q is within limits when some q + 2πk lies in
[min, max], and every such representative is its own configuration.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numba
import numpy as np

from ..model.poses import pose_errors
from ..model.robots import Robot
from ..numerics.solve import SolveResult
from ..numerics.threads import TARGET_GRAIN, over_ranges
from ..numerics.tracker import ReturnCode

REAL_TOL = 1e-8
TWO_PI = 2.0 * np.pi


@numba.njit(cache=True, nogil=True)
def _imag_and_modulus(x, imag, modulus, lo, hi):
    """max_i |Im x_i| and max_i |x_i| over the last axis of a (T, S, n) array, for targets lo..hi-1,
    NaN kept (one pass: numpy's reductions made realness a tenth of a study's time)."""
    n_paths, n = x.shape[1:]
    for t in range(lo, hi):
        for s in range(n_paths):
            m_imag, m_abs = 0.0, 0.0
            for i in range(n):
                a, b = abs(x[t, s, i].imag), abs(x[t, s, i])
                if a > m_imag or a != a:
                    m_imag = a
                if b > m_abs or b != b:
                    m_abs = b
            imag[t, s], modulus[t, s] = m_imag, m_abs


def realness(x: np.ndarray, tol: float = REAL_TOL) -> tuple[np.ndarray, np.ndarray]:
    """(is real, max |Im x_i|) per endpoint of a (T, S, n) array (README, Conventions)."""
    imag, modulus = np.empty(x.shape[:2]), np.empty(x.shape[:2])
    over_ranges(_imag_and_modulus, x.shape[0], x, imag, modulus, grain=TARGET_GRAIN)
    return imag <= tol * np.maximum(1.0, modulus), imag


def beyond_reach(robot: Robot, points) -> np.ndarray:
    """(T,) bool: the point lies farther from the base origin than ``robot.reach()``, a rigorous
    bound on |task point|: no real solution, m = 0 (the solve still runs; its far endpoints are
    regular, not singular: ``TrackerOptions.far_norm``)."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    return np.linalg.norm(pts, axis=1) > robot.reach()


def joint_angles(x: np.ndarray, robot: Robot, first: int = 0) -> np.ndarray:
    """Joint angles q (radians) of ``robot`` whose (c, s) pairs start at unknown ``2*first``."""
    cols = slice(2 * first, 2 * (first + robot.n))
    cs = x[..., cols].real
    return np.arctan2(cs[..., 1::2], cs[..., 0::2]) - robot.offsets_rad


@numba.njit(cache=True, nogil=True)
def _representatives(q, lo_limit, hi_limit, continuous, weight, first, lo, hi):
    """Per endpoint of q (T, S, n), for targets lo..hi-1: the in-limit configurations it stands for
    (the product over joints of how many q_j + 2πk lie in [lo_j, hi_j]; 1 for a continuous joint),
    and per joint the smallest in-limit q_j + 2πk where one exists, otherwise NaN
    (``representatives`` wraps those)."""
    n_paths, n = q.shape[1:]
    for t in range(lo, hi):
        for s in range(n_paths):
            w = 1
            for j in range(n):
                qj = q[t, s, j]
                k_lo = np.ceil((lo_limit[j] - qj) / TWO_PI)
                if not continuous[j]:
                    count = max(0.0, np.floor((hi_limit[j] - qj) / TWO_PI) - k_lo + 1.0)
                    w *= int(count) if count == count else 0
                rep = qj + TWO_PI * k_lo
                first[t, s, j] = rep if rep <= hi_limit[j] else np.nan
            weight[t, s] = w


def representatives(q: np.ndarray, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(configurations per real solution, its first in-limit representative) for q of shape (T, S,
    n) (README, Conventions: every in-limit q + 2πk is its own configuration)."""
    limits = robot.limits_rad
    q = np.ascontiguousarray(q, dtype=np.float64)
    weight, first = np.empty(q.shape[:2], np.int64), np.empty_like(q)
    over_ranges(
        _representatives,
        q.shape[0],
        q,
        limits[:, 0].copy(),
        limits[:, 1].copy(),
        np.asarray(robot.continuous, dtype=np.bool_),
        weight,
        first,
        grain=TARGET_GRAIN,
    )
    outside = np.isnan(first)
    first[outside] = np.angle(
        np.exp(1j * q[outside])
    )  # q wrapped to (-π, π], numpy's rounding as before
    return weight, first


def all_representatives(q: np.ndarray, robot: Robot) -> list[tuple[np.ndarray, bool]]:
    """Every in-limit configuration real solution q stands for, else [(q wrapped, False)]."""
    limits = robot.limits_rad
    per_joint = []
    for j, qj in enumerate(q):
        if robot.continuous[j]:
            per_joint.append([float(np.angle(np.exp(1j * qj)))])
            continue
        k0 = np.ceil((limits[j, 0] - qj) / TWO_PI)
        k1 = np.floor((limits[j, 1] - qj) / TWO_PI)
        per_joint.append([qj + TWO_PI * k for k in np.arange(k0, k1 + 1)])
    if any(not reps for reps in per_joint):
        return [(np.angle(np.exp(1j * np.asarray(q))), False)]
    return [(np.array(combo), True) for combo in itertools.product(*per_joint)]


@dataclass
class IKCounts:
    """Per target: m (in-limit configurations), n_real (real solutions), failed paths."""

    m: np.ndarray  # (T,)
    n_real: np.ndarray  # (T,)
    out_of_limits: np.ndarray  # (T,) real solutions with no in-limit representative
    failed: np.ndarray  # (T,)
    q: np.ndarray  # (T, S, n) radians, in the limits' representative where one exists
    real: np.ndarray  # (T, S) bool (successful and real)
    weight: np.ndarray  # (T, S) in-limit configurations per endpoint (0 when not real)
    max_imag: np.ndarray  # (T, S) raw, to recount with another threshold
    singular: (
        np.ndarray
    )  # (T,) paths that ended at a singular solution (not counted in m, nor as failed)
    retried: (
        np.ndarray
    )  # (T,) bool: re-solved from the second start after a failed or singular path
    # (T,) bool: no finite solution (every path at infinity: SolveResult.no_finite); m = 0, no
    # failed path
    no_finite: np.ndarray | None = None

    @property
    def postures(self) -> np.ndarray:
        """(T,) real solutions with an in-limit representative: configurations counted modulo 2π,
        one per distinct arm posture (m counts every in-limit representative: README,
        Conventions)."""
        return self.n_real - self.out_of_limits


def ik_counts(result: SolveResult, robot: Robot, first: int = 0) -> IKCounts:
    """IK counts per target from a solve of ``robot``'s IK (or of its unknowns from joint ``first``
    on, in a coupled system).

    Real SUCCESS endpoints only; each stands for its in-limit configurations (``representatives``).
    """
    ok = result.codes == ReturnCode.SUCCESS
    x = result.x[..., 2 * first : 2 * (first + robot.n)]
    real, imag = realness(x)
    real &= ok
    q_raw = joint_angles(x, robot)
    weight, q = representatives(q_raw, robot)
    weight = np.where(real, weight, 0)
    n_real = real.sum(axis=1)
    return IKCounts(
        m=weight.sum(axis=1),
        n_real=n_real,
        out_of_limits=(real & (weight == 0)).sum(axis=1),
        failed=result.failed,
        q=q,
        real=real,
        weight=weight,
        max_imag=imag,
        singular=result.singular,
        retried=result.retried,
        no_finite=result.no_finite,
    )


def configurations(counts: IKCounts, t: int, robot: Robot):
    """Target t's configurations, as the counts see them: (solution index, joint angles, within
    limits) for every joint-limit representative of every real solution."""
    for s in np.flatnonzero(counts.real[t]):
        for q, inside in all_representatives(counts.q[t, s], robot):
            yield int(s), q, inside


POSE_TOL = 1e-6  # metres and radians: a real endpoint farther from the target pose is no solution


def pose_counts(result: SolveResult, robot: Robot, poses: np.ndarray) -> tuple[IKCounts, dict]:
    """``ik_counts`` of a pose arm's solve at pose rows (T, 7), after checking every real endpoint
    against the target by the arm's forward kinematics: one that reaches another pose (a path that
    jumped to the square system's other solutions, whose orientation differs by a half turn) is
    marked RESIDUAL, a failed path, and never counted. Also returns the position and orientation
    errors (T, S) of every endpoint (NaN where not real)."""
    ok = result.codes == ReturnCode.SUCCESS
    real, _ = realness(result.x)
    real &= ok
    q = joint_angles(result.x, robot)
    position = np.full(real.shape, np.nan)
    orientation = np.full(real.shape, np.nan)
    t, s = np.nonzero(real)
    if t.size:
        position[t, s], orientation[t, s] = pose_errors(robot.fk_pose(q[t, s]), poses[t])
    wrong = real & ~((position <= POSE_TOL) & (orientation <= POSE_TOL))
    if wrong.any():
        codes = result.codes.copy()
        codes[wrong] = ReturnCode.RESIDUAL
        result = SolveResult(
            result.x, codes, result.residual, result.cond, result.steps, result.retried
        )
    return ik_counts(result, robot), {"position": position, "orientation": orientation}
