"""A study's chunks reduced to its tables (``schema.TABLES`` declares their columns and dtypes).

``study_tables(study, data, maps_data)`` turns the stacked sample and map chunks (``chunks.stack``)
into the seven parquet tables, in a fixed row order: the tables depend on the chunks' contents
only, not on how, where or in how many runs they were computed.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..counts.measures import convergence, estimate, wcap_values
from ..counts.omega import omega_grids, rank_helpers
from .config import MapCell, StudyConfig, map_grids, sample_points
from .schema import COUNTS, FREE_COUNTS, conform


def study_tables(
    study: StudyConfig, data: dict[str, np.ndarray], maps_data: dict[str, np.ndarray]
) -> dict[str, pd.DataFrame]:
    """Every table of the dataset, by name, each conformed to its schema. ``data``: the stacked
    samples chunks (per-sample arrays (N, ...)); ``maps_data``: the stacked map chunks (empty when
    the study has no map grids)."""
    points, replicate = sample_points(study)
    rep = replicate if study.sampler == "sobol" else None
    m1 = data["m1"].astype(np.int64)
    cols = ["x", "y", "z"][: points.shape[1]]
    samples = pd.DataFrame(points, columns=cols)
    samples["replicate"] = replicate
    samples["m1"], samples["out1"], samples["failed1"] = data["m1"], data["out1"], data["failed1"]
    samples["singular1"] = data["singular1"]
    if "m1_free" in data:
        samples["m1_free"] = data["m1_free"]
    samples["robot2"] = ""  # robot 1 alone
    cap = wcap_values(m1, data["m2"].astype(np.int64))  # (N, H, Y, D)
    free, gap_free = free_integrands(data)
    ns, conv, conv_se = convergence(m1, study.volume, rep)
    omega, optimum = omega_tables(study, data, m1, cap["wcap"], rep, gap_free)
    tables = {
        "samples": samples,
        "wcap": wcap_table(study, m1, cap, rep, free),
        "wf": wf_table(study, data, rep),
        "omega": omega,
        "optimum": optimum,
        "maps": maps_table(study, maps_data),
        "convergence": pd.DataFrame({"n": ns, "W1": conv, "W1_se": conv_se, "robot2": ""}),
    }
    return {name: conform(name, frame) for name, frame in tables.items()}


def free_integrands(data: dict[str, np.ndarray]) -> tuple:
    """((m1_free (N,), its |W∩| integrand (N, H, Y, D)), m1_free outside W∩_free (N, H, Y, D)):
    the integrands of the collision-free counts for ``wcap_table`` and ``omega_tables``; (None,
    None) in a study without them."""
    if "m1_free" not in data:
        return None, None
    m1_free = data["m1_free"].astype(np.int64)
    wcap_free = wcap_values(m1_free, data["m2_free"].astype(np.int64))["wcap"]
    return (m1_free, wcap_free), m1_free.reshape(-1, 1, 1, 1) - wcap_free


def _values(study: StudyConfig, axis: str) -> tuple:
    """The values along one axis of the arrays (``roll``: a pose study's socket rolls φ)."""
    name = {"yaw2": "yaw2_deg", "segment": "segments", "roll": "roll_deg"}.get(axis, axis)
    return getattr(study, name)


def _rows(study: StudyConfig, *axes: str):
    """(index tuple, row dict) over the named axes of the arrays, in array order."""
    values = {axis: _values(study, axis) for axis in axes}
    for index in np.ndindex(*(len(values[axis]) for axis in axes)):
        yield index, {axis: values[axis][k] for axis, k in zip(axes, index)}


def _marked(row: dict, reason: str, measured) -> dict:
    """``row`` with its ``feasible`` and ``infeasible`` columns; at an infeasible cell (``reason``
    not "") the ``measured`` columns are NaN: its robot-2 paths were not tracked."""
    if reason:
        row.update(dict.fromkeys(measured, float("nan")))
    return {**row, "feasible": not reason, "infeasible": reason}


def wcap_table(
    study: StudyConfig, m1: np.ndarray, cap: dict[str, np.ndarray], rep, free=None
) -> pd.DataFrame:
    """|W1|, |W∩| in its three definitions and |W1| − |W∩|, per (helper, ψ, δ); ``m1`` (N,),
    ``cap``: the per-sample integrands (N, H, Y, D) of ``measures.wcap_values``; ``free``: (m1_free
    (N,), its |W∩| integrand (N, H, Y, D)) for the ``_free`` columns, or None; NaN where the bases
    overlap."""
    V = study.volume
    shape = cap["wcap"].shape[1:]
    whole = {"W1": estimate(m1, V, rep)}  # the same in every row
    cells = {"W1_minus_wcap": estimate(m1[:, None, None, None] - cap["wcap"], V, rep)}
    cells |= {k: estimate(v, V, rep) for k, v in cap.items()}
    if free is not None:
        m1_free, wcap_free = free
        whole["W1_free"] = estimate(m1_free, V, rep)
        cells["W1_minus_wcap_free"] = estimate(m1_free[:, None, None, None] - wcap_free, V, rep)
        cells["wcap_free"] = estimate(wcap_free, V, rep)
    # in the schema's column order: W1, its difference and the |W∩| of all, then the free ones
    order = ["W1", *list(cells)[:4]] + (
        [] if free is None else ["W1_free", "W1_minus_wcap_free", "wcap_free"]
    )
    columns = {k: tuple(np.broadcast_to(x, shape) for x in (whole | cells)[k]) for k in order}
    apart = study.footprint_ok()
    measured = [f"{k}{s}" for k in cells for s in ("", "_se")]
    rows = []
    for i, row in _rows(study, "robot2", "yaw2", "delta"):
        for k, (value, se) in columns.items():
            row[k], row[f"{k}_se"] = float(value[i]), float(se[i])
        rows.append(_marked(row, "" if apart[i[0], i[2]] else "footprint", measured))
    return pd.DataFrame(rows)


def wf_table(study: StudyConfig, data: dict[str, np.ndarray], rep) -> pd.DataFrame:
    """|Wf| (held configurations) and its pair count per (helper, ψ, δ, a, segment), with the paths
    that failed; NaN at the infeasible cells."""
    columns = {"wf": "m_f", "wf_pairs": "n_pairs", "wf_free": "m_f_free"}
    columns["wf_pairs_free"] = "n_pairs_free"
    est = {
        name: estimate(data[col].astype(np.int64), study.volume, rep)
        for name, col in columns.items()
        if col in data
    }
    failed_f, singular_f = data["failed_f"].sum(axis=0), data["singular_f"].sum(axis=0)
    infeasible = study.infeasible()
    measured = [f"{name}{s}" for name in est for s in ("", "_se")]
    rows = []
    for i, row in _rows(study, "robot2", "yaw2", "delta", "a", "segment"):
        row.update(failed_paths=int(failed_f[i]), singular_paths=int(singular_f[i]))
        for name, (value, se) in est.items():
            row[name], row[f"{name}_se"] = float(value[i]), float(se[i])
        rows.append(_marked(row, infeasible[i], measured))
    return pd.DataFrame(rows)


def omega_tables(
    study: StudyConfig,
    data: dict[str, np.ndarray],
    m1: np.ndarray,
    wcap: np.ndarray,
    rep,
    gap_free: np.ndarray | None = None,
    cells: tuple[str, ...] = ("yaw2", "delta", "a"),
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Ω_λ on the ``cells`` grid per (count, λ, segment, helper), and each helper's optimum over
    the feasible cells, ranked among the helpers; ``m1`` (N,), ``wcap`` (N, H, Y, D); ``gap_free``
    (N, H, Y, D): m1_free outside W∩_free, for the collision-free counts (None: none). The counts
    are (N, H, Y, D, A, G), or with ``cells`` (ψ, δ, a, roll) a pose study's (N, H, Y, D, A, G, P):
    the optimum then ranges over the socket rolls φ too."""
    gap_all = m1.reshape(-1, 1, 1, 1) - wcap  # (N, H, Y, D): m1 outside W∩
    infeasible = study.infeasible()  # (H, Y, D, A, G), the same at every roll
    shape = tuple(len(_values(study, axis)) for axis in cells)
    blocks = {}  # (count, λ, segment, helper) -> (Ω rows, optimum row)
    every = COUNTS | (FREE_COUNTS if gap_free is not None else {})
    for count, col in every.items():
        counts = data[col]  # (N, H, Y, D, A, G[, P])
        gap = gap_free if count in FREE_COUNTS else gap_all
        for g, seg in enumerate(study.segments):
            at_best = {lam: [] for lam in study.lam}  # per helper, on the same samples
            for h, helper in enumerate(study.robot2):
                reason = infeasible[h, ..., g]  # (Y, D, A)
                reason = np.broadcast_to(
                    reason.reshape(reason.shape + (1,) * (len(shape) - 3)), shape
                )
                grids = omega_grids(
                    counts[:, h, :, :, :, g], gap[:, h], study.lam, study.volume, rep, reason == ""
                )
                for grid in grids:
                    at_best[grid.lam].append(grid.at_best)
                    blocks[count, grid.lam, seg, helper] = _omega_rows(
                        study, grid, helper, count, seg, reason, cells
                    )
            for lam in study.lam:
                rank, tied = rank_helpers(np.stack(at_best[lam], axis=1), study.volume, rep)
                for helper, r, t in zip(study.robot2, rank, tied):
                    blocks[count, lam, seg, helper][1].update(
                        helper_rank=int(r), helper_tied=bool(t)
                    )
    order = [
        (c, lam, seg, helper)
        for c in every
        for lam in study.lam
        for seg in study.segments
        for helper in study.robot2
    ]
    return (
        pd.DataFrame([row for key in order for row in blocks[key][0]]),
        pd.DataFrame([blocks[key][1] for key in order]),
    )


def _omega_rows(
    study: StudyConfig, grid, helper: str, count: str, seg: str, reason: np.ndarray, cells
):
    """The Ω rows of one (count, λ, segment, helper) grid over the ``cells`` axes and its optimum
    row; ``reason`` (the grid's shape): why each cell is infeasible ("" if not)."""
    key = {"robot2": helper, "count": count, "lam": grid.lam, "segment": seg}
    rows = [
        _marked(
            {
                **key,
                **row,
                "omega": float(grid.value[i]),
                "omega_se": float(grid.se[i]),
                "tied": bool(grid.tied[i]),
                "diff_se": float(grid.diff_se[i]),
                "is_optimum": bool(i == grid.best),
            },
            reason[i],
            ("omega", "omega_se", "diff_se"),
        )
        for i, row in _rows(study, *cells)
    ]
    optimum = {
        **key,
        **{axis: _values(study, axis)[k] for axis, k in zip(cells, grid.best)},
        "omega": float(grid.value[grid.best]),
        "omega_se": float(grid.se[grid.best]),
        "n_tied": int(grid.tied.sum()),
    }
    return rows, optimum


def maps_table(study: StudyConfig, data: dict[str, np.ndarray]) -> pd.DataFrame:
    """m1 (kind W1) and m_f, n_pairs per map cell (kind wf) at every grid point of every map plane;
    ``data``: the stacked map chunks (per-point arrays (T, ...), C map cells)."""
    if not data:  # no map grids: the columns without rows
        return pd.DataFrame(
            {c: [] for c in ("plane", "kind", "cell", "robot2", "m1", "m_f", "n_pairs")}
        )
    frames, offset = [], 0
    res = study.map_resolution
    for grid in map_grids(study):
        pts = grid["points"]
        sl = slice(offset, offset + pts.shape[0])
        offset += pts.shape[0]
        base = {
            "plane": grid["plane"],
            "u_axis": grid["u"],
            "v_axis": grid["v"],
            "i": np.tile(np.arange(res), res),
            "j": np.repeat(np.arange(res), res),
            **{c: pts[:, k] for k, c in enumerate("xyz"[: pts.shape[1]])},
        }
        frames.append(pd.DataFrame({**base, **_robot1_columns(data, sl)}))
        frames += [
            pd.DataFrame({**base, **_cell_columns(data, sl, j, cell)})
            for j, cell in enumerate(study.map_cells)
        ]
    return pd.concat(frames, ignore_index=True)


def _robot1_columns(data: dict[str, np.ndarray], sl: slice) -> dict:
    """The columns of a plane's W1 rows (no map cell)."""
    return {
        "kind": "W1",
        "cell": -1,
        "robot2": "",
        "m1": data["m1"][sl],
        "out1": data["out1"][sl],
        "m_f": -1,
        "n_pairs": -1,
        "failed_paths": data["failed1"][sl],
        "singular_paths": data["singular1"][sl],
        **_free_columns(data, sl, None),
    }


def _cell_columns(data: dict[str, np.ndarray], sl: slice, j: int, cell: MapCell) -> dict:
    """The columns of a plane's rows for map cell ``j``, keyed by its helper's name."""
    grasp = cell.grasp
    return {
        "kind": "wf",
        "cell": j,
        "robot2": cell.robot2,
        "m1": data["m1"][sl],
        "out1": data["out1"][sl],
        "m_f": data["m_f"][sl, j],
        "n_pairs": data["n_pairs"][sl, j],
        "failed_paths": data["failed1"][sl] + data["failed_cells"][sl, j],
        "singular_paths": data["singular1"][sl] + data["singular_cells"][sl, j],
        **_free_columns(data, sl, j),
        "delta": grasp.delta,
        "a": grasp.a,
        "segment": grasp.segment,
        "yaw2": grasp.yaw2_deg,
    }


def _free_columns(data: dict[str, np.ndarray], sl: slice, j: int | None) -> dict:
    """With collisions, a plane's m1_free and map cell ``j``'s m_f_free, n_pairs_free (-1 in the W1
    rows, ``j`` None); nothing without."""
    if "m1_free" not in data:
        return {}
    return {
        "m1_free": data["m1_free"][sl],
        "m_f_free": -1 if j is None else data["m_f_free"][sl, j].astype(np.int64),
        "n_pairs_free": -1 if j is None else data["n_pairs_free"][sl, j].astype(np.int64),
    }
