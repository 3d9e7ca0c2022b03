"""A page per reachability map of a pose arm (``coopws reach``): |W1| in R^3 × SO(3) with its SE
in both counts, the reachable and dexterous volumes, slices x = 0, y = 0, z = 0 of the reachability
index and of the mean postures, a 3D view, the sampling and its failed paths, the IK system and how
its start was solved.

A map is a directory with ``metadata.json`` (``"kind": "reach"``) and ``reach.parquet``;
:func:`load_reach_map` reads it, the site finds it by that kind.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..model.robots import Robot, robot_from_dict
from . import reach_figures as RF
from .omega_pages import fmt
from .records import Link, Page, Prose, Section, slug
from .system_items import systems_section

KIND = "reach"


@dataclass(frozen=True)
class ReachMap:
    """A finished reachability map: its directory, metadata, per-voxel table and robot."""

    path: Path
    meta: dict
    table: pd.DataFrame
    robot: Robot

    @property
    def name(self) -> str:
        """The robot's name: a site holds one map per robot."""
        return self.robot.name

    @property
    def file(self) -> str:
        """The map's page."""
        return f"reach-{slug(self.name)}.html"


def is_reach_map(path: Path) -> bool:
    """True when ``path/metadata.json`` says ``"kind": "reach"`` (a study's has no kind)."""
    meta = json.loads((Path(path) / "metadata.json").read_text(encoding="utf-8"))
    return meta.get("kind") == KIND


def load_reach_map(path: Path) -> ReachMap:
    """The map in directory ``path``."""
    path = Path(path)
    meta = json.loads((path / "metadata.json").read_text(encoding="utf-8"))
    table = pd.read_parquet(path / "reach.parquet")
    return ReachMap(path, meta, table, robot_from_dict(meta["robot"]))


def representatives(robot: Robot) -> str:
    """Why m and postures differ: the in-limit representatives of one posture, from the limits."""
    turns = [(j.max_deg - j.min_deg) / 360.0 for j in robot.joints]
    if all(t >= 1 and math.isclose(t, round(t)) for t in turns):
        spans = " × ".join(str(round(t)) for t in turns)
        return (
            f"every joint's range is a whole number of turns ({spans}), so every posture has "
            f"{math.prod(round(t) for t in turns)} in-limit joint-angle representatives and the "
            "two counts differ by exactly that factor"
        )
    wide = [f"joint {k}" for k, t in enumerate(turns, start=1) if t > 1]
    if not wide:
        return "no joint's range exceeds a turn, so a posture has one representative at most"
    return (
        f"{', '.join(wide)} {'ranges' if len(wide) == 1 else 'range'} over more than a turn, so "
        "some postures have several in-limit representatives (the angles within the overlap) "
        "and others one"
    )


def summary_row(rm: ReachMap) -> list:
    """The map's headline as the overview's table shows it."""
    f = rm.meta["figures"]
    return [
        Link(rm.file, rm.name),
        f"{rm.meta['voxel_m']:g}",
        str(rm.meta["orientations"]),
        fmt(f["w1_m3"], f["w1_se_m3"]),
        fmt(f["w1_postures_m3"], f["w1_postures_se_m3"]),
        f"{f['reachable_volume_m3']:.4g}",
        f"{f['dexterous_volume_m3']:.4g}",
    ]


SUMMARY_HEADER = [
    "pose arm",
    "voxel (m)",
    "K poses per voxel",
    "|W1| (m) ± SE, m³",
    "|W1| (postures) ± SE, m³",
    "reachable (m³)",
    "dexterous (m³)",
]


def overview_section(b) -> Section:
    """The overview's table of the site's reachability maps, one row per map."""
    return Section(
        "Reachability maps of pose arms",
        [
            b.table(
                SUMMARY_HEADER,
                [summary_row(rm) for rm in b.maps],
                caption="|W1| in R³ × SO(3) (orientations by the Haar probability measure) counted "
                "by m (every in-limit joint-angle representative) and by postures (one per "
                "configuration modulo 2π); dexterous: all K sampled poses of a voxel reached. "
                "Joint limits only, no collisions.",
            )
        ],
    )


def reach_page(b, rm: ReachMap) -> Page:
    """The map's page, its sections in reading order."""
    m = rm.meta
    page = Page(rm.file, f"{rm.name}: reachability map in R³ × SO(3)")
    K, voxel = int(m["orientations"]), float(m["voxel_m"])
    context = {
        "robot": rm.name,
        "robot_href": f"robot-{slug(rm.name)}.html",
        "voxel": f"{voxel:g}",
        "K": K,
        "shape": " × ".join(str(n) for n in m["grid"]["shape"]),
        "seed": m["seed"],
        "assumptions": m["assumptions"],
        "directory": rm.path.name,
    }
    page.sections.append(Section(None, [Prose("reach_intro.html", context)]))
    page.sections.append(Section("|W1| in R³ × SO(3)", _w1_items(b, rm)))
    page.sections.append(
        Section("Reachable and dexterous volume", [_volume_table(b, rm, K, voxel)])
    )
    slices = {axis: RF.nearest_layer(rm.table, axis) for axis in RF.AXES}
    for column, label, what, zmax in (
        ("reach_fraction", "reach fraction", "reachability index", 1.0),
        ("mean_postures", "mean postures", "mean number of postures", None),
    ):
        top = zmax if zmax is not None else max(float(rm.table[column].max()), 1.0)
        items = [
            b.figure(
                f"reach-{slug(rm.name)}-{slug(column)}-{axis}",
                RF.reach_slice(
                    layer,
                    axis,
                    column,
                    label,
                    f"{what} on the voxel layer nearest {axis} = 0 "
                    f"(centres at {axis} = {value:.4g} m)",
                    top,
                ),
                layer,
                height=520,
            )
            for axis, (value, layer) in slices.items()
        ]
        page.sections.append(Section(f"Slices of the {what}", items, grid=True))
    page.sections.append(Section("3D view", [_view_3d(b, rm, voxel)]))
    page.sections.append(Section("Sampling, failed paths and provenance", _run_items(b, rm)))
    systems = systems_section(b, f"reach-{slug(rm.name)}", rm.meta, "Polynomial system")
    if systems is not None:
        page.sections.append(systems)
    return page


def _w1_items(b, rm: ReachMap) -> list:
    f = rm.meta["figures"]
    ratio = f["w1_m3"] / f["w1_postures_m3"] if f["w1_postures_m3"] > 0 else float("nan")
    rows = [
        ["m: every in-limit joint-angle representative", fmt(f["w1_m3"], f["w1_se_m3"])],
        [
            "postures: one per configuration modulo 2π",
            fmt(f["w1_postures_m3"], f["w1_postures_se_m3"]),
        ],
        ["ratio m / postures", f"{ratio:.4g}"],
    ]
    data = pd.DataFrame([{k: v for k, v in f.items() if k.startswith("w1")}])
    return [
        Prose(
            "reach_w1.html",
            {
                "why": representatives(rm.robot),
                "K": rm.meta["orientations"],
                # a map from before the sampler could be chosen is Monte Carlo
                "sobol": rm.meta["replicates"] if rm.meta.get("sampler") == "sobol" else None,
            },
        ),
        b.table(
            ["count", "|W1| ± SE (m³, orientations by the Haar probability measure)"],
            rows,
            caption=f"Stratified estimate over the map's {f['voxels_solved']} solved voxels, "
            f"{rm.meta['orientations']} poses each; SE the standard error of that estimate",
            fid=f"reach-{slug(rm.name)}-w1",
            data=data,
        ),
    ]


def _volume_table(b, rm: ReachMap, K: int, voxel: float):
    f = rm.meta["figures"]
    reached = int((rm.table["reach_fraction"] > 0).sum())
    dexterous = int(rm.table["dexterous"].sum())
    rows = [
        [
            "reachable: at least one of the K poses reached",
            f"{f['reachable_volume_m3']:.4g}",
            reached,
        ],
        [
            f"dexterous: all K = {K} sampled poses of the voxel reached",
            f"{f['dexterous_volume_m3']:.4g}",
            dexterous,
        ],
    ]
    data = pd.DataFrame(
        [
            {
                "reachable_volume_m3": f["reachable_volume_m3"],
                "dexterous_volume_m3": f["dexterous_volume_m3"],
                "orientations": K,
                "voxel_m": voxel,
                "voxels_reached": reached,
                "voxels_dexterous": dexterous,
            }
        ]
    )
    return b.table(
        ["volume", "m³", f"voxels of {voxel:g} m"],
        rows,
        caption=f"Voxel counts × {voxel:g}³ m³, K = {K} poses sampled per voxel (position uniform "
        "in the voxel, orientation uniform). With more poses per voxel the dexterous volume can "
        "only shrink toward the true one (a voxel needs every sampled pose), and the reachable "
        "volume only grow.",
        fid=f"reach-{slug(rm.name)}-volumes",
        data=data,
    )


def _view_3d(b, rm: ReachMap, voxel: float):
    shown, stride = RF.reached_sample(rm.table)
    every = "every reached voxel" if stride == 1 else f"every {stride}th reached voxel"
    return b.figure(
        f"reach-{slug(rm.name)}-3d",
        RF.reach_3d(shown, voxel, f"{rm.name}: the reached voxels by reach fraction"),
        shown,
        height=600,
        caption=f"{every.capitalize()} in (i, j, k) order ({len(shown)} markers, at their "
        "centres); the full table is in the map's reach.parquet.",
    )


def _run_items(b, rm: ReachMap) -> list:
    m, f = rm.meta, rm.meta["figures"]
    failed = rm.table[rm.table["failed_paths"] > 0]
    rows = [
        ["voxels in the grid", f["voxels"]],
        ["voxels solved (nearest point within the arm's reach bound)", f["voxels_solved"]],
        ["paths tracked", f["paths"]],
        ["poses proven out of reach (m = 0, not tracked: model.reach_bound)", f["poses_culled"]],
        ["failed paths (after the retries)", f["failed_paths"]],
        ["voxels with a failed path", len(failed)],
        ["seconds (wall, this run)", f"{m['seconds']:.3g}"],
        ["peak memory (MB)", f"{m['peak_rss_mb']:.0f}"],
    ]
    (b.out / "data" / f"reach-{slug(rm.name)}-metadata.json").write_text(
        json.dumps(m, indent=1, sort_keys=True) + "\n", encoding="utf-8"
    )
    context = {
        "robot": rm.name,
        "voxel": f"{m['voxel_m']:g}",
        "K": m["orientations"],
        "seed": m["seed"],
        "sampler": (
            f" --sampler sobol --replicates {m['replicates']}"
            if m.get("sampler") == "sobol"
            else ""
        ),
        "metadata": f"data/reach-{slug(rm.name)}-metadata.json",
        "failed": f["failed_paths"],
    }
    cols = ["i", "j", "k", "x", "y", "z", "reach_fraction", "failed_paths"]
    return [
        Prose("reach_method.html", context),
        b.table(
            ["", "value"],
            rows,
            caption="A failed path may hide a solution: the voxel's values are then lower bounds "
            "(the slices mark such voxels with a black cross)",
            fid=f"reach-{slug(rm.name)}-failed",
            data=failed[cols] if len(failed) else pd.DataFrame(columns=cols, dtype=np.float64),
        ),
    ]
