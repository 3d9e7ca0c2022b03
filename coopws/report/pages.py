"""The site's pages: overview, robots, maps, measures (with the paper's Table 2) and method.

Each function returns a :class:`coopws.report.records.Page` of sections. The maps and method pages
are here; the overview and robot pages in :mod:`coopws.report.robot_pages`, the measures in
:mod:`coopws.report.measure_pages`, the Ω pages in :mod:`coopws.report.omega_pages`.
"""

from __future__ import annotations

import json

import pandas as pd

from ..counts.postfailure import Grasp
from ..study.dataset import Dataset
from . import figures as F
from .measure_pages import measures_page
from .omega_pages import helpers_page, omega_page
from .records import Page, Prose, Section, slug
from .robot_pages import index_page, robot_page
from .system_items import system_items

__all__ = [
    "index_page",
    "robot_page",
    "maps_page",
    "omega_page",
    "helpers_page",
    "measures_page",
    "method_page",
]

MAP_COLUMNS = [
    "plane",
    "u_axis",
    "v_axis",
    "i",
    "j",
    "x",
    "y",
    "z",
    "kind",
    "cell",
    "robot2",
    "m1",
    "out1",
    "m_f",
    "n_pairs",
    "failed_paths",
    "singular_paths",
    "m1_free",
    "m_f_free",
    "n_pairs_free",
    "delta",
    "a",
    "segment",
    "yaw2",
]


# ---- maps -------------------------------------------------------------------------------------
def _columns(frame: pd.DataFrame) -> pd.DataFrame:
    return frame[[c for c in MAP_COLUMNS if c in frame.columns]]


def maps_page(b, s: Dataset) -> Page:
    """A study's multiplicity maps: m1 per plane, and the post-failure maps of its map cells."""
    page = Page(f"{s.name}-maps.html", f"{s.name}: workspace multiplicity maps")
    maps = s.tables["maps"]
    page.sections.append(Section(None, [Prose("maps_intro.html")]))
    if maps.empty:
        page.sections.append(Section("Maps", [Prose("no_maps.html")]))
    planes = list(dict.fromkeys(maps["plane"])) if not maps.empty else []
    # W1 maps, one per plane, and (3D) the orthogonal slices in one scene
    items = []
    w1 = {p: maps[(maps["plane"] == p) & (maps["kind"] == "W1")] for p in planes}
    # with collisions: each count's collision-free map beside it
    free = "m1_free" in maps.columns
    for p, frame in w1.items():
        for col in ("m1", "m1_free") if free else ("m1",):
            items.append(
                b.figure(
                    f"{s.name}-map-w1-{slug(p)}" + ("-free" if col != "m1" else ""),
                    F.multiplicity_map(frame, col, s.robot1, s.dim, f"{col} on the plane {p}"),
                    _columns(frame),
                    height=520,
                )
            )
    if s.dim == 3 and len(w1) > 1:
        items.append(
            b.figure(
                f"{s.name}-slices3d-w1",
                F.slices_3d(w1, "m1", f"m1 on the slices {', '.join(w1)} (Fig. 4)"),
                _columns(pd.concat(w1.values())),
                height=560,
                preview=True,
            )
        )
    if items:
        page.sections.append(
            Section("Robot 1's workspace W1 (multiplicity m1)", items, grid=s.dim == 3)
        )
    wf = maps[maps["kind"] == "wf"]
    # a study without map cells has no wf rows (nor, then, their columns)
    keys = ["cell", "delta", "a", "segment", "yaw2", "robot2"]
    cells = wf[keys].drop_duplicates("cell") if not wf.empty else pd.DataFrame(columns=keys)
    for _, cell in cells.sort_values("cell").iterrows():
        page.sections.append(_cell_section(b, s, maps, planes, cell))
    samples = s.tables["samples"]
    fig = F.samples_scatter(samples, s.robot1, "The first Monte Carlo samples, coloured by m1")
    shown = b.figure(
        f"{s.name}-samples",
        fig,
        samples.iloc[:3000],
        height=560,
        preview=True,
        caption="The first 3000 samples (the full table is on the method page).",
    )
    page.sections.append(Section("Samples", [shown]))
    return page


def _cell_section(b, s: Dataset, maps: pd.DataFrame, planes: list[str], cell) -> Section:
    """One map cell's Wf maps: n_pairs and m_f on every plane (and the 3D slices)."""
    helper = str(cell["robot2"])  # as the study names it
    grasp = Grasp(
        float(cell["delta"]),
        float(cell["a"]),
        str(cell["segment"]),
        float(cell["yaw2"]),
        s.models()[helper],
    )
    label = (
        f"δ = {grasp.delta:g}, a = {grasp.a:g}, segment {grasp.segment}, ψ = {grasp.yaw2_deg:g}°"
    )
    if s.compares_helpers:
        label += f", robot 2 = {helper}"
    j = int(cell["cell"])
    items = []
    frames = {
        p: maps[(maps["plane"] == p) & (maps["kind"] == "wf") & (maps["cell"] == j)] for p in planes
    }
    shown = [("n_pairs", "pairs n_pairs"), ("m_f", "held configurations m_f")]
    if "m_f_free" in maps.columns:  # the held count's free map (n_pairs_free: in the data)
        shown.append(("m_f_free", "collision-free held configurations m_f_free"))
    for p, frame in frames.items():
        for col, what in shown:
            items.append(
                b.figure(
                    f"{s.name}-map-wf{j}-{slug(p)}-{slug(col)}",
                    F.multiplicity_map(
                        frame, col, s.robot1, s.dim, f"{what} on {p}", grasp, helper
                    ),
                    _columns(frame),
                    height=520,
                )
            )
    if s.dim == 3 and len(frames) > 1:
        items.append(
            b.figure(
                f"{s.name}-slices3d-wf{j}",
                F.slices_3d(
                    frames, "n_pairs", f"n_pairs on the slices {', '.join(frames)}, {label}"
                ),
                _columns(pd.concat(frames.values())),
                height=560,
                preview=True,
            )
        )
    return Section(f"Fault-tolerant workspace Wf at {label}", items, grid=True)


# ---- method -----------------------------------------------------------------------------------
def method_page(b, s: Dataset) -> Page:
    """A study's polynomial systems, failed paths, timings, host and package versions."""
    m = s.meta
    page = Page(f"{s.name}-method.html", f"{s.name}: method and provenance")
    page.sections.append(
        Section(
            "Polynomial systems",
            [item for system in m["systems"] for item in system_items(b, s.name, system)],
        )
    )
    page.sections.append(Section("Failed paths", _failed_items(b, s)))
    t, h = m["timings"], m["host"]
    items = [
        b.table(
            ["timing", "seconds"],
            [[k, f"{val:.2f}"] for k, val in t.items()],
            caption=f"Recorded when the dataset was computed on {h.get('cpus', '?')} CPUs "
            f"({h.get('platform', '')}).",
        ),
        b.table(
            ["package", "version"],
            [[k, val] for k, val in m["versions"].items()],
            caption="The packages that computed the dataset",
        ),
        b.table(
            ["package", "version"],
            [[k, val] for k, val in b.versions.items()],
            caption="The packages that built this site (data/site.json): two builds with these "
            "are byte-identical",
        ),
    ]
    page.sections.append(Section("Timings and versions", items))
    b.write_data(f"{s.name}-samples-all", s.tables["samples"])
    (b.out / "data" / f"{s.name}-metadata.json").write_text(
        json.dumps(m, indent=1, sort_keys=True) + "\n", encoding="utf-8"
    )
    cfg = {k: val for k, val in m["config"].items() if not k.endswith("_model")}
    lams = m["config"]["lam"]
    page.sections.append(
        Section(
            "Reproduce",
            [
                Prose(
                    "reproduce.html",
                    {
                        "dataset": m["dataset"],
                        "digest": m["digest"],
                        "name": s.name,
                        "lam": repr(lams[min(1, len(lams) - 1)]),
                        "config": json.dumps(cfg, indent=1),
                    },
                )
            ],
        )
    )
    return page


# size: one section: the failed and singular paths of every table, in table order
def _failed_items(b, s: Dataset) -> list:
    m = s.meta
    fp, sp, tr = m["failed_paths"], m["singular_paths"], m["targets_retried"]
    places = [
        ("samples", "robot1", "robot 1 at the samples (m1)"),
        ("wcap", "robot2_wcap", "robot 2 at the samples (m2, W∩)"),
        ("wf", "robot2_wf", "robot 2 at the grasp points (m_f, n_pairs)"),
        ("maps", "maps_robot1", "robot 1 on the map grids"),
        ("maps", "maps_robot2", "robot 2 on the map grids (map cells)"),
    ]
    wf, maps = s.tables["wf"], s.tables["maps"]
    per = (
        wf.groupby(["robot2", "segment"], sort=False)[["failed_paths", "singular_paths"]]
        .sum()
        .reset_index()
    )
    items = [
        b.table(
            ["table", "where", "failed paths", "singular endpoints", "targets retried"],
            [[t, what, fp[k], sp[k], tr[k]] for t, k, what in places]
            + [["", "paths tracked in total", m["paths"], "", ""]],
            caption="Per table: paths that failed after the retry, paths that ended at a singular "
            "solution (a singular target, not a solver failure), and targets re-solved from a "
            "second start",
        ),
        b.table(
            [
                "robot 2",
                "segment",
                "failed post-failure paths (sum over cells)",
                "singular endpoints",
            ],
            per.values.tolist(),
            fid=f"{s.name}-failed-paths",
            data=wf,
        ),
    ]
    if not maps.empty:
        flagged = maps.assign(
            failed_points=maps["failed_paths"] > 0, singular_points=maps["singular_paths"] > 0
        )
        per_map = (
            flagged.groupby(["kind", "cell", "plane"], sort=False)[
                ["failed_paths", "singular_paths", "failed_points", "singular_points"]
            ]
            .sum()
            .reset_index()
        )
        items.append(
            b.table(
                [
                    "map",
                    "cell",
                    "plane",
                    "failed paths",
                    "singular endpoints",
                    "points with a failed path",
                    "points with a singular endpoint",
                ],
                per_map.values.tolist(),
                caption="Per map (the points marked in their own colour on the maps page)",
                fid=f"{s.name}-failed-maps",
                data=per_map,
            )
        )
    return items
