"""The pure half of `coopws view`: a point and a grasp turned into configurations, arrays to draw
and the side panel's text, and a dataset's samples as a point cloud. Nothing here knows viser, so it
is tested as plain numbers; ``coopws.viewer.app`` wires it to the server.

The configurations are exactly the entries of `coopws solve`'s "configurations" for the same point:
pre-failure, one per in-limit representative of each real solution (or the wrapped solution when it
has none); post-failure, one per real (robot 1, robot 2) pair, found by the decomposed method with
robot 2 solved at every real robot-1 solution's grasp point.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..counts.postfailure import Grasp
from ..errors import InputError
from ..model.placement import pose_matrix, to_world
from ..model.robots import Robot, lift3
from ..study.dataset import load_dataset
from .collisions import HIT_RGB, arm_rgb, checks, hit_bodies, verdict_of

NO_SEGMENT = "none (pre-failure)"
ALL_SAMPLES = "all samples"
SLICE_BAND = 1.0 / 40.0  # slice half-thickness as a fraction of the box width on that axis

BASE_RGB = ((70, 70, 80), (130, 130, 140))
Q_RGB = (200, 20, 60)
P_RGB = (30, 90, 220)
BOX_RGB = (170, 170, 170)
# study samples by m1: 0 grey, then categorical colours; the last one stands for "this or more"
M_PALETTE = np.array(
    [
        (190, 190, 190),
        (31, 119, 180),
        (44, 160, 44),
        (188, 189, 34),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (23, 190, 207),
    ],
    dtype=np.uint8,
)
M_PALETTE_NAMES = ("grey", "blue", "green", "olive", "red", "purple", "brown", "pink", "cyan")


# ---- the box -----------------------------------------------------------------------------
def check_in_box(point: np.ndarray, box: np.ndarray) -> None:
    """InputError ("point") when ``point`` (dim,) lies outside ``box`` (dim, 2) of (lo, hi)
    metres per axis; the bounds count as inside."""
    inside = (point >= box[:, 0]) & (point <= box[:, 1])
    if not inside.all():
        bounds = " × ".join(f"[{lo:g}, {hi:g}]" for lo, hi in box)
        raise InputError("point", [float(v) for v in point], f"outside the box {bounds}")


# ---- configurations at a point -----------------------------------------------------------
@dataclass
class Configuration:
    """One entry of `coopws solve`'s "configurations": robot 1's joints and, after a failure,
    robot 2's and the grasp point they meet at."""

    q1: np.ndarray  # (n1,) robot 1's joint angles (radians)
    in1: bool  # robot 1 within its limits
    q2: np.ndarray | None = None  # (n2,) robot 2's joint angles (radians), post-failure only
    in2: bool | None = None
    grasp: np.ndarray | None = None  # grasp point P in world coordinates (dim,)
    m2: int | None = None  # robot 2's in-limit configurations at this P
    collision_free: bool | None = None  # None: not checked (not asked, no model, out of limits)
    first_collision: tuple[str, str] | None = None  # the first colliding pair of names

    @property
    def within_limits(self) -> bool:
        """Robot 1 (and robot 2, when there is one) within the joint limits."""
        return self.in1 and (self.in2 is None or self.in2)


@dataclass
class PointSolution:
    """Everything the viewer shows at one point Q: its configurations and counts, and how long
    the solve took (``seconds``, wall clock)."""

    point: np.ndarray  # (dim,)
    grasp: Grasp | None  # None before the failure
    configurations: list[Configuration]
    m1: int  # robot 1's in-limit configurations at Q
    n_real: int  # robot 1's real solutions at Q
    failed: int  # failed paths
    m_f: int | None = None  # held robot-1 configurations, post-failure only
    n_pairs: int | None = None  # in-limit arm pairs, post-failure only
    seconds: float = 0.0


def solve_at(
    robot1: Robot,
    point,
    grasp: Grasp | None = None,
    robot2: Robot | None = None,
    seed: int = 0,
    environment=None,
) -> PointSolution:
    """The configurations at one point: `coopws solve`'s "configurations" (after a failure, the
    pairs of ``api.solve_post_failure``; robot 2: ``robot2``, placed by ``grasp``), each with its
    collision verdict when an ``environment`` is given (``model.collision.Environment``)."""
    from .. import api
    from ..counts.multiplicity import configurations

    start = time.perf_counter()
    robot2 = robot2 or robot1
    pts = api.check_points(robot1, [point])
    if grasp is None:
        sol = api.solve_points(robot1, pts, seed, **checks(environment))
        c = sol.counts
        configs = [
            Configuration(q, inside, **verdict_of(sol.free, s))
            for s, q, inside in configurations(c, 0, robot1)
        ]
        return PointSolution(
            pts[0],
            None,
            configs,
            int(c.m[0]),
            int(c.n_real[0]),
            int(c.failed[0]),
            seconds=time.perf_counter() - start,
        )
    res = api.solve_post_failure(
        robot1,
        pts,
        replace(grasp, robot2=robot2),
        "decomposed",
        seed,
        solve_all_real=True,
        **checks(environment),
    )
    configs = [
        Configuration(p.q1, p.in1, p.q2, p.in2, p.grasp, p.m2, p.collision_free, p.first_collision)
        for p in res.pairs(0)
    ]
    return PointSolution(
        pts[0],
        grasp,
        configs,
        int(res.m1[0]),
        int(res.n_real[0]),
        int(res.failed[0]),
        int(res.m_f[0]),
        int(res.n_pairs[0]),
        time.perf_counter() - start,
    )


# ---- geometry ----------------------------------------------------------------------------
def base_pose(delta: float, yaw2_deg: float) -> tuple[np.ndarray, float]:
    """Robot 2's base position (3,) in metres and yaw in radians in the world (``placement``)."""
    pose = pose_matrix(delta, yaw2_deg)
    return pose[:3, 3].copy(), float(np.arctan2(pose[1, 0], pose[0, 0]))


def link_mask(robot: Robot) -> np.ndarray:
    """Which polyline pieces have length: they lie on one rigid body, so this holds at every q."""
    pts = robot.polyline(np.zeros(robot.n))
    return np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-12


@dataclass
class SceneArrays:
    """Per configuration (N of them): link segments and joint marks of both arms, coloured."""

    links: np.ndarray  # (N, L, 2, 3)
    link_rgb: np.ndarray  # (N, L, 3) uint8
    joints: np.ndarray  # (N, J, 3) joint axes' points A_k (and robot 2's)
    joint_rgb: np.ndarray  # (N, J, 3) uint8
    grasp: np.ndarray | None  # (N, 3)
    link_arm: np.ndarray  # (L,) 0 for robot 1's links, 1 for robot 2's
    joint_arm: np.ndarray  # (J,)
    colliding: np.ndarray  # (N,) bool: checked and not collision-free
    hit: np.ndarray  # (N, L) bool: the links on the bodies of the first colliding pair

    @property
    def count(self) -> int:
        """N, the number of configurations drawn."""
        return self.links.shape[0]


def scene_arrays(
    robot1: Robot, solution: PointSolution, robot2: Robot | None = None
) -> SceneArrays:
    """The segments and joint points of every configuration of ``solution``, in world
    coordinates (metres, z = 0 for planar arms), coloured by arm and by within/outside the limits;
    robot 2 (default: robot 1's model) placed at the solution's grasp."""
    robot2 = robot2 or robot1
    configs = solution.configurations
    arms = [(robot1, [c.q1 for c in configs], [c.in1 for c in configs], 0, None)]
    if solution.grasp is not None:
        arms.append((robot2, [c.q2 for c in configs], [c.in2 for c in configs], 1, solution.grasp))
    colliding = np.array([c.collision_free is False for c in configs], dtype=bool)
    links, link_rgb, joints, joint_rgb, link_arm, joint_arm, hit = [], [], [], [], [], [], []
    for robot, qs, inside, which, grasp in arms:
        q = np.array(qs, dtype=float).reshape(len(configs), robot.n)
        pts, jts = robot.polyline(q), robot.joint_points(q)
        if grasp is not None:
            pts, jts = (to_world(x, grasp.delta, grasp.yaw2_deg) for x in (pts, jts))
        pts, jts = lift3(pts), lift3(jts)
        mask = link_mask(robot)
        seg = np.stack([pts[:, :-1], pts[:, 1:]], axis=2)[:, mask]  # (N, L_arm, 2, 3)
        rgb = arm_rgb(inside, colliding, which)[:, None, :]
        bodies = piece_bodies(robot)
        struck = [np.isin(bodies, hit_bodies(c.first_collision, robot, which)) for c in configs]
        struck = np.array(struck, dtype=bool).reshape(len(configs), bodies.size)
        hit.append(struck)
        links.append(seg)
        link_rgb.append(np.where(struck[..., None], HIT_RGB, rgb).astype(np.uint8))
        joints.append(jts)
        joint_rgb.append(np.broadcast_to(rgb, jts.shape[:2] + (3,)))
        link_arm.append(np.full(seg.shape[1], which))
        joint_arm.append(np.full(jts.shape[1], which))
    grasp = None
    if solution.grasp is not None:
        grasp = lift3(
            np.array([c.grasp for c in configs], dtype=float).reshape(len(configs), robot1.dim)
        )
    return SceneArrays(
        np.concatenate(links, axis=1),
        np.concatenate(link_rgb, axis=1).astype(np.uint8),
        np.concatenate(joints, axis=1),
        np.concatenate(joint_rgb, axis=1).astype(np.uint8),
        grasp,
        np.concatenate(link_arm),
        np.concatenate(joint_arm),
        colliding,
        np.concatenate(hit, axis=1),
    )


def piece_bodies(robot: Robot) -> np.ndarray:
    """The body of each drawn piece of ``robot.polyline`` (``link_mask``'s, in order): the piece
    to joint 1's origin is the base's, a piece ending at a vertex turns with that vertex's joint,
    the last one (to the task point) with joint n."""
    _, _, vertices = robot.frames_cs(np.ones(robot.n), np.zeros(robot.n))
    return np.array([0, *(k for k, _ in vertices), robot.n])[link_mask(robot)]


# ---- a study's samples --------------------------------------------------------------------
@dataclass
class SampleCloud:
    """A dataset's Monte Carlo samples, to show robot 1's workspace around Q."""

    path: Path
    points: np.ndarray  # (N, 3), z = 0 for planar robots
    m1: np.ndarray  # (N,) int
    out1: np.ndarray  # (N,) int: real-but-out-of-limit solutions
    box: np.ndarray  # (dim, 2) the study's sampling box


def load_samples(path, robot: Robot) -> SampleCloud:
    """The samples of a dataset of robot ``robot`` (read and checked by ``dataset.load_dataset``);
    InputError ("--study") when it is not one, or a study of another arm (compared by kinematics,
    not by name)."""
    try:
        ds = load_dataset(path)
    except InputError as exc:
        raise InputError("--study", exc.value, exc.problem) from None
    same = json.dumps(ds.models()[ds.robot1].digest_fields(), sort_keys=True) == json.dumps(
        robot.digest_fields(), sort_keys=True
    )
    if not same:
        raise InputError(
            "--study", str(path), f"is a study of robot {ds.robot1}, not of {robot.name}"
        )
    frame = ds.tables["samples"]
    cols = ["x", "y", "z"][: robot.dim] + ["m1", "out1"]  # the schema's (load_dataset checks it)
    values = frame[cols].to_numpy(float)
    return SampleCloud(
        ds.path,
        lift3(values[:, : robot.dim]),
        values[:, -2].astype(np.int64),
        values[:, -1].astype(np.int64),
        np.asarray(ds.meta["config"]["box"], dtype=float),
    )


def slice_options(dim: int) -> list[str]:
    """The sample filter's choices: all samples, or a band around each coordinate plane."""
    return [ALL_SAMPLES] + [f"{axis} = 0" for axis in "xyz"[:dim]]


def slice_mask(points: np.ndarray, choice: str, box: np.ndarray) -> np.ndarray:
    """Samples within (box width)/40 of the chosen coordinate plane (all of them for
    ALL_SAMPLES)."""
    if choice == ALL_SAMPLES:
        return np.ones(len(points), dtype=bool)
    axis = "xyz".index(choice[0])
    width = box[axis, 1] - box[axis, 0]
    return np.abs(points[:, axis]) < width * SLICE_BAND


def multiplicity_rgb(m: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colours of multiplicities ``m`` (N,): grey for 0, the last colour for
    len(M_PALETTE) - 1 or more."""
    return M_PALETTE[np.clip(m, 0, len(M_PALETTE) - 1)]


# ---- the text panel ----------------------------------------------------------------------
def _angles(q: np.ndarray, limits_deg: list) -> str:
    """Degrees, each joint outside its limits (degrees, as floats) marked ✗ (a tiny slack for
    rounding)."""
    out = []
    for value, (lo, hi) in zip(np.degrees(q).tolist(), limits_deg):  # floats: fast to format
        mark = "" if lo - 1e-9 <= value <= hi + 1e-9 else " ✗"
        out.append(f"{value:.1f}{mark}")
    return ", ".join(out)


def _limits(robot: Robot) -> str:
    return " ".join(
        "continuous" if j.continuous else f"[{j.min_deg:g}, {j.max_deg:g}]" for j in robot.joints
    )


def table_row(i: int, selected: int, c: Configuration, *cells: str) -> str:
    """A row of the panel's table: configuration i's 1-based number (bold when selected), the
    cells, and whether it lies within the limits."""
    num = f"**{i + 1}**" if i == selected else str(i + 1)
    status = "in limits" if c.within_limits else "outside"
    if c.collision_free is not None:
        pair = c.first_collision
        status += ", collision-free" if c.collision_free else f", collides: {pair[0]} × {pair[1]}"
    return "| " + " | ".join([num, *cells, status]) + " |"


def panel_markdown(
    robot1: Robot, solution: PointSolution, robot2: Robot | None = None, selected: int = 0
) -> str:
    """The multiplicities and every configuration's joint angles against the limits."""
    robot2 = robot2 or robot1
    pt = ", ".join(f"{v:.3f}" for v in solution.point)
    lines = [
        f"**Q** = ({pt})",
        "",
        f"m1 = **{solution.m1}** in limits ({solution.n_real} real robot-1 solutions, "
        f"{solution.failed} failed paths)",
    ]
    g = solution.grasp
    if g is not None:
        lines += [
            "",
            f"segment {g.segment}, a = {g.a:.3f}, δ = {g.delta:.3f}: "
            f"m_f = **{solution.m_f}** held, n_pairs = **{solution.n_pairs}**",
        ]
    lines += ["", f"limits (deg), robot 1: {_limits(robot1)}"]
    if g is not None:
        lines += ["", f"robot 2: {_limits(robot2)}"]
    if not solution.configurations:
        lines += ["", "_no real configuration at this point_"]
        return "\n".join(lines)
    if g is None:
        lines += ["", "| # | robot 1 (deg) | |", "|---|---|---|"]
    else:
        lines += ["", "| # | robot 1 (deg) | robot 2 (deg) | m2 | |", "|---|---|---|---|---|"]
    lim1, lim2 = (np.degrees(r.limits_rad).tolist() for r in (robot1, robot2))  # once, not per row
    for i, c in enumerate(solution.configurations):
        if g is None:
            lines.append(table_row(i, selected, c, _angles(c.q1, lim1)))
        else:
            cells = (_angles(c.q1, lim1), _angles(c.q2, lim2), str(c.m2))
            lines.append(table_row(i, selected, c, *cells))
    lines += [
        "",
        "✗: joint outside its limits; m2: robot 2's in-limit configurations at this grasp point",
    ]
    return "\n".join(lines)


def config_label(i: int, c: Configuration) -> str:
    """The selector's label of configuration ``i`` (0-based; shown 1-based) and which robot is
    outside its limits."""
    if c.collision_free is False:
        return f"{i + 1}: in limits, collides"
    if c.within_limits:
        return f"{i + 1}: in limits"
    if c.in2 is None:
        return f"{i + 1}: outside limits"
    if not c.in1 and not c.in2:
        return f"{i + 1}: outside (both robots)"
    return f"{i + 1}: outside (robot {1 if not c.in1 else 2})"
