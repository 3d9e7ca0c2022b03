"""A polynomial system split into its structure and its coefficients.

The structure is what compiled code depends on: the unknowns, the parameters and, per equation, the
monomials that occur (its support), each with a coefficient symbol ``k_j``. The Pythagorean
equations c_j^2 + s_j^2 - 1 keep their literal coefficients (the same for every arm; the tracker's
factorisation relies on them), and so does a coefficient ±1 (the targets' own -1, in every IK
system). The other coefficients (the arm's geometry, robot 2's placement) are data: one float64
vector per system, read by the kernels at run time. There is one symbol per distinct magnitude,
with each term's sign relative to the magnitude's first term kept in the structure: one length
enters several terms (joint 1's rotation writes it into the x and the y equation), and one symbol
lets the generated code share their subexpressions as it does with numbers. Systems with the same
supports, unit entries and pattern of equal magnitudes share one compiled program: every general 3R
arm does, whatever its twists, lengths and offsets; the PUMA and the UR arms, whose right-angle
twists drop terms, have programs of their own (the UR5 and the UR10 share one). Every arm also has
a shared form whose support is its kind's full one (``ik_system(robot, shared=True)``, written with
its coefficients): the program a new arm answers with whatever its zeros (``kernels.tiered``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, replace
from functools import cache
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

if TYPE_CHECKING:
    from .systems import PolynomialSystem

COEFFICIENT_PREFIX = "k_"


@dataclass(frozen=True, eq=False)
class Structure:
    """A system's structure: ``system`` has the same unknowns, parameters and supports as the system
    it came from, with the coefficient symbols ``coefficients`` (real) in place of numbers."""

    system: PolynomialSystem
    coefficients: tuple[sp.Symbol, ...]
    digest: str
    product_form: bool = False  # the equations as the system wrote them, not expanded


@dataclass(frozen=True, eq=False)
class Split:
    """A system as its structure plus ``values`` (m,) float64, each coefficient symbol's value."""

    structure: Structure
    values: np.ndarray


def expression_keys(expressions) -> tuple[str, ...]:
    """A content key per sympy expression: a hash over its tree in sympy's canonical order of
    arguments, each shared subexpression hashed once (``sp.srepr`` prints one as often as it
    occurs: seconds for a 6-joint arm's unexpanded chain products)."""
    memo: dict[int, str] = {}  # by id: the expressions stay alive for the call

    def key(e) -> str:
        if id(e) not in memo:
            text = f"{type(e).__name__}({','.join(map(key, e.args))})" if e.args else sp.srepr(e)
            memo[id(e)] = hashlib.sha256(text.encode()).hexdigest()[:20]
        return memo[id(e)]

    return tuple(key(e) for e in expressions)


def _terms(equation: sp.Expr, gens) -> list[tuple[tuple[int, ...], float]]:
    """(exponents, coefficient) of every term, in the polynomial ring's lexicographic order."""
    poly = sp.Poly(equation, *gens)
    return [(monom, float(coeff)) for monom, coeff in poly.terms()]


@cache
def split(system: PolynomialSystem) -> Split:
    """``system`` as its structure (shared by every system with the same supports and pattern of
    coefficients) and its coefficients."""
    if system.coefficients:
        return _written_split(system)
    gens = tuple(system.unknowns) + tuple(system.params)
    pythagorean = set(range(system.n - system.pairs, system.n)) if system.pairs else set()
    equations, supports = [], []
    first: dict[float, tuple[int, float]] = {}  # |value| -> (symbol index, first signed value)
    for i, equation in enumerate(system.equations):
        if i in pythagorean:
            equations.append(equation)
            supports.append(["literal", sp.srepr(equation)])
            continue
        terms, support = [], []
        for monom, value in _terms(equation, gens):
            if abs(value) == 1.0:
                factor, index, sign = sp.Integer(int(value)), -1, int(value)
            else:
                if abs(value) not in first:
                    first[abs(value)] = (len(first), value)
                index, value_first = first[abs(value)]
                # the sign relative to the magnitude's first term: the rotations of the chain fix
                # it, while the sign of the first term is the arm's own (data)
                sign = 1 if value == value_first else -1
                factor = sign * sp.Symbol(f"{COEFFICIENT_PREFIX}{index}", real=True)
            terms.append(factor * sp.prod([g**e for g, e in zip(gens, monom) if e]))
            support.append([list(monom), index, sign])
        equations.append(sp.Add(*terms))
        supports.append(support)
    names = [[str(u) for u in system.unknowns], [str(p) for p in system.params]]
    digest = hashlib.sha256(json.dumps([names, supports]).encode()).hexdigest()[:20]
    # the system's own type, not an import of it: the kernels' digest then leaves out the robot
    # model that builds systems (the structure's digest says what the kernels compute)
    structural = replace(system, name=f"structure:{digest}", equations=tuple(equations))
    values = np.array([value for _, value in first.values()], dtype=np.float64)
    symbols = tuple(sp.Symbol(f"{COEFFICIENT_PREFIX}{j}", real=True) for j in range(len(first)))
    return Split(Structure(structural, symbols, digest), values)


def _written_split(system: PolynomialSystem) -> Split:
    """A system that names its own coefficients (``PolynomialSystem.coefficients``): its equations
    are the structure as written."""
    symbols = tuple(sp.Symbol(name, real=True) for name, _ in system.coefficients)
    payload = [
        list(system.equation_keys),
        [str(u) for u in system.unknowns],
        [str(p) for p in system.params],
        [str(k) for k in symbols],
    ] + (["expanded"] if system.expanded else [])  # Horner's form and a total-degree homotopy
    digest = hashlib.sha256(json.dumps(payload).encode()).hexdigest()[:20]
    structural = replace(
        system, name=f"structure:{digest}", coefficients=(), witness=None, probe=None, factors=()
    )
    values = np.array([value for _, value in system.coefficients], dtype=np.float64)
    return Split(Structure(structural, symbols, digest, product_form=not system.expanded), values)
