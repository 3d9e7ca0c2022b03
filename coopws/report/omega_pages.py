"""The site's Ω_λ pages: the contour maps with their λ sliders, and the helper arms compared."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pandas as pd

from ..study.dataset import Dataset
from . import figures as F
from .records import Page, Prose, Section, slug


def lam_label(lam: float) -> str:
    """λ as the configs write it: "0", "1", "1/3", "2/3", "1/2", "1/4", "3/4", else ``%g``."""
    for num, den in ((0, 1), (1, 1), (1, 3), (2, 3), (1, 2), (1, 4), (3, 4)):
        if math.isclose(lam, num / den, abs_tol=1e-9):
            return str(num) if den == 1 else f"{num}/{den}"
    return f"{lam:g}"


def fmt(value, se=None, digits=4) -> str:
    """``value`` to ``digits`` significant digits, with "± se" (2 digits) when given."""
    if se is None:
        return f"{value:.{digits}g}"
    return f"{value:.{digits}g} ± {se:.2g}"


# an optimum row's cell coordinates as table cells: ψ and φ in degrees, δ in metres, a
_CELL_FORMATS = {"yaw2": "{:g}", "delta": "{:.4g}", "a": "{:.4g}", "roll": "{:g}"}


def optimum_cells(r, axes=("yaw2", "delta", "a")) -> list:
    """An optimum row's cell (``axes``: ψ, δ, a and a pose study's φ), its Ω ± SE and the number
    of cells tied with it, as table cells."""
    cells = [_CELL_FORMATS[axis].format(r[axis]) for axis in axes]
    return cells + [fmt(r["omega"], r["omega_se"]), int(r["n_tied"])]


def default_lam(lams: list[float]) -> float:
    """The λ the maps open at: 1/3, as the paper's tables, when the study has it."""
    return next((v for v in lams if math.isclose(v, 1 / 3, abs_tol=1e-9)), lams[0])


# the omega table's counts as the pages name them
COUNT_TITLES = {
    "held": "held configurations (|Wf|)",
    "pairs": "pairs",
    "held_free": "collision-free held configurations (|Wf_free|)",
    "pairs_free": "collision-free pairs",
}
COUNT_SYMBOLS = {"held": "m_f", "pairs": "n_pairs", "held_free": "m_f_free"}
COUNT_SYMBOLS["pairs_free"] = "n_pairs_free"


def headline(s: Dataset) -> str:
    """Which counts the site leads with: "free" (a study whose [collisions] were checked and say
    so) or "all"."""
    return s.meta.get("collisions", {}).get("headline", "all")


def counts_shown(s: Dataset) -> list[str]:
    """The study's counts in the omega table, the headline's first."""
    present = list(dict.fromkeys(s.tables["omega"]["count"]))
    return sorted(present, key=lambda c: c.endswith("_free") != (headline(s) == "free"))


def for_helper(s: Dataset, helper: str) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The wf, wcap and omega tables' rows for one helper arm."""
    t = s.tables
    return tuple(t[name][t[name]["robot2"] == helper] for name in ("wf", "wcap", "omega"))


def omega_item(
    b,
    s: Dataset,
    helper: str,
    count: str,
    seg: str,
    yaw: float,
    fid: str,
    title: str,
    zrange: tuple[float, float] | None = None,
):
    """One Ω_λ contour map with its λ slider (the stored λ's optimum and ties travel with it)."""
    wf, wcap, omega = for_helper(s, helper)
    lams = sorted(set(float(v) for v in omega["lam"]))
    lam0 = default_lam(lams)
    why = why_infeasible(s, helper)
    fig = F.omega_contour(wf, wcap, omega, lam0, count, seg, yaw, title, zrange, why)
    sel = omega[(omega["count"] == count) & (omega["segment"] == seg) & (omega["yaw2"] == yaw)]
    col, gap = F.OMEGA_TERMS[count]
    deltas, avals, grid, cap = F.omega_parts(wf, wcap, count, seg, yaw)
    stored = [_stored_optimum(sel, lam) for lam in lams]
    payload = {
        "fid": fid,
        "delta": deltas.tolist(),
        "a": avals.tolist(),
        # null at the infeasible cells (JSON has no NaN): the slider skips them
        "wf": _nulls(np.round(grid, 10)),
        "diff": _nulls(np.round(cap, 10)),
        "stored": stored,
        "lam0": lam0,
    }
    keys = ["robot2", "yaw2", "delta", "a", "segment"]
    data = sel.merge(wf[keys + [col, f"{col}_se"]], on=keys)
    data = data.merge(
        wcap[["robot2", "yaw2", "delta", gap, f"{gap}_se"]],
        on=["robot2", "yaw2", "delta"],
    )
    figure = b.figure(fid, fig, data, height=480)
    return replace(
        figure, omega=json.dumps(payload, separators=(",", ":"), sort_keys=True), lam0=lam0
    )


def _stored_optimum(sel, lam: float) -> dict:
    """The stored optimum of one λ on a map's cells ``sel``, its ties and their count (the λ
    slider's payload)."""
    at = sel[np.isclose(sel["lam"], lam, atol=1e-9)]
    # the optimum is over (ψ, δ, a): on another ψ's map, that map's best cell
    best = at[at["is_optimum"]].iloc[0] if at["is_optimum"].any() else at.loc[at["omega"].idxmax()]
    return {
        "lam": lam,
        "tied_delta": at[at["tied"]]["delta"].tolist(),
        "tied_a": at[at["tied"]]["a"].tolist(),
        "best": [
            float(best["delta"]),
            float(best["a"]),
            float(best["omega"]),
            float(best["omega_se"]),
        ],
        "n_tied": int(at["tied"].sum()),
    }


def _nulls(values: np.ndarray) -> list:
    """``values`` as nested lists with None for NaN."""
    return np.where(np.isnan(values), None, values).tolist()


def assumptions(s: Dataset) -> dict:
    """What the study's Ω numbers assume: min_lever and the footprint radii used, the legend's
    words for each reason a cell is infeasible, and the infeasible cells counted by reason with
    the grasp positions each segment loses to the lever arm."""
    config, wf = s.meta["config"], s.tables["wf"]
    radii = {s.robot1: config["footprint1"], **dict(zip(s.robot2, config["footprint2"]))}
    overlap = ", ".join(
        f"{h}: |δ| < {config['footprint1'] + r:g} m" for h, r in zip(s.robot2, config["footprint2"])
    )
    short = wf[wf["infeasible"].str.contains("lever")]
    return {
        "min_lever": config["min_lever"],
        "radii": list(radii.items()),
        "footprints": any(r > 0 for r in radii.values()),
        "overlap": overlap,
        "cells": len(wf),
        "by_reason": wf[~wf["feasible"]]["infeasible"].value_counts().sort_index().to_dict(),
        "short_a": {
            seg: ", ".join(f"{a:g}" for a in sorted(set(part["a"])))
            for seg, part in short.groupby("segment", sort=False)
        },
    }


def why_infeasible(s: Dataset, helper: str) -> dict[str, str]:
    """The legend's words for each reason a cell of ``helper``'s maps is infeasible."""
    config = s.meta["config"]
    apart = config["footprint1"] + config["footprint2"][s.robot2.index(helper)]
    return {
        "lever": f"lever arm < {config['min_lever']:g} m",
        "footprint": f"bases overlap, |δ| < {apart:g} m",
    }


def omega_page(b, s: Dataset) -> Page:
    """The Ω_λ page of a study: a map over (δ, a) per helper, count, yaw and segment."""
    page = Page(f"{s.name}-omega.html", f"{s.name}: Ω_λ over (δ, a)")
    wf = s.tables["wf"]
    lams = sorted(set(float(v) for v in s.tables["omega"]["lam"]))
    page.sections.append(
        Section(
            None,
            [
                Prose(
                    "omega_intro.html",
                    {"lams": ", ".join(lam_label(v) for v in lams), **assumptions(s)},
                )
            ],
        )
    )
    several_yaws = wf["yaw2"].nunique() > 1
    for helper in s.robot2:
        by = f" by {helper}" if s.compares_helpers else ""
        for count in counts_shown(s):
            for yaw in sorted(set(wf["yaw2"])):
                items = []
                for seg in list(dict.fromkeys(wf["segment"])):
                    fid = (
                        f"{s.name}-omega-{count}-seg{slug(seg)}"
                        + (f"-yaw{slug(f'{yaw:g}')}" if several_yaws else "")
                        + (f"-r2{slug(helper)}" if s.compares_helpers else "")
                    )
                    items.append(
                        omega_item(
                            b,
                            s,
                            helper,
                            count,
                            seg,
                            yaw,
                            fid,
                            f"Ω_λ ({count}), segment {seg}, ψ = {yaw:g}°{by}",
                        )
                    )
                title = f"Counting {COUNT_TITLES[count]}"
                title += (f", ψ = {yaw:g}°" if several_yaws else "") + (
                    f", robot 2 = {helper}" if by else ""
                )
                page.sections.append(Section(title, items, grid=True))
    return page


# size: one page, its sections in reading order
def helpers_page(b, s: Dataset) -> Page:
    """Which helper arm restores the most: per segment, the helpers ranked by their optimum Ω with
    m_f (the pair count's optimum beside it), and their Ω maps side by side on one colour scale."""
    page = Page(f"{s.name}-helpers.html", f"{s.name}: which helper arm restores the most?")
    wf, optimum = s.tables["wf"], s.tables["optimum"]
    lam0 = default_lam(sorted(set(float(v) for v in optimum["lam"])))
    page.sections.append(
        Section(
            None,
            [
                Prose(
                    "helpers_intro.html",
                    {"robot1": s.robot1, "helpers": list(s.robot2), "free": headline(s) == "free"},
                )
            ],
        )
    )
    held_count, pairs_count = (
        ("held_free", "pairs_free") if headline(s) == "free" else ("held", "pairs")
    )
    pairs = optimum[optimum["count"] == pairs_count].set_index(["segment", "lam", "robot2"])
    several_yaws = wf["yaw2"].nunique() > 1
    for seg in list(dict.fromkeys(wf["segment"])):
        held = optimum[(optimum["count"] == held_count) & (optimum["segment"] == seg)].sort_values(
            ["lam", "helper_rank"]
        )
        rows = []
        for _, r in held.iterrows():
            p = pairs.loc[(seg, r["lam"], r["robot2"])]
            rows.append(
                [
                    lam_label(r["lam"]),
                    int(r["helper_rank"]),
                    r["robot2"],
                    fmt(r["omega"], r["omega_se"]),
                    f"{r['delta']:.4g}",
                    f"{r['a']:.4g}",
                    f"{r['yaw2']:g}",
                    "best" if r["helper_rank"] == 1 else ("yes" if r["helper_tied"] else "no"),
                    fmt(p["omega"], p["omega_se"]),
                    int(p["helper_rank"]),
                ]
            )
        data = held.merge(
            pairs.reset_index()[["segment", "lam", "robot2", "omega", "omega_se", "helper_rank"]],
            on=["segment", "lam", "robot2"],
            suffixes=("", "_pairs"),
        )
        items = [
            b.table(
                [
                    "λ",
                    "rank",
                    "robot 2",
                    f"Ω* ({COUNT_SYMBOLS[held_count]}) ± SE",
                    "δ*",
                    "a*",
                    "ψ (°)",
                    "tied with the best",
                    f"Ω* ({COUNT_SYMBOLS[pairs_count]}) ± SE",
                    f"rank ({COUNT_SYMBOLS[pairs_count]})",
                ],
                rows,
                fid=f"{s.name}-helpers-seg{slug(seg)}",
                data=data,
                caption=f"Segment {seg}: the helper arms ranked by their optimum Ω_λ",
            )
        ]
        order = (
            held[np.isclose(held["lam"], lam0, atol=1e-9)]
            .sort_values("helper_rank")["robot2"]
            .tolist()
        )
        for yaw in sorted(set(wf["yaw2"])):
            zrange = omega_range(s, held_count, seg, yaw)
            for rank, helper in enumerate(order, 1):
                fid = f"{s.name}-helpers-seg{slug(seg)}-r2{slug(helper)}" + (
                    f"-yaw{slug(f'{yaw:g}')}" if several_yaws else ""
                )
                items.append(
                    omega_item(
                        b,
                        s,
                        helper,
                        held_count,
                        seg,
                        yaw,
                        fid,
                        f"{rank}. robot 2 = {helper}: Ω_λ ({held_count}), segment {seg}, "
                        f"ψ = {yaw:g}°",
                        zrange,
                    )
                )
        page.sections.append(Section(f"Failure case: segment {seg}", items, grid=True))
    return page


def omega_range(s: Dataset, count: str, seg: str, yaw: float) -> tuple[float, float]:
    """Ω's range over every helper and every λ in [0, 1] (Ω is linear in λ: its ends suffice)."""
    values = []
    for helper in s.robot2:
        wf, wcap, _ = for_helper(s, helper)
        values += [F.omega_grid(wf, wcap, lam, count, seg, yaw)[2].ravel() for lam in (0.0, 1.0)]
    values = np.concatenate(values)
    return float(np.nanmin(values)), float(np.nanmax(values))
