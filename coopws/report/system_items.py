"""A polynomial system's section of a method page: its equations, how its start was solved and
the start's statistics, for a study's systems and a reachability map's."""

from __future__ import annotations

import pandas as pd

from ..numerics.start import PROBE_TARGETS
from .records import Prose, Section, slug


def _stat_cell(value) -> str:
    """A start-solve statistic as the page shows it: counts whole, seconds and means to 3 digits."""
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def _candidates(costs: list | None) -> dict:
    """The start's choice of p* among its candidate points (``start._best_start``) for the prose."""
    if not costs:
        return {"candidates": 0}
    reached = [c for c in costs if c is not None]
    return {
        "candidates": len(costs),
        "probes": PROBE_TARGETS,
        "unreached": len(costs) - len(reached),
        "first_cost": f"{costs[0]:.3g}",
        "chosen_cost": f"{min(reached):.3g}",
        "kept_first": costs[0] == min(reached),
    }


def system_items(b, owner: str, system: dict) -> list:
    """A system's equations and how its start was solved (prose), then its start statistics (a
    table whose id begins with ``owner``, the dataset or map it belongs to)."""
    st = system.get("start_stats", {})
    prose = Prose(
        "system.html",
        {
            **{
                k: system[k]
                for k in (
                    "name",
                    "unknowns",
                    "params",
                    "equations",
                    "degrees",
                    "total_degree",
                    "start_solutions",
                )
            },
            "paths": st.get("paths", "?"),
            "witness": st.get("witness", 0),
            "sampled": st.get("sampled", 0),
            "root_bound": st.get("root_bound", "?"),
            "loops": st.get("monodromy_loops", "?"),
            "seconds": f"{st.get('seconds', 0):.3g}",
            "codes": ", ".join(f"{k}: {v}" for k, v in sorted(st.get("codes", {}).items())),
            "coefficients": ", ".join(
                f"{k} = {v:.6g}" for k, v in system.get("coefficients", {}).items()
            ),
            **_candidates(st.get("start_candidate_costs")),
        },
    )
    stats = pd.DataFrame(
        [
            {
                "system": system["name"],
                **{k: v for k, v in st.items() if not isinstance(v, (dict, list))},
                **{f"code_{k}": v for k, v in st.get("codes", {}).items()},
            }
        ]
    )
    return [
        prose,
        b.table(
            [c.replace("_", " ") for c in stats.columns],  # headers that can wrap
            stats.map(_stat_cell).values.tolist(),  # the data files keep every digit
            caption="Start-solve statistics",
            fid=f"{owner}-start-{slug(system['name'])}",
            data=stats,
        ),
    ]


def systems_section(b, owner: str, meta: dict, title: str) -> Section | None:
    """The section of a map's or pose study's systems, or None for one written before its metadata
    kept them."""
    items = [item for system in meta.get("systems", []) for item in system_items(b, owner, system)]
    return Section(title, items) if items else None
