"""A witness of the coupled post-failure system (``systems.coupled_system``): a generic complex
parameter point (x, y[, z], δ, a) with one solution there, from which the start solve grows the
whole solution set by monodromy instead of a total-degree run (20,736 paths for the PUMA pair).

Every joint gets a random complex angle but robot 2's last; robot 1's task point follows from its
angles (the task equations are linear in the target); the grasp equations are then linear in δ, a
(the base translation and the grasp point's position along the segment) and robot 2's last (c, s),
a line of solutions that meets that joint's circle c² + s² = 1 in two points.
"""

from __future__ import annotations

from functools import cache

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
    pieces = _pieces(equations, unknowns, params)
    for _ in range(ATTEMPTS):
        witness = _attempt(pieces, len(unknowns) // 2, len(params) - 2, rng)
        if witness is not None:
            return witness
    raise RuntimeError("coupled system: no witness (robot 2's last joint does not move its point)")


@cache
def _pieces(equations, unknowns, params):
    """The witness's steps as numeric functions, built once per system (the monodromy loops draw
    two witnesses each): robot 1's target from the drawn angles; the grasp equations' matrix A and
    right side b in (δ[, a], robot 2's last c, s) from the drawn angles (and a, in the plane); every
    equation's value."""
    dim = len(params) - 2
    target, (delta, a) = params[:dim], params[dim:]
    drawn = list(unknowns[:-2]) + ([] if dim == 3 else [a])
    roots = [
        -equations[dim + i].subs(target[i], 0) / sp.diff(equations[dim + i], target[i])
        for i in range(dim)
    ]
    # in the plane the grasp gives 2 equations: a is drawn, δ and the last (c, s) solved for
    variables = ([delta, a] if dim == 3 else [delta]) + list(unknowns[-2:])
    A, b = sp.linear_eq_to_matrix(list(equations[:dim]), variables)
    return (
        sp.lambdify(drawn, roots),
        sp.lambdify(drawn, A),
        sp.lambdify(drawn, b),
        sp.lambdify(list(unknowns) + list(params), list(equations)),
    )


def _attempt(pieces, joints, dim, rng):
    """One draw: (p, x), or None where the draw is degenerate."""
    target_of, A_of, b_of, equations_at = pieces
    theta = rng.uniform(-np.pi, np.pi, joints) + 1j * WITNESS_IMAG * rng.standard_normal(joints)
    x = np.column_stack([np.cos(theta), np.sin(theta)]).ravel()
    a_drawn = [] if dim == 3 else [complex(rng.uniform(0.2, 0.8), 0.3 * rng.standard_normal())]
    drawn = [*x[:-2], *a_drawn]
    A = np.array(A_of(*drawn), dtype=complex)
    b = np.array(b_of(*drawn), dtype=complex).ravel()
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
    a_value = v[1] if dim == 3 else a_drawn[0]
    p = np.array([*np.array(target_of(*drawn), dtype=complex), v[0], a_value])
    x[-2:] = v[-2:]
    residual = np.abs(np.array(equations_at(*x, *p), dtype=complex)).max()
    return (p, x) if residual <= RESIDUAL_TOL * max(1.0, np.abs(p).max()) else None
