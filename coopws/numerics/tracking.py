"""The one entry point for tracking and refining: the lane tracker (coopws.numerics.lanes) where the
homotopy has lane steps, the scalar one (coopws.numerics.tracker) otherwise; the same results either
way, on the threads of ``coopws.numerics.threads``. The lane tracker is imported at its first use,
not here: with an empty numba cache its compilation is the largest piece of a first use, and the
helper process of ``first_use.prepare_first_use`` does it while this one compiles the new system's
kernels."""

from __future__ import annotations

from functools import cache

import numpy as np
from numba.core.types.function_type import WrapperAddressProtocol
from numba.experimental.function_type import _get_wrapper_address

from .kernel_runtime import CHORD_SIG, ENDPOINT_SIG, LANE_SIG, NEWTON_SIG
from .kernels import Homotopy, Steps
from .threads import over_ranges
from .tracker import INFO_FIELDS, TRACK_RANGE_SIG, TrackerOptions, refine_range, track_range

PATH_GRAIN = 64  # paths per thread at least: about 0.1 ms of work, twice a thread's hand-off


class _Address(WrapperAddressProtocol):
    """A compiled function passed to compiled code by its address, looked up once: passed as a numba
    dispatcher, its address is looked up in LLVM at every call from Python (0.2 ms for the tracker's
    six)."""

    def __init__(self, dispatcher, sig):
        self._dispatcher, self._sig = dispatcher, sig  # the dispatcher keeps the code alive
        self._address = _get_wrapper_address(dispatcher, sig)

    def __wrapper_address__(self):
        return self._address

    def signature(self):
        return self._sig


@cache
def _lane_functions(steps: Steps) -> tuple:
    """track_lanes and the lane steps (``track_lanes_range``'s functions) by address."""
    from . import lanes

    return (
        _Address(lanes.track_lanes, lanes._TRACK_LANES_SIG),
        *(_Address(f, LANE_SIG) for f in steps.lanes),
    )


@cache
def _scalar_functions(steps: Steps) -> tuple:
    """newton, chord and endpoint (``track_range``'s functions) by address."""
    return (
        _Address(steps.newton, NEWTON_SIG),
        _Address(steps.chord, CHORD_SIG),
        _Address(steps.endpoint, ENDPOINT_SIG),
    )


def track(
    homotopy: Homotopy, starts: np.ndarray, data: np.ndarray, options: TrackerOptions
) -> tuple[np.ndarray, np.ndarray]:
    """Track every start (S, n) under every data row (T, d; the homotopy's coefficients are
    appended): returns x (T, S, n) and info (T, S, 5)."""
    starts = np.ascontiguousarray(starts, dtype=np.complex128)
    data, steps = homotopy.rows(data), homotopy.steps
    n_targets, (n_starts, n) = data.shape[0], starts.shape
    out_x = np.empty((n_targets * n_starts, n), np.complex128)
    out_info = np.empty((n_targets * n_starts, len(INFO_FIELDS)), np.float64)
    arrays = (starts, data, options.as_array(), out_x, out_info)
    if steps.lanes is not None and options.homogeneous_index < 0:
        from .lanes import track_lanes_range

        over_ranges(
            track_lanes_range, out_x.shape[0], *_lane_functions(steps), *arrays, grain=PATH_GRAIN
        )
    else:
        over_ranges(
            track_range, out_x.shape[0], *_scalar_functions(steps), *arrays, grain=PATH_GRAIN
        )
    return out_x.reshape(n_targets, n_starts, n), out_info.reshape(
        n_targets, n_starts, len(INFO_FIELDS)
    )


def refine(
    homotopy: Homotopy, x: np.ndarray, data: np.ndarray, options: TrackerOptions
) -> tuple[np.ndarray, np.ndarray]:
    """Newton-refine the points x (N, n) at t = 1 with the one data row ``data`` (d,; the
    homotopy's coefficients are appended): returns x and info (N, 5)."""
    x = np.ascontiguousarray(x, dtype=np.complex128).copy()
    data, steps = homotopy.rows(data), homotopy.steps
    info = np.zeros((x.shape[0], len(INFO_FIELDS)))  # steps and t stay 0: no path was tracked
    if steps.lanes is not None:
        from .lanes import refine_lanes_range

        over_ranges(
            refine_lanes_range,
            x.shape[0],
            steps.lanes.newton,
            steps.lanes.endpoint,
            x,
            data,
            options.as_array(),
            info,
            grain=PATH_GRAIN,
        )
    else:
        over_ranges(
            refine_range,
            x.shape[0],
            *_scalar_functions(steps)[::2],
            x,
            data[0],
            options.as_array(),
            info,
            grain=PATH_GRAIN,
        )
    return x, info


def compile_trackers() -> None:
    """Compile the trackers every system shares, the lane tracker and the scalar one, into numba's
    cache (``make install`` does): a new arm's first use then compiles only its own kernels."""
    from . import lanes  # noqa: F401 (its functions compile at its import)

    track_range.compile(TRACK_RANGE_SIG)
