"""The tracker over SIMD lanes: LANES paths in lockstep, each with its own t, h, step count and
corrector, the generated lane steps (``kernels.LaneSteps``) computing all of them at once; a lane
whose path has ended is refilled from the chunk's queue, and ended paths are refined LANES at a
time. Per path it does what ``tracker.track_path`` does, operation for operation, so a path's
result does not depend on which lane, chunk or batch it ran in (tests/test_lanes.py).
"""

# size: one compiled tracker whose pieces mirror tracker.py's one for one; apart they could drift

from __future__ import annotations

import numba
import numpy as np
from numba import types

from .kernel_runtime import (
    LANE_TYPE,
    LANES,
    lane_get,
    lane_layout,
    lane_set,
)
from .tracker import (
    _AT_INFINITY,
    _C1,
    _CORR_ITERS,
    _CORR_TOL,
    _DIVERGED,
    _FINAL_ITERS,
    _FINAL_TOL,
    _HOM_INDEX,
    _INF_TOL,
    _INIT_STEP,
    _MAX_NORM,
    _MAX_STEPS,
    _MAX_STEPS_HIT,
    _MIN_STEP,
    _MIN_STEP_HIT,
    _SINGULAR,
    _at_infinity,
    _endpoint_code,
    _growth,
    _hot,
    _inline,
    _jit,
    _max_part,
    _next_step,
    _step_bounds,
)

# the per-lane state, ``state[row, lane]`` (flags as 1.0 / 0.0)
(
    _LANE_PATH,
    _LANE_T,
    _LANE_H,
    _LANE_STEPS,
    _LANE_REJECTED,
    _LANE_ACTIVE,
    _LANE_OK,
    _LANE_ITERATING,
    _LANE_CONVERGED,
    _LANE_FIRST,
    _LANE_PREVIOUS,
    # the growth test's history (``tracker._growth``): s_c, n_c, rate, s_run, streak
    _LANE_GROWTH_S,
    _LANE_GROWTH_N,
    _LANE_GROWTH_RATE,
    _LANE_GROWTH_RUN,
    _LANE_GROWTH_STREAK,
) = range(16)
_LANE_STATE_ROWS = 16
# the lanes' points and RK4 stages k1..k3 in Y[(q * n + i) * LANES + l] (k4 is the block's velocity)
_Y_X, _Y_K1, _Y_K2, _Y_K3 = range(4)
# the lane steps (``kernels.LaneSteps``)
_LANE_HOMOTOPY = (LANE_TYPE, LANE_TYPE, LANE_TYPE, LANE_TYPE)
# paths whose first velocity (at t = 0) is computed ahead, LANES at a time (``_first_velocities``)
_WINDOW = 64
# a worker's lane scratch (``_lane_buffers``): B, Y, the state, the refinement's block R and pending
# paths, the window's first velocities, their results and the window's first path
_LANE_BUFFERS = (
    types.float64[::1],
    _C1,
    types.float64[:, ::1],
    types.float64[::1],
    types.int64[::1],
    types.complex128[:, ::1],
    types.float64[::1],
    types.int64[::1],
)
# starts, data, opts, out_x, out_info
_ARRAYS = (
    types.complex128[:, ::1],
    types.complex128[:, ::1],
    types.float64[::1],
    types.complex128[:, ::1],
    types.float64[:, ::1],
)


@numba.njit(
    types.void(
        LANE_TYPE,
        types.int64,
        types.int64,
        *_ARRAYS[:2],
        types.float64[::1],
        types.complex128[:, ::1],
        types.float64[::1],
    ),
    **_hot,
)
def _first_velocities(lane_velocity, first, hi, starts, data, R, V, V_ok):
    """The velocity at t = 0 of paths first .. first + _WINDOW - 1 (at most hi - 1), LANES at a
    time in the lane block R, into V and V_ok (the step's result: < 0 where the start is singular):
    what ``track_path``'s first newton computes, with the same operations, at a lane block's cost
    rather than one scalar step's per path (and no scalar step to compile)."""
    n_starts, n = starts.shape
    row_x, row_t, row_data, row_v, _, row_out, _, _ = lane_layout(n, data.shape[1])
    last = min(first + _WINDOW, hi)
    for block in range(first, last, LANES):
        count = min(LANES, last - block)
        for p in range(LANES):
            k = block + min(p, count - 1)  # spare lanes repeat a path: finite values
            s, path_data = starts[k % n_starts], data[k // n_starts]
            R[2 * row_t * LANES + p] = 0.0
            for i in range(n):
                lane_set(R, row_x + i, p, s[i])
            for j in range(data.shape[1]):
                lane_set(R, row_data + j, p, path_data[j])
        lane_velocity(R)
        for p in range(count):
            w = block + p - first
            V_ok[w] = R[2 * row_out * LANES + p]
            for i in range(n):
                V[w, i] = lane_get(R, row_v + i, p)


# the lanes' rare events (a path starts, ends, is refined) are compiled once each, not inlined at
# every call site: the tracker's compile time
@numba.njit(
    types.int64(
        types.int64,
        types.int64,
        types.int64,
        LANE_TYPE,
        *_ARRAYS,
        types.float64[::1],
        _C1,
        types.float64[:, ::1],
        types.float64[::1],
        *_LANE_BUFFERS[5:],
    ),
    **_hot,
)
def _lane_refill(
    lane,
    queue,
    hi,
    lane_velocity,
    starts,
    data,
    opts,
    out_x,
    out_info,
    B,
    Y,
    state,
    R,
    V,
    V_ok,
    window,
):
    """Give ``lane`` the next path of the queue [queue, hi) whose start is regular (the others end
    SINGULAR at once, as in ``track_path``); returns the queue's new head."""
    n_starts, n = starts.shape
    row_data = lane_layout(n, data.shape[1])[2]
    while queue < hi:
        k = queue
        queue += 1
        if k >= window[0] + _WINDOW:
            window[0] = k
            _first_velocities(lane_velocity, k, hi, starts, data, R, V, V_ok)
        w = k - window[0]
        x, s, path_data = out_x[k], starts[k % n_starts], data[k // n_starts]
        xnorm = 0.0
        for i in range(n):
            x[i] = s[i]
            xnorm = _max_part(xnorm, x[i])
        state[_LANE_GROWTH_S, lane], state[_LANE_GROWTH_N, lane] = 1.0, max(1.0, xnorm)
        state[_LANE_GROWTH_RATE, lane], state[_LANE_GROWTH_RUN, lane] = 0.0, 1.0
        state[_LANE_GROWTH_STREAK, lane] = 0.0
        if V_ok[w] < 0.0:
            info = out_info[k]
            info[0], info[1], info[2], info[3], info[4] = _SINGULAR, 0.0, 0.0, np.inf, np.inf
            continue
        for i in range(n):
            Y[(_Y_X * n + i) * LANES + lane] = x[i]
            Y[(_Y_K1 * n + i) * LANES + lane] = V[w, i]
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


@numba.njit(
    types.void(LANE_TYPE, LANE_TYPE, types.int64[::1], types.int64, *_ARRAYS, types.float64[::1]),
    **_hot,
)
def _lanes_refine(
    lane_newton, lane_endpoint, pending, count, starts, data, opts, out_x, out_info, R
):
    """``_refine`` for the paths ``pending[:count]`` in the lanes of the block R: Newton at t = 1 in
    lockstep, a lane masked once its own iteration stops; then every endpoint judged at once."""
    n_starts, n = starts.shape
    ndata = data.shape[1]
    row_x, row_t, row_data, row_H, _, row_out, row_mask, _ = lane_layout(n, ndata)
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
            residual = _max_part(residual, lane_get(R, row_H + i, p))
            xnorm = _max_part(xnorm, x[i])
        _endpoint_code(residual, xnorm, R[2 * row_out * LANES + p], opts, out_info[k])


@numba.njit(
    types.int64(
        types.int64,
        types.int64,
        types.int64[::1],
        types.int64,
        LANE_TYPE,
        LANE_TYPE,
        *_ARRAYS,
        _C1,
        types.float64[:, ::1],
        types.float64[::1],
    ),
    **_hot,
)
def _lane_finish(
    lane,
    code,
    pending,
    count,
    lane_newton,
    lane_endpoint,
    starts,
    data,
    opts,
    out_x,
    out_info,
    Y,
    state,
    R,
):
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
        code = _at_infinity(
            code,
            state[_LANE_GROWTH_S, lane],
            state[_LANE_GROWTH_N, lane],
            state[_LANE_GROWTH_RUN, lane],
            state[_LANE_GROWTH_STREAK, lane],
            opts,
        )
        info[0], info[3], info[4] = code, np.inf, np.inf
        return count
    pending[count] = k
    if count + 1 < LANES:
        return count + 1
    _lanes_refine(
        lane_newton, lane_endpoint, pending, LANES, starts, data, opts, out_x, out_info, R
    )
    return 0


@numba.njit(**_inline)
def _lane_predict(lane_velocity, B, Y, state, n, ndata):
    """RK4 from each lane's (t, x) over its h into the block's trial point; _LANE_OK: no stage was
    singular."""
    row_x, row_t, _, row_v, _, row_out, _, _ = lane_layout(n, ndata)
    for l in range(LANES):
        h = state[_LANE_H, l]
        B[2 * row_t * LANES + l] = state[_LANE_T, l] + 0.5 * h
        for i in range(n):
            lane_set(
                B,
                row_x + i,
                l,
                Y[(_Y_X * n + i) * LANES + l] + 0.5 * h * Y[(_Y_K1 * n + i) * LANES + l],
            )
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
            lane_set(
                B,
                row_x + i,
                l,
                Y[(_Y_X * n + i) * LANES + l] + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4),
            )


@numba.njit(**_inline)
def _lane_judge(B, state, row_out, corr_tol, first):
    """Read each iterating lane's correction size (after newton if ``first``, else after chord), as
    ``track_path``'s corrector does: stop it on failure or convergence; True while any lane goes
    on."""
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
        xnorm = _max_part(xnorm, x)
    if xnorm > opts[_MAX_NORM] or xnorm != xnorm:
        return _DIVERGED
    hom_index = int(opts[_HOM_INDEX])
    if (
        hom_index >= 0
        and t > 0.9
        and abs(Y[(_Y_X * n + hom_index) * LANES + lane]) < opts[_INF_TOL] * xnorm
    ):
        return _AT_INFINITY
    if hom_index < 0:
        (
            state[_LANE_GROWTH_S, lane],
            state[_LANE_GROWTH_N, lane],
            state[_LANE_GROWTH_RATE, lane],
            state[_LANE_GROWTH_RUN, lane],
            state[_LANE_GROWTH_STREAK, lane],
        ) = _growth(
            t,
            xnorm,
            state[_LANE_GROWTH_S, lane],
            state[_LANE_GROWTH_N, lane],
            state[_LANE_GROWTH_RATE, lane],
            state[_LANE_GROWTH_RUN, lane],
            state[_LANE_GROWTH_STREAK, lane],
            opts,
        )
    state[_LANE_H, lane] = _next_step(
        state[_LANE_H, lane],
        state[_LANE_FIRST, lane],
        state[_LANE_REJECTED, lane] != 0.0,
        opts,
        bounds,
    )
    state[_LANE_REJECTED, lane] = 0.0
    return -1


_TRACK_LANES_SIG = types.void(*_LANE_HOMOTOPY, *_ARRAYS, types.int64, types.int64, *_LANE_BUFFERS)


# size: the hot loop as one compiled function, its state in locals (calls cost a third of a step)
@numba.njit(_TRACK_LANES_SIG, **_hot)
def track_lanes(
    lane_velocity,
    lane_newton,
    lane_chord,
    lane_endpoint,
    starts,
    data,
    opts,
    out_x,
    out_info,
    lo,
    hi,
    B,
    Y,
    state,
    R,
    pending,
    V,
    V_ok,
    window,
):
    """Track paths lo..hi-1 of ``tracker.track_range``'s numbering, LANES at a time (buffers:
    ``_lane_buffers``)."""
    n, ndata = starts.shape[1], data.shape[1]
    max_steps, min_step = opts[_MAX_STEPS], opts[_MIN_STEP]
    bounds = _step_bounds(opts)
    queue = lo
    count = 0
    window[0] = lo - _WINDOW  # no first velocities yet
    for lane in range(LANES):
        queue = _lane_refill(
            lane,
            queue,
            hi,
            lane_velocity,
            starts,
            data,
            opts,
            out_x,
            out_info,
            B,
            Y,
            state,
            R,
            V,
            V_ok,
            window,
        )
    while True:
        live = False
        for lane in range(LANES):
            while (
                state[_LANE_PATH, lane] >= 0.0
            ):  # a path may end at its step limits: refill the lane
                code = (
                    _MAX_STEPS_HIT
                    if state[_LANE_STEPS, lane] >= max_steps
                    else (_MIN_STEP_HIT if state[_LANE_H, lane] < min_step else -1)
                )
                if code < 0:
                    break
                count = _lane_finish(
                    lane,
                    code,
                    pending,
                    count,
                    lane_newton,
                    lane_endpoint,
                    starts,
                    data,
                    opts,
                    out_x,
                    out_info,
                    Y,
                    state,
                    R,
                )
                queue = _lane_refill(
                    lane,
                    queue,
                    hi,
                    lane_velocity,
                    starts,
                    data,
                    opts,
                    out_x,
                    out_info,
                    B,
                    Y,
                    state,
                    R,
                    V,
                    V_ok,
                    window,
                )
            active = state[_LANE_PATH, lane] >= 0.0
            state[_LANE_ACTIVE, lane] = 1.0 if active else 0.0
            if active:
                live = True
                if state[_LANE_T, lane] + state[_LANE_H, lane] > 1.0:
                    state[_LANE_H, lane] = 1.0 - state[_LANE_T, lane]
                state[_LANE_STEPS, lane] += 1.0
        if not live:
            _lanes_refine(
                lane_newton, lane_endpoint, pending, count, starts, data, opts, out_x, out_info, R
            )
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
                count = _lane_finish(
                    lane,
                    code,
                    pending,
                    count,
                    lane_newton,
                    lane_endpoint,
                    starts,
                    data,
                    opts,
                    out_x,
                    out_info,
                    Y,
                    state,
                    R,
                )
                queue = _lane_refill(
                    lane,
                    queue,
                    hi,
                    lane_velocity,
                    starts,
                    data,
                    opts,
                    out_x,
                    out_info,
                    B,
                    Y,
                    state,
                    R,
                    V,
                    V_ok,
                    window,
                )


@numba.njit(**_inline)
def _lane_buffers(n, ndata):
    """One worker's lane block B (``lane_layout``), Y (``_Y_X``..), the lane state, the refinement's
    lane block R (also the first velocities') and its pending paths, and the window of first
    velocities (``_first_velocities``)."""
    c = np.complex128
    block = 2 * lane_layout(n, ndata)[7] * LANES
    return (
        _aligned_zeros(block),
        np.zeros(4 * n * LANES, c),
        np.zeros((_LANE_STATE_ROWS, LANES)),
        _aligned_zeros(block),
        np.zeros(LANES, np.int64),
        np.zeros((_WINDOW, n), c),
        np.zeros(_WINDOW),
        np.zeros(1, np.int64),
    )


@numba.njit(**_inline)
def _aligned_zeros(size):
    """Zeros whose first element starts a 64-byte cache line, so that every lane-block row (LANES
    doubles) is one line: an allocation's own alignment varies, and rows split across lines made
    the lane steps up to a third slower from one run to the next."""
    buffer = np.zeros(size + 8)
    skip = ((64 - buffer.ctypes.data % 64) % 64) // 8
    return buffer[skip : skip + size]


@numba.njit(
    types.void(
        types.FunctionType(_TRACK_LANES_SIG), *_LANE_HOMOTOPY, *_ARRAYS, types.int64, types.int64
    ),
    **_jit,
)
def track_lanes_range(
    track_lanes,
    lane_velocity,
    lane_newton,
    lane_chord,
    lane_endpoint,
    starts,
    data,
    opts,
    out_x,
    out_info,
    lo,
    hi,
):
    """``tracker.track_range`` over lanes: the same paths, numbering and results. ``track_lanes``
    comes as a function pointer: called directly, it would be compiled again inside this
    function."""
    B, Y, state, R, pending, V, V_ok, window = _lane_buffers(starts.shape[1], data.shape[1])
    track_lanes(
        lane_velocity,
        lane_newton,
        lane_chord,
        lane_endpoint,
        starts,
        data,
        opts,
        out_x,
        out_info,
        lo,
        hi,
        B,
        Y,
        state,
        R,
        pending,
        V,
        V_ok,
        window,
    )


@numba.njit(
    types.void(
        LANE_TYPE,
        LANE_TYPE,
        types.complex128[:, ::1],
        types.complex128[:, ::1],
        types.float64[::1],
        types.float64[:, ::1],
        types.int64,
        types.int64,
    ),
    **_jit,
)
def refine_lanes_range(lane_newton, lane_endpoint, x, data, opts, out_info, lo, hi):
    """``tracker.refine_range`` over lanes, LANES points at a time, at the one data row
    ``data[0]``."""
    R = _lane_buffers(x.shape[1], data.shape[1])[3]
    pending = np.empty(LANES, np.int64)
    for first in range(lo, hi, LANES):
        count = min(LANES, hi - first)
        for p in range(count):
            pending[p] = first + p
        # the points are x's "starts" of a single target: each one's data row is data[k // len(x)] =
        # data[0]
        _lanes_refine(lane_newton, lane_endpoint, pending, count, x, data, opts, x, out_info, R)
