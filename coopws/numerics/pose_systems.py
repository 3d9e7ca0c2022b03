"""The pose IK system of a 6-joint arm (``pose_system(robot)``): its tool frame = the target pose;
parameters (x, y, z, qw, qx, qy, qz), the orientation as a quaternion of any non-zero norm.
``pose_system(robot, shared=True)`` is the same system with every number of the arm a coefficient:
one program for every 6-joint arm (the first tier, ``kernels.tiered``).
"""

from __future__ import annotations

from functools import cache, partial

import numpy as np
import sympy as sp

from ..errors import InputError
from ..model.robots import Robot
from .chains import pose_probe, pose_witness, reaches_target
from .systems import PolynomialSystem, _cs_symbols, _interleave

# the tracker's first step on a pose system's paths: 7 % fewer step attempts per path than the
# position systems' 0.5, the same endpoints (BENCHMARKS.md, session 17)
POSE_INITIAL_STEP = 0.15
QUATERNION = ("qw", "qx", "qy", "qz")
QUATERNION_PARAMS = (3, 4, 5, 6)  # where the quaternion sits in a pose target row
ZERO_ENTRY = 1e-12  # a fixed-transform entry this small (metres or cosines) is exactly 0
# The orientation: three combinations of the entries of D = |q|²·(A_R − R_target·B⁻¹_R), each an
# off-diagonal entry, its transpose and a diagonal entry, with fixed complex weights (the same for
# every arm: part of the structure). At R = I the three give (w − 1)·ω on the three axes; complex
# weights leave the true solutions regular wherever the arm is, except on a set of real
# codimension 2 among real configurations (real weights: a hypersurface of them).
ORIENTATION_COMBINATIONS = (
    (((0, 1), 1.0), ((1, 0), complex(0.35, 1.21)), ((2, 2), complex(-0.62, 0.48))),
    (((0, 2), 1.0), ((2, 0), complex(-0.87, -0.74)), ((1, 1), complex(0.53, -0.91))),
    (((1, 2), 1.0), ((2, 1), complex(1.13, -0.46)), ((0, 0), complex(-0.29, 0.77))),
)


def quaternion_matrix(w, x, y, z):
    """|q|² · R(q) as nested lists: the rotation of the quaternion (w, x, y, z) scaled by its
    squared norm, polynomial (numbers, arrays or sympy)."""
    return [
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ]


def _matmul(A, B):
    """4x4 nested lists, the zero terms left out (sympy keeps the products unexpanded)."""
    return [
        [
            sum((A[i][k] * B[k][j] for k in range(4) if A[i][k] != 0 and B[k][j] != 0), 0)
            for j in range(4)
        ]
        for i in range(4)
    ]


def _rz(c, s):
    return [[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]


class _Symbols:
    """Real coefficient symbols for the arm's numbers: with ``snap``, exactly 0 and rotation entries
    ±1 stay literal (so arms with right angles where others have general twists get programs of
    their own, sparser); without, every entry is a symbol. ``pairs`` holds (name, value)."""

    def __init__(self, first: int = 0, snap: bool = True):
        self.pairs: list[tuple[str, float]] = []
        self.first, self.snap = first, snap

    def entry(self, v: float, tol: float, rotation: bool):
        if self.snap and abs(v) <= tol:
            return 0
        if self.snap and rotation and abs(abs(v) - 1.0) <= ZERO_ENTRY:  # right angles: no product
            return sp.Integer(1 if v > 0 else -1)
        self.pairs.append((f"k_{self.first + len(self.pairs)}", float(v)))
        return sp.Symbol(self.pairs[-1][0], real=True)

    def transform(self, m: np.ndarray):
        """4x4 nested lists of a rigid transform, its numbers as symbols."""
        tol = ZERO_ENTRY * max(1.0, float(np.abs(m[:3, 3]).max()))
        rows = [[self.entry(m[i, j], ZERO_ENTRY, True) for j in range(3)] for i in range(3)]
        for i in range(3):
            rows[i].append(self.entry(m[i, 3], tol, False))
        return rows + [[0, 0, 0, 1]]


def _inverse(rows, m: np.ndarray, symbols: _Symbols):
    """The inverse of the rigid transform ``rows`` (symbols of ``m``): its rotation transposed, the
    translation −Rᵀt as symbols of its own."""
    inv = np.linalg.inv(m)
    out = [[rows[j][i] for j in range(3)] for i in range(3)]
    tol = ZERO_ENTRY * max(1.0, float(np.abs(inv[:3, 3]).max()))
    for i in range(3):
        out[i].append(symbols.entry(inv[i, 3], tol, False))
    return out + [[0, 0, 0, 1]]


def split_chain(robot: Robot, c, s, first: int = 0, snap: bool = True):
    """A = M_0·Rz_1·M_1·Rz_2·M_2·Rz_3 and B⁻¹ = (M_3·Rz_4·M_4·Rz_5·M_5·Rz_6·M_6)⁻¹ (``z_chain``) as
    nested lists of degree 3 in the (c, s) symbols, with the (name, value) pairs of the arm's
    numbers (k_first, k_first+1, ...): the tool frame A·B equals the target T where A = T·B⁻¹.
    ``snap``: exact zeros and right angles written in (``_Symbols``)."""
    symbols = _Symbols(first, snap)
    chain = robot.z_chain()
    ms = [symbols.transform(m) for m in chain]
    A = _matmul(ms[0], _rz(c[0], s[0]))
    for k in (1, 2):
        A = _matmul(_matmul(A, ms[k]), _rz(c[k], s[k]))
    B_inv = _inverse(ms[6], chain[6], symbols)
    for k in (5, 4, 3):
        turn_back = _rz(c[k], -s[k])
        B_inv = _matmul(_matmul(B_inv, turn_back), _inverse(ms[k], chain[k], symbols))
    return A, B_inv, tuple(symbols.pairs)


def _frame_residuals(A, rhs, n=1):
    """n·A − rhs (3x4 nested lists) in position (3) and its rotation entries'
    ``ORIENTATION_COMBINATIONS`` (3)."""
    entries = [[n * A[i][j] - rhs[i][j] for j in range(4)] for i in range(3)]
    orientation = [
        sum(sp.nsimplify(w) * entries[i][j] for (i, j), w in row)
        for row in ORIENTATION_COMBINATIONS
    ]
    return [entries[i][3] for i in range(3)] + orientation


def pose_residuals(A, B_inv, target, quat):
    """The pose equations' task part for the split chain (``split_chain``), target position
    ``target`` and quaternion ``quat`` (any non-zero norm): with n = |q|² and Q = n·R_target,
    n·A = [Q | n·p]·B⁻¹ in position (3), and the ``ORIENTATION_COMBINATIONS`` of its rotation
    entries (3)."""
    Q = quaternion_matrix(*quat)
    n = sum(v * v for v in quat)
    rhs = [
        [sum(Q[i][k] * B_inv[k][j] for k in range(3) if B_inv[k][j] != 0) for j in range(4)]
        for i in range(3)
    ]
    position = [n * (A[i][3] - target[i]) - rhs[i][3] for i in range(3)]
    return position + _frame_residuals(A, rhs, n)[3:]


def _check_pose_arm(robot: Robot):
    if robot.task != "pose" or robot.n != 6:
        raise InputError(
            f"robot {robot.name}",
            robot.task,
            "a pose system needs a pose arm (task = 'pose', 6 study joints)",
        )


@cache
def pose_system(robot: Robot, shared: bool = False) -> PolynomialSystem:
    """Pose IK of a 6-joint arm: its tool frame at the target position (x, y, z) and at the
    orientation of the quaternion (qw, qx, qy, qz) (``pose_residuals``), and c_j^2 + s_j^2 = 1.

    The equations keep the chain's products unexpanded, with the arm's numbers as coefficient
    symbols: every arm with the same zero entries in its transforms shares one compiled program;
    with ``shared``, every arm does (its zeros are coefficients too: the program a new arm answers
    with, slower per path than its own, ``kernels.tiered``). The start is a random complex
    configuration and its pose, completed by monodromy."""
    _check_pose_arm(robot)
    c, s = _cs_symbols(1, 6)
    A, B_inv, coefficients = split_chain(robot, c, s, snap=not shared)
    chain = tuple(robot.z_chain())
    target = sp.symbols("x y z", seq=True)
    quat = sp.symbols(" ".join(QUATERNION), seq=True)
    equations = pose_residuals(A, B_inv, target, quat)
    equations += [sj**2 + cj**2 - 1 for cj, sj in zip(c, s)]
    return PolynomialSystem(
        f"pose:{robot.name}",
        tuple(equations),
        _interleave(c, s),
        tuple(target) + tuple(quat),
        coefficients,
        partial(pose_witness, chain),
        partial(reaches_target, chain),
        shared=None if shared else partial(pose_system, robot, shared=True),
        initial_step=POSE_INITIAL_STEP,
        even_params=QUATERNION_PARAMS,
        probe=partial(pose_probe, chain),
    )
