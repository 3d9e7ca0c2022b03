"""``coopws query``: the optimum of Ω_λ, its ties and the Ω grid, read from a finished dataset.

A position study's optimum is over (ψ, δ, a); a pose study's (``Dataset.is_pose``) over
(ψ, δ, a, φ) (its ``optimum_overall`` table, the ties in omega's ``tied_overall``), or with --roll
that roll's own (the ``optimum`` table's rows of φ, the ties in ``tied``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError


def add_query_verb(verbs, number) -> None:
    """Add ``query`` to the sub-command action ``verbs`` (``number(name)``: an argparse type)."""
    que = verbs.add_parser(
        "query",
        help="answer from a finished dataset (Ω grid, optimum, ties)",
        description="The optimum (δ*, a*) of Ω_λ per segment and λ (a pose study: (δ*, a*, φ*) "
        "over every socket roll, or with --roll at one), the cells statistically tied with it, "
        "and the Ω grid, read from a finished dataset.",
    )
    que.add_argument(
        "dataset", type=Path, help="a dataset directory written by `coopws precompute`"
    )
    que.add_argument(
        "--lam", type=number("--lam"), help="one of the dataset's λ values, e.g. 1/3 (default: all)"
    )
    que.add_argument("--segment", help="one of the dataset's segments (default: all)")
    que.add_argument("--robot2", help="one of the dataset's helper arms (default: all, ranked)")
    que.add_argument(
        "--roll",
        type=number("--roll"),
        help="a pose study: one of its socket rolls φ in degrees, the optimum at that roll "
        "(default: over every roll)",
    )
    que.add_argument(
        "--count",
        choices=("held", "pairs", "held_free", "pairs_free"),
        default="held",
        help="m_f (held robot-1 configurations, default) or n_pairs; with _free: their "
        "collision-free counts (a study with [collisions])",
    )
    que.add_argument(
        "--json", action="store_true", help="one JSON object per (segment, λ), with the whole grid"
    )


def cmd_query(args) -> None:
    """``coopws query``: the Ω optimum per (robot 2, segment, λ), its ties and the Ω grid, as
    text or one JSON object each, filtered by --lam, --segment, --robot2, --roll and --count."""
    from ..study.dataset import load_any_dataset

    ds = load_any_dataset(args.dataset)
    omega, optimum, tied = _study_rows(args, ds)
    n_helpers = optimum["robot2"].nunique()
    omega, optimum = selected(args, omega, optimum)
    # the helpers of one (segment, λ) together, best first
    optimum = optimum.sort_values(["segment", "lam", "helper_rank"], kind="stable")
    axes = ["yaw2", "delta", "a"] + (["roll"] if ds.is_pose else [])
    for _, row in optimum.iterrows():
        cells = omega[
            (omega["lam"] == row["lam"])
            & (omega["segment"] == row["segment"])
            & (omega["robot2"] == row["robot2"])
        ]
        ties = cells[cells[tied]]
        if args.json:
            print(json.dumps(_query_record(row, ties, cells, axes)))
        else:
            print(_query_text(ds.meta["dataset"], row, ties, cells, n_helpers, axes))


def _study_rows(args, ds):
    """(omega rows, optimum rows, the omega column that marks the ties) of the dataset's kind and
    --roll; InputError naming --roll when the dataset has no such roll."""
    omega = ds.tables["omega"]
    if not ds.is_pose:
        if args.roll is not None:
            raise InputError("--roll", args.roll, "a position study has no socket roll")
        return omega, ds.tables["optimum"], "tied"
    if args.roll is None:
        return omega, ds.tables["optimum_overall"], "tied_overall"
    rolls = np.array(ds.meta["config"]["roll_deg"], dtype=float)
    if not np.any(np.isclose(rolls, args.roll, atol=1e-9)):
        raise InputError(
            "--roll", args.roll, f"not in the dataset; has {', '.join(f'{v:g}' for v in rolls)}"
        )
    optimum = ds.tables["optimum"]
    return (
        omega[np.isclose(omega["roll"], args.roll, atol=1e-9)],
        optimum[np.isclose(optimum["roll"], args.roll, atol=1e-9)],
        "tied",
    )


def selected(args, omega, optimum):
    """The omega and optimum rows of --lam, --segment, --robot2 and --count; InputError naming the
    option whose value the dataset does not have."""
    if args.lam is not None:
        lams = np.array(sorted(set(omega["lam"])))
        if not np.any(np.isclose(lams, args.lam, atol=1e-9)):
            raise InputError(
                "--lam", args.lam, f"not in the dataset; has {', '.join(f'{v:g}' for v in lams)}"
            )
        omega = omega[np.isclose(omega["lam"], args.lam, atol=1e-9)]
        optimum = optimum[np.isclose(optimum["lam"], args.lam, atol=1e-9)]
    if args.segment is not None:
        if args.segment not in set(omega["segment"]):
            raise InputError(
                "--segment",
                args.segment,
                f"not in the dataset; has {', '.join(sorted(set(omega['segment'])))}",
            )
        omega, optimum = (
            omega[omega["segment"] == args.segment],
            optimum[optimum["segment"] == args.segment],
        )
    if args.robot2 is not None:
        helpers = list(dict.fromkeys(omega["robot2"]))
        if args.robot2 not in helpers:
            raise InputError(
                "--robot2", args.robot2, f"not in the dataset; has {', '.join(helpers)}"
            )
        omega, optimum = (
            omega[omega["robot2"] == args.robot2],
            optimum[optimum["robot2"] == args.robot2],
        )
    if args.count not in set(omega["count"]):
        raise InputError(
            "--count", args.count, "not in the dataset: its study has no [collisions] checked"
        )
    return omega[omega["count"] == args.count], optimum[optimum["count"] == args.count]


def _query_record(row, ties, cells, axes) -> dict:
    """One (robot 2, segment, λ) of ``coopws query --json``: the optimum at its cell ``axes``
    (ψ, δ, a, and a pose study's roll φ), its ties and the grid."""
    return {
        "robot2": row["robot2"],
        "helper_rank": int(row["helper_rank"]),
        "helper_tied": bool(row["helper_tied"]),
        "count": row["count"],
        "lam": row["lam"],
        "segment": row["segment"],
        **{axis: row[axis] for axis in axes},
        "omega": row["omega"],
        "omega_se": row["omega_se"],
        "tied": ties[[*axes, "omega"]].to_dict("records"),
        "grid": cells[[*axes, "omega", "omega_se"]].to_dict("records"),
    }


def _query_text(dataset: str, row, ties, cells, helpers: int, axes) -> str:
    """The optimum, its ties and the Ω grid (rows δ, columns a; per ψ, and per roll φ of a pose
    study) as text."""
    several_yaws = cells["yaw2"].nunique() > 1
    pose = "roll" in axes

    def where(t) -> str:
        return (
            f"(δ {t['delta']:.4g}, a {t['a']:.4g}"
            + (f", ψ {t['yaw2']:g}°" if several_yaws else "")
            + (f", φ {t['roll']:g}°" if pose else "")
            + ")"
        )

    rank = ""
    if helpers > 1:  # helper_tied: its optimum's paired difference from the best within 2 SE
        if row["helper_rank"] == 1:
            tied = ", the best"
        else:
            tied = ", tied with the best" if row["helper_tied"] else ", below the best"
        flag = bool(row["helper_tied"])
        rank = f" (helper rank {row['helper_rank']} of {helpers}{tied}; helper_tied = {flag})"
    roll = f", φ* = {row['roll']:g}°" if pose else ""
    lines = [
        f"{dataset}: robot 2 {row['robot2']}{rank}, segment {row['segment']}, "
        f"λ = {row['lam']:.6g}, count {row['count']}",
        f"  optimum  δ* = {row['delta']:.4g}, a* = {row['a']:.4g}{roll}, ψ = {row['yaw2']:g}°: "
        f"Ω = {row['omega']:.4f} ± {row['omega_se']:.4f}",
        f"  tied with it (paired difference < 2 SE): {len(ties)} "
        f"{'cell' if len(ties) == 1 else 'cells'}: "
        + ", ".join(where(t) for _, t in ties.iterrows()),
    ]
    for key, grid in cells.groupby(["roll", "yaw2"] if pose else ["yaw2"]):
        table = grid.pivot(index="delta", columns="a", values="omega")
        table.index = [f"δ={v:.4g}" for v in table.index]
        table.columns = [f"a={v:.3g}" for v in table.columns]
        at = f"φ = {key[0]:g}°, ψ = {key[1]:g}°" if pose else f"ψ = {key[0]:g}°"
        lines += [
            f"  Ω grid, {at} (rows δ, columns a):",
            table.to_string(float_format=lambda v: f"{v:.3f}"),
        ]
    return "\n".join(lines)
