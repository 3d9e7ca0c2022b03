"""The singular endgame: a path that stalls within LATE of t = 1 and is still a failure after the
retries heads for a singular solution of the target (a double root, or a curve of configurations:
a UR arm's wrist at θ5 = 0 turns joints 4 and 6 about one axis). Where its last point settles,
by truncated Gauss-Newton at the target, onto a solution at which the Jacobian is numerically rank
deficient (σ_min ≤ RCOND σ_max, the truncation the steps assumed), the path ends SINGULAR, the
target's property, as the tracker's own singular endpoints do; anywhere else it stays a failure.

The equations and their exact Jacobian come from the system's sympy expressions (lambdified
once per system, in under a second for a 6R pose system): the compiled kernels factor the
Jacobian but do not return it, and a rank test needs its singular values.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import sympy as sp

from .systems import PolynomialSystem
from .tracker import ReturnCode, TrackerOptions

LATE = 1e-6  # 1 - t at which a stalled path is in the endgame
# Gauss-Newton steps in the directions whose singular values exceed RCOND · σ_max: along the
# null direction of a curve of solutions a full step is huge and leaves the curve
RCOND = 1e-6
ITERATIONS = 10
STALLED = (ReturnCode.MIN_STEP, ReturnCode.MAX_STEPS, ReturnCode.RESIDUAL)


@cache
def _evaluators(system: PolynomialSystem):
    """H(x, p) (n,) and its Jacobian in x (n, n), as numpy functions of the system's unknowns,
    parameters and coefficient values."""
    by_name = {str(v): v for e in system.equations for v in e.free_symbols}
    names = [k for k, _ in system.coefficients if k in by_name]
    symbols = [by_name[k] for k in names]
    values = dict(system.coefficients)
    coefficients = np.array([values[k] for k in names], dtype=float)
    jacobian = [[sp.diff(e, u) for u in system.unknowns] for e in system.equations]
    args = [system.unknowns, system.params, symbols]
    h = sp.lambdify(args, list(system.equations), "numpy", cse=True)
    j = sp.lambdify(args, jacobian, "numpy", cse=True)
    n = system.n

    def residual(x, p):
        return np.broadcast_to(np.asarray(h(x, p, coefficients), dtype=complex), (n,))

    def derivative(x, p):
        return np.array(
            [np.broadcast_to(np.asarray(row, dtype=complex), (n,)) for row in j(x, p, coefficients)]
        )

    return residual, derivative


def settles_singular(
    system: PolynomialSystem, x: np.ndarray, params: np.ndarray, options: TrackerOptions
) -> tuple[np.ndarray, bool]:
    """Truncated Gauss-Newton at the target ``params`` from a stalled path's last point x (n,):
    the point it settles at, and whether that is a solution (residual within the tracker's
    residual_tol) where the Jacobian is numerically rank deficient (σ_min ≤ RCOND σ_max: no
    regular root for Newton to refine to at this residual)."""
    residual, derivative = _evaluators(system)
    x = np.array(x, dtype=complex)
    for _ in range(ITERATIONS):
        dx = np.linalg.lstsq(derivative(x, params), residual(x, params), rcond=RCOND)[0]
        x -= dx
        if np.abs(dx).max() <= options.final_tol * (1.0 + np.abs(x).max()):
            break
    scale = max(1.0, float(np.abs(x).max()))
    if not np.abs(residual(x, params)).max() <= options.residual_tol * scale:
        return x, False
    sigma = np.linalg.svd(derivative(x, params), compute_uv=False)
    return x, bool(sigma[-1] <= RCOND * sigma[0])


def singular_endgame(
    system: PolynomialSystem,
    x: np.ndarray,
    codes: np.ndarray,
    t: np.ndarray,
    params: np.ndarray,
    options: TrackerOptions,
) -> tuple[np.ndarray, np.ndarray]:
    """x (T, S, n) and codes (T, S) anew: every stalled path (MIN_STEP, MAX_STEPS, RESIDUAL) whose
    t (T, S) reached 1 - LATE and that settles on a singular solution of its target ``params``
    (T, p) ends there as SINGULAR; a system with ``verify`` must also accept the point."""
    x, codes = x.copy(), codes.copy()
    late = np.isin(codes, STALLED) & (t >= 1.0 - LATE)
    for target, path in zip(*np.nonzero(late)):
        point, singular = settles_singular(system, x[target, path], params[target], options)
        if singular and system.verify is not None:
            singular = bool(system.verify(point[None, None], params[target][None])[0, 0])
        if singular:
            x[target, path], codes[target, path] = point, ReturnCode.SINGULAR
    return x, codes
