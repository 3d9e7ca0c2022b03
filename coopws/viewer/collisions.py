"""The collision verdicts in the viewer (README, "Collisions"): the options that ask the solves for
them, each configuration's verdict, the arms' colours they change and which links of a colliding
configuration to highlight. Nothing here knows viser."""

from __future__ import annotations

import numpy as np

from ..model.robots import Robot

# Robot 1 and robot 2 share the meaning of the hue (green: within the limits, orange: real but
# outside them); robot 2 is a lighter shade so the two arms stay apart where they meet at P.
IN_LIMITS = ((34, 139, 34), (120, 200, 120))
OUTSIDE = ((225, 85, 10), (245, 160, 110))
# a configuration that collides (checked, not free): purple, robot 2 lighter; the first colliding
# pair's two links (their bodies' segments) red
COLLIDING = ((140, 60, 170), (200, 150, 220))
HIT_RGB = (230, 0, 0)


def checks(environment) -> dict:
    """The collision options of ``api.solve_*`` for ``environment`` (an ``Environment``; None: no
    checks)."""
    if environment is None:
        return {}
    return {"collisions": True, "floor_z": environment.floor_z, "obstacles": environment.boxes}


def verdict_of(free, s: int) -> dict:
    """Robot 1's solution s at target 0: its Configuration's verdict fields from ``free``
    (``FreeCounts``; None: not checked)."""
    if free is None:
        return {}
    return {"collision_free": free.free[0, s], "first_collision": free.first[0, s]}


def hit_bodies(first: tuple[str, str] | None, robot: Robot, which: int) -> list[int]:
    """The bodies of arm ``which`` (0: robot 1, 1: robot 2) among the first colliding pair's two
    links ``first`` (names ``<link>`` of one arm, ``robot1/<link>``, ``robot2/<link>`` of a pair;
    the floor and boxes are no link)."""
    from ..model.collision import ARM_PREFIXES, collision_model

    if first is None:
        return []
    arm = collision_model(robot).arms[0]
    body = dict(zip(arm.names, arm.bodies))
    out = []
    for name in first:
        prefix = next((p for p in ARM_PREFIXES if name.startswith(p)), ARM_PREFIXES[0])
        link = name.removeprefix(prefix)
        if ARM_PREFIXES.index(prefix) == which and link in body:
            out.append(body[link])
    return out


def arm_rgb(inside, colliding, which: int) -> np.ndarray:
    """(..., 3) uint8: arm ``which``'s colour per configuration, from whether it lies within its
    limits and whether it collides (``inside``, ``colliding``: bools or arrays of them)."""
    limits = np.where(np.asarray(inside, bool)[..., None], IN_LIMITS[which], OUTSIDE[which])
    return np.where(np.asarray(colliding, bool)[..., None], COLLIDING[which], limits).astype(
        np.uint8
    )


def segment_rgb(c, which: int, robot: Robot) -> np.ndarray:
    """(S, 3) uint8: arm ``which``'s grasp segments' colours in configuration ``c`` (the mesh
    view draws them): the arm's colour, the first colliding pair's bodies in HIT_RGB."""
    bodies = np.array([seg.body for seg in robot.segments()])
    base = arm_rgb(c.in1 if which == 0 else c.in2, c.collision_free is False, which)
    struck = np.isin(bodies, hit_bodies(c.first_collision, robot, which))
    return np.where(struck[:, None], HIT_RGB, base).astype(np.uint8)
