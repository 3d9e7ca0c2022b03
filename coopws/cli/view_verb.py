"""``coopws view``: serve the live 3D viewer; with a pose study's --study, at its optimum's socket
placement (``pose_study_grasp``)."""

from __future__ import annotations

import json
import signal
import sys

from ..errors import InputError
from .options import failure_case
from .query import selected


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
    from .main import target_rows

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
        grasp, row = pose_study_grasp(args, robot)
        print(
            f"coopws view: the optimum of Ω_λ (λ = {row['lam']:.6g}, m_f) of {args.study.name}: "
            f"segment {grasp.segment}, robot 2 {row['robot2']}, δ {grasp.delta:g}, a {grasp.a:g}, "
            f"φ {grasp.roll_deg:g}°, ψ {grasp.yaw2_deg:g}°",
            file=sys.stderr,
        )
    else:
        grasp = failure_case(args, robot)
    # robot 2 as the grasp resolved it; before a failure the GUI may pick one later
    robot2 = grasp.robot2 if grasp is not None else args.robot2
    if robot.task == "pose":
        from ..viewer.pose import PoseViewerApp

        app = PoseViewerApp(
            robot,
            target,
            grasp,
            robot2,
            grasp.yaw2_deg if from_study else args.yaw2,
            port=args.port,
        )
    else:
        app = ViewerApp(robot, target, grasp, robot2, args.yaw2, args.study, args.port)
    _stop_on_signals()
    # a Ctrl-C right after the address is printed, before serve_forever's own handler, stops cleanly
    try:
        print(f"coopws view: serving {app.url} (Ctrl-C stops)", flush=True)
        app.serve_forever()
    except KeyboardInterrupt:
        app.stop()
    print("coopws view: stopped", flush=True)


def pose_study_grasp(args, robot1):
    """The Grasp of a pose study's optimum of Ω_λ over (ψ, δ, a, φ) with m_f, for ``coopws view
    --study``: λ of --lam (default 1/3 when the study has it, else its first), the segment of
    --segment (default: the one whose optimum is largest) and the helper of --robot2 (default:
    the best ranked); InputError naming the option (--study: not a pose study of ``robot1``)."""
    from types import SimpleNamespace

    from ..counts.postfailure import Grasp
    from ..report.omega_pages import default_lam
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
    chosen = SimpleNamespace(lam=lam, segment=args.segment, robot2=args.robot2, count="held")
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
