"""A witness of the coupled post-failure system (``systems.coupled_system``): a generic complex
parameter point (x, y[, z], δ, a) with one solution there, from which the start solve grows the
whole solution set by monodromy instead of a total-degree run (20,736 paths for the PUMA pair).

Every joint gets a random complex angle but robot 2's last; robot 1's task point follows from its
angles (the task equations are linear in the target); the grasp equations are then linear in δ, a
(the base translation and the grasp point's position along the segment) and robot 2's last (c, s),
a line of solutions that meets that joint's circle c² + s² = 1 in two points.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from .chains import WITNESS_IMAG

ATTEMPTS = 20  # fresh random angles until the grasp line meets the circle regularly
RESIDUAL_TOL = 1e-9


def coupled_witness(equations, unknowns, params, rng: np.random.Generator):
    """(p, x) for the coupled system with these ``equations`` (grasp, then task, then circles),
    ``unknowns`` (robot 1's (c, s) pairs, then robot 2's) and ``params`` (target, δ, a).
    RuntimeError when no attempt gives a regular point (robot 2's last joint does not move its
    task point)."""
    dim = len(params) - 2
    for _ in range(ATTEMPTS):
        witness = _attempt(equations, unknowns, params, dim, rng)
        if witness is not None:
            return witness
    raise RuntimeError("coupled system: no witness (robot 2's last joint does not move its point)")


def _attempt(equations, unknowns, params, dim, rng):
    """One draw: (p, x), or None where the draw is degenerate."""
    joints = len(unknowns) // 2
    theta = rng.uniform(-np.pi, np.pi, joints) + 1j * WITNESS_IMAG * rng.standard_normal(joints)
    x = np.column_stack([np.cos(theta), np.sin(theta)]).ravel()
    known = dict(zip(unknowns[:-2], x[:-2]))
    target = params[:dim]
    p_target = [_linear_root(equations[dim + i].subs(known), target[i]) for i in range(dim)]
    delta, a = params[dim:]
    # in the plane the grasp gives 2 equations: a is drawn, δ and the last (c, s) solved for
    free = [delta, a] if dim == 3 else [delta]
    p_a = {} if dim == 3 else {a: complex(rng.uniform(0.2, 0.8), 0.3 * rng.standard_normal())}
    grasp = [sp.expand(eq.subs(known).subs(p_a)) for eq in equations[:dim]]
    variables = [*free, *unknowns[-2:]]
    A, b = sp.linear_eq_to_matrix(grasp, variables)
    A, b = np.array(A, dtype=complex), np.array(b, dtype=complex).ravel()
    v0 = np.linalg.lstsq(A, b, rcond=None)[0]
    _, sigma, vh = np.linalg.svd(A)
    if sigma[-1] < 1e-8 * sigma[0]:
        return None
    direction = vh[-1].conj()
    (c0, s0), (dc, ds) = v0[-2:], direction[-2:]
    roots = np.roots([dc * dc + ds * ds, 2 * (c0 * dc + s0 * ds), c0 * c0 + s0 * s0 - 1])
    if len(roots) != 2:
        return None  # the line is isotropic: its points are on no circle or all
    v = v0 + rng.choice(roots) * direction
    values = {**dict(zip(variables, v)), **p_a}
    p = np.array([*p_target, complex(values[delta]), complex(values[a])])
    x[-2:] = v[-2:]
    point = {**dict(zip(unknowns, x)), **dict(zip(params, p))}
    residual = max(abs(complex(eq.subs(point))) for eq in equations)
    return (p, x) if residual <= RESIDUAL_TOL * max(1.0, np.abs(p).max()) else None


def _linear_root(expr, symbol) -> complex:
    """The root of ``expr``, linear in ``symbol`` once the angles are substituted."""
    slope = complex(sp.diff(expr, symbol))
    return -complex(expr.subs(symbol, 0)) / slope
