"""The site's overview page (the robots and each study's headline) and a page per robot (joints,
grasp segments, picture)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..model.meshes import segment_chords
from . import figures as F
from .omega_pages import counts_shown, fmt, lam_label, optimum_cells
from .pose_study_pages import pose_overview_section
from .reach_pages import overview_section
from .records import Link, Page, Prose, Section, slug
from .robot_picture import picture_pose, robot_picture


def _vec(values) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in values) + ")"


def _robot_link(name: str) -> Link:
    return Link(f"robot-{slug(name)}.html", name)


# ---- overview ---------------------------------------------------------------------------------
# size: one page, its sections in reading order
def index_page(b, robots) -> Page:
    """The overview page: the robots of the site's studies, and the studies."""
    page = Page("index.html", "Workspace multiplicity and fault tolerance of cooperating robots")
    page.sections.append(Section(None, [Prose("index_intro.html")]))
    rows = []
    for name in robots:
        r = b.models[name]
        rows.append(
            [
                _robot_link(name),
                str(r.n),
                r.kind,
                "planar" if r.planar else "spatial",
                ", ".join(f"{g.label} ({g.length:.4g})" for g in r.segments())
                if r.task == "position"
                else "none (a pose arm: its task is the tool frame)",
                r.source,
            ]
        )
    page.sections.append(
        Section(
            "The robots",
            [
                b.table(
                    ["robot", "joints", "convention", "kind", "grasp segments", "provenance"], rows
                )
            ],
        )
    )
    for s in b.studies:
        wcap = s.tables["wcap"]
        items = [
            Prose(
                "study_summary.html",
                {
                    "name": s.name,
                    "dataset": s.meta["dataset"],
                    "robot1": s.robot1,
                    "robot1_slug": slug(s.robot1),
                    "helpers": [_robot_link(h) for h in s.robot2],
                    "compares": s.compares_helpers,
                    "samples": s.meta["samples"],
                    "sampler": s.meta["config"]["sampler"],
                    "w1": fmt(wcap["W1"].iloc[0], wcap["W1_se"].iloc[0]),
                    "w1_free": (
                        fmt(wcap["W1_free"].iloc[0], wcap["W1_free_se"].iloc[0])
                        if "W1_free" in wcap
                        else None
                    ),
                    "notes": s.meta.get("notes", []),
                },
            )
        ]
        order = {c: k for k, c in enumerate(counts_shown(s))}  # the headline counts first
        opt = s.tables["optimum"].sort_values(
            ["count", "segment", "lam", "helper_rank"],
            key=lambda col: col.map(order) if col.name == "count" else col,
            kind="stable",
        )
        helper_cols = ["robot 2", "rank"] if s.compares_helpers else []
        rows = [
            [
                *([r["robot2"], int(r["helper_rank"])] if s.compares_helpers else []),
                r["count"],
                r["segment"],
                lam_label(r["lam"]),
                *optimum_cells(r),
            ]
            for _, r in opt.iterrows()
        ]
        caption = (
            "Headline: the optimum (δ*, a*) and its Ω per segment and λ ('held' counts held "
            "configurations of robot 1, 'pairs' counts pairs, '_free' the collision-free ones"
            + ("; rank: the helper arms ordered by their optimum)." if s.compares_helpers else ").")
        )
        items.append(
            b.table(
                [
                    *helper_cols,
                    "count",
                    "segment",
                    "λ",
                    "ψ (°)",
                    "δ*",
                    "a*",
                    "Ω_λ ± SE",
                    "cells tied",
                ],
                rows,
                caption=caption,
                fid=f"{s.name}-optimum",
                data=opt,
            )
        )
        page.sections.append(Section(f"Study {s.name}: headline results", items))
    if b.poses:
        page.sections.append(pose_overview_section(b))
    if b.maps:
        page.sections.append(overview_section(b))
    return page


# ---- robots -----------------------------------------------------------------------------------
def robot_page(b, name: str) -> Page:
    """A robot's page: its joint table and picture, and its grasp segments (a position arm) or its
    tool frame (a pose arm)."""
    r = b.models[name]
    page = Page(f"robot-{slug(name)}.html", f"Robot {name}")
    if r.task == "pose":
        maps = [Link(rm.file, "its reachability map") for rm in b.maps if rm.name == name]
        context = {"n": r.n, "kind": r.kind, "source": r.source, "maps": maps}
        items = [
            Prose("pose_robot_intro.html", context),
            _joints_table(b, name, r),
            _tool_table(b, name, r),
            _picture(b, name, r),
        ]
    else:
        items = [
            Prose(
                "robot_intro.html",
                {
                    "n": r.n,
                    "kind": r.kind,
                    "space": "planar" if r.planar else "spatial",
                    "held": ", ".join(f"{j} = {v:g}" for j, v in r.held) or "none",
                    "w1": f"{r.w1_exact():.5g}",
                    "source": r.source,
                },
            ),
            _joints_table(b, name, r),
            _segments_table(b, name, r),
            _picture(b, name, r),
            _configurations(b, name, r),
        ]
    page.sections.append(Section("Kinematics", items))
    return page


def _joints_table(b, name: str, r):
    joints = pd.DataFrame(r.joint_table())
    rows = [
        [
            row["joint"],
            row["name"],
            _vec(row["axis"]),
            _vec(row["origin"]),
            row["limits_deg"],
            f"{row['offset_deg']:g}",
        ]
        for _, row in joints.iterrows()
    ]
    return b.table(
        [
            "joint",
            "name",
            "axis (base frame, q = 0)",
            "origin (base frame, q = 0)",
            "limits (°)",
            "θ offset (°)",
        ],
        rows,
        caption="Joints",
        fid=f"robot-{slug(name)}-joints",
        data=joints,
    )


def _tool_table(b, name: str, r):
    """The tool frame at q = 0: its origin and axes in the base frame."""
    frame = r.fk_pose(np.zeros(r.n))
    parts = [("origin", frame[:3, 3])] + [(f"{a} axis", frame[:3, k]) for k, a in enumerate("xyz")]
    data = pd.DataFrame(
        [{"part": part, **{c: float(v) for c, v in zip("xyz", vec)}} for part, vec in parts]
    )
    return b.table(
        ["tool frame at q = 0", "base frame coordinates"],
        [[part, _vec(vec)] for part, vec in parts],
        caption="The tool frame (the chain's last frame moved to the tool point "
        f"{_vec(r.tip_point)} in it): the task is its position and orientation",
        fid=f"robot-{slug(name)}-tool",
        data=data,
    )


def _segments_table(b, name: str, r):
    frames = r.body_frames(np.zeros(r.n))
    ends = [(g, r.grasp_point(g, 0.0, frames), r.grasp_point(g, 1.0, frames)) for g in r.segments()]
    seg_rows = [
        {
            "segment": g.label,
            "body": g.body,
            "length": g.length,
            **{f"start_{c}": float(v) for c, v in zip("xyz", start)},
            **{f"end_{c}": float(v) for c, v in zip("xyz", end)},
        }
        for g, start, end in ends
    ]
    return b.table(
        ["segment", "body", "from (q = 0)", "to (q = 0)", "length"],
        [[g.label, g.body, _vec(start), _vec(end), f"{g.length:.6g}"] for g, start, end in ends],
        caption="Grasp segments",
        fid=f"robot-{slug(name)}-segments",
        data=pd.DataFrame(seg_rows),
    )


def _picture(b, name: str, r):
    """The arm's picture; its data the segments' chords (a position arm) or the chain's points."""
    q = picture_pose(r)
    angles = {f"q{j + 1}_deg": float(np.degrees(v)) for j, v in enumerate(q)}
    if r.task == "pose":
        data = pd.DataFrame(
            [
                {"point": k, **angles, **{c: float(v) for c, v in zip("xyz", p)}}
                for k, p in enumerate(r.polyline(q))
            ]
        )
        caption = "The arm's stick figure (joint origins and link vertices) with its tool point."
    else:
        data = pd.DataFrame(
            [
                {
                    "segment": g.label,
                    "body": g.body,
                    **angles,
                    **{f"start_{c}": float(v) for c, v in zip("xyz", p0)},
                    **{f"end_{c}": float(v) for c, v in zip("xyz", p1)},
                }
                for g, (p0, p1) in zip(r.segments(), segment_chords(r, q))
            ]
        )
        caption = (
            "The arm with its links (the meshes of its URDF where they resolve, else the stick "
            "figure) and its grasp segments on top: each segment should lie on its physical link."
        )
    return b.figure(
        f"robot-{slug(name)}-picture", robot_picture(r, q), data, height=560, caption=caption
    )


def _configurations(b, name: str, r):
    """The arm at q = 0 and at 30 % and 75 % of every joint range, its segments coloured."""
    lim = r.limits_rad
    configs = [
        np.zeros(r.n),
        lim[:, 0] + 0.3 * (lim[:, 1] - lim[:, 0]),
        lim[:, 0] + 0.75 * (lim[:, 1] - lim[:, 0]),
    ]
    fig = F.arm_3d(r, configs, f"{name} at three configurations, grasp segments coloured")
    rows = []
    for c, q in enumerate(configs):
        pts = r.polyline(q)
        for k, p in enumerate(pts):
            rows.append(
                {
                    "config": c,
                    **{f"q{j + 1}_deg": float(np.degrees(v)) for j, v in enumerate(q)},
                    "point": "root"
                    if k == 0
                    else ("task point" if k == pts.shape[0] - 1 else f"vertex {k}"),
                    **{a: float(p[i]) for i, a in enumerate("xyz"[: pts.shape[1]])},
                }
            )
    return b.figure(f"robot-{slug(name)}-arm", fig, pd.DataFrame(rows), height=520)
