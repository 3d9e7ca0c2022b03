"""``coopws solve`` of a pose arm: its configurations at each pose, or after a failure (--delta,
--a, --segment, --roll, --robot2) the post-failure counts and the arm pairs with their sockets."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..model import units
from ..model.poses import POSE_COLUMNS, poses_from
from . import records
from .options import environment_of, failure_case


def solve_poses(args, robot, poses: np.ndarray) -> None:
    """One record per pose row (T, 7): every configuration with its pose errors, or the
    post-failure record when a failure is given."""
    from .. import api
    from ..counts.multiplicity import configurations

    units.check_reach(robot, poses[:, :3], "--points" if args.points is not None else "point")
    grasp = failure_case(args, robot)
    obstacles = environment_of(args).boxes
    if grasp is not None:
        _solve_pose_failure(args, robot, poses, grasp, obstacles)
        return
    sol = api.solve_poses(robot, poses, None, args.seed, args.collisions, args.floor_z, obstacles)
    records.collision_note(sol, "m_free")
    for t, pose in enumerate(poses):
        configs = [
            {
                "joints_deg": records.degrees(q),
                "real": True,
                "within_limits": inside,
                "residual": float(sol.result.residual[t, s]),
                "position_residual_m": float(sol.position_error[t, s]),
                "orientation_residual_rad": float(sol.orientation_error[t, s]),
                "max_imag": float(sol.counts.max_imag[t, s]),
                **records.verdict(sol, t, s),
            }
            for s, q, inside in configurations(sol.counts, t, robot)
        ]
        record = {
            "robot": robot.name,
            "task": "pose",
            "pose": dict(zip(POSE_COLUMNS, pose.tolist())),
            "paths": int(sol.counts.q.shape[1]),
            "failed_paths": int(sol.counts.failed[t]),
            "singular_paths": int(sol.counts.singular[t]),
            "beyond_reach": records.beyond_reach(robot, pose[:3]),
            "m": int(sol.counts.m[t]),
            "postures": int(sol.counts.postures[t]),
            "n_real": int(sol.counts.n_real[t]),
            **records.free_fields(sol, t),
            "configurations": configs,
        }
        records.emit(record, args.json)


def _solve_pose_failure(args, robot, poses, grasp, obstacles) -> None:
    """One post-failure record per pose, from ``api.solve_pose_failure``: the pairs once modulo
    2π, each with the configurations it stands for, its socket, robot 2's mating residual and,
    with collisions asked for, its verdict."""
    from .. import api

    try:
        res = api.solve_pose_failure(
            robot,
            poses,
            grasp,
            args.seed,
            args.method == "decomposed",
            args.collisions,
            args.floor_z,
            obstacles,
            args.method,
        )
    except InputError as exc:
        if exc.where != "method":
            raise
        raise InputError("--method", exc.value, exc.problem) from None
    records.collision_note(res, "m_f_free, n_pairs_free")
    for t, pose in enumerate(poses):
        record = {
            "method": res.method,
            "robot": robot.name,
            "robot2": res.robot2_model.name,
            "task": "pose",
            "pose": dict(zip(POSE_COLUMNS, pose.tolist())),
            "grasp": {
                "delta": grasp.delta,
                "a": grasp.a,
                "segment": grasp.segment,
                "roll_deg": grasp.roll,
                "yaw2_deg": grasp.yaw2_deg,
            },
            "beyond_reach": records.beyond_reach(robot, pose[:3]),
            "m_f": int(res.m_f[t]),
            "n_pairs": int(res.n_pairs[t]),
            **records.pair_free_fields(res, t),
            "paths": res.paths(t),
            "failed_paths": int(res.failed[t]),
            "singular_paths": int(res.singular[t]),
            "configurations": [_pair_record(res, p) for p in res.posture_pairs(t)],
        }
        records.emit(record, args.json)


def _pair_record(res, pair) -> dict:
    """A posture pair as JSON: both arms' angles, the configurations it stands for, the socket
    pose and robot 2's tool frame against the mated socket frame."""
    from ..counts.posefailure import mating_residual

    position, orientation = mating_residual(res.robot2_model, res.grasp, pair.q2, pair.socket)
    socket = poses_from(pair.socket[None, :3, 3], pair.socket[None, :3, :3], "socket")[0]
    return {
        "joints_deg": records.degrees(pair.q1),
        "joints2_deg": records.degrees(pair.q2),
        "configurations1": pair.w1,
        "configurations2": pair.w2,
        "within_limits": pair.w1 * pair.w2 > 0,
        "socket": dict(zip(POSE_COLUMNS, socket.tolist())),
        "mating_position_residual_m": position,
        "mating_orientation_residual_rad": orientation,
        "max_imag": pair.max_imag,
        **records.pair_verdict(res, pair),
    }
