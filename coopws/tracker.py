"""Numba predictor-corrector path tracker, batched over (target, start) pairs, parallel over paths.

One compiled tracker serves every system: the homotopy comes as the three generated functions of
``codegen.Homotopy``, passed as first-class function pointers (their straight-line code holds the
system's evaluation, factorisation and solves). Per step: an RK4 predictor for
dx/dt = -Hx^{-1} Ht (its first stage is the velocity the corrector computed with its
factorisation), a Newton corrector (one factorisation, then chord iterations), and a step size
chosen from the first Newton correction (the predictor's error, O(h^5) for RK4). Every endpoint
is Newton-refined at t = 1 and its residual and condition number are re-evaluated there
(a converged path is not trusted on the tracker's word alone).

Where the homotopy has lane steps, ``track`` runs the same tracker over SIMD lanes
(``track_lanes``): LANES paths in lockstep, each with its own t, step and corrector, refilled from
the queue as they end; every path's result is the scalar tracker's, to the bit.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from enum import IntEnum

import numba
import numpy as np
from numba import prange, types

from .codegen import Homotopy
from .kernel_runtime import (CHORD_TYPE, ENDPOINT_TYPE, LANE_TYPE, LANES, NEWTON_TYPE, factorisation_size, lane_get,
                             lane_layout, lane_set)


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

    @staticmethod
    def counts(codes: np.ndarray) -> dict[str, int]:
        """How many endpoints ended with each code, by name."""
        values, counts = np.unique(np.asarray(codes, dtype=np.int64), return_counts=True)
        return {ReturnCode(int(v)).name: int(c) for v, c in zip(values, counts)}


# the codes as plain ints for the compiled code (numba freezes module globals as constants)
_SUCCESS, _SINGULAR, _MIN_STEP_HIT, _MAX_STEPS_HIT, _DIVERGED, _RESIDUAL, _AT_INFINITY = (
    int(c) for c in (ReturnCode.SUCCESS, ReturnCode.SINGULAR, ReturnCode.MIN_STEP, ReturnCode.MAX_STEPS,
                     ReturnCode.DIVERGED, ReturnCode.RESIDUAL, ReturnCode.AT_INFINITY))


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

    def as_array(self) -> np.ndarray:
        """The options for the compiled code."""
        return np.array(list(asdict(self).values()), dtype=np.float64)


PRESETS = {
    "default": TrackerOptions(),
    "fast": TrackerOptions(predictor_tol=3e-2, corrector_tol=1e-4),
    "conservative": TrackerOptions(predictor_tol=1e-5, corrector_tol=1e-8, initial_step=0.05, max_step=0.1,
                                   max_growth=2.0, max_steps=4000),
}

# where each TrackerOptions field sits in ``as_array()``, looked up by name (numba freezes these as constants)
_OPTION_INDEX = {f.name: i for i, f in enumerate(fields(TrackerOptions))}
(_INIT_STEP, _MIN_STEP, _MAX_STEP, _MAX_STEPS, _PRED_TOL, _CORR_TOL, _CORR_ITERS, _FINAL_TOL, _FINAL_ITERS,
 _RES_TOL, _COND_MAX, _MAX_NORM, _HOM_INDEX, _INF_TOL, _MAX_GROWTH) = (
    _OPTION_INDEX[name] for name in ("initial_step", "min_step", "max_step", "max_steps", "predictor_tol",
                                     "corrector_tol", "max_corrector_iters", "final_tol", "final_iters", "residual_tol",
                                     "cond_max", "max_norm", "homogeneous_index", "infinity_tol", "max_growth"))
INFO_FIELDS = ("code", "steps", "t", "residual", "cond")

_jit = dict(cache=True, nogil=True, error_model="numpy", fastmath=False)
# the step's helpers are inlined into the tracker (a numba call passes every array as a
# struct of fields); they carry no signature, so none is compiled on its own
_inline = dict(_jit, inline="always")
# the per-path functions run without reference counting: numba's atomic incref/decref of every
# array passed to a helper or to the homotopy cost more than the arithmetic (2x on the planar IK)
_hot = dict(_jit, _nrt=False)


_C1 = types.complex128[::1]


@numba.njit(**_inline)
def _max_part(m, z):
    """max(m, |Re z|, |Im z|), NaN kept once it appears (``_norm``'s step)."""
    a = max(abs(z.real), abs(z.imag))
    return a if a > m or a != a else m


@numba.njit(**_inline)
def _norm(v, n):
    """max_i max(|Re v_i|, |Im v_i|): a norm, cheaper than the modulus."""
    m = 0.0
    for i in range(n):
        m = _max_part(m, v[i])
    return m


@numba.njit(**_inline)
def _endpoint_code(residual, xnorm, cond, opts, info):
    """info's code, residual and condition number for a refined endpoint."""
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


@numba.njit(types.void(ENDPOINT_TYPE, _C1, _C1, types.float64[::1], types.float64[::1], _C1, _C1), **_hot)
def _judge_endpoint(endpoint, x, data, opts, info, H, F):
    """The residual and 1-norm condition number of a refined endpoint, evaluated afresh there, and its code."""
    n = x.shape[0]
    cond = endpoint(x, 1.0, data, H, F)
    _endpoint_code(_norm(H, n), _norm(x, n), cond, opts, info)


@numba.njit(types.void(NEWTON_TYPE, ENDPOINT_TYPE, _C1, _C1, types.float64[::1], types.float64[::1], _C1, _C1, _C1),
           **_hot)
def _refine(newton, endpoint, x, data, opts, info, H, vel, F):
    """Newton at t = 1, then the endpoint judged (``_judge_endpoint``)."""
    for _ in range(int(opts[_FINAL_ITERS])):
        size = newton(x, 1.0, data, vel, F, True)
        if size < 0.0 or size <= opts[_FINAL_TOL]:
            break
    _judge_endpoint(endpoint, x, data, opts, info, H, F)


@numba.njit(**_inline)
def _rk4(newton, x, t, h, data, k1, k2, k3, k4, xp, F):
    """RK4 for dx/dt = -Hx^{-1} Ht from (t, x), k1 given; the prediction goes to xp."""
    n = x.shape[0]
    for i in range(n):
        xp[i] = x[i] + 0.5 * h * k1[i]
    if newton(xp, t + 0.5 * h, data, k2, F, False) < 0.0:
        return False
    for i in range(n):
        xp[i] = x[i] + 0.5 * h * k2[i]
    if newton(xp, t + 0.5 * h, data, k3, F, False) < 0.0:
        return False
    for i in range(n):
        xp[i] = x[i] + h * k3[i]
    if newton(xp, t + h, data, k4, F, False) < 0.0:
        return False
    for i in range(n):
        xp[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return True


@numba.njit(**_inline)
def _step_bounds(opts):
    """The first correction's ratios beyond which the step factor's clamp decides (see ``_next_step``)."""
    # the step factor 0.9 (pred_tol / first)^(1/5) is clamped to [0.5, growth]: beyond these ratios
    # (a hair outside, so the clamp would decide anyway) it needs no pow, a tenth of a step's time
    low = (0.5 / 0.9) ** 5 * (1.0 - 1e-9)
    return low, (opts[_MAX_GROWTH] / 0.9) ** 5 * (1.0 + 1e-9), (1.0 / 0.9) ** 5 * (1.0 + 1e-9)


@numba.njit(**_inline)
def _next_step(h, first, rejected, opts, bounds):
    """The step after an accepted one whose first Newton correction had size ``first``."""
    low, high_grow, high_stay = bounds
    # no growth right after a rejection: the error estimate was just wrong at this size
    growth, high = (1.0, high_stay) if rejected else (opts[_MAX_GROWTH], high_grow)
    ratio = opts[_PRED_TOL] / first if first > 0.0 else np.inf
    if ratio >= high:
        h *= growth
    elif ratio <= low:
        h *= 0.5
    else:
        h *= min(growth, max(0.5, 0.9 * ratio ** 0.2))
    return min(h, opts[_MAX_STEP])


# the generated functions of one homotopy (``codegen.Homotopy``)
_HOMOTOPY = (NEWTON_TYPE, CHORD_TYPE, ENDPOINT_TYPE)
# a worker's scratch, each its own array (views made per call would cost reference counting):
# k1..k4, the trial point (corrected in place), the next k1, H at the endpoint, the factorisation F
_BUFFERS = (_C1,) * 8


@numba.njit(types.void(*_HOMOTOPY, _C1, _C1, types.float64[::1], types.float64[::1], *_BUFFERS), **_hot)
def track_path(newton, chord, endpoint, x, data, opts, info, k1, k2, k3, k4, xp, k_next, H, F):
    """Track one path from t = 0 to 1 in place; ``info`` gets (code, steps, t, residual, cond).

    The buffers are described at ``_BUFFERS``.
    """
    n = x.shape[0]
    h = opts[_INIT_STEP]
    min_step = opts[_MIN_STEP]
    max_steps = int(opts[_MAX_STEPS])
    corr_tol = opts[_CORR_TOL]
    corr_iters = int(opts[_CORR_ITERS])
    hom_index = int(opts[_HOM_INDEX])
    bounds = _step_bounds(opts)
    t = 0.0
    steps = 0
    code = -1
    rejected = False
    if newton(x, t, data, k1, F, False) < 0.0:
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
        if not _rk4(newton, x, t, h, data, k1, k2, k3, k4, xp, F):
            h *= 0.5
            rejected = True
            continue
        # Newton corrector at t + h: one fresh factorisation (which also gives the next k1), then
        # chord iterations with it
        t1 = t + h
        first = 0.0
        previous = 0.0
        converged = False
        for it in range(corr_iters):
            if it == 0:
                size = newton(xp, t1, data, k_next, F, True)
                if size < 0.0:
                    break
            else:
                size = chord(xp, t1, data, F)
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
        # accept; the next k1 is the velocity at the prediction (taken within the tolerance)
        t = t1
        for i in range(n):
            x[i] = xp[i]
            k1[i] = k_next[i]
        xnorm = _norm(x, n)
        if xnorm > opts[_MAX_NORM] or xnorm != xnorm:
            code = _DIVERGED
            break
        if hom_index >= 0 and t > 0.9 and abs(x[hom_index]) < opts[_INF_TOL] * xnorm:
            code = _AT_INFINITY
            break
        h = _next_step(h, first, rejected, opts, bounds)
        rejected = False
    info[1] = steps
    info[2] = t
    if code >= 0:
        info[0] = code
        info[3] = np.inf
        info[4] = np.inf
        return
    _refine(newton, endpoint, x, data, opts, info, H, k_next, F)


@numba.njit(**_inline)
def _buffers(n):
    """One worker's scratch, as listed at ``_BUFFERS``."""
    c = np.complex128
    return (np.empty(n, c), np.empty(n, c), np.empty(n, c), np.empty(n, c), np.empty(n, c), np.empty(n, c),
            np.empty(n, c), np.empty(factorisation_size(n), c))


@numba.njit(
    types.void(*_HOMOTOPY, types.complex128[:, ::1], types.complex128[:, ::1], types.float64[::1],
               types.complex128[:, ::1], types.float64[:, ::1], types.int64),
    parallel=True, **_jit,
)
def track_batch(newton, chord, endpoint, starts, data, opts, out_x, out_info, n_chunks):
    """Paths k = target * S + start for every data row (target) and start point.

    Path k starts at ``starts[k % S]`` with homotopy data ``data[k // S]``; results go to
    ``out_x[k]`` and ``out_info[k]``. Each path is computed independently, so the result
    does not depend on the number of threads or chunks.
    """
    n_starts, n = starts.shape
    total = n_starts * data.shape[0]
    n_chunks = min(total, n_chunks)
    for chunk in prange(n_chunks):
        k1, k2, k3, k4, xp, k_next, H, F = _buffers(n)
        for k in range(chunk * total // n_chunks, (chunk + 1) * total // n_chunks):
            x = out_x[k]
            s = starts[k % n_starts]
            for i in range(n):
                x[i] = s[i]
            track_path(newton, chord, endpoint, x, data[k // n_starts], opts, out_info[k], k1, k2, k3, k4, xp, k_next,
                       H, F)


@numba.njit(
    types.void(NEWTON_TYPE, ENDPOINT_TYPE, types.complex128[:, ::1], types.complex128[:, ::1], types.int64[::1],
               types.float64[::1], types.float64[:, ::1], types.int64),
    parallel=True, **_jit,
)
def refine_batch(newton, endpoint, x, data, data_row, opts, out_info, n_chunks):
    """Newton-refine points x[k] at t = 1 with homotopy data ``data[data_row[k]]``."""
    total, n = x.shape
    n_chunks = min(total, n_chunks)
    for chunk in prange(n_chunks):
        _, _, _, _, _, vel, H, F = _buffers(n)
        for k in range(chunk * total // n_chunks, (chunk + 1) * total // n_chunks):
            _refine(newton, endpoint, x[k], data[data_row[k]], opts, out_info[k], H, vel, F)


# --- The tracker over SIMD lanes: LANES paths in lockstep, each with its own t, h, step count and
# corrector, the generated lane steps computing all of them at once; a lane whose path has ended
# is refilled from the chunk's queue. Per path it does what ``track_path`` does, operation for
# operation, so a path's result does not depend on which lane, chunk or batch it ran in.

# the per-lane state, ``state[row, lane]`` (flags as 1.0 / 0.0)
(_LANE_PATH, _LANE_T, _LANE_H, _LANE_STEPS, _LANE_REJECTED, _LANE_ACTIVE, _LANE_OK, _LANE_ITERATING,
 _LANE_CONVERGED, _LANE_FIRST, _LANE_PREVIOUS) = range(11)
_LANE_STATE_ROWS = 11
# the lanes' points and RK4 stages k1..k3 in Y[(q * n + i) * LANES + l] (k4 is the block's velocity)
_Y_X, _Y_K1, _Y_K2, _Y_K3 = range(4)
# the lane steps (``codegen.LaneSteps``), then the scalar newton for each path's first velocity
_LANE_HOMOTOPY = (LANE_TYPE, LANE_TYPE, LANE_TYPE, LANE_TYPE, NEWTON_TYPE)
# a worker's lane scratch (``_lane_buffers``): B, Y, the state, the refinement's block R and pending
# paths, the scalar velocity and F of a path's first step
_LANE_BUFFERS = (types.float64[::1], _C1, types.float64[:, ::1], types.float64[::1], types.int64[::1], _C1, _C1)


# the lanes' rare events (a path starts, ends, is refined) are compiled once each, not inlined at
# every call site: the tracker's compile time
_ARRAYS = (types.complex128[:, ::1], types.complex128[:, ::1], types.float64[::1], types.complex128[:, ::1], types.float64[:, ::1])  # starts, data, opts, out_x, out_info


@numba.njit(types.int64(types.int64, types.int64, types.int64, NEWTON_TYPE, *_ARRAYS, types.float64[::1], _C1, types.float64[:, ::1], _C1, _C1), **_hot)
def _lane_refill(lane, queue, hi, newton, starts, data, opts, out_x, out_info, B, Y, state, v1, F1):
    """Give ``lane`` the next path of the queue [queue, hi) whose start is regular (the others end
    SINGULAR at once, as in ``track_path``); returns the queue's new head."""
    n_starts, n = starts.shape
    row_data = lane_layout(n, data.shape[1])[2]
    while queue < hi:
        k = queue
        queue += 1
        x, s, path_data = out_x[k], starts[k % n_starts], data[k // n_starts]
        for i in range(n):
            x[i] = s[i]
        if newton(x, 0.0, path_data, v1, F1, False) < 0.0:
            info = out_info[k]
            info[0], info[1], info[2], info[3], info[4] = _SINGULAR, 0.0, 0.0, np.inf, np.inf
            continue
        for i in range(n):
            Y[(_Y_X * n + i) * LANES + lane] = x[i]
            Y[(_Y_K1 * n + i) * LANES + lane] = v1[i]
        for j in range(data.shape[1]):
            lane_set(B, row_data + j, lane, path_data[j])
        state[_LANE_PATH, lane] = k
        state[_LANE_T, lane] = 0.0
        state[_LANE_H, lane] = opts[_INIT_STEP]
        state[_LANE_STEPS, lane] = 0.0
        state[_LANE_REJECTED, lane] = 0.0
        return queue
    state[_LANE_PATH, lane] = -1.0
    return queue


@numba.njit(types.void(LANE_TYPE, LANE_TYPE, types.int64[::1], types.int64, *_ARRAYS, types.float64[::1]), **_hot)
def _lanes_refine(lane_newton, lane_endpoint, pending, count, starts, data, opts, out_x, out_info, R):
    """``_refine`` for the paths ``pending[:count]`` in the lanes of the block R: Newton at t = 1 in
    lockstep, a lane masked once its own iteration stops; then every endpoint judged at once."""
    n_starts, n = starts.shape
    ndata = data.shape[1]
    row_x, row_t, row_data, row_h, _, row_out, row_mask, _ = lane_layout(n, ndata)
    for p in range(LANES):
        R[2 * row_mask * LANES + p] = 1.0 if p < count else 0.0
        R[2 * row_t * LANES + p] = 1.0
    for p in range(count):
        k = pending[p]
        x, path_data = out_x[k], data[k // n_starts]
        for i in range(n):
            lane_set(R, row_x + i, p, x[i])
        for j in range(ndata):
            lane_set(R, row_data + j, p, path_data[j])
    for _ in range(int(opts[_FINAL_ITERS])):
        going = False
        for p in range(count):
            going = going or R[2 * row_mask * LANES + p] != 0.0
        if not going:
            break
        lane_newton(R)
        for p in range(count):
            size = R[2 * row_out * LANES + p]
            if size < 0.0 or size <= opts[_FINAL_TOL]:
                R[2 * row_mask * LANES + p] = 0.0
    lane_endpoint(R)  # H in the velocity rows, the condition number in the result row
    for p in range(count):
        k = pending[p]
        x = out_x[k]
        residual, xnorm = 0.0, 0.0
        for i in range(n):
            x[i] = lane_get(R, row_x + i, p)
            residual = _max_part(residual, lane_get(R, row_h + i, p))
            xnorm = _max_part(xnorm, x[i])
        _endpoint_code(residual, xnorm, R[2 * row_out * LANES + p], opts, out_info[k])


@numba.njit(types.int64(types.int64, types.int64, types.int64[::1], types.int64, LANE_TYPE, LANE_TYPE, *_ARRAYS, _C1,
                        types.float64[:, ::1], types.float64[::1]), **_hot)
def _lane_finish(lane, code, pending, count, lane_newton, lane_endpoint, starts, data, opts, out_x, out_info, Y, state,
                 R):
    """Write the lane's path out: its last point and (code, steps, t); unless ``code`` says how it
    failed, it joins the ``count`` paths pending refinement, refined LANES at a time. Returns the
    new count."""
    n_starts, n = starts.shape
    k = int(state[_LANE_PATH, lane])
    x, info = out_x[k], out_info[k]
    for i in range(n):
        x[i] = Y[(_Y_X * n + i) * LANES + lane]
    info[1] = state[_LANE_STEPS, lane]
    info[2] = state[_LANE_T, lane]
    if code >= 0:
        info[0], info[3], info[4] = code, np.inf, np.inf
        return count
    pending[count] = k
    if count + 1 < LANES:
        return count + 1
    _lanes_refine(lane_newton, lane_endpoint, pending, LANES, starts, data, opts, out_x, out_info, R)
    return 0


@numba.njit(**_inline)
def _lane_predict(lane_velocity, B, Y, state, n, ndata):
    """RK4 from each lane's (t, x) over its h into the block's trial point; _LANE_OK: no stage was singular."""
    row_x, row_t, _, row_v, _, row_out, _, _ = lane_layout(n, ndata)
    for l in range(LANES):
        h = state[_LANE_H, l]
        B[2 * row_t * LANES + l] = state[_LANE_T, l] + 0.5 * h
        for i in range(n):
            lane_set(B, row_x + i, l, Y[(_Y_X * n + i) * LANES + l] + 0.5 * h * Y[(_Y_K1 * n + i) * LANES + l])
    lane_velocity(B)
    for l in range(LANES):
        h = state[_LANE_H, l]
        state[_LANE_OK, l] = 1.0 if B[2 * row_out * LANES + l] >= 0.0 else 0.0
        for i in range(n):
            k2 = lane_get(B, row_v + i, l)
            Y[(_Y_K2 * n + i) * LANES + l] = k2
            lane_set(B, row_x + i, l, Y[(_Y_X * n + i) * LANES + l] + 0.5 * h * k2)
    lane_velocity(B)
    for l in range(LANES):
        h = state[_LANE_H, l]
        if B[2 * row_out * LANES + l] < 0.0:
            state[_LANE_OK, l] = 0.0
        B[2 * row_t * LANES + l] = state[_LANE_T, l] + h
        for i in range(n):
            k3 = lane_get(B, row_v + i, l)
            Y[(_Y_K3 * n + i) * LANES + l] = k3
            lane_set(B, row_x + i, l, Y[(_Y_X * n + i) * LANES + l] + h * k3)
    lane_velocity(B)
    for l in range(LANES):
        h = state[_LANE_H, l]
        if B[2 * row_out * LANES + l] < 0.0:
            state[_LANE_OK, l] = 0.0
        for i in range(n):
            k1, k2 = Y[(_Y_K1 * n + i) * LANES + l], Y[(_Y_K2 * n + i) * LANES + l]
            k3, k4 = Y[(_Y_K3 * n + i) * LANES + l], lane_get(B, row_v + i, l)
            lane_set(B, row_x + i, l, Y[(_Y_X * n + i) * LANES + l] + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4))


@numba.njit(**_inline)
def _lane_judge(B, state, row_out, corr_tol, first):
    """Read each iterating lane's correction size (after newton if ``first``, else after chord), as
    ``track_path``'s corrector does: stop it on failure or convergence; True while any lane goes on."""
    going = False
    for l in range(LANES):
        if state[_LANE_ITERATING, l] == 0.0:
            continue
        size = B[2 * row_out * LANES + l]
        # singular or NaN; after chord, also not contracting (the prediction left the basin)
        if size != size or (size < 0.0 if first else size > 0.5 * state[_LANE_PREVIOUS, l]):
            state[_LANE_ITERATING, l] = 0.0
            continue
        if first:
            state[_LANE_FIRST, l] = size
        state[_LANE_PREVIOUS, l] = size
        if size < corr_tol:
            state[_LANE_CONVERGED, l] = 1.0
            state[_LANE_ITERATING, l] = 0.0
        else:
            going = True
    return going


@numba.njit(**_inline)
def _lane_correct(lane_newton, lane_chord, B, state, opts, n, ndata):
    """The Newton corrector at t + h in every lane whose prediction held (one factorisation, then
    chord iterations while any lane still iterates; a lane that stopped is masked); sets
    _LANE_CONVERGED and _LANE_FIRST (the first correction's size)."""
    row_out, row_mask = lane_layout(n, ndata)[5:7]
    for l in range(LANES):
        going = state[_LANE_ACTIVE, l] != 0.0 and state[_LANE_OK, l] != 0.0
        state[_LANE_ITERATING, l] = 1.0 if going else 0.0
        state[_LANE_CONVERGED, l] = 0.0
        state[_LANE_FIRST, l] = 0.0
        B[2 * row_mask * LANES + l] = state[_LANE_ITERATING, l]
    lane_newton(B)
    iterating = _lane_judge(B, state, row_out, opts[_CORR_TOL], True)
    for _ in range(1, int(opts[_CORR_ITERS])):
        if not iterating:
            break
        for l in range(LANES):
            B[2 * row_mask * LANES + l] = state[_LANE_ITERATING, l]
        lane_chord(B)
        iterating = _lane_judge(B, state, row_out, opts[_CORR_TOL], False)


@numba.njit(**_inline)
def _lane_accept(lane, B, Y, state, opts, bounds, n, ndata):
    """Take the lane's corrected point and velocity at t + h and choose its next step as
    ``track_path`` does; returns a failure code, or -1 (the path goes on, or reached t = 1)."""
    row_x, row_t, _, row_v = lane_layout(n, ndata)[:4]
    t = B[2 * row_t * LANES + lane]
    state[_LANE_T, lane] = t
    xnorm = 0.0
    for i in range(n):
        x = lane_get(B, row_x + i, lane)
        Y[(_Y_X * n + i) * LANES + lane] = x
        Y[(_Y_K1 * n + i) * LANES + lane] = lane_get(B, row_v + i, lane)
        a = max(abs(x.real), abs(x.imag))
        if a > xnorm or a != a:
            xnorm = a
    if xnorm > opts[_MAX_NORM] or xnorm != xnorm:
        return _DIVERGED
    hom_index = int(opts[_HOM_INDEX])
    if hom_index >= 0 and t > 0.9 and abs(Y[(_Y_X * n + hom_index) * LANES + lane]) < opts[_INF_TOL] * xnorm:
        return _AT_INFINITY
    state[_LANE_H, lane] = _next_step(state[_LANE_H, lane], state[_LANE_FIRST, lane],
                                      state[_LANE_REJECTED, lane] != 0.0, opts, bounds)
    state[_LANE_REJECTED, lane] = 0.0
    return -1


_TRACK_LANES_SIG = types.void(*_LANE_HOMOTOPY, *_ARRAYS, types.int64, types.int64, *_LANE_BUFFERS)


@numba.njit(_TRACK_LANES_SIG, **_hot)
def track_lanes(lane_velocity, lane_newton, lane_chord, lane_endpoint, newton, starts, data, opts, out_x, out_info, lo,
                hi, B, Y, state, R, pending, v1, F1):
    """Track paths lo..hi-1 of ``track_batch``'s numbering, LANES at a time (buffers: ``_lane_buffers``)."""
    n, ndata = starts.shape[1], data.shape[1]
    max_steps, min_step = opts[_MAX_STEPS], opts[_MIN_STEP]
    bounds = _step_bounds(opts)
    queue = lo
    count = 0
    for lane in range(LANES):
        queue = _lane_refill(lane, queue, hi, newton, starts, data, opts, out_x, out_info, B, Y, state, v1, F1)
    while True:
        live = False
        for lane in range(LANES):
            while state[_LANE_PATH, lane] >= 0.0:  # a path may end at its step limits: refill the lane
                code = _MAX_STEPS_HIT if state[_LANE_STEPS, lane] >= max_steps else (
                    _MIN_STEP_HIT if state[_LANE_H, lane] < min_step else -1)
                if code < 0:
                    break
                count = _lane_finish(lane, code, pending, count, lane_newton, lane_endpoint, starts, data, opts,
                                     out_x, out_info, Y, state, R)
                queue = _lane_refill(lane, queue, hi, newton, starts, data, opts, out_x, out_info, B, Y, state, v1, F1)
            active = state[_LANE_PATH, lane] >= 0.0
            state[_LANE_ACTIVE, lane] = 1.0 if active else 0.0
            if active:
                live = True
                if state[_LANE_T, lane] + state[_LANE_H, lane] > 1.0:
                    state[_LANE_H, lane] = 1.0 - state[_LANE_T, lane]
                state[_LANE_STEPS, lane] += 1.0
        if not live:
            _lanes_refine(lane_newton, lane_endpoint, pending, count, starts, data, opts, out_x, out_info, R)
            return
        _lane_predict(lane_velocity, B, Y, state, n, ndata)
        _lane_correct(lane_newton, lane_chord, B, state, opts, n, ndata)
        for lane in range(LANES):
            if state[_LANE_ACTIVE, lane] == 0.0:
                continue
            if state[_LANE_CONVERGED, lane] == 0.0:
                state[_LANE_H, lane] *= 0.5
                state[_LANE_REJECTED, lane] = 1.0
                continue
            code = _lane_accept(lane, B, Y, state, opts, bounds, n, ndata)
            if code >= 0 or state[_LANE_T, lane] >= 1.0:
                count = _lane_finish(lane, code, pending, count, lane_newton, lane_endpoint, starts, data, opts,
                                     out_x, out_info, Y, state, R)
                queue = _lane_refill(lane, queue, hi, newton, starts, data, opts, out_x, out_info, B, Y, state, v1, F1)


@numba.njit(**_inline)
def _lane_buffers(n, ndata):
    """One worker's lane block B (``lane_layout``), Y (``_Y_X``..), the lane state, the refinement's
    lane block R and its pending paths, and the scalar scratch of a path's first velocity."""
    c = np.complex128
    block = 2 * lane_layout(n, ndata)[7] * LANES
    return (_aligned_zeros(block), np.zeros(4 * n * LANES, c), np.zeros((_LANE_STATE_ROWS, LANES)),
            _aligned_zeros(block), np.zeros(LANES, np.int64), np.empty(n, c), np.empty(factorisation_size(n), c))


@numba.njit(**_inline)
def _aligned_zeros(size):
    """Zeros whose first element starts a 64-byte cache line, so that every lane-block row (LANES
    doubles) is one line: an allocation's own alignment varies, and rows split across lines made
    the lane steps up to a third slower from one run to the next."""
    buffer = np.zeros(size + 8)
    skip = ((64 - buffer.ctypes.data % 64) % 64) // 8
    return buffer[skip:skip + size]


@numba.njit(types.void(types.FunctionType(_TRACK_LANES_SIG), *_LANE_HOMOTOPY, *_ARRAYS, types.int64), parallel=True,
            **_jit)
def _track_lanes_batch(track_lanes, lane_velocity, lane_newton, lane_chord, lane_endpoint, newton, starts, data, opts,
                       out_x, out_info, n_chunks):
    """``track_batch`` over lanes: the same paths, numbering and results. ``track_lanes`` comes as a
    function pointer, so that it is compiled once and not again inside this parallel loop."""
    n_starts, n = starts.shape
    total = n_starts * data.shape[0]
    n_chunks = min(total, n_chunks)
    for chunk in prange(n_chunks):
        B, Y, state, R, pending, v1, F1 = _lane_buffers(n, data.shape[1])
        track_lanes(lane_velocity, lane_newton, lane_chord, lane_endpoint, newton, starts, data, opts, out_x, out_info,
                    chunk * total // n_chunks, (chunk + 1) * total // n_chunks, B, Y, state, R, pending, v1, F1)


def track_lanes_batch(lane_velocity, lane_newton, lane_chord, lane_endpoint, newton, starts, data, opts, out_x, out_info,
                      n_chunks):
    """``track_batch`` over lanes (``track_lanes``), paths numbered and results given as there."""
    _track_lanes_batch(track_lanes, lane_velocity, lane_newton, lane_chord, lane_endpoint, newton, starts, data, opts,
                       out_x, out_info, n_chunks)


def chunk_count() -> int:
    """Work chunks per parallel call: enough for load balance, few enough to amortise set-up."""
    return 8 * numba.get_num_threads()


def track(homotopy: Homotopy, starts: np.ndarray, data: np.ndarray, options: TrackerOptions
          ) -> tuple[np.ndarray, np.ndarray]:
    """Track every start under every data row: returns x (T, S, n) and info (T, S, 5)."""
    starts = np.ascontiguousarray(starts, dtype=np.complex128)
    data = np.ascontiguousarray(np.atleast_2d(data), dtype=np.complex128)
    n_targets, (n_starts, n) = data.shape[0], starts.shape
    out_x = np.empty((n_targets * n_starts, n), np.complex128)
    out_info = np.empty((n_targets * n_starts, len(INFO_FIELDS)), np.float64)
    if out_x.shape[0] and homotopy.lanes is not None and options.homogeneous_index < 0:
        track_lanes_batch(*homotopy.lanes, homotopy.newton, starts, data, options.as_array(), out_x, out_info,
                          chunk_count())
    elif out_x.shape[0]:
        track_batch(homotopy.newton, homotopy.chord, homotopy.endpoint, starts, data, options.as_array(), out_x,
                    out_info, chunk_count())
    return out_x.reshape(n_targets, n_starts, n), out_info.reshape(n_targets, n_starts, len(INFO_FIELDS))
