"""CLI verbs for studies: precompute, measure, reach (registered by coopws.cli.main; query is
``cli.query``'s)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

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

    from .query import add_query_verb

    add_query_verb(verbs, number)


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


def handlers() -> dict:
    """The study verbs' functions by verb name, for ``cli.main``'s dispatch."""
    from .query import cmd_query

    return {
        "precompute": cmd_precompute,
        "measure": cmd_measure,
        "query": cmd_query,
        "reach": cmd_reach,
    }
