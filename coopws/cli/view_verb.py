"""``coopws view``: serve the live 3D viewer; with a pose study's --study, at its optimum's socket
placement (``pose_study_grasp``)."""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

from ..errors import InputError
from .options import add_collision_args, checked_environment, failure_case, target_rows
from .query import selected


def add_view_verb(verbs, add_shared, number) -> None:
    """Add ``view`` to the sub-command action ``verbs``: ``add_shared``, the functions adding the
    options it shares with ``solve`` (the target, orientation, failure and roll), then its own
    (``number(name)``: an argparse type)."""
    view = verbs.add_parser(
        "view",
        help="live 3D view of the configurations at a point or pose (viser)",
        description="Serve a live 3D view (viser, on 127.0.0.1) of every configuration at a "
        "point, pre-failure or, with --delta, --a and --segment, post-failure; "
        "the GUI moves the point and the grasp and re-solves. A pose arm: at the pose "
        "X Y Z with --quat or --rpy, after a failure also with --roll. Ctrl-C stops it.",
    )
    for add in add_shared:
        add(view)
    add_collision_args(
        view,
        "check every in-limit configuration (pair) as `solve --collisions` does: the colliding "
        "ones drawn purple, their first colliding pair's links red",
        number,
    )
    view.add_argument(
        "--study",
        type=Path,
        metavar="DATASET",
        help="a study dataset directory: its samples as a point cloud coloured by m1; a pose "
        "study: its optimum's socket placement (δ, a, φ, ψ, segment, helper) at the pose given",
    )
    view.add_argument(
        "--lam",
        type=number("--lam"),
        help="with a pose study's --study: the λ of the optimum shown (default 1/3 when the "
        "study has it, else its first)",
    )
    view.add_argument(
        "--port", type=int, default=8080, help="port on 127.0.0.1 (default 8080; 0: any free one)"
    )


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _stop_on_signals() -> None:
    """Ctrl-C and SIGTERM stop the server cleanly, also where the parent left SIGINT ignored or
    blocked (a script's background job inherits SIGINT ignored, and Python then keeps it so)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)


def cmd_view(args) -> None:
    """``coopws view``: serve the live 3D viewer until Ctrl-C."""
    from .. import api
    from ..viewer.app import ViewerApp

    robot = api.load_robot(args.robot)
    from_study = robot.task == "pose" and args.study is not None
    if args.lam is not None and not from_study:
        raise InputError("--lam", args.lam, "goes with a pose study's --study")
    if from_study and len(args.coords) != 3:
        raise InputError(
            "coords",
            args.coords,
            "--study gives the socket's placement (the study's optimum), not the pose: give "
            "X Y Z and --quat or --rpy",
        )
    target = target_rows(args, robot)[0]
    if from_study:
        from ..report.omega_pages import COUNT_SYMBOLS

        grasp, row = pose_study_grasp(args, robot)
        count = COUNT_SYMBOLS[row["count"]]
        print(
            f"coopws view: the optimum of Ω_λ (λ = {row['lam']:.6g}, {count}) of "
            f"{args.study.name}: segment {grasp.segment}, robot 2 {row['robot2']}, "
            f"δ {grasp.delta:g}, a {grasp.a:g}, φ {grasp.roll_deg:g}°, ψ {grasp.yaw2_deg:g}°",
            file=sys.stderr,
        )
    else:
        grasp = failure_case(args, robot)
    environment = checked_environment(args)
    # robot 2 as the grasp resolved it; before a failure the GUI may pick one later
    robot2 = grasp.robot2 if grasp is not None else args.robot2
    yaw2 = grasp.yaw2_deg if from_study else args.yaw2
    if robot.task == "pose":
        from ..viewer.pose import PoseViewerApp

        app = PoseViewerApp(
            robot, target, grasp, robot2, yaw2, port=args.port, environment=environment
        )
    else:
        app = ViewerApp(
            robot, target, grasp, robot2, yaw2, args.study, args.port, environment=environment
        )
    _stop_on_signals()
    # a Ctrl-C right after the address is printed, before serve_forever's own handler, stops cleanly
    try:
        print(f"coopws view: serving {app.url} (Ctrl-C stops)", flush=True)
        app.serve_forever()
    except KeyboardInterrupt:
        app.stop()
    print("coopws view: stopped", flush=True)


def pose_study_grasp(args, robot1):
    """The Grasp of a pose study's optimum of Ω_λ over (ψ, δ, a, φ) with its headline count (m_f,
    or m_f_free where its [collisions] headline the collision-free counts, as the site's overview
    does), for ``coopws view --study``: λ of --lam (default 1/3 when the study has it, else its
    first), the segment of --segment (default: the one whose optimum is largest) and the helper of
    --robot2 (default: the best ranked); InputError naming the option (--study: not a pose study
    of ``robot1``)."""
    from types import SimpleNamespace

    from ..counts.postfailure import Grasp
    from ..report.omega_pages import default_lam, headline
    from ..study.dataset import load_any_dataset

    for flag, value in (("--delta", args.delta), ("--a", args.a), ("--roll", args.roll)):
        if value is not None:
            raise InputError(flag, value, "is the study's optimum with --study: leave it out")
    try:
        ds = load_any_dataset(args.study)
    except InputError as exc:
        raise InputError("--study", exc.value, exc.problem) from None
    if not ds.is_pose:
        raise InputError(
            "--study", str(args.study), f"is a position study; {robot1.name} is a pose arm"
        )
    models = ds.models()
    if json.dumps(models[ds.robot1].digest_fields(), sort_keys=True) != json.dumps(
        robot1.digest_fields(), sort_keys=True
    ):
        raise InputError(
            "--study", str(args.study), f"is a study of robot {ds.robot1}, not of {robot1.name}"
        )
    optimum = ds.tables["optimum_overall"]
    lam = default_lam(sorted(set(optimum["lam"]))) if args.lam is None else args.lam
    count = "held_free" if headline(ds) == "free" else "held"
    chosen = SimpleNamespace(lam=lam, segment=args.segment, robot2=args.robot2, count=count)
    _, optimum = selected(chosen, ds.tables["omega"], optimum)
    row = optimum.sort_values(["omega", "helper_rank"], ascending=[False, True]).iloc[0]
    grasp = Grasp(
        float(row["delta"]),
        float(row["a"]),
        str(row["segment"]),
        float(row["yaw2"]),
        models[row["robot2"]],
        float(row["roll"]),
    )
    grasp.check(robot1)
    return grasp, row
