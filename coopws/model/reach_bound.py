"""Rigorous reach bounds of serial revolute arms, tighter than ``Robot.reach``.

The task point is P_1 + Σ_i r_i, with P_i any point on joint i's axis and r_i the vector, fixed in
body i, from P_i to P_{i+1} (P_{n+1} the task point). Turning joint i leaves P_i fixed, so
|task − P_1| <= Σ |r_i| in every configuration, for every choice of the points; the choice
P_i = o_i + t_i·u_i (o_i, u_i joint i's axis at q = 0) minimising the sum is a small convex problem
(a sum of norms of affine functions of t). Whatever the optimiser returns, the bound is the sum
evaluated at its points, so it stays rigorous if the optimiser stops short.

Pose arms (``pose_bound``): P_n on the last axis is fixed in the tool frame, so a target pose
(Q, R) puts it at Q + R·w; the pose is unreachable when |Q + R·w − P_1'| exceeds the optimal sum
over bodies 1..n−1 alone. Every joint of a ``Robot`` is revolute (held joints, prismatic ones
too, are fixed transforms), so the bound needs no case for sliding axes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from .robots import Robot

SMOOTH = 1e-9  # metres: the optimiser's smoothing of |r| (its result is evaluated exactly)
SAFETY = 1e-9  # relative slack over float rounding in FK and in the sum


@dataclass(frozen=True)
class ReachSphere:
    """The task point lies within ``radius`` (metres) of ``centre`` (3,), a point on joint 1's
    axis in the root frame, in every configuration."""

    centre: np.ndarray
    radius: float


@dataclass(frozen=True)
class PoseBound:
    """A pose (Q, R) is unreachable when |Q + R·w_k − c_k| > ρ_k for some k: w_k =
    ``tool_points[k]`` is a point on the last joint's axis in the tool frame (or the tool point
    itself), c_k = ``centres[k]`` one on joint 1's axis (root frame) and ρ_k = ``radii[k]`` the
    bound over the bodies between them; each row is one choice of the points, each rigorous."""

    centres: np.ndarray  # (K, 3)
    tool_points: np.ndarray  # (K, 3)
    radii: np.ndarray  # (K,)


def chain_length(t: np.ndarray, points: np.ndarray, dirs: np.ndarray, end=None) -> float:
    """Σ_i |P_{i+1} − P_i| with P_i = points_i + t_i·dirs_i, then to ``end`` (3,) if given."""
    chain = points + t[:, None] * dirs
    if end is not None:
        chain = np.vstack([chain, end])
    return float(np.linalg.norm(np.diff(chain, axis=0), axis=1).sum())


def shortest_chain(points: np.ndarray, dirs: np.ndarray, end=None):
    """(t (m,), length): the points on the m axes (``points`` + t·``dirs``, each (m, 3)) that make
    the chain through them (and on to ``end``, if given) shortest, and its length evaluated there
    (never above t = 0's)."""
    from scipy.optimize import minimize

    def smoothed(t):
        chain = points + t[:, None] * dirs
        links = np.diff(chain if end is None else np.vstack([chain, end]), axis=0)
        norms = np.sqrt((links * links).sum(axis=1) + SMOOTH**2)
        unit = links / norms[:, None]
        # P_i starts link i (if any) and ends link i − 1
        grad = np.zeros(len(points))
        grad[: len(unit)] -= (unit * dirs[: len(unit)]).sum(axis=1)
        grad[1:] += (unit[: len(points) - 1] * dirs[1:]).sum(axis=1)
        return norms.sum(), grad

    zero = np.zeros(len(points))
    t = minimize(smoothed, zero, jac=True, method="BFGS", options={"gtol": 1e-12}).x
    best = min((chain_length(x, points, dirs, end), i) for i, x in enumerate((t, zero)))
    return (t, zero)[best[1]], best[0]


def _axes(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) a point on every joint's axis and its unit direction, root frame, at q = 0."""
    zero = np.zeros(robot.n)
    pairs = [robot.joint_axis(k, zero) for k in range(1, robot.n + 1)]
    return np.array([p for p, _ in pairs]), np.array([u for _, u in pairs])


@cache
def reach_sphere(robot: Robot) -> ReachSphere:
    """The tightest sphere of the construction above holding the task point (metres)."""
    points, dirs = _axes(robot)
    tool = robot.fk_pose(np.zeros(robot.n))[:3, 3]
    t, length = shortest_chain(points, dirs, tool)
    return ReachSphere(points[0] + t[0] * dirs[0], length * (1 + SAFETY) + SAFETY)


@cache
def pose_bound(robot: Robot) -> PoseBound:
    """The tests of a pose arm's target poses: the reach sphere (w = the tool point), and the
    shortest chains of bodies 1..n−1 to the last axis's point of the whole chain's optimum and to
    the one of their own optimum (for a UR arm: the wrist, where axes 5 and 6 meet)."""
    points, dirs = _axes(robot)
    frame = robot.fk_pose(np.zeros(robot.n))
    sphere = reach_sphere(robot)
    t_whole, _ = shortest_chain(points, dirs, frame[:3, 3])
    t_own, _ = shortest_chain(points, dirs)
    rows = [(sphere.centre, np.zeros(3), sphere.radius)]
    for t_last in (t_whole[-1], t_own[-1]):
        last = points[-1] + t_last * dirs[-1]
        t, length = shortest_chain(points[:-1], dirs[:-1], last)
        tool_point = frame[:3, :3].T @ (last - frame[:3, 3])
        rows.append((points[0] + t[0] * dirs[0], tool_point, length * (1 + SAFETY) + SAFETY))
    centres, tool_points, radii = (np.array(column) for column in zip(*rows))
    return PoseBound(centres, tool_points, radii)


def unreachable_poses(robot: Robot, positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """(T,) bool: no configuration of the pose arm ``robot`` has its tool frame at (position (T, 3),
    rotation (T, 3, 3)), proven by one of ``pose_bound``'s tests (m = 0 there). Root frame."""
    bound = pose_bound(robot)
    on_axis = positions[:, None, :] + np.einsum("tij,kj->tki", rotations, bound.tool_points)
    return (np.linalg.norm(on_axis - bound.centres, axis=2) > bound.radii).any(axis=1)
