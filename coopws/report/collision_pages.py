"""A study's "with and without collisions" page: what the collision verdicts assume, |W1| beside
|W1_free|, and each optimum of Ω_λ on every configuration beside the one on the collision-free
configurations, with how far it moves."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..study.dataset import Dataset
from .omega_pages import COUNT_SYMBOLS, fmt, headline, lam_label
from .records import Page, Prose, Section

KEYS = ["robot2", "lam", "segment"]


def has_collisions(s: Dataset) -> bool:
    """The study has a [collisions] table (checked or not: the page says which)."""
    return "collisions" in s.meta


def collisions_page(b, s: Dataset) -> Page:
    """The collision verdicts' assumptions, then both counts side by side."""
    page = Page(f"{s.name}-collisions.html", f"{s.name}: with and without collisions")
    c = s.meta["collisions"]
    context = {**c, "robot1": s.robot1, "kind": s.meta.get("kind")}  # a pose study: the socket
    page.sections.append(Section(None, [Prose("collisions_intro.html", context)]))
    if not c["checked"]:
        return page
    page.sections.append(Section("Robot 1's workspace", [_workspace_table(b, s)]))
    page.sections.append(
        Section("The fault-tolerant workspace with and without collisions", [_wf_table(b, s)])
    )
    for count in ("held", "pairs"):
        moved = optimum_moves(s.tables["optimum"], s.tables["omega"], count)
        page.sections.append(
            Section(
                f"The optimum of Ω_λ with and without collisions ({COUNT_SYMBOLS[count]})",
                [_moves_table(b, s, count, moved)],
            )
        )
    return page


def _workspace_table(b, s: Dataset):
    """|W1| and |W1_free| with their SEs, and the share of robot 1's configurations left."""
    w = s.tables["wcap"].iloc[0]
    share = w["W1_free"] / w["W1"] if w["W1"] > 0 else float("nan")
    data = pd.DataFrame([{k: w[k] for k in ("W1", "W1_se", "W1_free", "W1_free_se")}])
    return b.table(
        ["|W1| ± SE", "|W1_free| ± SE", "free share"],
        [[fmt(w["W1"], w["W1_se"]), fmt(w["W1_free"], w["W1_free_se"]), f"{share:.1%}"]],
        caption="The volume of robot 1's workspace weighted by its configurations (m1), and by its "
        "collision-free ones (m1_free): the same samples.",
        fid=f"{s.name}-collisions-w1",
        data=data,
    )


def largest_wf(wf: pd.DataFrame) -> pd.DataFrame:
    """Per (helper, segment): the feasible cell with the largest |Wf| and the one with the largest
    |Wf_free|, their values, and |Wf_free| at the first (what collisions leave of it)."""
    rows = []
    feasible = wf[wf["feasible"]]
    for (helper, seg), part in feasible.groupby(["robot2", "segment"], sort=False):
        best, best_free = part.loc[part["wf"].idxmax()], part.loc[part["wf_free"].idxmax()]
        rows.append(
            {
                "robot2": helper,
                "segment": seg,
                **{k: best[k] for k in ("yaw2", "delta", "a", "wf", "wf_se")},
                "wf_free_there": best["wf_free"],
                **{f"{k}_free": best_free[k] for k in ("yaw2", "delta", "a")},
                "wf_free": best_free["wf_free"],
                "wf_free_se": best_free["wf_free_se"],
            }
        )
    return pd.DataFrame(rows)


def _wf_table(b, s: Dataset):
    """|Wf| beside |Wf_free|: each one's largest cell per helper and failure case."""
    data = largest_wf(s.tables["wf"])
    rows = [
        [
            r["segment"],
            *([r["robot2"]] if s.compares_helpers else []),
            fmt(r["wf"], r["wf_se"]),
            f"({r['delta']:.4g}, {r['a']:.4g})",
            fmt(r["wf_free_there"]),
            fmt(r["wf_free"], r["wf_free_se"]),
            f"({r['delta_free']:.4g}, {r['a_free']:.4g})",
        ]
        for _, r in data.iterrows()
    ]
    return b.table(
        [
            "segment",
            *(["robot 2"] if s.compares_helpers else []),
            "largest |Wf| ± SE",
            "at (δ, a)",
            "|Wf_free| there",
            "largest |Wf_free| ± SE",
            "at (δ, a)",
        ],
        rows,
        caption="|Wf| counts robot 1's configurations held by an in-limit pair (m_f), |Wf_free| "
        "those held by a collision-free pair (m_f_free); over the feasible cells.",
        fid=f"{s.name}-collisions-wf",
        data=data,
    )


def optimum_moves(optimum: pd.DataFrame, omega: pd.DataFrame, count: str) -> pd.DataFrame:
    """Per (helper, λ, segment): the optimum of ``count`` (e.g. "held") and of its free twin, how
    far it moves (δ, a), and the free Ω at the collision-blind optimum with whether it is tied
    with the free optimum (within 2 SE, paired)."""
    free = f"{count}_free"
    both = optimum[optimum["count"] == count].merge(
        optimum[optimum["count"] == free], on=KEYS, suffixes=("", "_free")
    )
    # the collision-free Ω at the cell the collision-blind optimum chose
    cells = omega[omega["count"] == free][[*KEYS, "yaw2", "delta", "a", "omega", "tied"]]
    blind = both[[*KEYS, "yaw2", "delta", "a"]].merge(cells, on=[*KEYS, "yaw2", "delta", "a"])
    both = both.merge(
        blind[[*KEYS, "omega", "tied"]].rename(
            columns={"omega": "omega_free_at_blind", "tied": "blind_tied"}
        ),
        on=KEYS,
    )
    both["delta_moved"] = both["delta_free"] - both["delta"]
    both["a_moved"] = both["a_free"] - both["a"]
    both["yaw2_moved"] = both["yaw2_free"] - both["yaw2"]
    both["moved"] = ~(
        np.isclose(both["delta_moved"], 0.0)
        & np.isclose(both["a_moved"], 0.0)
        & np.isclose(both["yaw2_moved"], 0.0)
    )
    return both


def _moves_table(b, s: Dataset, count: str, moved: pd.DataFrame):
    """One row per (segment, λ, helper): both optima and what choosing the blind one costs."""
    symbol, free = COUNT_SYMBOLS[count], COUNT_SYMBOLS[f"{count}_free"]
    rows = [
        [
            r["segment"],
            lam_label(r["lam"]),
            *([r["robot2"]] if s.compares_helpers else []),
            fmt(r["omega"], r["omega_se"]),
            f"({r['delta']:.4g}, {r['a']:.4g})",
            fmt(r["omega_free"], r["omega_se_free"]),
            f"({r['delta_free']:.4g}, {r['a_free']:.4g})",
            f"Δδ = {r['delta_moved']:+.4g}, Δa = {r['a_moved']:+.4g}" if r["moved"] else "no",
            fmt(r["omega_free_at_blind"]),
            "yes" if r["blind_tied"] else "no",
        ]
        for _, r in moved.sort_values(["segment", "lam", "robot2"], kind="stable").iterrows()
    ]
    lead = "collision-free" if headline(s) == "free" else "every configuration"
    return b.table(
        [
            "segment",
            "λ",
            *(["robot 2"] if s.compares_helpers else []),
            f"Ω* ({symbol}) ± SE",
            "(δ*, a*)",
            f"Ω* ({free}) ± SE",
            "(δ*, a*) free",
            "moved",
            f"Ω ({free}) at the first (δ*, a*)",
            "tied with the free optimum",
        ],
        rows,
        caption=f"Ω_λ's optimum counting every in-limit configuration ({symbol}) beside the one "
        f"counting the collision-free configurations ({free}); the last two columns: what the "
        "collision-blind placement is worth once collisions count, and whether it is within 2 SE "
        f"(paired) of the collision-free optimum. The site's headline: {lead}.",
        fid=f"{s.name}-collisions-{count}",
        data=moved,
    )
