"""CLI verbs for studies: precompute, measure, query (registered by coopws.cli.main)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from ..errors import InputError
from .options import add_min_lever


# size: the study verbs' options, one add_argument each, as --help lists them
def add_study_verbs(verbs, add_failure_args, number, seed) -> None:
    """Add precompute, measure, reach and query to the sub-command action ``verbs``; the option
    helpers come from ``cli.main`` (``number(name)``, ``seed``: argparse types)."""
    pre = verbs.add_parser(
        "precompute",
        help="run a study into a dataset directory",
        description="Run a study config (TOML) into OUT/<name>-<digest>/: metadata.json and "
        "parquet tables. Chunks are written atomically; a rerun resumes. A config with "
        "kind = 'pose-failure' is a pose arms' fault-tolerance study (README).",
    )
    pre.add_argument("study", type=Path, help="study config, e.g. precompute/planar2.toml")
    pre.add_argument(
        "--out", type=Path, default=Path("datasets"), help="output directory (default: datasets)"
    )
    pre.add_argument(
        "--workers", type=int, help="threads (local) or Dask workers (--scheduler local)"
    )
    pre.add_argument("--scheduler", help="'local' for a Dask LocalCluster, or a scheduler ADDRESS")
    pre.add_argument("--quiet", action="store_true", help="no progress bar")

    mea = verbs.add_parser(
        "measure",
        help="one-off workspace measures with standard errors",
        description="|W1|, and with --delta |W∩|; with --a and --segment |Wf| and Ω_λ.",
    )
    mea.add_argument("robot", help="robot 1: a built-in name (see `coopws robots`) or a robot file")
    mea.add_argument(
        "--samples", type=int, required=True, help="N, the samples drawn in the box (at least 2)"
    )
    mea.add_argument(
        "--seed",
        type=seed,
        required=True,
        help="seed of the samples (required: the estimates are random, and a seed makes them "
        "repeatable)",
    )
    mea.add_argument(
        "--sampler",
        choices=("mc", "sobol"),
        default="mc",
        help="uniform random (mc, default) or scrambled Sobol replicates",
    )
    mea.add_argument(
        "--replicates", type=int, help="Sobol replicates R, whose spread is the SE (default 8)"
    )
    mea.add_argument("--box", help="x0,x1,y0,y1[,z0,z1] in metres (default: the robot's box)")
    add_failure_args(mea)
    add_min_lever(mea, number)
    mea.add_argument(
        "--lam", type=number("--lam"), default=1.0 / 3.0, help="λ of Ω_λ (default 1/3)"
    )
    mea.add_argument(
        "--json", action="store_true", help="one JSON object (keys with their units in 'units')"
    )

    rea = verbs.add_parser(
        "reach",
        help="a pose arm's reachability map (voxels x orientations) and |W1| in R^3 x SO(3)",
        description="Per voxel of the arm's box, K poses (position uniform in the voxel, "
        "orientation uniform): the share reached, the mean m and postures, the dexterous voxels; "
        "|W1| with its SE. Writes OUT/<robot>-reach-<digest>/ (reach.parquet, metadata.json); "
        "blocks are written atomically, a rerun resumes.",
    )
    rea.add_argument("robot", help="a pose arm (task = 'pose'): a built-in name or a robot file")
    rea.add_argument(
        "--voxel", type=number("--voxel"), default=0.05, help="voxel edge in metres (default 0.05)"
    )
    rea.add_argument("--orientations", type=int, default=50, help="K poses per voxel (default 50)")
    rea.add_argument("--seed", type=seed, default=0, help="seed of the poses (default 0)")
    rea.add_argument(
        "--sampler",
        default="mc",
        help="uniform random (mc, default) or scrambled Sobol replicates (sobol; orientations by "
        "Shoemake's measure-preserving map)",
    )
    rea.add_argument(
        "--replicates", type=int, help="Sobol replicates R, whose spread is the SE (default 8)"
    )
    rea.add_argument(
        "--out", type=Path, default=Path("datasets"), help="output directory (default: datasets)"
    )
    rea.add_argument(
        "--workers", type=int, help="threads (local) or Dask workers (--scheduler local)"
    )
    rea.add_argument("--scheduler", help="'local' for a Dask LocalCluster, or a scheduler ADDRESS")
    rea.add_argument("--quiet", action="store_true", help="no progress bar")

    que = verbs.add_parser(
        "query",
        help="answer from a finished dataset (Ω grid, optimum, ties)",
        description="The optimum (δ*, a*) of Ω_λ per segment and λ, the cells statistically "
        "tied with it, and the Ω grid, read from a finished dataset.",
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
        "--count",
        choices=("held", "pairs", "held_free", "pairs_free"),
        default="held",
        help="m_f (held robot-1 configurations, default) or n_pairs; with _free: their "
        "collision-free counts (a study with [collisions])",
    )
    que.add_argument(
        "--json", action="store_true", help="one JSON object per (segment, λ), with the whole grid"
    )


def cmd_precompute(args) -> None:
    """``coopws precompute``: run (or resume) a study; prints its notes and dataset directory."""
    from ..study.pose_config import PoseStudyConfig, load_any_study
    from ..study.pose_study import pose_study
    from ..study.run import precompute

    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", args.workers, "must be at least 1")
    study = load_any_study(args.study)  # kind = "pose-failure": a pose fault-tolerance study
    for note in study.notes:  # stderr: stdout is the dataset path alone (d=$(coopws precompute …))
        print(f"note: {note}", file=sys.stderr)
    run = pose_study if isinstance(study, PoseStudyConfig) else precompute
    directory = run(study, args.out, args.workers, args.scheduler, args.quiet)
    print(directory)


def cmd_reach(args) -> None:
    """``coopws reach``: run (or resume) a reachability map; prints its figures (stderr) and its
    directory (stdout)."""
    import json

    from ..model.robot_files import load_robot
    from ..study.reach import ReachConfig, reach_map

    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", args.workers, "must be at least 1")
    default = 8 if args.sampler == "sobol" else 1
    replicates = default if args.replicates is None else args.replicates
    config = ReachConfig(
        load_robot(args.robot), args.voxel, args.orientations, args.seed, args.sampler, replicates
    )
    directory = reach_map(config, args.out, args.workers, args.scheduler, args.quiet)
    figures = json.loads((directory / "metadata.json").read_text())["figures"]
    print(
        f"|W1| = {figures['w1_m3']:.4g} ± {figures['w1_se_m3']:.2g} m³ (postures: "
        f"{figures['w1_postures_m3']:.4g} ± {figures['w1_postures_se_m3']:.2g}); reachable "
        f"{figures['reachable_volume_m3']:.4g} m³, dexterous "
        f"{figures['dexterous_volume_m3']:.4g} m³ "
        f"(all {figures['dexterous_orientations']} poses of a voxel); failed paths "
        f"{figures['failed_paths']} of {figures['paths']}",
        file=sys.stderr,
    )
    print(directory)


def _box(text, robot):
    if text is None:
        return robot.box().tolist()
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError("--box", text, "must be comma-separated numbers") from None
    if len(values) != 2 * robot.dim:
        raise InputError("--box", text, f"needs {2 * robot.dim} numbers for {robot.name}")
    return [values[i : i + 2] for i in range(0, len(values), 2)]


_MEASURE_OPTIONS = {
    "box": "--box",
    "replicates": "--replicates",
    "samples": "--samples",
    "robot1/robot2": "--robot2",
    "robot2": "--robot2",
    "segments": "--segment",
    "a": "--a",
}


def cmd_measure(args) -> None:
    """``coopws measure``: ``api.measure`` on the options, printed as lines or one JSON object."""
    from .. import api
    from .options import failure_case, warn_short_lever

    robot = api.load_robot(args.robot)
    if args.samples < 2:
        raise InputError("--samples", args.samples, "must be at least 2")
    # --delta alone gives |W∩|(δ); --a and --segment add |Wf| and Ω
    case = failure_case(args) if (args.a is not None or args.segment is not None) else None
    if case is not None:
        warn_short_lever(robot, case, args.min_lever)
    try:
        record = api.measure(
            args.robot,
            args.samples,
            args.seed,
            sampler=args.sampler,
            replicates=args.replicates,
            box=_box(args.box, robot),
            delta=args.delta,
            yaw2_deg=args.yaw2,
            grasp=case,
            robot2=args.robot2,
            lam=args.lam,
        )
    except InputError as exc:  # name the option, not the config key it became
        key = exc.where.removeprefix("measure: ")
        raise InputError(_MEASURE_OPTIONS.get(key, exc.where), exc.value, exc.problem) from None
    unit = "m^3" if robot.dim == 3 else "m^2"
    measures = [k for k in MEASURES if k in record]
    # the README's names and the units, beside the old keys (which other code reads)
    record["names"] = {k: MEASURES[k] for k in measures}
    record["units"] = {**{k: unit for k in measures}, "box": "m"}
    if args.json:
        print(json.dumps(record))
        return
    print(
        "\n".join(
            _measure_line(k, v, record) for k, v in record.items() if k not in ("names", "units")
        )
    )


# the measures of `measure`'s record, as the README's Conventions name them
MEASURES = {
    "W1": "|W1|",
    "wcap": "|W∩|",
    "wcap_area": "area of W1 ∩ W2",
    "wcap_min": "∫ min(m1, m2) over W1 ∩ W2",
    "wf": "|Wf| (m_f)",
    "wf_pairs": "|Wf| (n_pairs)",
    "omega": "Ω_λ (m_f)",
}


def _measure_line(key: str, value, record: dict) -> str:
    """One line of `measure`'s text output: a measure with its SE and unit, or a plain field."""
    if isinstance(value, dict) and "se" in value:
        extra = "".join(f", {k} = {v:.6g}" for k, v in value.items() if k not in ("value", "se"))
        unit = record["units"].get(key, "")
        return (
            f"{record['names'].get(key, key)} ({key}) = {value['value']:.6g} ± "
            f"{value['se']:.2g} {unit}{extra}"
        )
    return f"{key}: {value}"


def cmd_query(args) -> None:
    """``coopws query``: the Ω optimum per (robot 2, segment, λ), its ties and the Ω grid, as
    text or one JSON object each, filtered by --lam, --segment, --robot2 and --count."""
    from ..study.dataset import load_dataset

    ds = load_dataset(args.dataset)
    omega, optimum = _selected(args, ds.tables["omega"], ds.tables["optimum"])
    # the helpers of one (segment, λ) together, best first
    optimum = optimum.sort_values(["segment", "lam", "helper_rank"], kind="stable")
    n_helpers = ds.tables["optimum"]["robot2"].nunique()
    for _, row in optimum.iterrows():
        cells = omega[
            (omega["lam"] == row["lam"])
            & (omega["segment"] == row["segment"])
            & (omega["robot2"] == row["robot2"])
        ]
        ties = cells[cells["tied"]]
        if args.json:
            print(json.dumps(_query_record(row, ties, cells)))
        else:
            print(_query_text(ds.meta["dataset"], row, ties, cells, n_helpers))


def _selected(args, omega, optimum):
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


def _query_record(row, ties, cells) -> dict:
    """One (robot 2, segment, λ) of ``coopws query --json``: the optimum, its ties and the grid."""
    return {
        "robot2": row["robot2"],
        "helper_rank": int(row["helper_rank"]),
        "helper_tied": bool(row["helper_tied"]),
        "count": row["count"],
        "lam": row["lam"],
        "segment": row["segment"],
        "yaw2": row["yaw2"],
        "delta": row["delta"],
        "a": row["a"],
        "omega": row["omega"],
        "omega_se": row["omega_se"],
        "tied": ties[["yaw2", "delta", "a", "omega"]].to_dict("records"),
        "grid": cells[["yaw2", "delta", "a", "omega", "omega_se"]].to_dict("records"),
    }


def _query_text(dataset: str, row, ties, cells, helpers: int) -> str:
    """The optimum, its ties and the Ω grid (rows δ, columns a) as text."""
    several_yaws = cells["yaw2"].nunique() > 1
    psi = lambda t: f", ψ {t['yaw2']:g}°" if several_yaws else ""  # noqa: E731
    rank = ""
    if helpers > 1:  # helper_tied: its optimum's paired difference from the best within 2 SE
        if row["helper_rank"] == 1:
            tied = ", the best"
        else:
            tied = ", tied with the best" if row["helper_tied"] else ", below the best"
        flag = bool(row["helper_tied"])
        rank = f" (helper rank {row['helper_rank']} of {helpers}{tied}; helper_tied = {flag})"
    lines = [
        f"{dataset}: robot 2 {row['robot2']}{rank}, segment {row['segment']}, "
        f"λ = {row['lam']:.6g}, count {row['count']}",
        f"  optimum  δ* = {row['delta']:.4g}, a* = {row['a']:.4g}, ψ = {row['yaw2']:g}°: "
        f"Ω = {row['omega']:.4f} ± {row['omega_se']:.4f}",
        f"  tied with it (paired difference < 2 SE): {len(ties)} "
        f"{'cell' if len(ties) == 1 else 'cells'}: "
        + ", ".join(f"(δ {t['delta']:.4g}, a {t['a']:.4g}{psi(t)})" for _, t in ties.iterrows()),
    ]
    for yaw, grid in cells.groupby("yaw2"):
        table = grid.pivot(index="delta", columns="a", values="omega")
        table.index = [f"δ={v:.4g}" for v in table.index]
        table.columns = [f"a={v:.3g}" for v in table.columns]
        lines += [
            f"  Ω grid, ψ = {yaw:g}° (rows δ, columns a):",
            table.to_string(float_format=lambda v: f"{v:.3f}"),
        ]
    return "\n".join(lines)


def handlers() -> dict:
    """The study verbs' functions by verb name, for ``cli.main``'s dispatch."""
    return {
        "precompute": cmd_precompute,
        "measure": cmd_measure,
        "query": cmd_query,
        "reach": cmd_reach,
    }
