"""The one entry point for tracking and refining: the lane tracker (coopws.lanes) where the homotopy
has lane steps, the scalar one (coopws.tracker) otherwise; the same results either way, on the
threads of ``coopws.threads``."""
from __future__ import annotations

import numpy as np

from .codegen import Homotopy
from .lanes import refine_lanes_range, track_lanes, track_lanes_range
from .threads import over_ranges
from .tracker import INFO_FIELDS, TrackerOptions, refine_range, track_range

PATH_GRAIN = 64  # paths per thread at least: about 0.1 ms of work, twice a thread's hand-off


def track(homotopy: Homotopy, starts: np.ndarray, data: np.ndarray, options: TrackerOptions
          ) -> tuple[np.ndarray, np.ndarray]:
    """Track every start under every data row: returns x (T, S, n) and info (T, S, 5)."""
    starts = np.ascontiguousarray(starts, dtype=np.complex128)
    data = np.ascontiguousarray(np.atleast_2d(data), dtype=np.complex128)
    n_targets, (n_starts, n) = data.shape[0], starts.shape
    out_x = np.empty((n_targets * n_starts, n), np.complex128)
    out_info = np.empty((n_targets * n_starts, len(INFO_FIELDS)), np.float64)
    arrays = (starts, data, options.as_array(), out_x, out_info)
    if homotopy.lanes is not None and options.homogeneous_index < 0:
        over_ranges(track_lanes_range, out_x.shape[0], track_lanes, *homotopy.lanes, homotopy.newton, *arrays,
                    grain=PATH_GRAIN)
    else:
        over_ranges(track_range, out_x.shape[0], homotopy.newton, homotopy.chord, homotopy.endpoint, *arrays,
                    grain=PATH_GRAIN)
    return out_x.reshape(n_targets, n_starts, n), out_info.reshape(n_targets, n_starts, len(INFO_FIELDS))


def refine(homotopy: Homotopy, x: np.ndarray, data: np.ndarray, options: TrackerOptions
           ) -> tuple[np.ndarray, np.ndarray]:
    """Newton-refine the points x (N, n) at t = 1 with homotopy data ``data``: returns x and info (N, 5)."""
    x = np.ascontiguousarray(x, dtype=np.complex128).copy()
    data = np.ascontiguousarray(data, dtype=np.complex128)
    info = np.zeros((x.shape[0], len(INFO_FIELDS)))  # steps and t stay 0: no path was tracked
    if homotopy.lanes is not None:
        over_ranges(refine_lanes_range, x.shape[0], homotopy.lanes.newton, homotopy.lanes.endpoint, x, data[None, :],
                    options.as_array(), info, grain=PATH_GRAIN)
    else:
        over_ranges(refine_range, x.shape[0], homotopy.newton, homotopy.endpoint, x, data, options.as_array(), info,
                    grain=PATH_GRAIN)
    return x, info
