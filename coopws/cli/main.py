# size: the argparse declarations and the handlers of the verbs that print results, read together
"""The ``coopws`` command line. Bad input: one line on stderr naming the field and value, exit 2."""

from __future__ import annotations

import argparse
import ctypes
import errno
import math
import os
import re
import sys
from fractions import Fraction
from pathlib import Path

from .. import __version__
from ..errors import InputError, RunFault
from ..model import units
from . import robots_verb, view_verb
from .options import (
    add_collision_args,
    add_min_lever,
    environment_of,
    failure_case,
    target_rows,
    warn_short_lever,
)
from .records import (
    beyond_reach,
    collision_note,
    degrees,
    emit,
    free_fields,
    pair_free_fields,
    pair_verdict,
    verdict,
)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # "-0.2", "-2e-1" and "-1,1,-1,1" are values, not options (no option starts with a digit)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message):  # one line, no usage dump
        self.exit(2, f"coopws: error: {message}\n")


def _float(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            try:
                value = float(Fraction(text))  # "1/3", as study configs write λ
            except (ValueError, ZeroDivisionError):
                raise argparse.ArgumentTypeError(
                    f"{name} must be a number (got {text!r})"
                ) from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{name} must be finite (got {text!r})")
        return value

    return parse


def _coords(text):
    return _float("coordinate")(text)


# size: one argparse declaration per verb, read top to bottom as the --help pages are
def build_parser() -> argparse.ArgumentParser:
    """The ``coopws`` parser: one sub-command per verb (the study verbs from ``study_verbs``)."""
    parser = _Parser(
        prog="coopws",
        description="Workspace multiplicity and fault tolerance of cooperating robot arms.",
    )
    parser.add_argument("--version", action="version", version=f"coopws {__version__}")
    verbs = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser)

    robots = verbs.add_parser(
        "robots",
        help="list the built-in robots, or describe one robot (file)",
        description="List the built-in robots; given ROBOT, what coopws read from it: joints "
        "(axes, origins, limits), held joints, grasp segments (labels, lengths, study joint), "
        "reach and box.",
    )
    robots.add_argument(
        "robot", nargs="?", help="a built-in name, a robot TOML or a .urdf file to describe"
    )
    robots.add_argument("--json", action="store_true", help="print JSON instead of text")

    solve = verbs.add_parser(
        "solve",
        help="all IK configurations at points (pre- or post-failure)",
        description="Solve inverse kinematics at a point (or a CSV of points) by parameter "
        "homotopy. With --delta, --a and --segment: the post-failure counts "
        "m_f and n_pairs with robot 2 grasping robot 1.",
    )
    _add_point_args(solve)
    solve.add_argument(
        "--points",
        type=Path,
        help="CSV with columns x, y[, z] (a pose arm: x, y, z, qw, qx, qy, qz): one JSON line per "
        "row, one batch",
    )
    _add_orientation_args(solve)
    _add_failure_args(solve)
    add_min_lever(solve, _float)
    _add_roll_arg(solve)
    solve.add_argument(
        "--method",
        choices=("decomposed", "coupled"),
        default="decomposed",
        help="post-failure method (default: decomposed)",
    )
    solve.add_argument(
        "--seed", type=_seed, default=0, help="seed of the random start parameters p*"
    )
    add_collision_args(
        solve,
        "check every in-limit configuration against the arm itself: m_free, and per "
        "configuration collision_free and first_collision; after a failure each (robot 1, robot 2) "
        "pair, both arms and each other less the grasp contact: m_f_free and n_pairs_free",
        _float,
    )
    solve.add_argument("--json", action="store_true", help="print one JSON object per point")
    from .study_verbs import add_study_verbs

    add_study_verbs(verbs, _add_failure_args, _float, _seed)

    view_verb.add_view_verb(
        verbs, (_add_point_args, _add_orientation_args, _add_failure_args, _add_roll_arg), _float
    )

    site = verbs.add_parser(
        "site",
        help="render the offline static report from finished datasets",
        description="Render the static report (HTML, plotly.js, data downloads) from finished "
        "datasets: studies (coopws precompute) and reachability maps (coopws reach). Each "
        "--datasets path is a dataset or a directory of datasets.",
    )
    site.add_argument(
        "--datasets",
        type=Path,
        nargs="+",
        default=[Path("datasets")],
        help="dataset directories, or directories holding them (default: datasets)",
    )
    site.add_argument(
        "--out", type=Path, default=Path("public"), help="output directory (default: public)"
    )
    return parser


def _add_point_args(p):
    p.add_argument(
        "robot",
        help="built-in name (see `coopws robots`), a robot TOML (DH table or URDF sub-chain) "
        "or a .urdf file",
    )
    p.add_argument(
        "coords",
        nargs="*",
        type=_coords,
        metavar="X Y [Z]",
        help="the point (negative values work)",
    )


def _add_orientation_args(p):
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        "--quat",
        nargs=4,
        type=_float("--quat"),
        metavar=("W", "X", "Y", "Z"),
        help="a pose arm's target orientation: a unit quaternion, scalar first",
    )
    group.add_argument(
        "--rpy",
        nargs=3,
        type=_float("--rpy"),
        metavar=("R", "P", "Y"),
        help="a pose arm's target orientation: roll, pitch, yaw in degrees about the fixed axes "
        "x, y, z (URDF: R = Rz(Y)·Ry(P)·Rx(R))",
    )


def _add_roll_arg(p):
    p.add_argument(
        "--roll",
        type=_float("--roll"),
        help="a pose arm's failure: the socket's roll φ in degrees about the segment (default 0)",
    )


def _add_failure_args(p):
    p.add_argument(
        "--delta", type=_float("--delta"), help="base separation δ (robot 2 at (δ, 0, 0))"
    )
    p.add_argument("--a", type=_float("--a"), help="grasp position a in [0, 1] along the segment")
    p.add_argument("--segment", help="grasped segment: a joint number or 'tool'")
    p.add_argument("--robot2", help="robot 2 (default: robot 1)")
    p.add_argument(
        "--yaw2",
        type=_float("--yaw2"),
        default=180.0,
        help="robot 2's yaw ψ in degrees (default 180)",
    )


def _seed(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed must be an integer (got {text!r})") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"--seed must be a non-negative integer (got {text!r})")
    return value


def cmd_solve(args) -> None:
    """``coopws solve``: one record per point, robot 1's configurations, or after a failure
    (--delta, --a, --segment) the post-failure counts and the arm pairs."""
    from .. import api
    from ..counts.multiplicity import configurations

    robot = api.load_robot(args.robot)
    if robot.task == "pose":
        from .pose_solve import solve_poses

        solve_poses(args, robot, target_rows(args, robot))
        return
    api.ik_system(robot)  # the robot's own errors (joint count) before those of the points
    points = target_rows(args, robot)
    units.check_reach(robot, points, "--points" if args.points is not None else "point")
    grasp = failure_case(args, robot)
    warn_short_lever(robot, grasp, args.min_lever)
    obstacles = environment_of(args).boxes
    if grasp is None:
        sol = api.solve_points(robot, points, args.seed, args.collisions, args.floor_z, obstacles)
        collision_note(sol, "m_free")
        for t, point in enumerate(points):
            configs = [
                {
                    "joints_deg": degrees(q),
                    "real": True,
                    "within_limits": inside,
                    "residual": float(sol.result.residual[t, s]),
                    "max_imag": float(sol.counts.max_imag[t, s]),
                    **verdict(sol, t, s),
                }
                for s, q, inside in configurations(sol.counts, t, robot)
            ]
            record = {
                "robot": robot.name,
                "point": point.tolist(),
                "paths": int(sol.counts.q.shape[1]),
                "failed_paths": int(sol.counts.failed[t]),
                "singular_paths": int(sol.counts.singular[t]),
                "no_finite_solution": bool(sol.counts.no_finite[t]),
                "beyond_reach": beyond_reach(robot, point),
                "m": int(sol.counts.m[t]),
                "postures": int(sol.counts.postures[t]),
                "n_real": int(sol.counts.n_real[t]),
                **free_fields(sol, t),
                "configurations": configs,
            }
            emit(record, args.json)
        return
    _solve_post_failure(args, robot, points, grasp, obstacles)


def _solve_post_failure(args, robot, points, grasp, obstacles) -> None:
    """``coopws solve`` after a failure: one record per point, from ``api.solve_post_failure``."""
    from .. import api

    try:
        res = api.solve_post_failure(
            robot,
            points,
            grasp,
            args.method,
            args.seed,
            args.method == "decomposed",
            args.collisions,
            args.floor_z,
            obstacles,
        )
    except InputError as exc:
        if exc.where != "method":
            raise
        raise InputError("--method", exc.value, exc.problem) from None
    collision_note(res, "m_f_free, n_pairs_free")
    for t, point in enumerate(points):
        robot1 = [
            {
                "joints_deg": degrees(c.q1),
                "within_limits": c.within_limits,
                "held": c.held,
                "max_imag": c.max_imag,
            }
            for c in res.robot1(t)
        ]
        pairs = [
            {
                "joints_deg": degrees(p.q1),
                "joints2_deg": degrees(p.q2),
                "grasp_point": p.grasp.tolist(),
                "within_limits": p.within_limits,
                "max_imag": p.max_imag,
                **pair_verdict(res, p),
            }
            for p in res.pairs(t)
        ]
        record = {
            "method": res.method,
            "robot": robot.name,
            "point": point.tolist(),
            "beyond_reach": beyond_reach(robot, point),
            "m_f": int(res.m_f[t]),
            "n_pairs": int(res.n_pairs[t]),
            **pair_free_fields(res, t),
            "paths": res.paths(t),
            "failed_paths": int(res.failed[t]),
            "singular_paths": int(res.singular[t]),
            "robot1": robot1,
            "configurations": pairs,
        }
        emit(record, args.json)


def cmd_site(args) -> None:
    """``coopws site``: render the static report from the datasets; prints its index page."""
    from ..report.site import build_site

    out = build_site(args.datasets, args.out)
    print(out / "index.html")


def _reuse_freed_memory() -> None:
    """Keep freed memory for the next allocation (glibc): numpy's large temporaries otherwise come
    back from the kernel as fresh pages every time, a page fault per 4 KiB, a tenth of a study's
    time."""
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc: its own allocator's defaults
        return
    m_trim_threshold, m_mmap_threshold = -1, -3  # malloc.h
    libc.mallopt(m_mmap_threshold, 1 << 30)
    libc.mallopt(m_trim_threshold, (1 << 31) - 1)


# a write that failed for want of room: a fault of the run, not of the code (no traceback)
_OUT_OF_SPACE = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


def main(argv=None) -> int:
    """Run one ``coopws`` command (``argv``: the arguments, default ``sys.argv[1:]``); returns
    the exit status: 0, 2 for bad input, 1 for a failed run."""
    _reuse_freed_memory()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        from .study_verbs import handlers

        if "COOPWS_KERNELS" in os.environ:  # refused before any output is begun
            from ..numerics.kernels import kernel_tier

            kernel_tier()
        {
            "robots": robots_verb.cmd_robots,
            "solve": cmd_solve,
            "view": view_verb.cmd_view,
            "site": cmd_site,
            **handlers(),
        }[args.verb](args)
    except InputError as exc:
        print(f"coopws: error: {exc}", file=sys.stderr)
        return 2
    except RunFault as exc:
        print(f"coopws: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        return 0
    except OSError as exc:
        if exc.errno not in _OUT_OF_SPACE:
            raise
        return _write_fault(exc)
    return 0


def _write_fault(exc: OSError) -> int:
    """One line for a write that failed (the file it names, else the output); the status 1."""
    print(f"coopws: error: writing {exc.filename or 'the output'}: {exc.strerror}", file=sys.stderr)
    return 1


# verbs that leave no thread, server or worker behind once main() returns
_NOTHING_LEFT_RUNNING = {"solve", "robots"}


def run() -> None:
    """The ``coopws`` command: ``main()``, then for a quick verb an exit without the interpreter's
    teardown, which frees a first use's compiled kernels one object at a time (~1 s of a 13 s first
    use, BENCHMARKS.md); every output is written and closed by then."""
    status = main()
    if sys.argv[1:2] and sys.argv[1] in _NOTHING_LEFT_RUNNING:
        try:
            sys.stdout.flush()
        except BrokenPipeError:  # a reader that stopped early (`| head`) wants no more
            pass
        except OSError as exc:  # a full disk, say: the output is incomplete
            status = _write_fault(exc)
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)


if __name__ == "__main__":
    run()
