# size: the Robot model and its kinematics, numpy and sympy from one builder
"""Robot models: serial chains of fixed transforms and revolute axes, their kinematics and grasp
segments.

A chain is ``base · R_1(θ_1) · E_1,1 · E_1,2 ⋯ R_2(θ_2) ⋯ R_n(θ_n) · E_n,1 ⋯`` then ``tip_point``:
``base`` takes the root frame to joint 1's frame, R_k(θ) = I + s·K + (1 − c)·K² rotates about joint
k's unit axis (K its cross-product matrix; polynomial in c = cos θ, s = sin θ), and body k carries
the fixed transforms E_k,j whose origins are the chain's vertices on that body (held and fixed
joints, the next joint's frame, the tip link). A DH row and a URDF joint are two ways to write a
link; both are read in ``robot_files``. One transform builder serves numpy (batched numbers) and
sympy (symbols c_j, s_j), so the polynomial systems and the numeric kinematics cannot drift apart.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from functools import cache

import numpy as np

from ..errors import InputError, finite

Vec3 = tuple[float, float, float]
Mat4 = tuple[tuple[float, ...], ...]
# A fixed rotation entry this close to 0 or ±1 is taken as exact (URDF files round π/2 to 7 digits).
SNAP_TOL = 1e-7
MIN_CHORD = 1e-9  # metres: shorter grasp chords are dropped


@dataclass(frozen=True)
class Joint:
    """A revolute study joint: its axis in its own frame, then the fixed transforms of its body."""

    name: str
    axis: Vec3
    min_deg: float
    max_deg: float
    offset_deg: float = 0.0
    continuous: bool = False  # no limits: one configuration per solution
    # body k's fixed transforms, in order, from the rotated joint frame
    after: tuple[Mat4, ...] = ()
    # the frame declared segments are written in (None: the rotated joint frame)
    body_frame: Mat4 | None = None


@dataclass(frozen=True)
class Segment:
    """A straight grasp chord on body ``body`` (1-based).

    ``start`` and ``end`` (metres) are in that body's rotated joint frame; ``label`` names it.
    """

    label: str
    body: int
    start: Vec3
    end: Vec3

    @property
    def length(self) -> float:
        """Chord length, metres."""
        return float(np.linalg.norm(np.subtract(self.end, self.start)))


@dataclass(frozen=True)
class Visual:
    """The arm's URDF, to draw it with meshes: drawing only, so not in ``digest_fields``.

    ``urdf`` is a path among the files of the installed distribution ``package``, or a file path
    when ``package`` is empty; the study joints drive the URDF joints ``joints`` with the same
    angles, its other movable joints stand at the robot's held values (else 0); ``base`` is the URDF
    root frame in the robot's root frame.
    """

    urdf: str
    package: str
    joints: tuple[str, ...]
    base: Mat4 = (
        (1.0, 0.0, 0.0, 0.0),
        (0.0, 1.0, 0.0, 0.0),
        (0.0, 0.0, 1.0, 0.0),
        (0.0, 0.0, 0.0, 1.0),
    )


@dataclass(frozen=True)
class Robot:
    """A serial arm of revolute study joints: its kinematics, limits and grasp segments.

    Read from a file by ``robot_files``; immutable. Lengths are metres, angles in the fields are
    degrees, angle arrays passed to and returned by the methods are radians.

    Attributes
    ----------
    name : str
        The robot's name (the file's ``name`` or its stem).
    planar : bool
        True: the task space is the xy plane (dim 2), else 3D.
    base : Mat4
        Fixed 4x4 transform from the root frame to joint 1's frame.
    joints : tuple of Joint
        The study joints in chain order, each with its body's fixed transforms.
    tip_point : Vec3
        The task point in the last frame of the chain (metres).
    declared_segments : tuple of Segment or None
        Grasp chords the file declares; None: derived from the chain's vertices (``segments``).
    source : str
        Where the numbers come from (a datasheet, a URDF package).
    kind : str
        How the file wrote the chain ("standard DH", "modified DH", "URDF ur5.urdf").
    held : tuple of (str, float)
        Joints on the path held rigid, with their values (degrees or metres).
    visual : Visual or None
        A URDF with meshes for the viewer and the site's picture.
    declared_box : tuple of (float, float) or None
        The file's sampling box S, (lo, hi) metres per axis; None: ``box`` derives one.
    task : str
        "position": the task is the task point (``dim`` joints); "pose": the tool frame, the last
        frame of the chain moved to ``tip_point``, in position and orientation (6 joints).
    collision_radius : float or None
        A DH file's ``[collision] radius`` (metres): capsules of that radius around the grasp
        segments are its collision model (``collision``); None: its URDF's meshes, or none.
    """

    name: str
    planar: bool
    base: Mat4
    joints: tuple[Joint, ...]
    tip_point: Vec3 = (0.0, 0.0, 0.0)
    declared_segments: tuple[Segment, ...] | None = None
    source: str = ""
    kind: str = ""
    held: tuple[tuple[str, float], ...] = ()
    visual: Visual | None = None
    declared_box: tuple[tuple[float, float], ...] | None = None
    task: str = "position"
    collision_radius: float | None = None

    @property
    def n(self) -> int:
        """Number of study joints."""
        return len(self.joints)

    @property
    def dim(self) -> int:
        """Task-space dimension: 2 for a planar arm, else 3."""
        return 2 if self.planar else 3

    @property
    def limits_rad(self) -> np.ndarray:
        """(n, 2) float64 joint limits [min, max], radians."""
        return np.radians([[j.min_deg, j.max_deg] for j in self.joints])

    @property
    def joint_box(self) -> np.ndarray:
        """(n, 2) radians holding each configuration's joint angles once (continuous: one turn)."""
        return np.where(self.continuous[:, None], [[-math.pi, math.pi]], self.limits_rad)

    @property
    def continuous(self) -> np.ndarray:
        """Per joint: no limits, one configuration per solution (``multiplicity`` counts it so)."""
        return np.array([j.continuous for j in self.joints], dtype=bool)

    @property
    def offsets_rad(self) -> np.ndarray:
        """(n,) float64 joint offsets, radians: the chain turns by θ_j = q_j + offset_j."""
        return np.radians([j.offset_deg for j in self.joints])

    def digest_fields(self) -> dict:
        """Everything that determines the kinematics and the grasps (not the name or provenance)."""
        return {
            "task": self.task,
            "planar": self.planar,
            "base": self.base,
            "tip_point": self.tip_point,
            "joints": [
                {
                    "axis": j.axis,
                    "min_deg": j.min_deg,
                    "max_deg": j.max_deg,
                    "offset_deg": j.offset_deg,
                    "continuous": j.continuous,
                    "after": j.after,
                }
                for j in self.joints
            ],
            "segments": [[s.label, s.body, s.start, s.end] for s in self.segments()],
        }

    def joint_table(self) -> list[dict]:
        """Per study joint: name, axis and origin in the base frame at q = 0, limits, offset."""
        zero = np.zeros(self.n)
        rows = []
        for k, j in enumerate(self.joints, start=1):
            point, axis = self.joint_axis(k, zero)
            limits = "continuous" if j.continuous else f"[{j.min_deg:g}, {j.max_deg:g}]"
            rows.append(
                {
                    "joint": k,
                    "name": j.name,
                    "axis": [float(v) for v in axis],
                    "origin": [float(v) for v in point],
                    "limits_deg": limits,
                    "offset_deg": j.offset_deg,
                }
            )
        return rows

    def placed(self, transform) -> Robot:
        """This arm with its root frame at ``transform`` (4x4 nested lists or array; numbers or
        sympy expressions) in a new root frame: ``base`` becomes transform · base
        (``placement.placed``)."""
        moved = _matmul(_as_lists(transform), _as_lists(self.base))
        return replace(self, base=tuple(tuple(row) for row in moved))

    # ---- kinematics shared by numpy and sympy -------------------------------------------
    def frames_cs(self, c, s):
        """Rotated joint frames 1..n and the tip frame (4x4 nested lists) for cos/sin of every θ_j,
        and the vertices after each rotation (origins of a body's fixed transforms) as (body, point)
        pairs."""
        current, rotated, vertices = _as_lists(self.base), [], []
        for k, (joint, cj, sj) in enumerate(zip(self.joints, c, s), start=1):
            current = _matmul(current, _rotation(joint.axis, cj, sj))
            rotated.append(current)
            for transform in joint.after:
                current = _matmul(current, _as_lists(transform))
                vertices.append((k, _origin(current)))
        return rotated, current, vertices

    def task_point_cs(self, c, s):
        """The task point (x, y, z) in base coordinates at cos/sin of the θ_j (numbers or sympy)."""
        _, tip, _ = self.frames_cs(c, s)
        return _apply(tip, self.tip_point)

    def tool_frame_cs(self, c, s):
        """The tool frame (4x4 nested lists): the chain's last frame moved to ``tip_point``."""
        _, tip, _ = self.frames_cs(c, s)
        return _matmul(tip, _as_lists(translation(*self.tip_point)))

    def z_chain(self) -> list[np.ndarray]:
        """Fixed 4x4 transforms M_0..M_n with tool frame = M_0 · Rz(θ_1) · M_1 ⋯ Rz(θ_n) · M_n:
        every joint turned about z (R_k(θ) = G_k Rz(θ) G_kᵀ, G_k taking z to axis k), so that arms
        that differ only in their numbers have transforms with the same zero entries."""
        turn = [_z_to(j.axis) for j in self.joints]
        out, current = [], np.asarray(self.base, dtype=float)
        for k, joint in enumerate(self.joints):
            out.append(current @ turn[k])
            current = turn[k].T
            for transform in joint.after:
                current = current @ np.asarray(transform, dtype=float)
        out.append(current @ translation(*self.tip_point))
        return out

    def grasp_cs(self, segment: Segment, a, c, s):
        """P(a) = start + a·(end − start) on ``segment``, in base coordinates, for cos/sin of θ."""
        rotated, _, _ = self.frames_cs(c, s)
        frame = rotated[segment.body - 1]
        p0, p1 = _apply(frame, segment.start), _apply(frame, segment.end)
        return [u + a * (v - u) for u, v in zip(p0, p1)]

    # ---- numeric ------------------------------------------------------------------------
    def _cs(self, q):
        theta = np.asarray(q, dtype=float) + self.offsets_rad
        return [np.cos(theta[..., j]) for j in range(self.n)], [
            np.sin(theta[..., j]) for j in range(self.n)
        ]

    def body_frames(self, q) -> np.ndarray:
        """(..., n, 3, 4): the rotated frame [R | o] of every body at joint angles q (radians)."""
        rotated, _, _ = self.frames_cs(*self._cs(q))
        return _numeric([frame[:3] for frame in rotated], np.shape(q)[:-1])

    def fk(self, q) -> np.ndarray:
        """The task point (..., dim) at joint angles q (radians)."""
        ee = self.task_point_cs(*self._cs(q))
        return _numeric(ee[: self.dim], np.shape(q)[:-1])

    def fk_pose(self, q) -> np.ndarray:
        """The tool frame (..., 4, 4) at joint angles q (radians)."""
        frame = self.tool_frame_cs(*self._cs(q))
        return _numeric(frame, np.shape(q)[:-1])

    def polyline(self, q) -> np.ndarray:
        """(..., V, dim) metres, the arm's drawing: root origin, joint 1's origin, every vertex, and
        the task point."""
        c, s = self._cs(q)
        _, tip, vertices = self.frames_cs(c, s)
        points = (
            [[0.0, 0.0, 0.0], _origin(_as_lists(self.base))]
            + [p for _, p in vertices]
            + [_apply(tip, self.tip_point)]
        )
        return _numeric([p[: self.dim] for p in points], np.shape(q)[:-1])

    def joint_points(self, q) -> np.ndarray:
        """(..., n, dim): the origin of every study joint (a point on its axis)."""
        return self.body_frames(q)[..., : self.dim, 3]

    def joint_axis(self, k: int, q) -> tuple[np.ndarray, np.ndarray]:
        """A point on joint k's axis and its unit direction, in base coordinates, at q."""
        frame = self.body_frames(np.asarray(q, dtype=float))[k - 1]
        return frame[:, 3], frame[:, :3] @ np.asarray(self.joints[k - 1].axis)

    def grasp_point(self, segment: Segment, a, frames: np.ndarray) -> np.ndarray:
        """P(a) (..., dim) from body frames (..., n, 3, 4) and a (scalar or broadcast to ...)."""
        frame = frames[..., segment.body - 1, :, :]
        local = np.asarray(segment.start) + np.asarray(a, dtype=float)[..., None] * np.subtract(
            segment.end, segment.start
        )
        return (np.einsum("...ij,...j->...i", frame[..., :3], local) + frame[..., 3])[
            ..., : self.dim
        ]

    def task_jacobian(self, q) -> np.ndarray:
        """(..., dim, n) dP/dq at configurations q (..., n): column k is axis_k × (P − o_k); for a
        pose arm (..., 6, n), the tool point's velocity over the angular velocity axis_k."""
        q = np.asarray(q, dtype=float)
        frames = self.body_frames(q)
        p = np.zeros(q.shape[:-1] + (3,))
        p[..., : self.dim] = self.fk(q)
        axes = [frames[..., k, :, :3] @ np.asarray(j.axis) for k, j in enumerate(self.joints)]
        cols = [np.cross(w, p - frames[..., k, :, 3]) for k, w in enumerate(axes)]
        if self.task == "pose":
            return np.concatenate([np.stack(cols, axis=-1), np.stack(axes, axis=-1)], axis=-2)
        return np.stack(cols, axis=-1)[..., : self.dim, :]

    @cache  # noqa: B019 (robots are immutable and few)
    def segments(self) -> tuple[Segment, ...]:
        """The grasp chords: declared ones, else the polyline through each body's vertices."""
        if self.declared_segments is not None:
            return self.declared_segments
        return derived_segments(self)

    def segment(self, label) -> Segment:
        """The grasp segment labelled ``label``; InputError naming the valid labels otherwise."""
        label = str(label)
        for seg in self.segments():
            if seg.label == label:
                return seg
        valid = ", ".join(s.label for s in self.segments())
        if label.isdigit() and 1 <= int(label) <= self.n:
            raise InputError(
                "segment",
                label,
                f"joint {label} of {self.name} has no graspable segment (zero length); "
                f"graspable: {valid}",
            )
        raise InputError("segment", label, f"no such segment on {self.name}; graspable: {valid}")

    @cache  # noqa: B019
    def lever_arm(self, segment: Segment, a: float) -> float:
        """The distance (metres) of P(a) from the axis of joint ``segment.body``, the failed joint.
        P(a) lies on that joint's body, so the distance is the same in every configuration: it is
        taken in the body's rotated joint frame, whose origin is on the axis."""
        point = np.asarray(segment.start) + float(a) * np.subtract(segment.end, segment.start)
        # the axis is a unit vector (``unit_axis``)
        return float(np.linalg.norm(np.cross(point, self.joints[segment.body - 1].axis)))

    def holds_nothing(self, segment: Segment, a: float) -> bool:
        """True when P(a) lies on the failed joint's axis: a grasp there cannot stop it swinging."""
        return self.lever_arm(segment, a) <= 1e-12 * max(1.0, segment.length)

    @cache  # noqa: B019
    def w1_exact(self, nodes: int = 800) -> float:
        """|W1| = ∫ m1 dx by the area formula: ∫ |det J(q)| over the joint box, every in-limit
        representative counted (a continuous joint's box is one turn). det J does not depend on q1
        (joint 1 turns the whole arm rigidly), so q1 contributes its range and the rest a midpoint
        rule."""
        lim = self.joint_box
        axes = [np.zeros(1)] + [
            lo + (np.arange(nodes) + 0.5) * (hi - lo) / nodes for lo, hi in lim[1:]
        ]
        q = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, self.n)
        return float(
            np.abs(np.linalg.det(self.task_jacobian(q))).mean() * np.prod(lim[:, 1] - lim[:, 0])
        )

    def with_box(self, box, where: str) -> Robot:
        """This arm with a declared sampling box ``[[lo, hi], ...]`` (metres) holding its reach."""
        if (
            not isinstance(box, list)
            or len(box) != self.dim
            or any(not isinstance(b, list) or len(b) != 2 for b in box)
        ):
            raise InputError(where, box, f"must be {self.dim} pairs [lo, hi]")
        box = [[finite(lo, where), finite(hi, where)] for lo, hi in box]
        for axis, ((lo, hi), (reach_lo, reach_hi)) in enumerate(zip(box, self.fk_bounds())):
            if not lo < hi:
                raise InputError(where, [lo, hi], f"axis {'xyz'[axis]}: lo must be below hi")
            if reach_lo < lo or reach_hi > hi:
                raise InputError(
                    where,
                    [lo, hi],
                    f"does not hold the workspace: the arm reaches {'xyz'[axis]} in "
                    f"[{reach_lo:.4f}, {reach_hi:.4f}]",
                )
        return replace(self, declared_box=tuple((float(lo), float(hi)) for lo, hi in box))

    @cache  # noqa: B019
    def fk_bounds(self, n: int = 200_000, seed: int = 0) -> np.ndarray:
        """(dim, 2) bounds of the task point over joint angles drawn uniformly within the limits."""
        lim = self.joint_box
        task = self.fk(np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], (n, self.n)))
        return np.stack([task.min(axis=0), task.max(axis=0)], axis=1)

    def box(self) -> np.ndarray:
        """(dim, 2) metres, the default sampling box S: the file's ``box``, else ±reach per axis
        (rounded up to 1 mm)."""
        if self.declared_box is not None:
            return np.array(self.declared_box, dtype=float)
        half = math.ceil(self.reach() * 1000.0) / 1000.0
        return np.array([[-half, half]] * self.dim)

    @cache  # noqa: B019
    def reach(self) -> float:
        """A rigorous upper bound on |task point| (triangle inequality over the rigid bodies)."""
        pts = np.vstack([self.joint_points(np.zeros(self.n)), self.fk(np.zeros(self.n))])
        return float(np.linalg.norm(pts[0]) + np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def derived_segments(robot: Robot) -> tuple[Segment, ...]:
    """Body k's chords between consecutive vertices, labelled k, k.2, …, and ``tool`` for the last
    body's final chord (when not its first); zero-length chords are labelled, then dropped."""
    c, s = robot._cs(np.zeros(robot.n))
    rotated, tip, vertices = robot.frames_cs(c, s)
    by_body = {k: [np.asarray(_origin(rotated[k - 1]), dtype=float)] for k in range(1, robot.n + 1)}
    for k, p in vertices:
        by_body[k].append(np.asarray(p, dtype=float))
    task = np.asarray(_apply(tip, robot.tip_point), dtype=float)
    if np.linalg.norm(robot.tip_point) > 0:
        by_body[robot.n].append(task)
    out = []
    for k in range(1, robot.n + 1):
        inverse = np.linalg.inv(
            np.vstack([np.asarray(rotated[k - 1], dtype=float)[:3], [0, 0, 0, 1]])
        )
        points = by_body[k]
        chords = list(zip(points[:-1], points[1:]))
        for i, (p0, p1) in enumerate(chords):
            label = (
                str(k)
                if i == 0
                else ("tool" if k == robot.n and i == len(chords) - 1 else f"{k}.{i + 1}")
            )
            if np.linalg.norm(p1 - p0) < MIN_CHORD:
                continue
            local = [tuple(float(v) for v in (inverse @ np.append(p, 1.0))[:3]) for p in (p0, p1)]
            out.append(Segment(label, k, local[0], local[1]))
    return tuple(out)


def _numeric(nested, shape) -> np.ndarray:
    """The builder's nested lists of numbers and arrays as one array, ``shape`` + the nesting."""
    if isinstance(nested, (list, tuple)):
        return np.stack([_numeric(item, shape) for item in nested], axis=len(shape))
    return np.broadcast_to(np.asarray(nested, dtype=float), shape)


# ---- transform algebra on nested lists (works for numpy arrays and sympy expressions) ------
def _as_lists(matrix) -> list[list]:
    return [list(row) for row in matrix]


def _matmul(A, B):
    return [
        [_dot([A[i][k] for k in range(4)], [B[k][j] for k in range(4)]) for j in range(4)]
        for i in range(4)
    ]


def _dot(row, col):
    total = 0
    for x, y in zip(row, col):
        if _is_zero(x) or _is_zero(y):
            continue
        total = total + (y if _is_one(x) else x if _is_one(y) else x * y)
    return total


# sympy's is_Number is structural: its is_zero / is_number ask the assumptions system, which was
# most of building an arm's system (a new arm's first answer)
def _is_zero(v):
    return isinstance(v, (int, float)) and v == 0 or (getattr(v, "is_Number", False) and v == 0)


def _is_one(v):
    return isinstance(v, (int, float)) and v == 1 or (getattr(v, "is_Number", False) and v == 1)


def _rotation(axis: Vec3, c, s):
    """R = c·I + s·K + (1 − c)·k kᵀ, entry by entry with the zero terms left out."""
    k = axis
    cross = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]]
    out = [[0, 0, 0, 0] for _ in range(4)]
    for i in range(3):
        for j in range(3):
            const = k[i] * k[j]
            total = const if const != 0 else 0
            for coef, var in ((float(i == j) - const, c), (cross[i][j], s)):
                if coef != 0:
                    total = total + (var if coef == 1 else coef * var)
            out[i][j] = total
    out[3][3] = 1
    return out


def _z_to(axis: Vec3) -> np.ndarray:
    """A 4x4 rotation taking the z axis to the unit ``axis`` (the identity for z itself)."""
    z = np.asarray(axis, dtype=float)
    if np.allclose(z, (0.0, 0.0, 1.0)):
        return np.eye(4)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    out = np.eye(4)
    out[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    return out


def _origin(frame):
    return [frame[i][3] for i in range(3)]


def _apply(frame, point: Vec3):
    """frame · (point, 1), leaving out the zero coordinates."""
    out = []
    for i in range(3):
        total = frame[i][3]
        for j in range(3):
            if point[j] != 0 and not _is_zero(frame[i][j]):
                total = total + frame[i][j] * point[j]
        out.append(total)
    return out


# ---- exact fixed transforms -----------------------------------------------------------------
def lift3(points: np.ndarray) -> np.ndarray:
    """Planar (…, 2) points into the z = 0 plane; spatial points unchanged."""
    points = np.asarray(points, dtype=float)
    if points.shape[-1] == 3:
        return points
    return np.concatenate([points, np.zeros(points.shape[:-1] + (1,))], axis=-1)


def snap(value: float) -> float:
    """0 or ±1 when within SNAP_TOL (multiples of 90° are exact), else the value."""
    for exact in (0.0, 1.0, -1.0):
        if abs(value - exact) <= SNAP_TOL:
            return exact
    return float(value)


def trig_deg(deg: float) -> tuple[float, float]:
    """cos/sin of an angle in degrees, exact at multiples of 90°."""
    rad = math.radians(deg)
    return snap(math.cos(rad)), snap(math.sin(rad))


def rot_x(deg: float) -> np.ndarray:
    """4x4 rotation about x by ``deg`` degrees (float64)."""
    c, s = trig_deg(deg)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]], dtype=float)


def rot_z(deg: float) -> np.ndarray:
    """4x4 rotation about z by ``deg`` degrees (float64)."""
    c, s = trig_deg(deg)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)


def translation(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """4x4 translation by (x, y, z) metres (float64)."""
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


def rotation_about(axis, angle_rad: float) -> np.ndarray:
    """The numeric 4x4 rotation about a unit axis (a held joint, URDF rpy)."""
    c, s = snap(math.cos(angle_rad)), snap(math.sin(angle_rad))
    return np.array([[float(v) for v in row] for row in _rotation(tuple(axis), c, s)], dtype=float)


def as_mat4(matrix) -> Mat4:
    """A fixed transform, its rotation entries snapped (``_snap``), as a hashable tuple."""
    m = np.asarray(matrix, dtype=float)
    out = [
        [snap(m[i, j]) if i < 3 and j < 3 else float(m[i, j]) for j in range(4)] for i in range(4)
    ]
    out[3] = [0.0, 0.0, 0.0, 1.0]
    return tuple(tuple(row) for row in out)


def unit_axis(axis, where: str) -> Vec3:
    """``axis`` normalised to a unit 3-vector (entries snapped); InputError at ``where`` if zero."""
    v = np.asarray(axis, dtype=float)
    norm = float(np.linalg.norm(v))
    if v.shape != (3,) or not np.isfinite(v).all() or norm < 1e-12:
        raise InputError(where, list(np.ravel(v)), "must be a non-zero 3-vector")
    return tuple(snap(float(x)) for x in v / norm)


# ---- the resolved model as data (datasets carry it: a site or viewer never needs the files) ---
def robot_to_dict(robot: Robot) -> dict:
    """The resolved robot as plain JSON data (datasets store it); ``robot_from_dict`` reads it."""
    return json.loads(json.dumps(asdict(robot)))


def robot_from_dict(data: dict) -> Robot:
    """The robot ``robot_to_dict`` wrote."""

    def mat(m):
        return None if m is None else tuple(tuple(float(v) for v in row) for row in m)

    def seg(s):
        return Segment(s["label"], int(s["body"]), tuple(s["start"]), tuple(s["end"]))

    joints = tuple(
        Joint(
            j["name"],
            tuple(j["axis"]),
            j["min_deg"],
            j["max_deg"],
            j["offset_deg"],
            j["continuous"],
            tuple(mat(t) for t in j["after"]),
            mat(j["body_frame"]),
        )
        for j in data["joints"]
    )
    declared = (
        None
        if data["declared_segments"] is None
        else tuple(seg(s) for s in data["declared_segments"])
    )
    v = data.get("visual")  # datasets written before visuals have none
    visual = (
        None if v is None else Visual(v["urdf"], v["package"], tuple(v["joints"]), mat(v["base"]))
    )
    return Robot(
        data["name"],
        data["planar"],
        mat(data["base"]),
        joints,
        tuple(data["tip_point"]),
        declared,
        data["source"],
        data["kind"],
        tuple((h[0], float(h[1])) for h in data["held"]),
        visual,
        None if data.get("declared_box") is None else tuple(tuple(b) for b in data["declared_box"]),
        data.get("task", "position"),  # datasets written before pose arms are position arms
        data.get("collision_radius"),
    )
