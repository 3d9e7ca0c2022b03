"""The Python API the CLI is built on (and that a notebook calls directly).

>>> from coopws import api
>>> puma = api.load_robot("puma3")
>>> ik = api.solve_points(puma, [[0.4, 0.2, 0.3]])          # robot-1 IK, m(x) per point
>>> ik.counts.m.tolist()
[4]
>>> pf = api.solve_post_failure(puma, [[0.4, 0.2, 0.3]], api.Grasp(delta=0.9, a=0.5, segment="3"))
>>> pf.m_f.tolist(), pf.n_pairs.tolist()
([3], [6])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .counts.collisions import (
    FreeCounts,
    PairFreeCounts,
    free_counts,
    pair_free_counts,
    verdicts,
)
from .counts.multiplicity import IKCounts, ik_counts, pose_counts
from .counts.posefailure import pose_decomposed
from .counts.postfailure import Grasp, coupled, decomposed
from .counts.result import PostFailure
from .errors import InputError
from .model.collision import Box, Environment, NoCollisionModel, collision_model, pair_model
from .model.poses import check_poses, poses_from
from .model.robot_files import load_robot
from .model.robots import Robot
from .model.socket import socket_frames
from .numerics.coupled_pose import coupled_pose_system
from .numerics.pose_systems import pose_system
from .numerics.solve import SolveResult, solver_for
from .numerics.systems import coupled_system, ik_system

__all__ = [
    "load_robot",
    "ik_system",
    "coupled_pose_system",
    "coupled_system",
    "solver_for",
    "solve_points",
    "solve_poses",
    "pose_system",
    "PoseSolution",
    "solve_post_failure",
    "solve_pose_failure",
    "Grasp",
    "IKSolution",
    "PostFailure",
    "check_points",
    "measure",
    "collision_free",
    "pair_collision_free",
    "FreeCounts",
    "PairFreeCounts",
    "Box",
    "Environment",
]


@dataclass
class IKSolution:
    """Robot 1's IK at T points: the points (T, dim), the solver's result and the counts; with
    collisions asked for, ``free`` (m_free and the verdicts; None when the arm has no collision
    model) and ``collision_model`` (what was checked, or why nothing was)."""

    points: np.ndarray
    result: SolveResult
    counts: IKCounts
    free: FreeCounts | None = None
    collision_model: str | None = None


def collision_free(robot, q, floor_z: float | None = None, obstacles=()) -> tuple[np.ndarray, list]:
    """(N,) True where configuration q (N, n) radians hits neither the arm itself nor the floor
    at z = ``floor_z`` metres (None: no floor) nor an obstacle (``Box``, or rows CX CY CZ SX SY SZ
    YAW: metres, degrees), and per configuration its first colliding pair of names (a link and
    ``"floor"`` or ``"obstacle <i>"``; None where free). NoCollisionModel when the arm has none
    (README, "Collisions")."""
    robot = load_robot(robot)
    return verdicts(collision_model(robot, Environment.make(floor_z, obstacles)), q)


def pair_collision_free(
    robot1, q1, q2, grasp: Grasp, floor_z: float | None = None, obstacles=()
) -> tuple[np.ndarray, list]:
    """(N,) True where the pair of robot 1 at q1 (N, n1) and robot 2 (``grasp.robot2``, default
    robot 1's model, at Tx(δ)·Rz(ψ)) at q2 (N, n2), radians, is collision-free: each arm against
    itself, the floor and the obstacles, and the two arms against each other except robot 1's
    grasped body against robot 2's holding bodies (its last; a pose arm's last two, the socket);
    per pair its first colliding pair of names
    (``robot1/<link>``, ``robot2/<link>``, ``floor``, ``obstacle <i>``; README, "Collisions")."""
    robot1 = load_robot(robot1)
    robot2 = grasp.robot2 if grasp.robot2 is not None else robot1
    environment = Environment.make(floor_z, obstacles)
    model = pair_model(
        robot1, robot2, grasp.delta, grasp.yaw2_deg, grasp.on(robot1).body, environment
    )
    return verdicts(model, np.hstack([np.atleast_2d(q1), np.atleast_2d(q2)]))


def _environment(collisions: bool, floor_z, obstacles) -> Environment | None:
    """The environment when collisions are asked for (``collisions``, a floor or obstacles)."""
    if not collisions and floor_z is None and not len(obstacles):
        return None
    return Environment.make(floor_z, obstacles)


def _with_free(solution, environment: Environment | None, count):
    """``solution`` with its collision-free counts ``count()`` when collisions are asked for
    (``environment`` not None), or why there are none."""
    if environment is None:
        return solution
    try:
        solution.free = count()
        solution.collision_model = solution.free.kind
    except NoCollisionModel as exc:
        solution.collision_model = f"none: {exc}"
    return solution


def check_points(robot: Robot, points) -> np.ndarray:
    """Points as a (T, dim) float array, or an InputError naming the bad value."""
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InputError("point", points, "must be numbers") from None
    pts = np.atleast_2d(pts)
    if pts.ndim != 2 or pts.shape[1] != robot.dim:
        raise InputError("point", points, f"{robot.name} needs {robot.dim} coordinates per point")
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        raise InputError("point", pts[np.argmax(bad)].tolist(), "coordinates must be finite")
    return pts


def solve_points(
    robot,
    points,
    seed: int = 0,
    collisions: bool = False,
    floor_z: float | None = None,
    obstacles=(),
) -> IKSolution:
    """m(x) and the configurations at points (T, dim) for ``robot`` (a name, a file or a model);
    ``collisions`` (or a ``floor_z``, metres, or ``obstacles`` as for ``collision_free``) adds
    m_free and each configuration's verdict."""
    robot = load_robot(robot)
    pts = check_points(robot, points)
    environment = _environment(collisions, floor_z, obstacles)
    if environment is not None:
        _model_or_none(collision_model, robot, environment)  # bad geometry before the solve
    result = solver_for(ik_system(robot), seed).solve(pts)
    solution = IKSolution(pts, result, ik_counts(result, robot))
    return _with_free(
        solution, environment, lambda: free_counts(robot, solution.counts, environment)
    )


def _model_or_none(build, *args):
    """A collision model ``build(*args)`` (InputError for bad meshes), None when an arm has
    none."""
    try:
        return build(*args)
    except NoCollisionModel:
        return None


@dataclass
class PoseSolution:
    """A pose arm's IK at T poses: the pose rows (T, 7), the solver's result, the counts, and the
    position (metres) and orientation (radians) errors (T, S) of every real endpoint."""

    poses: np.ndarray
    result: SolveResult
    counts: IKCounts
    position_error: np.ndarray
    orientation_error: np.ndarray
    free: FreeCounts | None = None
    collision_model: str | None = None


def pose_arm(robot) -> Robot:
    """``robot`` loaded and checked to be a pose arm (task = "pose")."""
    robot = load_robot(robot)
    if robot.task != "pose":
        raise InputError(
            "robot",
            robot.name,
            "is a position arm: it takes points; a pose needs a robot file with task = 'pose'",
        )
    return robot


def solve_poses(
    robot,
    poses,
    rotations=None,
    seed: int = 0,
    collisions: bool = False,
    floor_z: float | None = None,
    obstacles=(),
) -> PoseSolution:
    """m(x, R) and the configurations of a pose arm at poses: rows (T, 7) (x, y, z, qw, qx, qy, qz;
    a unit quaternion, scalar first), or positions (T, 3) with ``rotations`` (T, 3, 3) matrices or
    a scipy ``Rotation``; ``collisions``, ``floor_z`` and ``obstacles`` as for ``solve_points``."""
    robot = pose_arm(robot)
    rows = check_poses(poses) if rotations is None else poses_from(poses, rotations)
    environment = _environment(collisions, floor_z, obstacles)
    if environment is not None:
        _model_or_none(collision_model, robot, environment)
    result = solver_for(pose_system(robot), seed).solve(rows)
    counts, errors = pose_counts(result, robot, rows)
    solution = PoseSolution(rows, result, counts, errors["position"], errors["orientation"])
    return _with_free(solution, environment, lambda: free_counts(robot, counts, environment))


def solve_post_failure(
    robot1,
    points,
    grasp: Grasp,
    method: str = "decomposed",
    seed: int = 0,
    solve_all_real: bool = False,
    collisions: bool = False,
    floor_z: float | None = None,
    obstacles=(),
) -> PostFailure:
    """m_f and n_pairs at points Q (T, dim) for ``grasp`` (robot 2: the model ``grasp.robot2``,
    default robot 1's), by ``decomposed`` or ``coupled``, with robot 1's configurations and the
    pairs.
    ``solve_all_real``: the decomposed method solves robot 2 at every real robot-1 solution's grasp
    point, not only the in-limit ones (so that the pairs outside the limits are listed too).
    ``collisions`` (or a ``floor_z`` or ``obstacles``, as for ``collision_free``; decomposed method
    only) adds ``free``: m_f_free, n_pairs_free and every in-limit pair's verdict
    (``pair_collision_free``)."""
    robot1 = load_robot(robot1)
    if robot1.task == "pose":
        raise InputError("robot", robot1.name, "is a pose arm: its failure is solve_pose_failure's")
    robot2 = grasp.robot2 if grasp.robot2 is not None else robot1
    pts = check_points(robot1, points)
    seg = grasp.check(robot1)
    if method not in ("decomposed", "coupled"):
        raise InputError("method", method, "must be 'decomposed' or 'coupled'")
    environment = _environment(collisions, floor_z, obstacles)
    if environment is not None:
        _pair_model_first(robot1, robot2, grasp, environment, method)
    ik1 = solve_points(robot1, pts, seed).counts
    if method == "coupled":
        system = coupled_system(robot1, seg.label, robot2, grasp.yaw2_deg)
        params = np.hstack(
            [pts, np.full((pts.shape[0], 1), grasp.delta), np.full((pts.shape[0], 1), grasp.a)]
        )
        result = solver_for(system, seed).solve(params)
        counts = coupled(robot1, robot2, result, holds_nothing=robot1.holds_nothing(seg, grasp.a))
    else:
        mask = ik1.real if solve_all_real else None
        solver2 = solver_for(ik_system(robot2), seed)
        counts = decomposed(robot1, ik1, grasp, solver2, robot2, mask)
    result = PostFailure(method, robot1, robot2, grasp, ik1, counts)
    return _with_free(
        result, environment, lambda: pair_free_counts(robot1, robot2, grasp, counts, environment)
    )


def _pair_model_first(robot1, robot2, grasp: Grasp, environment: Environment, method: str):
    """Before a solve: the method counts collisions (decomposed) and the pair's geometry loads
    (InputError otherwise; an arm without a collision model is reported after the solve)."""
    if method != "decomposed":
        raise InputError("method", method, "collision-free counts use the decomposed method")
    body = grasp.on(robot1).body
    _model_or_none(pair_model, robot1, robot2, grasp.delta, grasp.yaw2_deg, body, environment)


def solve_pose_failure(
    robot1,
    poses,
    grasp: Grasp,
    seed: int = 0,
    solve_all_real: bool = False,
    collisions: bool = False,
    floor_z: float | None = None,
    obstacles=(),
    method: str = "decomposed",
) -> PostFailure:
    """m_f and n_pairs of a pose arm at pose rows (T, 7) (``solve_poses``) for ``grasp`` (with its
    socket roll ``roll_deg``; robot 2 a pose arm, default robot 1's model). ``decomposed``:
    robot 1's pose IK, the socket frame of each of its solutions, robot 2's pose IK at every mated
    socket frame in one batch; ``coupled``: the coupled system of both arms
    (``coupled_pose_system``). The pairs carry their socket frames. ``solve_all_real``: robot 2
    is solved at every real robot-1 solution, not only the in-limit ones (decomposed).
    ``collisions``, ``floor_z`` and ``obstacles`` as for ``solve_post_failure`` (the grasp
    contact: the socket, ``pair_collision_free``; decomposed method only)."""
    robot1 = pose_arm(robot1)
    robot2 = grasp.robot2 if grasp.robot2 is not None else robot1
    segment = grasp.check(robot1)
    if method not in ("decomposed", "coupled"):
        raise InputError("method", method, "must be 'decomposed' or 'coupled'")
    environment = _environment(collisions, floor_z, obstacles)
    if environment is not None:
        _pair_model_first(robot1, robot2, grasp, environment, method)
    if method == "coupled":  # its system checks the arms before anything is solved
        system = coupled_pose_system(robot1, segment.label, robot2, grasp.yaw2_deg, grasp.roll)
    sol1 = solve_poses(robot1, poses, seed=seed)
    if method == "coupled":
        rows = sol1.poses
        params = np.hstack([rows, np.tile([grasp.delta, grasp.a], (len(rows), 1))])
        result = solver_for(system, seed).solve(params)
        counts = coupled(
            robot1, robot2, result, holds_nothing=robot1.holds_nothing(segment, grasp.a)
        )
        counts.sockets = socket_frames(
            robot1, segment, grasp.a, grasp.roll, robot1.body_frames(counts.q1)
        )
        return PostFailure(method, robot1, robot2, grasp, sol1.counts, counts)
    mask = sol1.counts.real if solve_all_real else None
    solver2 = solver_for(pose_system(robot2), seed)
    counts = pose_decomposed(robot1, sol1.counts, grasp, solver2, robot2, mask)
    result = PostFailure("decomposed", robot1, robot2, grasp, sol1.counts, counts)
    return _with_free(
        result, environment, lambda: pair_free_counts(robot1, robot2, grasp, counts, environment)
    )


def measure(
    robot1: str,
    samples: int,
    seed: int,
    *,
    sampler: str = "mc",
    replicates: int | None = None,
    box=None,
    delta: float | None = None,
    yaw2_deg: float = 180.0,
    grasp: Grasp | None = None,
    robot2: str | None = None,
    lam: float = 1.0 / 3.0,
) -> dict:
    """One-off workspace measures with standard errors, as ``coopws measure`` prints them.

    ``robot1``/``robot2``: built-in names or robot files; ``box``: [[lo, hi], ...] per axis
    (default: robot 1's box); ``delta`` (robot 2 at Tx(δ)·Rz(ψ), ψ = ``yaw2_deg``) gives |W∩|(δ);
    ``grasp`` (its δ, a, segment and ψ replace ``delta`` and ``yaw2_deg``) adds |Wf|, its pair
    count and Ω_λ. Returns {"W1": {"value", "se"}, ["wcap", "wcap_area", "wcap_min",] ["wf",
    "wf_pairs", "omega" (with "lam"),] ["notes",] "samples", "box", "failed_paths"}; the measures
    are in the units of |S| (m² for planar arms, m³ for spatial ones). InputError names the study
    key of a bad value (``measure: box``, ...).
    """
    from .study.measure import measure_study

    robot = load_robot(robot1)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise InputError("samples", samples, "must be at least 2")
    if grasp is not None:
        delta, yaw2_deg = grasp.delta, grasp.yaw2_deg
    config = {
        "name": "measure",
        "robot1": robot1,
        "box": robot.box().tolist() if box is None else box,
        "samples": samples,
        "seed": seed,
        "sampler": sampler,
        "yaw2_deg": yaw2_deg,
        "lam": [lam],
        "delta": [delta if delta is not None else 0.0],
        "a": [grasp.a if grasp else 0.5],
        "segments": [grasp.segment if grasp else robot.segments()[0].label],
        "maps": {"resolution": 2, "slices": []},
    }
    if robot2:
        config["robot2"] = robot2
    if replicates is not None:
        config["replicates"] = replicates
    return measure_study(config, with_wcap=delta is not None, with_wf=grasp is not None)
