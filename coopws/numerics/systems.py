"""Polynomial systems (sympy) for inverse kinematics: unknowns are (c_j, s_j) pairs.

- ``ik_system(robot)``: end effector = target, plus c_j^2 + s_j^2 = 1; parameters (x, y[, z]).
- ``coupled_system(robot1, segment, robot2, yaw2_deg)``: the paper's post-failure system:
  robot 1's grasp point P(a) on ``segment`` = robot 2's end effector (base Tx(δ)·Rz(ψ)), and
  robot 1's end effector = Q; parameters (x, y[, z], delta, a).
- ``pose_systems.pose_system(robot)``: a 6-joint arm's tool frame = the target pose.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache, cached_property, partial

import numpy as np
import sympy as sp

from ..errors import InputError
from ..model.chain_checks import axes_off_z
from ..model.placement import placed
from ..model.robots import Robot
from .chains import random_complex_angles
from .coupled_witness import coupled_witness
from .structure import COEFFICIENT_PREFIX, expression_keys

COORDS = ("x", "y", "z")
DROP_TOL = 1e-12
# the most position-IK solutions of any arm at any target, by task dimension: a planar 2-joint
# arm's elbow up and down; a spatial 3-joint arm's 4, the degree of Pieper's quartic
POSITION_ROOT_BOUND = {2: 2, 3: 4}


@dataclass(frozen=True, eq=False)
class PolynomialSystem:
    """Square polynomial equations F(x; p) = 0 in the unknowns x, with parameters p.

    Compared by content (``digest``), not identity: kernels and start solutions are cached per
    digest. Built by ``ik_system`` and ``coupled_system``.

    Attributes
    ----------
    name : str
        A readable label ("ik:puma3", "coupled:planar2:2:planar2:yaw180"); not part of the digest.
    equations : tuple of sympy.Expr
        The polynomials, each = 0; as many as unknowns.
    unknowns : tuple of sympy.Symbol
        x, in the order of the solution vectors (for the IK: c1, s1, c2, s2, ...).
    params : tuple of sympy.Symbol
        p, in the order of a target row: the task point (x, y[, z]) in metres, then for the
        coupled system δ (metres) and a (0 to 1), for the pose system the quaternion.
    coefficients : tuple of (str, float)
        Empty for expanded equations with numbers in them. Otherwise the equations are written
        with real symbols in place of the arm's numbers, and these are the symbols' names and
        values: unexpanded (products of the chain's transforms), or with ``expanded`` a sum over
        monomials, one symbol each.
    expanded : bool
        The written equations are expanded polynomials (``ik_system(robot, shared=True)``): their
        kernels get Horner's form and a total-degree homotopy as for numbers.
    witness : callable or None
        ``witness(rng)`` -> (p, x): a generic complex parameter point and one solution there (or
        (k, n): several, or all of them); the start solve then grows the solution set by
        monodromy from x instead of a total-degree run.
    verify : callable or None
        ``verify(x, params)`` -> (T, S) bool: which endpoints x (T, S, n) at parameter rows (T, p)
        solve the problem the square system stands for (a pose system's six task equations also
        hold where the tool reaches another pose); the others are failed paths (RESIDUAL).
    factors : tuple of PolynomialSystem
        Systems whose generic root counts multiply to this one's (the coupled system: robot 1's IK
        and robot 2's): a start grown from the witness that falls short of it is completed by a
        total-degree run (an error for a system written in product form, which has none).
    shared : callable or None
        ``shared()`` -> the same equations with every number of the arm a coefficient, the
        arm's exact zeros and right angles included: a structure every arm of its kind shares,
        whose compiled kernels answer a new arm at once while this system's own, sparser ones
        compile (``kernels.tiered``). None where the system is that shared form, or has none.
    sample : callable or None
        ``sample(rng)`` -> (p, x): a random complex configuration x and the target p it reaches,
        for a system that starts at a random p* (no ``witness``) but need not run a total-degree
        homotopy: the start solve moves x to p* and grows the set by monodromy (``root_bound``).
    root_bound : int or None
        The most isolated nonsingular solutions any system of its family has at any parameter
        point (parameter continuation: no more than at generic ones), e.g. Pieper's quartic for a
        3-joint position IK: a start that reaches it is complete; one that stays below it is
        completed by a total-degree run.
    initial_step : float
        The tracker's first step in t on this system's paths where the caller gives no options
        (``TrackerOptions.initial_step``): 0.5, or ``POSE_INITIAL_STEP`` for the pose systems.
    even_params : tuple of int
        Indices of a block of parameters that enter the equations only through even polynomials
        (a quaternion: q and −q give the same equations): ``align_even_params`` turns a target's
        block to the sign nearer the path's start, a shorter path to the same solutions.
    probe : callable or None
        ``probe(rng, count)`` -> (count, p) real parameter rows such as the system is solved at:
        the start solve keeps, of several points p*, the one whose paths to them take the fewest
        steps (``start.START_CANDIDATES``).
    """

    name: str
    equations: tuple[sp.Expr, ...]
    unknowns: tuple[sp.Symbol, ...]
    params: tuple[sp.Symbol, ...]
    coefficients: tuple[tuple[str, float], ...] = ()
    witness: Callable | None = field(default=None, compare=False)
    verify: Callable | None = field(default=None, compare=False)
    factors: tuple[PolynomialSystem, ...] = field(default=(), compare=False)
    shared: Callable | None = field(default=None, compare=False)
    sample: Callable | None = field(default=None, compare=False)
    root_bound: int | None = field(default=None, compare=False)
    initial_step: float = field(default=0.5, compare=False)
    even_params: tuple[int, ...] = field(default=(), compare=False)
    probe: Callable | None = field(default=None, compare=False)
    expanded: bool = False

    @property
    def n(self) -> int:
        """Number of unknowns (and equations)."""
        return len(self.unknowns)

    @cached_property
    def degrees(self) -> tuple[int, ...]:
        """Total degree of each equation in the unknowns."""
        return tuple(sp.Poly(eq, *self.unknowns).total_degree() for eq in self.equations)

    @cached_property
    def pairs(self) -> int:
        """P when the unknowns are P pairs (c_j, s_j) and the last P equations are c_j^2 + s_j^2 - 1
        in pair order (the tracker then factors Jacobians by pair elimination); 0 otherwise."""
        P = self.n // 2
        if self.n != 2 * P or len(self.equations) != self.n:
            return 0
        for j in range(P):
            c, s = self.unknowns[2 * j], self.unknowns[2 * j + 1]
            if sp.expand(self.equations[P + j] - (c**2 + s**2 - 1)) != 0:
                return 0
        return P

    @property
    def total_degree(self) -> int:
        """Bézout's bound: the product of ``degrees``, the number of total-degree start paths."""
        out = 1
        for d in self.degrees:
            out *= d
        return out

    @cached_property
    def equation_keys(self) -> tuple[str, ...]:
        """A content key per equation (``structure.expression_keys``)."""
        return expression_keys(self.equations)

    @cached_property
    def digest(self) -> str:
        """Content hash: equal systems (polynomials, names, order) share kernels and starts."""
        payload = json.dumps(
            [
                list(self.equation_keys),
                [str(u) for u in self.unknowns],
                [str(p) for p in self.params],
                [[k, repr(v)] for k, v in self.coefficients],
            ]
        )
        return hashlib.sha256(payload.encode()).hexdigest()[:20]

    def __str__(self) -> str:
        return "\n".join(f"f{i + 1} = {sp.sstr(e)}" for i, e in enumerate(self.equations))


def align_even_params(p_start: np.ndarray, params: np.ndarray, block: tuple[int, ...]):
    """``params`` (T, p) with each row's ``block`` negated where its hermitian product with the
    start's block has a negative real part: the nearer of two rows with the same equations (the
    system's ``even_params``), so the path to it is the shorter (10 % fewer steps per path on the
    ur5-pose arm, up to half from a point that had them doubled: BENCHMARKS.md, session 20)."""
    if not block:
        return params
    index = list(block)
    farther = np.flatnonzero((params[:, index].conj() @ p_start[index]).real < 0.0)
    aligned = params.copy()
    aligned[np.ix_(farther, index)] *= -1.0
    return aligned


def path_rows(system: PolynomialSystem, p_start: np.ndarray, params: np.ndarray) -> np.ndarray:
    """The parameter homotopy's data rows (T, 2p) from p_start to each row of ``params``: the
    start, then the target with its even block aligned (``align_even_params``)."""
    aligned = align_even_params(p_start, params, system.even_params)
    return np.hstack([np.broadcast_to(p_start, params.shape), aligned])


def _polynomial(expr) -> sp.Expr:
    """Expanded, with every term below DROP_TOL of the equation's largest coefficient dropped
    (floating-point residue of the fixed geometry, e.g. cos of a twist rounded near 90°)."""
    poly = sp.expand(expr)
    terms = sp.Add.make_args(poly)
    sizes = [abs(float(t.as_coeff_Mul()[0])) for t in terms]
    largest = max(sizes, default=0.0)
    return sp.Add(*[t for t, size in zip(terms, sizes) if size > DROP_TOL * largest])


def _cs_symbols(first: int, count: int):
    c = sp.symbols(" ".join(f"c{j}" for j in range(first, first + count)), seq=True)
    s = sp.symbols(" ".join(f"s{j}" for j in range(first, first + count)), seq=True)
    return list(c), list(s)


def _interleave(c, s):
    return tuple(v for pair in zip(c, s) for v in pair)


def _check_square(robot: Robot):
    if robot.n != robot.dim:
        raise InputError(
            f"robot {robot.name}",
            robot.n,
            f"IK needs exactly {robot.dim} joints for a {robot.dim}D position task",
        )


def _target_symbols(robot: Robot):
    return sp.symbols(" ".join(COORDS[: robot.dim]), seq=True)


@cache
def ik_system(robot: Robot, shared: bool = False) -> PolynomialSystem:
    """Position IK of ``robot``: its task point = (x, y[, z]), and c_j^2 + s_j^2 = 1 per joint.

    Unknowns (c_1, s_1, ..., c_n, s_n) are cos/sin of the chain angles θ_j (offsets included);
    parameters the target in metres. InputError unless the arm has as many joints as task
    dimensions.

    With ``shared``, the same polynomials over the full support of an n-joint arm's task point
    (every product of one of 1, c_j, s_j per joint), each monomial's coefficient a symbol, zero
    where this arm has no such term: one program for every arm with n joints in the task's
    dimension, whatever its zeros and right angles (the first tier, ``kernels.tiered``).
    """
    _check_square(robot)
    c, s = _cs_symbols(1, robot.n)
    ee = robot.task_point_cs(c, s)
    target = _target_symbols(robot)
    equations = [_polynomial(ee[i] - target[i]) for i in range(robot.dim)]
    coefficients = ()
    if shared:
        equations, coefficients = _full_support(equations, c, s, target)
    equations += [sp.expand(sj**2 + cj**2 - 1) for cj, sj in zip(c, s)]
    return PolynomialSystem(
        f"ik:{robot.name}",
        tuple(equations),
        _interleave(c, s),
        tuple(target),
        coefficients,
        shared=None if shared else partial(ik_system, robot, shared=True),
        sample=partial(position_sample, robot),
        root_bound=_root_bound(robot),
        probe=partial(position_probe, robot),
        expanded=shared,
    )


def _full_support(equations, c, s, target):
    """The task equations ``equations`` (point − target) written as Σ k_m·monomial_m − target over
    every monomial with one of 1, c_j, s_j per joint (their multilinear support), with the
    (name, value) of every k_m: the same numbers, the arm's zeros as coefficients."""
    unknowns = _interleave(c, s)
    per_joint = ((0, 0), (1, 0), (0, 1))  # the exponents of (c_j, s_j) in 1, c_j, s_j
    exponents = [sum(m, ()) for m in itertools.product(per_joint, repeat=len(c))]
    written, coefficients = [], []
    for i, equation in enumerate(equations):
        terms = sp.Poly(equation + target[i], *unknowns).as_dict()
        if not set(terms) <= set(exponents):
            raise ValueError(f"task equation {i} is not multilinear in the joints' (c, s)")
        total = -target[i]
        for e in exponents:
            name = f"{COEFFICIENT_PREFIX}{len(coefficients)}"
            coefficients.append((name, float(terms.get(e, 0.0))))
            total += sp.Symbol(name, real=True) * sp.prod(u**k for u, k in zip(unknowns, e) if k)
        written.append(total)
    return written, tuple(coefficients)


def _root_bound(robot: Robot) -> int | None:
    """``POSITION_ROOT_BOUND`` of the arm's task; None for a 2-joint arm with an axis off the root
    z axis (a file's arm cannot be one, ``chain_checks``), which may have up to 8 solutions."""
    if robot.dim == 2 and axes_off_z(robot):
        return None
    return POSITION_ROOT_BOUND[robot.dim]


def position_sample(robot: Robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(p, x): the task point p (dim,) the arm reaches at random complex chain angles, whose (c, s)
    are x (2n,), interleaved as the unknowns."""
    c, s = random_complex_angles(rng, robot.n)
    point = robot.task_point_cs(list(c), list(s))
    return np.array(point[: robot.dim], dtype=complex), np.column_stack([c, s]).ravel()


def position_probe(robot: Robot, rng: np.random.Generator, count: int) -> np.ndarray:
    """(count, dim) task points uniform in the arm's box, its studies' default sampling box (most
    out of reach: paths to complex solutions are most of a study's). On eight arms the p* they
    chose took 16–33 % fewer steps per path than the first point; probes within reach chose one
    0–23 % better (BENCHMARKS.md, session 21)."""
    box = robot.box()
    return rng.uniform(box[:, 0], box[:, 1], (count, robot.dim))


@cache
def coupled_system(
    robot1: Robot, segment_label: str, robot2: Robot, yaw2_deg: float
) -> PolynomialSystem:
    """The paper's post-failure system for robot 1 held by robot 2 at ``segment_label``.

    Robot 1's grasp point P(a) on the segment = robot 2's task point, robot 2's base at
    Tx(δ)·Rz(ψ) with ψ = ``yaw2_deg`` degrees, and robot 1's task point = Q; plus c^2 + s^2 = 1
    per joint. Unknowns: robot 1's (c_j, s_j), then robot 2's; parameters (x, y[, z], delta, a).
    Cached per arguments.
    """
    _check_square(robot1)
    _check_square(robot2)
    if robot1.dim != robot2.dim:
        raise InputError("robot2", robot2.name, "must work in the same dimension as robot 1")
    segment = robot1.segment(segment_label)
    c1, s1 = _cs_symbols(1, robot1.n)
    c2, s2 = _cs_symbols(robot1.n + 1, robot2.n)
    ee1 = robot1.task_point_cs(c1, s1)
    target = _target_symbols(robot1)
    delta, a = sp.symbols("delta a")
    grasp = robot1.grasp_cs(segment, a, c1, s1)
    ee2_world = placed(robot2, delta, yaw2_deg).task_point_cs(c2, s2)  # robot 2 at Tx(δ)·Rz(ψ)
    dim = robot1.dim
    equations = [_polynomial(grasp[i] - ee2_world[i]) for i in range(dim)]
    equations += [_polynomial(ee1[i] - target[i]) for i in range(dim)]
    equations += [sp.expand(sj**2 + cj**2 - 1) for cj, sj in zip(c1 + c2, s1 + s2)]
    unknowns = _interleave(c1, s1) + _interleave(c2, s2)
    name = f"coupled:{robot1.name}:{segment.label}:{robot2.name}:yaw{yaw2_deg:g}"
    params = tuple(target) + (delta, a)
    witness = partial(coupled_witness, tuple(equations), unknowns, params)
    # generically robot 1's IK solutions at Q times robot 2's at the grasp point
    factors = (ik_system(robot1), ik_system(robot2))
    return PolynomialSystem(
        name, tuple(equations), unknowns, params, witness=witness, factors=factors
    )
