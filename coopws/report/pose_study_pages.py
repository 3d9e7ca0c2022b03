"""The pages of a pose fault-tolerance study (``kind = "pose-failure"``): its measures in
R³ × SO(3) with what they assume and the helpers ranked by their optimum over (ψ, δ, a, φ), and per
socket roll φ the position studies' Ω_λ and helper pages (``omega_pages``), drawn from the rows of
that roll.

A pose study is a directory whose ``metadata.json`` says ``"kind": "pose-failure"``, with the
samples, wcap, wf, omega, optimum and optimum_overall tables (``study.pose_study``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..counts.measures import estimate
from ..model.robots import robot_from_dict
from ..numerics.start import PROBE_TARGETS, START_CANDIDATES
from ..study.dataset import Dataset, load_any_dataset
from ..study.pose_config import KIND
from . import figures as F
from .collision_pages import collisions_page, has_collisions
from .omega_pages import (
    COUNT_SYMBOLS,
    default_lam,
    fmt,
    headline,
    helpers_page,
    lam_label,
    omega_page,
    optimum_cells,
)
from .records import Link, Page, Prose, Section, slug
from .system_items import systems_section


@dataclass(frozen=True)
class PoseStudy:
    """A finished pose study: its directory, metadata and tables."""

    path: Path
    meta: dict
    tables: dict[str, pd.DataFrame]

    @property
    def name(self) -> str:
        """The study's name (its config's ``name``)."""
        return self.meta["study"]

    @property
    def file(self) -> str:
        """The study's measures page."""
        return f"{self.name}-pose-measures.html"

    @property
    def rolls(self) -> list[float]:
        """The socket rolls φ of the study, degrees."""
        return [float(v) for v in self.meta["config"]["roll_deg"]]

    def models(self) -> dict:
        """Every arm of the study by the name the study gives it."""
        cfg, robots = self.meta["config"], self.meta["robots"]
        return {
            cfg["robot1"]: robot_from_dict(robots["robot1"]),
            **{n: robot_from_dict(d) for n, d in zip(cfg["robot2"], robots["robot2"])},
        }

    def at_roll(self, roll: float) -> Dataset:
        """The study at one roll φ as a position study's Dataset (named "<name>-roll<φ>"), for the
        Ω and helper pages."""
        tables = {
            name: frame[np.isclose(frame["roll"], roll)].drop(columns="roll")
            if "roll" in frame
            else frame
            for name, frame in self.tables.items()
            if name != "optimum_overall"  # over every roll: not one roll's
        }
        meta = {**self.meta, "study": roll_name(self.name, roll)}
        return Dataset(meta, tables, self.path)


def roll_name(name: str, roll: float) -> str:
    """The name of a study's pages at roll φ."""
    return f"{name}-roll{slug(f'{roll:g}')}"


def is_pose_study(path: Path) -> bool:
    """True when ``path/metadata.json`` says ``"kind": "pose-failure"``."""
    meta = json.loads((Path(path) / "metadata.json").read_text(encoding="utf-8"))
    return meta.get("kind") == KIND


def load_pose_study(path: Path) -> PoseStudy:
    """The pose study in directory ``path`` (``dataset.load_any_dataset``: one line if it is
    unfinished or lacks a table)."""
    ds = load_any_dataset(path)
    return PoseStudy(ds.path, ds.meta, ds.tables)


def pose_pages(b, ps: PoseStudy) -> list[Page]:
    """The measures page, then per roll the Ω page, (helpers compared) the helpers page and (with
    [collisions]) the page with and without collisions."""
    pages = [measures_page(b, ps)]
    for roll in ps.rolls:
        view = ps.at_roll(roll)
        if view.compares_helpers:
            pages.append(helpers_page(b, view))
        pages.append(omega_page(b, view))
        if has_collisions(view):
            pages.append(collisions_page(b, view))
    return pages


def nav_links(ps: PoseStudy) -> list[Link]:
    """The study's pages in the navigation."""
    links = [Link(ps.file, f"{ps.name}: pose measures")]
    for roll in ps.rolls:
        name = roll_name(ps.name, roll)
        if len(ps.meta["config"]["robot2"]) > 1:
            links.append(Link(f"{name}-helpers.html", f"{ps.name}: helpers, φ = {roll:g}°"))
        links.append(Link(f"{name}-omega.html", f"{ps.name}: Ω_λ, φ = {roll:g}°"))
        if "collisions" in ps.meta:
            links.append(Link(f"{name}-collisions.html", f"{ps.name}: collisions, φ = {roll:g}°"))
    return links


def w1_rows(ps: PoseStudy) -> tuple[list, pd.DataFrame]:
    """|W1| by m and by postures with their SE: the table's rows and its data."""
    samples, volume = ps.tables["samples"], ps.meta["volume"]
    rows, data = [], []
    for column, what in (
        ("m1", "m: every in-limit joint-angle representative"),
        ("postures1", "postures: one per configuration modulo 2π"),
        ("m1_free", "m_free: the collision-free ones of m"),
    ):
        if column not in samples:  # a study without [collisions]
            continue
        value, se = estimate(samples[column].to_numpy(np.int64), volume)
        rows.append([what, fmt(float(value), float(se))])
        data.append({"count": column, "W1_m3": float(value), "W1_se_m3": float(se)})
    return rows, pd.DataFrame(data)


def _w1_caption(samples: int, sobol: int | None) -> str:
    """The |W1| table's caption: the mean and how its SE is formed (``sobol``: replicates)."""
    se = f"the spread of the {sobol} Sobol replicates' means" if sobol else "|S| · std/√N"
    return f"|S| · mean over the {samples} sample poses; SE {se}"


def _intro_context(ps: PoseStudy) -> dict:
    """The introduction's context (``pose_study_intro.html``): the study and its assumptions."""
    m, cfg = ps.meta, ps.meta["config"]
    return {
        "name": ps.name,
        "dataset": m["dataset"],
        "robot1": cfg["robot1"],
        "helpers": cfg["robot2"],
        "samples": m["samples"],
        "seed": cfg["seed"],
        # Monte Carlo's pages read as they did before a pose study could choose its sampler
        "sobol": cfg.get("replicates") if cfg.get("sampler") == "sobol" else None,
        "box": " × ".join(f"[{lo:g}, {hi:g}]" for lo, hi in cfg["box"]),
        "volume": f"{m['volume']:.4g}",
        "rolls": ", ".join(f"{v:g}°" for v in ps.rolls),
        "yaws": ", ".join(f"{v:g}°" for v in cfg["yaw2_deg"]),
        "lams": ", ".join(lam_label(v) for v in cfg["lam"]),
        "assumptions": m["assumptions"],
        "holds_nothing": ", ".join(m["holds_nothing"]) or "none",
        "failed": sum(m["failed_paths"].values()),
        "start_points": START_CANDIDATES,
        "probes": PROBE_TARGETS,
        "paths": m["paths"],
        "omega_pages": [
            Link(f"{roll_name(ps.name, r)}-omega.html", f"φ = {r:g}°") for r in ps.rolls
        ],
    }


def measures_page(b, ps: PoseStudy) -> Page:
    """|W1|, |W∩|(δ) and |Wf| with their SE, and what each number assumes."""
    m = ps.meta
    page = Page(ps.file, f"{ps.name}: fault tolerance of pose arms in R³ × SO(3)")
    context = _intro_context(ps)
    page.sections.append(Section(None, [Prose("pose_study_intro.html", context)]))
    rows, data = w1_rows(ps)
    page.sections.append(
        Section(
            "|W1| in R³ × SO(3)",
            [
                b.table(
                    ["count", "|W1| ± SE (m³)"],
                    rows,
                    caption=_w1_caption(m["samples"], context["sobol"]),
                    fid=f"{ps.name}-pose-w1",
                    data=data,
                )
            ],
        )
    )
    wcap = ps.tables["wcap"]
    page.sections.append(
        Section(
            "|W∩|(δ): poses both arms reach",
            [
                b.figure(
                    f"{ps.name}-pose-wcap",
                    F.wcap_vs_delta(wcap, "|W∩| against δ (m³)"),
                    wcap,
                    caption="Robot 2 reaches the same tool frame as robot 1. Error bars: ±2 SE; "
                    "the alternative definitions of |W∩| are in the legend (click to show).",
                )
            ],
        )
    )
    page.sections.append(_wf_section(b, ps))
    page.sections.append(_overall_section(b, ps))
    systems = systems_section(b, ps.name, m, "Polynomial systems")
    if systems is not None:
        page.sections.append(systems)
    return page


def _overall_section(b, ps: PoseStudy) -> Section:
    """Per segment the helpers ranked by their optimum of Ω_λ (m_f, and with [collisions] m_f_free,
    the headline's first) over (ψ, δ, a, φ), at every λ, with the cells and helpers tied with it."""
    opt = ps.tables["optimum_overall"]
    counts = [c for c in ("held", "held_free") if c in set(opt["count"])]
    counts.sort(key=lambda c: c.endswith("_free") != (headline(ps) == "free"))
    header = ["segment", "λ", "robot 2", "rank", "ψ* (°)", "δ* (m)", "a*", "φ* (°)"]
    tables = []
    for k, count in enumerate(counts):
        held = opt[opt["count"] == count].sort_values(
            ["segment", "lam", "helper_rank"], kind="stable"
        )
        rows = [
            [
                r["segment"],
                lam_label(r["lam"]),
                r["robot2"],
                f"{r['helper_rank']}"
                + (" (tied with the best)" if r["helper_tied"] and r["helper_rank"] > 1 else ""),
                *optimum_cells(r, ("yaw2", "delta", "a", "roll")),
            ]
            for _, r in held.iterrows()
        ]
        tables.append(
            b.table(
                header + [f"Ω* ({COUNT_SYMBOLS[count]}) ± SE, m³", "cells tied"],
                rows,
                caption="Each helper's optimum of Ω_λ over every cell and socket roll, ranked per "
                "segment and λ on the same samples; cells tied: within 2 SE of the optimum "
                "(paired), the optimum included. The per-φ maps are the Ω pages'.",
                # the whole table, every count, for download once
                fid=f"{ps.name}-pose-optimum-overall" if k == 0 else None,
                data=opt,
            )
        )
    return Section("The best socket over (ψ, δ, a, φ)", tables)


def _wf_section(b, ps: PoseStudy) -> Section:
    """|Wf| and its pair count with their SE, per helper, roll, segment, δ and a."""
    wf = ps.tables["wf"]
    rows = [
        [
            r["robot2"],
            f"{r['roll']:g}",
            r["segment"],
            f"{r['delta']:.4g}",
            f"{r['a']:.4g}",
            f"{r['yaw2']:g}",
            fmt(r["wf"], r["wf_se"]),
            fmt(r["wf_pairs"], r["wf_pairs_se"]),
            int(r["failed_paths"]),
        ]
        for _, r in wf.iterrows()
    ]
    return Section(
        "|Wf|(δ, a, φ) per failure case",
        [
            b.table(
                [
                    "robot 2",
                    "φ (°)",
                    "segment",
                    "δ (m)",
                    "a",
                    "ψ (°)",
                    "|Wf| (m_f) ± SE",
                    "|Wf| (n_pairs) ± SE",
                    "failed paths",
                ],
                rows,
                caption="m³; m_f: robot-1 configurations robot 2 can hold through the socket; "
                "n_pairs: (robot 1, robot 2) configuration pairs",
                fid=f"{ps.name}-pose-wf",
                data=wf,
            )
        ],
    )


def pose_overview_section(b) -> Section:
    """The overview's table of the site's pose studies: |W1| and the best Ω_λ at λ = 1/3 (or the
    first λ) over (ψ, δ, a, φ) per study and helper, counting held configurations (the
    collision-free ones where the study headlines them)."""
    rows = []
    for ps in b.poses:
        w1 = w1_rows(ps)[0][0][1]
        opt = ps.tables["optimum_overall"]
        lam = default_lam(sorted(set(float(v) for v in opt["lam"])))
        count = "held_free" if headline(ps) == "free" else "held"
        best = opt[(opt["count"] == count) & np.isclose(opt["lam"], lam)]
        best = best.loc[best.groupby("robot2", sort=False)["omega"].idxmax()]
        for _, r in best.iterrows():
            rows.append(
                [
                    Link(ps.file, ps.name),
                    w1,
                    r["robot2"],
                    f"{r['roll']:g}",
                    lam_label(lam),
                    r["segment"],
                    f"{r['delta']:.4g}",
                    f"{r['a']:.4g}",
                    COUNT_SYMBOLS[count],
                    fmt(r["omega"], r["omega_se"]),
                ]
            )
    header = ["pose study", "|W1| (m) ± SE, m³", "robot 2", "φ* (°)", "λ", "segment", "δ*", "a*"]
    return Section(
        "Pose fault-tolerance studies",
        [
            b.table(
                header + ["count", "Ω* ± SE, m³"],
                rows,
                caption="Per helper, the failure case (segment) whose optimum Ω_λ over (ψ, δ, a, "
                "φ) is largest, and its socket roll φ*; poses uniform in robot 1's box × SO(3)",
            )
        ],
    )
