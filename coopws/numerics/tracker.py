# size: the scalar tracker, its options and return codes: the reference lanes.py is held to
"""Numba predictor-corrector path tracker, batched over (target, start) pairs, parallel over paths.

One compiled tracker serves every system: the homotopy comes as the three generated functions of
``kernels.Steps``, passed as first-class function pointers (their straight-line code holds the
system's evaluation, factorisation and solves). Per step: an RK4 predictor for
dx/dt = -Hx^{-1} Ht (its first stage is the velocity the corrector computed with its
factorisation), a Newton corrector (one factorisation, then chord iterations), and a step size
chosen from the first Newton correction (the predictor's error, O(h^5) for RK4). Every endpoint
is Newton-refined at t = 1 and its residual and condition number are re-evaluated there
(a converged path is not trusted on the tracker's word alone).

coopws.numerics.lanes runs the same tracker over SIMD lanes, and coopws.numerics.tracking picks
one of the two.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from enum import IntEnum

import numba
import numpy as np
from numba import types

from .kernel_runtime import CHORD_TYPE, ENDPOINT_TYPE, NEWTON_TYPE, factorisation_size


class ReturnCode(IntEnum):
    """How a path ended: ``info[:, 0]`` of the trackers, ``SolveResult.codes``.

    Only SUCCESS endpoints are solutions. SINGULAR is the target's property (e.g. a double root
    on the workspace boundary), not the solver's failure, nor is FAR_AWAY; every other code is a
    failed path (``SolveResult.failed`` and ``SolveResult.singular`` count them so).
    """

    SUCCESS = 0
    SINGULAR = 1  # the Jacobian at the refined endpoint (or at the start) is numerically singular
    MIN_STEP = 2  # step size fell below min_step
    MAX_STEPS = 3  # max_steps step attempts (rejected ones included) before t = 1
    DIVERGED = 4  # non-finite values or |x| beyond max_norm
    RESIDUAL = 5  # refined endpoint still has a large residual ("false success")
    # projective tracking: the homogenising coordinate went to 0; affine tracking: the path failed
    # while its norm grew without bound as t -> 1 (the growth test, ``_at_infinity``), or it reached
    # t = 1 beyond max_norm (set by the caller)
    AT_INFINITY = 6
    DUPLICATE = 7  # two paths ended at the same point (path jumping); set by the caller
    # stalled late (t >= 0.9) beyond |x| = 1e4 beside finite endpoints of its target: on its way to
    # a solution that cannot be real (|c|, |s| <= 1); not a failure. Set by the caller
    FAR_AWAY = 8

    @staticmethod
    def counts(codes: np.ndarray) -> dict[str, int]:
        """How many endpoints ended with each code, by name."""
        values, counts = np.unique(np.asarray(codes, dtype=np.int64), return_counts=True)
        return {ReturnCode(int(v)).name: int(c) for v, c in zip(values, counts)}


# the codes as plain ints for the compiled code (numba freezes module globals as constants)
_SUCCESS, _SINGULAR, _MIN_STEP_HIT, _MAX_STEPS_HIT, _DIVERGED, _RESIDUAL, _AT_INFINITY = (
    int(c)
    for c in (
        ReturnCode.SUCCESS,
        ReturnCode.SINGULAR,
        ReturnCode.MIN_STEP,
        ReturnCode.MAX_STEPS,
        ReturnCode.DIVERGED,
        ReturnCode.RESIDUAL,
        ReturnCode.AT_INFINITY,
    )
)


@dataclass(frozen=True)
class TrackerOptions:
    """The path tracker's settings; the path parameter t runs from 0 to 1.

    |x| is the max-norm max_i max(|Re x_i|, |Im x_i|); the size of a Newton or chord update dx
    is relative, |dx| / (1 + |x|). The compiled code reads the fields as one float64 array
    (``as_array``) in this order.

    Attributes
    ----------
    initial_step : float, default 0.5
        First step size in t.
    min_step : float, default 1e-12
        A path whose step size falls below this ends as MIN_STEP.
    max_step : float, default 1.0
        Largest step size in t.
    max_steps : int, default 400
        Step attempts per path, rejected ones included; reaching it ends the path as MAX_STEPS.
    predictor_tol : float, default 1e-2
        Target size of the first Newton correction after the RK4 prediction; the next step is
        scaled by 0.9 (predictor_tol / correction)^(1/5), clamped to [0.5, max_growth].
    corrector_tol : float, default 1e-5
        A step is accepted once a Newton/chord update is smaller than this; otherwise (or when
        the updates stop contracting) the step is halved and retried.
    max_corrector_iters : int, default 5
        Corrector iterations per step: one Newton step with a fresh factorisation, then chord
        steps reusing it.
    final_tol : float, default 1e-13
        Newton refinement at t = 1 stops once an update is this small.
    final_iters : int, default 6
        At most this many refinement steps at t = 1.
    residual_tol : float, default 1e-9
        A refined endpoint whose residual exceeds residual_tol * max(1, |x|) is RESIDUAL.
    cond_max : float, default 1e10
        A refined endpoint whose 1-norm condition number exceeds this is SINGULAR.
    max_norm : float, default 1e8
        A path with |x| beyond this (or non-finite) is DIVERGED.
    homogeneous_index : int, default -1
        -1: affine tracking. k >= 0: projective tracking with x[k] the homogenising coordinate x0.
    infinity_tol : float, default 1e-9
        Projective tracking only: after t > 0.9, |x0| < infinity_tol * |x| ends the path as
        AT_INFINITY.
    max_growth : float, default 2.0
        Largest factor by which the step grows after an accepted step (none right after a
        rejection).
    """

    initial_step: float = 0.5
    min_step: float = 1e-12
    max_step: float = 1.0
    max_steps: int = 400
    predictor_tol: float = 1e-2
    corrector_tol: float = 1e-5
    max_corrector_iters: int = 5
    final_tol: float = 1e-13
    final_iters: int = 6
    residual_tol: float = 1e-9
    cond_max: float = 1e10
    max_norm: float = 1e8
    homogeneous_index: int = -1  # >= 0: projective tracking, this coordinate is x0
    infinity_tol: float = 1e-9  # |x0| / |x| below this (late in the path) means AT_INFINITY
    max_growth: float = 2.0  # largest step-size increase after an accepted step
    # the growth test (affine tracking): a path that fails (MIN_STEP, MAX_STEPS, DIVERGED) after its
    # norm grew as (1 - t)^-rate, the rate agreeing over growth_decades decades of 1 - t, up to at
    # least growth_norm, ended at infinity (AT_INFINITY; ``_growth``, ``_at_infinity``)
    growth_norm: float = 1e2
    growth_tol: float = 0.1  # relative agreement of successive checkpoints' rates
    growth_decades: int = 2
    # endpoints with |x| beyond far_norm scale the singular test by (|x| / far_norm)^2: far beyond
    # reach a regular endpoint's condition number grows as |x|^2, and so large an endpoint is
    # complex (a real one has |c|, |s| <= 1), so it counts nothing either way (``_endpoint_code``)
    far_norm: float = 1e2

    @classmethod
    def preset(cls, name: str) -> TrackerOptions:
        """One of ``PRESETS`` by name: "default", "fast" or "conservative"."""
        return PRESETS[name]

    def tighter(self) -> TrackerOptions:
        """The retry setting: tolerances x0.1, smaller steps, more of them."""
        return replace(
            self,
            predictor_tol=self.predictor_tol * 0.1,
            corrector_tol=self.corrector_tol * 0.1,
            initial_step=self.initial_step * 0.1,
            max_step=self.max_step * 0.5,
            max_steps=self.max_steps * 4,
        )

    def as_array(self) -> np.ndarray:
        """The options for the compiled code: (15,) float64 in field order."""
        return np.array(list(asdict(self).values()), dtype=np.float64)


PRESETS = {
    "default": TrackerOptions(),
    "fast": TrackerOptions(predictor_tol=3e-2, corrector_tol=1e-4),
    "conservative": TrackerOptions(
        predictor_tol=1e-5,
        corrector_tol=1e-8,
        initial_step=0.05,
        max_step=0.1,
        max_growth=2.0,
        max_steps=4000,
    ),
}

# where each TrackerOptions field sits in ``as_array()``, by name (numba freezes them as constants)
_OPTION_INDEX = {f.name: i for i, f in enumerate(fields(TrackerOptions))}
(
    _INIT_STEP,
    _MIN_STEP,
    _MAX_STEP,
    _MAX_STEPS,
    _PRED_TOL,
    _CORR_TOL,
    _CORR_ITERS,
    _FINAL_TOL,
    _FINAL_ITERS,
    _RES_TOL,
    _COND_MAX,
    _MAX_NORM,
    _HOM_INDEX,
    _INF_TOL,
    _MAX_GROWTH,
    _GROWTH_NORM,
    _GROWTH_TOL,
    _GROWTH_DECADES,
    _FAR_NORM,
) = (
    _OPTION_INDEX[name]
    for name in (
        "initial_step",
        "min_step",
        "max_step",
        "max_steps",
        "predictor_tol",
        "corrector_tol",
        "max_corrector_iters",
        "final_tol",
        "final_iters",
        "residual_tol",
        "cond_max",
        "max_norm",
        "homogeneous_index",
        "infinity_tol",
        "max_growth",
        "growth_norm",
        "growth_tol",
        "growth_decades",
        "far_norm",
    )
)
# the growth test's smallest rate: a norm that grows slower than (1 - t)^-0.1 is not going anywhere
_MIN_RATE = 0.1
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
    """info's code, residual and condition number for a refined endpoint; the singular test scaled
    by max(1, |x| / far_norm)^2 (see ``TrackerOptions.far_norm``)."""
    info[3] = residual
    info[4] = cond
    far = max(1.0, xnorm / opts[_FAR_NORM])
    if residual != residual or xnorm != xnorm or xnorm > opts[_MAX_NORM]:
        info[0] = _DIVERGED
    elif cond > opts[_COND_MAX] * far * far:
        info[0] = _SINGULAR
    elif residual > opts[_RES_TOL] * max(1.0, xnorm):
        info[0] = _RESIDUAL
    else:
        info[0] = _SUCCESS


@numba.njit(**_inline)
def _growth(t, xnorm, s_c, n_c, rate, s_run, streak, opts):
    """The growth test's history (s_c, n_c, rate, s_run, streak) after an accepted step at (t, |x| =
    xnorm), returned anew: at each checkpoint (the first step with s = 1 - t <= 0.6 s_c) the rate
    log(n / n_c) / log(s_c / s) of n = max(1, |x|) since the last checkpoint (s_c, n_c); the current
    run of rates, each within growth_tol of the one before, began at s_run and has ``streak``
    agreements. A path starts with (1, max(1, |x0|), 0, 1, 0)."""
    s = 1.0 - t
    if s <= 0.0 or s > 0.6 * s_c:
        return s_c, n_c, rate, s_run, streak
    norm = max(1.0, xnorm)
    r = math.log(norm / n_c) / math.log(s_c / s)
    if r >= _MIN_RATE and rate >= _MIN_RATE and abs(r - rate) <= opts[_GROWTH_TOL] * rate:
        streak += 1.0
    else:
        s_run, streak = s_c, 0.0
    return s, norm, r, s_run, streak


@numba.njit(**_inline)
def _at_infinity(code, s_c, n_c, s_run, streak, opts):
    """``code``, or AT_INFINITY where a path that failed (MIN_STEP, MAX_STEPS, DIVERGED) in affine
    tracking had grown as (1 - t)^-rate (``_growth``), the rate agreeing from checkpoint to
    checkpoint over at least growth_decades decades of 1 - t, to a norm of at least growth_norm."""
    if (
        (code == _MIN_STEP_HIT or code == _MAX_STEPS_HIT or code == _DIVERGED)
        and opts[_HOM_INDEX] < 0.0
        and streak >= 1.0
        and s_run >= s_c * 10.0 ** opts[_GROWTH_DECADES]
        and n_c >= opts[_GROWTH_NORM]
    ):
        return _AT_INFINITY
    return code


@numba.njit(**_hot)
def _judge_endpoint(endpoint, x, data, opts, info, H, F):
    """A refined endpoint's code, from its residual and 1-norm condition number evaluated afresh."""
    n = x.shape[0]
    cond = endpoint(x, 1.0, data, H, F)
    _endpoint_code(_norm(H, n), _norm(x, n), cond, opts, info)


@numba.njit(**_hot)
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
    """The first correction's ratios past which the step factor's clamp decides (_next_step)."""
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
        h *= min(growth, max(0.5, 0.9 * ratio**0.2))
    return min(h, opts[_MAX_STEP])


# the generated functions of one homotopy (``kernels.Steps``)
_HOMOTOPY = (NEWTON_TYPE, CHORD_TYPE, ENDPOINT_TYPE)


# size: the hot loop as one compiled function, its state in locals (calls cost a third of a step)
@numba.njit(**_hot)
def track_path(newton, chord, endpoint, x, data, opts, info, k1, k2, k3, k4, xp, k_next, H, F):
    """Track one path from t = 0 to 1 in place; ``info`` gets (code, steps, t, residual, cond).

    The buffers are described at ``_buffers``.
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
    # the growth test's history (``_growth``)
    s_c, n_c, rate, s_run, streak = 1.0, max(1.0, _norm(x, n)), 0.0, 1.0, 0.0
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
        if hom_index < 0:
            s_c, n_c, rate, s_run, streak = _growth(t, xnorm, s_c, n_c, rate, s_run, streak, opts)
        h = _next_step(h, first, rejected, opts, bounds)
        rejected = False
    info[1] = steps
    info[2] = t
    if code >= 0:
        info[0] = _at_infinity(code, s_c, n_c, s_run, streak, opts)
        info[3] = np.inf
        info[4] = np.inf
        return
    _refine(newton, endpoint, x, data, opts, info, H, k_next, F)


@numba.njit(**_inline)
def _buffers(n):
    """One worker's scratch, each its own array (views made per call would cost reference counting):
    k1..k4, the trial point (corrected in place), the next k1, H at the endpoint, the
    factorisation F."""
    c = np.complex128
    return (
        np.empty(n, c),
        np.empty(n, c),
        np.empty(n, c),
        np.empty(n, c),
        np.empty(n, c),
        np.empty(n, c),
        np.empty(n, c),
        np.empty(factorisation_size(n), c),
    )


# the scalar tracker's entry points compile at their first call (their signatures: the arguments
# ``tracking`` passes), or in a first use of a system with a total-degree start
# (``first_use.prepare_first_use``):
# most runs need only the lanes
TRACK_RANGE_SIG = types.void(
    *_HOMOTOPY,
    types.complex128[:, ::1],
    types.complex128[:, ::1],
    types.float64[::1],
    types.complex128[:, ::1],
    types.float64[:, ::1],
    types.int64,
    types.int64,
)


@numba.njit(**_jit)
def track_range(newton, chord, endpoint, starts, data, opts, out_x, out_info, lo, hi):
    """Paths k = lo..hi-1 of k = target * S + start, over every data row (target) and start point.

    Path k starts at ``starts[k % S]`` with homotopy data ``data[k // S]``; results go to
    ``out_x[k]`` and ``out_info[k]``. Each path is computed independently, so the result
    does not depend on how the paths are split into ranges (``threads.over_ranges``).
    """
    n_starts, n = starts.shape
    k1, k2, k3, k4, xp, k_next, H, F = _buffers(n)
    for k in range(lo, hi):
        x = out_x[k]
        s = starts[k % n_starts]
        for i in range(n):
            x[i] = s[i]
        track_path(
            newton,
            chord,
            endpoint,
            x,
            data[k // n_starts],
            opts,
            out_info[k],
            k1,
            k2,
            k3,
            k4,
            xp,
            k_next,
            H,
            F,
        )


@numba.njit(**_jit)
def refine_range(newton, endpoint, x, data, opts, out_info, lo, hi):
    """Newton-refine points x[lo..hi-1] at t = 1 with the homotopy data ``data``."""
    n = x.shape[1]
    _, _, _, _, _, vel, H, F = _buffers(n)
    for k in range(lo, hi):
        _refine(newton, endpoint, x[k], data, opts, out_info[k], H, vel, F)
