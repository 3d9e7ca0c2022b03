"""Numba predictor-corrector path tracker, batched over (target, start) pairs, parallel over paths.

One compiled tracker serves every system: the homotopy is passed as a first-class function
of signature ``codegen.HOMOTOPY_SIG``. Per step: an RK4 predictor for
dx/dt = -Hx^{-1} Ht (its first stage reuses the corrector's last factorisation), a Newton
corrector (one factorisation, then chord iterations), and a step size chosen from the first
Newton correction (the predictor's error, O(h^5) for RK4). Jacobians whose trailing rows are
the Pythagorean identities are factored by eliminating those rows first. Every endpoint
is Newton-refined at t = 1 and its residual and condition number are re-evaluated there
(a converged path is not trusted on the tracker's word alone).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from enum import IntEnum

import numba
import numpy as np
from numba import prange, types

from .codegen import HOMOTOPY_TYPE


class ReturnCode(IntEnum):
    SUCCESS = 0
    SINGULAR = 1  # reached t = 1, but the Jacobian there is numerically singular
    MIN_STEP = 2  # step size fell below min_step
    MAX_STEPS = 3
    DIVERGED = 4  # non-finite values or |x| beyond max_norm
    RESIDUAL = 5  # refined endpoint still has a large residual ("false success")
    AT_INFINITY = 6  # projective tracking: the homogenising coordinate went to 0
    DUPLICATE = 7  # two paths ended at the same point (path jumping); set by the caller

    def is_success(self) -> bool:
        return self is ReturnCode.SUCCESS

    def is_failure(self) -> bool:
        return self not in (ReturnCode.SUCCESS, ReturnCode.AT_INFINITY)


# plain ints for the compiled code
_SUCCESS, _SINGULAR, _MIN_STEP_HIT, _MAX_STEPS_HIT, _DIVERGED, _RESIDUAL, _AT_INFINITY = range(7)


@dataclass(frozen=True)
class TrackerOptions:
    initial_step: float = 0.5
    min_step: float = 1e-12
    max_step: float = 1.0
    max_steps: int = 400
    predictor_tol: float = 1e-2  # target size of the first Newton correction (relative)
    corrector_tol: float = 1e-5  # a step is accepted when the Newton update is below this
    max_corrector_iters: int = 5  # one factorisation, then cheap chord iterations
    final_tol: float = 1e-13  # endpoint Newton refinement tolerance (relative)
    final_iters: int = 6
    residual_tol: float = 1e-9  # endpoint residual, relative to max(1, |x|)
    cond_max: float = 1e10  # endpoints with a larger condition number are SINGULAR
    max_norm: float = 1e8
    homogeneous_index: int = -1  # >= 0: projective tracking, this coordinate is x0
    infinity_tol: float = 1e-9  # |x0| / |x| below this (late in the path) means AT_INFINITY
    max_growth: float = 2.0  # largest step-size increase after an accepted step

    @classmethod
    def preset(cls, name: str) -> "TrackerOptions":
        return PRESETS[name]

    def tighter(self) -> "TrackerOptions":
        """The retry setting: tolerances x0.1, smaller steps, more of them."""
        return replace(self, predictor_tol=self.predictor_tol * 0.1, corrector_tol=self.corrector_tol * 0.1,
                       initial_step=self.initial_step * 0.1, max_step=self.max_step * 0.5, max_steps=self.max_steps * 4)

    def as_array(self, pairs: int = 0) -> np.ndarray:
        """The options for the compiled code, with the system's pair structure appended."""
        return np.array(list(asdict(self).values()) + [pairs], dtype=np.float64)


PRESETS = {
    "default": TrackerOptions(),
    "fast": TrackerOptions(predictor_tol=3e-2, corrector_tol=1e-4),
    "conservative": TrackerOptions(predictor_tol=1e-5, corrector_tol=1e-8, initial_step=0.05, max_step=0.1,
                                   max_growth=2.0, max_steps=4000),
}

# indices into the options array (the dataclass field order)
(_INIT_STEP, _MIN_STEP, _MAX_STEP, _MAX_STEPS, _PRED_TOL, _CORR_TOL, _CORR_ITERS, _FINAL_TOL, _FINAL_ITERS,
 _RES_TOL, _COND_MAX, _MAX_NORM, _HOM_INDEX, _INF_TOL, _MAX_GROWTH) = range(15)
_PAIRS = 15  # appended by ``options_array``: the Jacobian's pair structure (0: dense)
INFO_FIELDS = ("code", "steps", "t", "residual", "cond")

_jit = dict(cache=True, nogil=True, error_model="numpy", fastmath=False)
# the step's helpers are inlined into the tracker (a numba call passes every array as a
# struct of fields); they carry no signature, so none is compiled on its own
_inline = dict(_jit, inline="always")
# the per-path functions run without reference counting: numba's atomic incref/decref of every
# array passed to a helper or to the homotopy cost more than the arithmetic (2x on the planar IK)
_hot = dict(_jit, _nrt=False)


@numba.njit(**_inline)
def _reciprocal(z):
    """1/z with one real division (numba's complex division is Smith's algorithm: slow here)."""
    r = 1.0 / (z.real * z.real + z.imag * z.imag)
    return complex(z.real * r, -z.imag * r)


def _lu_factor(A, piv, rdiag, n):
    """In-place LU with partial pivoting, reciprocal pivots in ``rdiag``; False on a zero pivot."""
    for k in range(n):
        best, p = -1.0, k
        for i in range(k, n):
            v = abs(A[i, k].real) + abs(A[i, k].imag)
            if v > best:
                best, p = v, i
        piv[k] = p
        if best == 0.0:
            return False
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
        d = A[k, k]
        inv = _reciprocal(d)
        rdiag[k] = inv
        for i in range(k + 1, n):
            m = A[i, k] * inv
            A[i, k] = m
            if m != 0:
                for j in range(k + 1, n):
                    A[i, j] -= m * A[k, j]
    return True


def _lu_solve(LU, piv, rdiag, b, n):
    for k in range(n):
        p = piv[k]
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(n):
        acc = b[i]
        for j in range(i):
            acc -= LU[i, j] * b[j]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= LU[i, j] * b[j]
        b[i] = acc * rdiag[i]


_C1, _C2, _I1 = types.complex128[::1], types.complex128[:, ::1], types.int64[::1]
# dense systems (the start solves) call the LU, the small Schur complement inlines it (inlining
# the dense LU too took 1.6x the compile time, for 3 % on the planar arm)
lu_factor = numba.njit(types.boolean(_C2, _I1, _C1, types.int64), **_hot)(_lu_factor)
lu_solve = numba.njit(types.void(_C2, _I1, _C1, _C1, types.int64), **_hot)(_lu_solve)
_lu_factor_small = numba.njit(**_inline)(_lu_factor)
_lu_solve_small = numba.njit(**_inline)(_lu_solve)

# the linear-algebra state: Jacobian A, Schur complement R, pivots, reciprocal pivots, scratch
_LINALG = (_C2, _C2, _I1, _C1, _C1)


@numba.njit(**_inline)
def factor(A, R, piv, rdiag, n, pairs):
    """Factor the Jacobian A; False when it is singular.

    pairs = 0: dense LU of A in place. pairs = P > 0: the last P rows are c_j^2 + s_j^2 = 1 on
    the unknown pair (2j, 2j+1); each such row eliminates the larger-pivot unknown of its pair,
    and the P x P Schur complement R gets a dense LU: an 8x cheaper factorisation.
    """
    if pairs == 0:
        return lu_factor(A, piv, rdiag, n)
    for j in range(pairs):
        row = pairs + j
        c, s = A[row, 2 * j], A[row, 2 * j + 1]
        if abs(c.real) + abs(c.imag) >= abs(s.real) + abs(s.imag):
            sel, pivot, other = 0, c, s
        else:
            sel, pivot, other = 1, s, c
        if pivot.real == 0.0 and pivot.imag == 0.0:
            return False
        inv = _reciprocal(pivot)
        piv[row] = sel
        rdiag[row] = inv
        ratio = other * inv
        R[row, 0] = ratio
        elim, keep = 2 * j + sel, 2 * j + 1 - sel
        for i in range(pairs):
            R[i, j] = A[i, keep] - A[i, elim] * ratio
    return _lu_factor_small(R, piv, rdiag, pairs)


@numba.njit(**_inline)
def solve(A, R, piv, rdiag, tmp, b, n, pairs):
    """b <- A^{-1} b with the factorisation from ``factor``."""
    if pairs == 0:
        lu_solve(A, piv, rdiag, b, n)
        return
    for j in range(pairs):
        tmp[pairs + j] = b[pairs + j]
    for i in range(pairs):
        acc = b[i]
        for j in range(pairs):
            acc -= A[i, 2 * j + piv[pairs + j]] * (rdiag[pairs + j] * tmp[pairs + j])
        tmp[i] = acc
    _lu_solve_small(R, piv, rdiag, tmp, pairs)
    for j in range(pairs):
        sel = piv[pairs + j]
        kept = tmp[j]
        b[2 * j + 1 - sel] = kept
        b[2 * j + sel] = rdiag[pairs + j] * tmp[pairs + j] - R[pairs + j, 0] * kept


@numba.njit(**_inline)
def _norm(v, n):
    """max_i max(|Re v_i|, |Im v_i|): a norm, cheaper than the modulus."""
    m = 0.0
    for i in range(n):
        a = max(abs(v[i].real), abs(v[i].imag))
        if a > m or a != a:
            m = a
    return m


@numba.njit(**_inline)
def _velocity(hom, x, t, data, pairs, H, Ht, A, R, piv, rdiag, tmp, out):
    """out = dx/dt = -Hx^{-1} Ht at (x, t), leaving Hx factored in (A, R); False if singular."""
    n = x.shape[0]
    hom(x, t, data, H, A, Ht)
    if not factor(A, R, piv, rdiag, n, pairs):
        return False
    for i in range(n):
        out[i] = -Ht[i]
    solve(A, R, piv, rdiag, tmp, out, n, pairs)
    return True


@numba.njit(types.void(HOMOTOPY_TYPE, _C1, _C1, types.float64[::1], types.float64[::1], _C1, _C1, *_LINALG, _C1,
                       _C2), **_hot)
def _refine(hom, x, data, opts, info, H, Ht, A, R, piv, rdiag, tmp, dx, S):
    """Newton at t = 1, then the residual and 1-norm condition number re-evaluated there.

    The condition number takes the last Newton factorisation (within final_tol of x); the
    residual and the Jacobian's norm are evaluated afresh at x (in the scratch matrix S).
    """
    n = x.shape[0]
    pairs = int(opts[_PAIRS])
    factored = False
    for _ in range(int(opts[_FINAL_ITERS])):
        hom(x, 1.0, data, H, A, Ht)
        factored = factor(A, R, piv, rdiag, n, pairs)
        if not factored:
            break
        for i in range(n):
            dx[i] = H[i]
        solve(A, R, piv, rdiag, tmp, dx, n, pairs)
        for i in range(n):
            x[i] -= dx[i]
        if _norm(dx, n) <= opts[_FINAL_TOL] * (1.0 + _norm(x, n)):
            break
    hom(x, 1.0, data, H, S, Ht)
    residual = _norm(H, n)
    anorm = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            col += abs(S[i, j])
        anorm = max(anorm, col)
    if not factored:
        for i in range(n):
            for j in range(n):
                A[i, j] = S[i, j]
        factored = factor(A, R, piv, rdiag, n, pairs)
    cond = np.inf
    if factored:
        inv_norm = 0.0
        for j in range(n):
            for i in range(n):
                dx[i] = 0.0
            dx[j] = 1.0
            solve(A, R, piv, rdiag, tmp, dx, n, pairs)
            col = 0.0
            for i in range(n):
                col += abs(dx[i])
            inv_norm = max(inv_norm, col)
        cond = anorm * inv_norm
    xnorm = _norm(x, n)
    info[3] = residual
    info[4] = cond
    if residual != residual or xnorm != xnorm or xnorm > opts[_MAX_NORM]:
        info[0] = _DIVERGED
    elif cond > opts[_COND_MAX]:
        info[0] = _SINGULAR
    elif residual > opts[_RES_TOL] * max(1.0, xnorm):
        info[0] = _RESIDUAL
    else:
        info[0] = _SUCCESS


@numba.njit(**_inline)
def _rk4(hom, x, t, h, data, pairs, H, Ht, A, R, piv, rdiag, tmp, k1, k2, k3, k4, xp):
    """RK4 for dx/dt = -Hx^{-1} Ht from (t, x), k1 given; the prediction goes to xp."""
    n = x.shape[0]
    for i in range(n):
        xp[i] = x[i] + 0.5 * h * k1[i]
    if not _velocity(hom, xp, t + 0.5 * h, data, pairs, H, Ht, A, R, piv, rdiag, tmp, k2):
        return False
    for i in range(n):
        xp[i] = x[i] + 0.5 * h * k2[i]
    if not _velocity(hom, xp, t + 0.5 * h, data, pairs, H, Ht, A, R, piv, rdiag, tmp, k3):
        return False
    for i in range(n):
        xp[i] = x[i] + h * k3[i]
    if not _velocity(hom, xp, t + h, data, pairs, H, Ht, A, R, piv, rdiag, tmp, k4):
        return False
    for i in range(n):
        xp[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return True


# a worker's scratch, each its own array (views made per call would cost reference counting):
# H, Ht; the Jacobian A, a scratch matrix S, the Schur complement R; pivots and reciprocal
# pivots; k1..k4, the trial point, the Newton update and two scratch vectors
_BUFFERS = (_C1, _C1, _C2, _C2, _C2, _I1, _C1, _C1, _C1, _C1, _C1, _C1, _C1, _C1, _C1)


@numba.njit(types.void(HOMOTOPY_TYPE, types.complex128[::1], types.complex128[::1], types.float64[::1],
                       types.float64[::1], *_BUFFERS), **_hot)
def track_path(hom, x, data, opts, info, H, Ht, A, S, R, piv, rdiag, k1, k2, k3, k4, xp, dx, scratch, tmp):
    """Track one path from t = 0 to 1 in place; ``info`` gets (code, steps, t, residual, cond).

    The buffers are described at ``_BUFFERS``; A holds the Jacobian (or its dense LU).
    """
    n = x.shape[0]
    pairs = int(opts[_PAIRS])
    h = opts[_INIT_STEP]
    min_step, max_step = opts[_MIN_STEP], opts[_MAX_STEP]
    max_steps = int(opts[_MAX_STEPS])
    pred_tol, corr_tol = opts[_PRED_TOL], opts[_CORR_TOL]
    corr_iters = int(opts[_CORR_ITERS])
    hom_index = int(opts[_HOM_INDEX])
    t = 0.0
    steps = 0
    code = -1
    rejected = False
    if not _velocity(hom, x, t, data, pairs, H, Ht, A, R, piv, rdiag, tmp, k1):
        code = _SINGULAR
    while code < 0 and t < 1.0:
        if steps >= max_steps:
            code = _MAX_STEPS_HIT
            break
        if h < min_step:
            code = _MIN_STEP_HIT
            break
        if t + h > 1.0:
            h = 1.0 - t
        steps += 1
        if not _rk4(hom, x, t, h, data, pairs, H, Ht, A, R, piv, rdiag, tmp, k1, k2, k3, k4, xp):
            h *= 0.5
            rejected = True
            continue
        # Newton corrector at t + h: one fresh factorisation, then chord iterations with it
        t1 = t + h
        first = 0.0
        previous = 0.0
        converged = False
        for it in range(corr_iters):
            if it == 0:
                hom(xp, t1, data, H, A, Ht)
                if not factor(A, R, piv, rdiag, n, pairs):
                    break
            else:
                hom(xp, t1, data, H, S, scratch)
            for i in range(n):
                dx[i] = H[i]
            solve(A, R, piv, rdiag, tmp, dx, n, pairs)
            for i in range(n):
                xp[i] -= dx[i]
            size = _norm(dx, n) / (1.0 + _norm(xp, n))
            if size != size:
                break
            if it == 0:
                first = size
            elif size > 0.5 * previous:
                break  # not contracting: the prediction left the basin
            previous = size
            if size < corr_tol:
                converged = True
                break
        if not converged:
            h *= 0.5
            rejected = True
            continue
        # accept; the next k1 reuses the corrector's factorisation (taken within the tolerance)
        t = t1
        for i in range(n):
            x[i] = xp[i]
            k1[i] = -Ht[i]
        solve(A, R, piv, rdiag, tmp, k1, n, pairs)
        xnorm = _norm(x, n)
        if xnorm > opts[_MAX_NORM] or xnorm != xnorm:
            code = _DIVERGED
            break
        if hom_index >= 0 and t > 0.9 and abs(x[hom_index]) < opts[_INF_TOL] * xnorm:
            code = _AT_INFINITY
            break
        # no growth right after a rejection: the error estimate was just wrong at this size
        growth = 1.0 if rejected else opts[_MAX_GROWTH]
        rejected = False
        if first > 0.0:
            h *= min(growth, max(0.5, 0.9 * (pred_tol / first) ** 0.2))
        else:
            h *= growth
        if h > max_step:
            h = max_step
    info[1] = steps
    info[2] = t
    if code >= 0:
        info[0] = code
        info[3] = np.inf
        info[4] = np.inf
        return
    _refine(hom, x, data, opts, info, H, Ht, A, R, piv, rdiag, tmp, dx, S)


@numba.njit(**_inline)
def _buffers(n):
    """One worker's scratch, as listed at ``_BUFFERS``."""
    c = np.complex128
    return (np.empty(n, c), np.empty(n, c), np.empty((n, n), c), np.empty((n, n), c), np.empty((n, n), c),
            np.empty(n, np.int64), np.empty(n, c), np.empty(n, c), np.empty(n, c), np.empty(n, c), np.empty(n, c),
            np.empty(n, c), np.empty(n, c), np.empty(n, c), np.empty(n, c))


@numba.njit(
    types.void(HOMOTOPY_TYPE, types.complex128[:, ::1], types.complex128[:, ::1], types.float64[::1],
               types.complex128[:, ::1], types.float64[:, ::1], types.int64),
    parallel=True, **_jit,
)
def track_batch(hom, starts, data, opts, out_x, out_info, n_chunks):
    """Paths k = target * S + start for every data row (target) and start point.

    Path k starts at ``starts[k % S]`` with homotopy data ``data[k // S]``; results go to
    ``out_x[k]`` and ``out_info[k]``. Each path is computed independently, so the result
    does not depend on the number of threads or chunks.
    """
    n_starts, n = starts.shape
    total = n_starts * data.shape[0]
    n_chunks = min(total, n_chunks)
    for chunk in prange(n_chunks):
        H, Ht, A, S, R, piv, rdiag, k1, k2, k3, k4, xp, dx, scratch, tmp = _buffers(n)
        for k in range(chunk * total // n_chunks, (chunk + 1) * total // n_chunks):
            x = out_x[k]
            s = starts[k % n_starts]
            for i in range(n):
                x[i] = s[i]
            track_path(hom, x, data[k // n_starts], opts, out_info[k], H, Ht, A, S, R, piv, rdiag, k1, k2, k3, k4, xp,
                       dx, scratch, tmp)


@numba.njit(
    types.void(HOMOTOPY_TYPE, types.complex128[:, ::1], types.complex128[:, ::1], types.int64[::1],
               types.float64[::1], types.float64[:, ::1], types.int64),
    parallel=True, **_jit,
)
def refine_batch(hom, x, data, data_row, opts, out_info, n_chunks):
    """Newton-refine points x[k] at t = 1 with homotopy data ``data[data_row[k]]``."""
    total, n = x.shape
    n_chunks = min(total, n_chunks)
    for chunk in prange(n_chunks):
        H, Ht, A, S, R, piv, rdiag, _, _, _, _, _, dx, _, tmp = _buffers(n)
        for k in range(chunk * total // n_chunks, (chunk + 1) * total // n_chunks):
            _refine(hom, x[k], data[data_row[k]], opts, out_info[k], H, Ht, A, R, piv, rdiag, tmp, dx, S)


def chunk_count() -> int:
    """Work chunks per parallel call: enough for load balance, few enough to amortise set-up."""
    return 8 * numba.get_num_threads()


def track(hom, starts: np.ndarray, data: np.ndarray, options: TrackerOptions, pairs: int = 0
          ) -> tuple[np.ndarray, np.ndarray]:
    """Track every start under every data row: returns x (T, S, n) and info (T, S, 5).

    ``pairs``: the number of trailing Pythagorean rows on unknown pairs (``Kernels.pairs``).
    """
    starts = np.ascontiguousarray(starts, dtype=np.complex128)
    data = np.ascontiguousarray(np.atleast_2d(data), dtype=np.complex128)
    n_targets, (n_starts, n) = data.shape[0], starts.shape
    out_x = np.empty((n_targets * n_starts, n), np.complex128)
    out_info = np.empty((n_targets * n_starts, len(INFO_FIELDS)), np.float64)
    if out_x.shape[0]:
        track_batch(hom, starts, data, options.as_array(pairs), out_x, out_info, chunk_count())
    return out_x.reshape(n_targets, n_starts, n), out_info.reshape(n_targets, n_starts, len(INFO_FIELDS))
