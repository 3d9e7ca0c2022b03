"""Options several verbs share (here, not in ``main``, which the study verbs would import back)."""

from __future__ import annotations

from dataclasses import replace

from ..errors import InputError
from ..model import units
from ..model.poses import POSE_COLUMNS, check_poses, quaternion_from_rpy
from .points import read_points


def failure_case(args, robot1=None):
    """The Grasp of --delta, --a, --segment (with --yaw2, --roll, and --robot2 loaded; without it
    robot 2 is robot 1's model) when all three are given, None when none are; InputError naming
    the option otherwise. With ``robot1``, also checked against it (``Grasp.check``)."""
    from ..counts.postfailure import Grasp
    from ..model.robot_files import load_robot

    given = {"--delta": args.delta, "--a": args.a, "--segment": args.segment}
    roll = getattr(args, "roll", None)
    if all(v is None for v in given.values()):
        if roll is not None:
            raise InputError("--roll", roll, "goes with a failure: give --delta, --a, --segment")
        return None
    missing = [k for k, v in given.items() if v is None]
    if missing:
        raise InputError(
            missing[0], None, "is needed with " + ", ".join(k for k in given if k not in missing)
        )
    units.check_angle(args.yaw2, "--yaw2")
    grasp = Grasp.make(
        args.delta,
        args.a,
        args.segment,
        args.yaw2,
        where=lambda field: f"--{field}",
        roll_deg=roll,
    )
    if getattr(args, "robot2", None):
        try:
            grasp = replace(grasp, robot2=load_robot(args.robot2))
        except InputError as exc:
            raise InputError("--robot2", exc.value, exc.problem) from None
    if robot1 is not None:
        try:
            grasp.check(robot1)
        except InputError as exc:
            raise InputError(f"--{exc.where}", exc.value, exc.problem) from None
    return grasp


def add_min_lever(p, number) -> None:
    """``--min-lever`` of the verbs that answer one grasp (``number(name)``: an argparse type)."""
    p.add_argument(
        "--min-lever",
        type=number("--min-lever"),
        default=0.0,
        help="metres: warn when the grasp point is nearer the failed joint's axis (a study's "
        "min_lever marks such cells infeasible; default 0, no check)",
    )


def target_rows(args, robot):
    """The targets of ``coopws solve``/``view``: points (T, dim), or a pose arm's pose rows (T, 7)
    from the coordinates and --quat / --rpy, or from --points."""
    from .. import api

    pose = robot.task == "pose"
    orientation = args.quat if args.quat is not None else args.rpy
    flag = "--quat" if args.quat is not None else "--rpy"
    if not pose and orientation is not None:
        raise InputError(flag, orientation, f"{robot.name} is a position arm: give a point only")
    if getattr(args, "points", None) is not None:
        if args.coords:
            raise InputError("coords", args.coords, "give either a target or --points, not both")
        if orientation is not None:
            raise InputError(flag, orientation, "--points gives each row's orientation: not both")
        return read_points(args.points, robot.dim, POSE_COLUMNS if pose else None)
    if not pose:
        return api.check_points(robot, [args.coords])
    if len(args.coords) != 3:
        raise InputError("coords", args.coords, f"{robot.name} needs X Y Z and --quat or --rpy")
    if orientation is None:
        raise InputError(
            "--quat", None, f"{robot.name} is a pose arm: give the orientation (--quat or --rpy)"
        )
    quat = args.quat if args.quat is not None else quaternion_from_rpy(*args.rpy).tolist()
    return check_poses([list(args.coords) + list(quat)], flag)


def add_collision_args(p, what: str, number) -> None:
    """--collisions (its help ``what``), --floor-z and --obstacle of ``solve`` and ``view``
    (``number(name)``: an argparse type)."""
    p.add_argument("--collisions", action="store_true", help=what)
    p.add_argument(
        "--floor-z",
        type=number("--floor-z"),
        metavar="Z",
        help="a floor at height Z metres in the arm's base frame (implies --collisions)",
    )
    p.add_argument(
        "--obstacle",
        nargs=7,
        type=float,  # finite and positive where it matters: checked by the Environment
        action="append",
        metavar=("CX", "CY", "CZ", "SX", "SY", "SZ", "YAW"),
        help="a box obstacle: centre and size in metres, yaw in degrees about z, in robot 1's "
        "base frame; repeatable (implies --collisions)",
    )


def warn_short_lever(robot1, grasp, min_lever: float) -> None:
    """One warning line on stderr when ``grasp`` leaves robot 1 less than ``min_lever`` of lever
    arm; the answer still comes (the counts hold, a study would mark the cell infeasible)."""
    from ..study.feasibility import length, lever_ok

    if length(min_lever, "--min-lever") == 0 or grasp is None:
        return
    if not lever_ok(robot1, [grasp.segment], [grasp.a], min_lever)[0, 0]:
        lever = robot1.lever_arm(robot1.segment(grasp.segment), grasp.a)
        units.warn(
            "--a",
            grasp.a,
            f"the grasp point is {lever:.4g} m from joint {robot1.segment(grasp.segment).body}'s "
            f"axis, under --min-lever {min_lever:g} m: little lever to drive the joint (a study "
            "marks such a cell infeasible)",
        )


def environment_of(args):
    """The Environment of --floor-z and --obstacle (InputError naming the option and obstacle)."""
    from ..model.collision import Environment

    return Environment.make(
        getattr(args, "floor_z", None),
        getattr(args, "obstacle", None) or (),
        "--floor-z",
        "--obstacle",
    )


def checked_environment(args):
    """The Environment of --floor-z and --obstacle when --collisions, a floor or a box asks for the
    checks; None when nothing does."""
    environment = environment_of(args)
    asked = getattr(args, "collisions", False) or environment.floor_z is not None
    return environment if asked or environment.boxes else None
