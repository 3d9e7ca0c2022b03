"""The singular endgame: a path that stalls within LATE of t = 1 and is still a failure after the
retries mostly heads for a singular solution of the target (a double root, or a curve of
configurations: a UR arm's wrist at θ5 = 0 turns joints 4 and 6 about one axis). From its last
point, at the target: where Newton converges to a regular solution (condition number ≤ 1 / RCOND)
the path ends there, SUCCESS; else where truncated Gauss-Newton settles onto a
solution at which the Jacobian is numerically rank deficient (σ_min ≤ RCOND σ_max, the truncation
the steps assumed), the path ends SINGULAR, the target's property, as the tracker's own singular
endpoints do; anywhere else it stays a failure.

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


def _newton(residual, derivative, x, params, options, rcond=None):
    """x after at most ITERATIONS (truncated, with ``rcond``) Gauss-Newton steps at ``params``."""
    x = np.array(x, dtype=complex)
    for _ in range(ITERATIONS):
        dx = np.linalg.lstsq(derivative(x, params), residual(x, params), rcond=rcond)[0]
        x -= dx
        if not np.all(np.isfinite(x)):
            break
        if np.abs(dx).max() <= options.final_tol * (1.0 + np.abs(x).max()):
            break
    return x


def settle(
    system: PolynomialSystem, x: np.ndarray, params: np.ndarray, options: TrackerOptions
) -> tuple[np.ndarray, int | None, float, float]:
    """Where a stalled path's last point x (n,) settles at the target ``params``: the point, its
    code and its residual and 2-norm condition number. SUCCESS where Newton converges to a regular
    solution (condition number ≤ 1 / RCOND: a stall is a sign of ill-conditioning, and between
    that and the tracker's cond_max a point on a curve of solutions passes for regular); else
    SINGULAR where
    truncated Gauss-Newton settles on a solution (residual ≤ residual_tol) at which the Jacobian
    is numerically rank deficient (σ_min ≤ RCOND σ_max); None otherwise. A stalled path can be
    far from its end (0.05 to 0.3 from a curve of solutions that it approaches as a power of
    1 − t), so the distance it moves is not bounded; a SUCCESS that another path reached too is a
    duplicate (``mark_duplicates``), a failure."""
    residual, derivative = _evaluators(system)
    start = np.array(x, dtype=complex)
    for rcond in (None, RCOND):
        point = _newton(residual, derivative, start, params, options, rcond)
        scale = max(1.0, float(np.abs(point).max()))
        if not np.all(np.isfinite(point)):
            continue
        res = float(np.abs(residual(point, params)).max())
        if not res <= options.residual_tol * scale:
            continue
        sigma = np.linalg.svd(derivative(point, params), compute_uv=False)
        cond = float(sigma[0] / sigma[-1]) if sigma[-1] > 0 else np.inf
        if rcond is None and cond * RCOND <= 1.0:
            return point, int(ReturnCode.SUCCESS), res, cond
        if rcond is not None and sigma[-1] <= RCOND * sigma[0]:
            return point, int(ReturnCode.SINGULAR), res, cond
    return start, None, np.nan, np.nan


def singular_endgame(
    system: PolynomialSystem,
    x: np.ndarray,
    codes: np.ndarray,
    t: np.ndarray,
    params: np.ndarray,
    options: TrackerOptions,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x (T, S, n), codes (T, S) and the settled paths' residual and condition number ((T, S),
    NaN elsewhere) anew: every stalled path (MIN_STEP, MAX_STEPS, RESIDUAL) whose t (T, S)
    reached 1 - LATE ends where it settles (``settle``) at its target ``params`` (T, p), if it
    does; a system with ``verify`` must also accept the point. A settled SUCCESS may duplicate
    another path's end: the caller marks duplicates again."""
    x, codes = x.copy(), codes.copy()
    residuals, conds = np.full(codes.shape, np.nan), np.full(codes.shape, np.nan)
    late = np.isin(codes, STALLED) & (t >= 1.0 - LATE)
    for target, path in zip(*np.nonzero(late)):
        point, code, res, cond = settle(system, x[target, path], params[target], options)
        if code is not None and system.verify is not None:
            if not system.verify(point[None, None], params[target][None])[0, 0]:
                code = None
        if code is not None:
            x[target, path], codes[target, path] = point, code
            residuals[target, path], conds[target, path] = res, cond
    return x, codes, residuals, conds
