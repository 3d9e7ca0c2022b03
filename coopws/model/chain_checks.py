"""The checks robot files share: table fields, the declared grasp segments, and the whole chain
(what the position IK cannot serve). Every failure is one ``InputError`` naming file and field.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import InputError, check_keys, finite
from .robots import (
    Robot,
    Segment,
)

_SEGMENT_KEYS = {"label", "body", "start", "end"}
PARALLEL_TOL = 1e-9
RANK_TOL = (
    1e-9  # σ_min / σ_max of the task Jacobian below this at random configurations: degenerate
)


def unknown_keys(table: dict, allowed, where: str) -> None:
    """Refuse a key of ``table`` not in ``allowed``, named as "``where``, field KEY"."""
    check_keys(table, allowed, lambda key: f"{where}, field {key}")


def vector(value, where) -> tuple[float, float, float]:
    """A list of 3 finite numbers as a tuple (metres, or degrees for angles), else InputError."""
    if not isinstance(value, list) or len(value) != 3:
        raise InputError(where, value, "must be a list of 3 numbers")
    return tuple(finite(v, where) for v in value)


def table(row, where) -> dict:
    """``row`` when it is a TOML table, else InputError naming ``where``."""
    if not isinstance(row, dict):
        raise InputError(where, row, "must be a table")
    return row


def with_declared_segments(robot: Robot, data: dict, filename: str) -> Robot:
    """Replace the derived grasp chords by the file's [[segments]] (written in body k's frame)."""
    if "segments" not in data:
        return robot
    rows = data["segments"]
    if not isinstance(rows, list) or not rows:
        raise InputError(f"{filename}: segments", rows, "must be a list of [[segments]] tables")
    out, seen = [], set()
    for i, row in enumerate(rows, start=1):
        where = f"{filename}: segments[{i}]"
        row = table(row, where)
        unknown_keys(row, _SEGMENT_KEYS, where)
        for key in sorted(_SEGMENT_KEYS):
            if key not in row:
                raise InputError(f"{where}, field {key}", None, "is missing")
        label = row["label"]
        if not isinstance(label, str) or not label.strip() or label in seen:
            raise InputError(
                f"{where}, field label",
                label,
                "must be a non-empty string, unique among the segments",
            )
        seen.add(label)
        body = row["body"]
        if isinstance(body, bool) or not isinstance(body, int) or not 1 <= body <= robot.n:
            raise InputError(f"{where}, field body", body, f"must be a joint number 1..{robot.n}")
        frame = np.asarray(robot.joints[body - 1].body_frame or np.eye(4))
        start, end = (vector(row[key], f"{where}, field {key}") for key in ("start", "end"))
        local = [tuple(float(v) for v in (frame @ np.append(p, 1.0))[:3]) for p in (start, end)]
        segment = Segment(label, body, local[0], local[1])
        if segment.length < 1e-9:
            raise InputError(
                f"{where}, field end",
                list(end),
                "must differ from start (a chord of non-zero length)",
            )
        out.append(segment)
    return replace(robot, declared_segments=tuple(out))


# ---- checks on the whole chain ---------------------------------------------------------------
def axes_off_z(robot: Robot) -> list[tuple[int, np.ndarray]]:
    """(k, axis) of each joint k whose axis is not parallel to the root z axis (at q = 0)."""
    out = []
    for k in range(1, robot.n + 1):
        _, axis = robot.joint_axis(k, np.zeros(robot.n))
        if np.linalg.norm(np.cross(axis, [0.0, 0.0, 1.0])) > PARALLEL_TOL:
            out.append((k, axis))
    return out


def check_chain(robot: Robot, where: str) -> None:
    """Refuse chains the position IK cannot serve: non-planar 2-joint arms, degenerate Jacobians."""
    off_z = axes_off_z(robot) if robot.planar else []
    if off_z:
        k, axis = off_z[0]
        raise InputError(
            f"{where}: joint {robot.joints[k - 1].name}",
            [round(float(v), 9) for v in axis],
            "a 2-joint arm is planar: every axis must be parallel to the root z axis",
        )
    q = np.random.default_rng(7).uniform(-math.pi, math.pi, (5, robot.n))
    ratios = []
    for qi in q:
        sigma = np.linalg.svd(robot.task_jacobian(qi), compute_uv=False)
        ratios.append(sigma[-1] / max(sigma[0], 1e-300))
    if np.median(ratios) <= RANK_TOL:
        raise InputError(
            where,
            robot.name,
            "degenerate chain: the task Jacobian is rank-deficient at random "
            "configurations (parallel axes, or the task point on the last axis)",
        )
