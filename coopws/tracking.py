"""The one entry point for tracking: the lane tracker (coopws.lanes) where the homotopy has lane
steps, the scalar one (coopws.tracker) otherwise; the same results either way."""
from __future__ import annotations

import numba
import numpy as np

from .codegen import Homotopy
from .lanes import track_lanes_batch
from .tracker import INFO_FIELDS, TrackerOptions, track_batch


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
