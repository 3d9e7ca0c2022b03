# size: the one- and two-arm collision models share their builders and pair rules
"""Collision geometry: a Pinocchio model of an arm's chain (or of two arms after a failure)
carrying coal shapes, the pairs that count and the environment: a floor plane and boxes (README,
"Collisions").

An arm with a URDF (``Robot.visual``: the URDF arms and the DH files with a [visual] table) uses
the URDF's collision meshes as their convex hulls, with the SRDF's disabled pairs where the URDF's
package ships one beside it (``../srdf/<name>.srdf``); a DH arm with ``[collision] radius`` gets a
capsule of that radius around each grasp segment; any other arm has no collision model
(``NoCollisionModel``). Links are grouped into bodies: body 0 is the base (moved by no study
joint), body k what study joint k moves (held and fixed joints after it included). Pairs on the same
body or on consecutive bodies among those that carry geometry never count; the floor (the solid
half-space z <= floor_z of the world) does not count for the base, nor for body 1 when joint 1's
axis is vertical (it turns on the base at a fixed height); a box counts for every link.

Two arms (``pair_model``): robot 2's Pinocchio tree is attached to robot 1's universe at its base
pose Tx(δ)·Rz(ψ) (``pin.appendModel``), so one batched C++ call checks both arms' own pairs, the
environment and every robot 1-robot 2 pair but the grasp contact: the links of robot 1's grasped
body against those of robot 2's holding bodies (``holding_bodies``). Chosen over two
models with the cross pairs posed and checked by ``coal.collide`` from Python because it is the
same code path as one arm and stays in C++: measured on two UR5s with a floor and a box
(BENCHMARKS.md, "Collisions"), about 107 µs per pair for all 87 pairs batched, against about
2,000 µs for the 64 cross pairs alone from Python.

Pinocchio with coal was chosen over python-fcl by measurement (BENCHMARKS.md, "Collisions"): the
UR5's convex hulls cost about 27 µs per configuration batched in C++ against about 106 µs through
python-fcl's per-object calls; the exact meshes cost about 930 µs (their BVH against the floor's
half-space), so the hulls are the model. Both install from PyPI wheels.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, lru_cache
from pathlib import Path

import numpy as np

from ..errors import InputError, finite
from .placement import pose_matrix, to_local
from .robots import Robot

AXIS_TOL = 1e-6  # metres and radians: the collision model's joint axes on the arm's
VERTICAL_TOL = 1e-9  # |axis_z| this close to 1: joint 1 turns about the floor's normal
FLOOR = "floor"
ARM_PREFIXES = ("robot1/", "robot2/")  # a pair model's link names: which arm


class NoCollisionModel(Exception):
    """The arm has no collision geometry: ``str()`` says so in one line."""


@dataclass(frozen=True)
class Box:
    """A box obstacle in the world (robot 1's root frame): ``centre`` (x, y, z) and ``size``
    (sx, sy, sz, full edge lengths) in metres, turned by ``yaw_deg`` degrees about z."""

    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw_deg: float = 0.0

    def __post_init__(self):
        centre = _three(self.centre, "centre")
        size = _three(self.size, "size")
        if min(size) <= 0.0:
            raise InputError("size", list(size), "must be positive (metres)")
        object.__setattr__(self, "centre", centre)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "yaw_deg", finite(self.yaw_deg, "yaw"))

    def pose(self) -> np.ndarray:
        """(4, 4) the box's frame in the world: Tx(centre)·Rz(yaw)."""
        out = pose_matrix(0.0, self.yaw_deg)
        out[:3, 3] = self.centre
        return out


def _three(values, where: str) -> tuple[float, float, float]:
    try:
        items = tuple(values)
    except TypeError:
        raise InputError(where, values, "must be three numbers (metres)") from None
    if len(items) != 3:
        raise InputError(where, list(items), "must be three numbers (metres)")
    try:
        return tuple(finite(v, where) for v in items)
    except InputError:
        raise InputError(where, list(items), "must be three finite numbers (metres)") from None


@dataclass(frozen=True)
class Environment:
    """What the arms stand in: the floor (the solid half-space z <= ``floor_z`` metres; None: no
    floor) and box obstacles, all in the world (robot 1's root frame)."""

    floor_z: float | None = None
    boxes: tuple[Box, ...] = ()

    @classmethod
    def make(
        cls, floor_z=None, obstacles=(), floor_field="floor_z", obstacle_field="obstacle"
    ) -> Environment:
        """An Environment from a floor height and obstacles (``Box`` or rows of seven numbers:
        CX CY CZ SX SY SZ YAW); errors name ``floor_field`` or ``<obstacle_field> <i>: <field>``
        (i from 1)."""
        if floor_z is not None:
            floor_z = finite(floor_z, floor_field)
        boxes = tuple(_box(o, f"{obstacle_field} {i}") for i, o in enumerate(obstacles, start=1))
        return cls(floor_z, boxes)

    def seen_from(self, delta: float, yaw2_deg: float) -> Environment:
        """This environment in the root frame of an arm based at Tx(δ)·Rz(ψ) (δ metres, ψ
        degrees): the floor keeps its height (the base only turns about z), each box moves."""
        pose = pose_matrix(delta, yaw2_deg)
        boxes = tuple(
            Box(tuple(to_local(np.array(b.centre), pose)), b.size, b.yaw_deg - yaw2_deg)
            for b in self.boxes
        )
        return Environment(self.floor_z, boxes)

    def objects(self) -> list[tuple[str, object, np.ndarray]]:
        """(name, coal shape, (4, 4) pose in the world) of the floor and each box."""
        import coal

        out = []
        if self.floor_z is not None:
            out.append((FLOOR, coal.Halfspace(np.array([0.0, 0.0, 1.0]), self.floor_z), np.eye(4)))
        for i, box in enumerate(self.boxes, start=1):
            out.append((f"obstacle {i}", coal.Box(*box.size), box.pose()))
        return out


def _box(obstacle, where: str) -> Box:
    """An obstacle as a Box, its errors named ``<where>: <field>``."""
    if isinstance(obstacle, Box):
        return obstacle
    try:
        row = [v for v in obstacle]
    except TypeError:
        row = None
    if row is None or len(row) != 7:
        raise InputError(where, obstacle, "needs seven numbers: CX CY CZ SX SY SZ YAW")
    try:
        return Box(tuple(row[:3]), tuple(row[3:6]), row[6])
    except InputError as exc:
        raise InputError(f"{where}: {exc.where}", exc.value, exc.problem) from None


@dataclass(eq=False)
class _Arm:
    """One arm's Pinocchio model and geometry (no environment, no pairs), the body of every
    geometry object and what its pairs need."""

    robot: Robot
    model: object  # pinocchio.Model
    geometry: object  # pinocchio.GeometryModel without pairs
    bodies: tuple[int, ...]  # per geometry object
    names: tuple[str, ...]  # per geometry object: URDF link names or ``segment <label>``
    kind: str
    study_q: np.ndarray  # (n,) index in Pinocchio's q of study joint k
    q0: np.ndarray  # (nq,) held joints at their values, the rest 0
    offsets: np.ndarray  # (n,) added to the study angles (DH offsets; 0 for a URDF)
    root: np.ndarray  # (4, 4) Pinocchio's universe (the URDF root) in the arm's root frame
    disabled: frozenset  # the SRDF's link pairs

    def pin_q(self, q) -> np.ndarray:
        """(N, nq) Pinocchio configurations at study angles q (N, n) radians."""
        out = np.tile(self.q0, (q.shape[0], 1))
        out[:, self.study_q] = q + self.offsets
        return out

    def self_pairs(self) -> list[tuple[int, int]]:
        """Geometry index pairs on bodies neither the same nor consecutive among those with
        geometry, less the SRDF's."""
        rank = {b: i for i, b in enumerate(sorted(set(self.bodies)))}
        return [
            (i, j)
            for i in range(len(self.bodies))
            for j in range(i + 1, len(self.bodies))
            if abs(rank[self.bodies[i]] - rank[self.bodies[j]]) > 1
            and frozenset((self.names[i], self.names[j])) not in self.disabled
        ]

    def meets(self, i: int, environment_name: str) -> bool:
        """Geometry object i counts against this environment object: a box always, the floor
        unless i is on the base or on body 1 turning about a vertical axis."""
        if environment_name != FLOOR:
            return True
        axis = self.robot.joint_axis(1, np.zeros(self.robot.n))[1]
        exempt = {0} | ({1} if abs(axis[2]) >= 1.0 - VERTICAL_TOL else set())
        return self.bodies[i] not in exempt


@dataclass(eq=False)
class CollisionModel:
    """The Pinocchio model and coal geometry of one arm, or of two (``pair_model``), with the
    environment and the pairs that count; ``names`` label the geometry objects (URDF link names,
    ``segment <label>``, ``floor``, ``obstacle <i>``; in a pair model the arms' prefixed
    ``robot1/``, ``robot2/``)."""

    model: object  # pinocchio.Model
    geometry: object  # pinocchio.GeometryModel, collision pairs set
    names: tuple[str, ...]
    kind: str  # one line: what the shapes are
    arms: tuple[_Arm, ...]

    def pin_q(self, q) -> np.ndarray:
        """(N, nq) Pinocchio configurations at study angles q (N, n1 [+ n2]) radians: robot 1's
        columns, then robot 2's."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        parts, lo = [], 0
        for arm in self.arms:
            parts.append(arm.pin_q(q[:, lo : lo + arm.robot.n]))
            lo += arm.robot.n
        return np.hstack(parts)


def collision_model(robot: Robot, environment: Environment | None = None) -> CollisionModel:
    """The arm's collision model in ``environment`` (None: empty); NoCollisionModel when it has
    none, InputError when its URDF's meshes do not load."""
    return _single(robot, environment or Environment())


@cache
def _single(robot: Robot, environment: Environment) -> CollisionModel:
    arm = _arm(robot)
    geometry = arm.geometry.copy()
    names = arm.names + _add_environment(geometry, environment, np.linalg.inv(arm.root))
    count = len(arm.names)
    pairs = arm.self_pairs() + [
        (i, e) for e in range(count, len(names)) for i in range(count) if arm.meets(i, names[e])
    ]
    return CollisionModel(arm.model, _with_pairs(geometry, pairs), names, arm.kind, (arm,))


@lru_cache(maxsize=16)
def pair_model(
    robot1: Robot,
    robot2: Robot,
    delta: float,
    yaw2_deg: float,
    grasped_body: int,
    environment: Environment | None = None,
) -> CollisionModel:
    """Robot 1 and robot 2 (its base at Tx(δ)·Rz(ψ), δ metres, ψ degrees) in one model, with each
    arm's own pairs, each arm against ``environment`` and every robot 1-robot 2 pair except robot
    1's ``grasped_body`` against robot 2's ``holding_bodies`` (the grasp contact)."""
    import pinocchio as pin

    environment = environment or Environment()
    arm1, arm2 = _arm(robot1), _arm(robot2)
    placement = np.linalg.inv(arm1.root) @ pose_matrix(delta, yaw2_deg) @ arm2.root
    model, geometry = pin.appendModel(
        arm1.model,
        _prefixed(arm2.model, ARM_PREFIXES[1]),
        arm1.geometry.copy(),
        arm2.geometry.copy(),
        0,
        _se3(placement),
    )
    n1, n2 = len(arm1.names), len(arm2.names)
    assert geometry.ngeoms == n1 + n2 and model.nq == arm1.model.nq + arm2.model.nq
    geometry.removeAllCollisionPairs()
    names = tuple(ARM_PREFIXES[0] + n for n in arm1.names) + tuple(
        ARM_PREFIXES[1] + n for n in arm2.names
    )
    names += _add_environment(geometry, environment, np.linalg.inv(arm1.root))
    holding = holding_bodies(robot2)
    pairs = arm1.self_pairs() + [(n1 + i, n1 + j) for i, j in arm2.self_pairs()]
    pairs += [
        (i, n1 + j)
        for i in range(n1)
        for j in range(n2)
        if not (arm1.bodies[i] == grasped_body and arm2.bodies[j] in holding)
    ]
    for e in range(n1 + n2, len(names)):
        pairs += [(i, e) for i in range(n1) if arm1.meets(i, names[e])]
        pairs += [(n1 + j, e) for j in range(n2) if arm2.meets(j, names[e])]
    kind = f"robot 1: {arm1.kind}; robot 2: {arm2.kind}"
    return CollisionModel(model, _with_pairs(geometry, pairs), names, kind, (arm1, arm2))


def holding_bodies(robot2: Robot) -> frozenset[int]:
    """Robot 2's bodies in the grasp contact: a position arm's last body n (its tool point holds
    P(a)); a pose arm's socket, bodies n - 1 and n: its flange sits at P(a) on the segment, inside
    robot 1's link, and the housing of joint n (body n - 1: a UR's wrist_2_link) reaches the
    flange, so both always touch the grasped link (README, "Collisions")."""
    return frozenset((robot2.n - 1, robot2.n) if robot2.task == "pose" else (robot2.n,))


def _prefixed(model, prefix: str):
    """A copy of a Pinocchio model with every frame and joint name prefixed (``appendModel``
    refuses two models that share a frame name, as two copies of one arm do)."""
    import pinocchio as pin

    out = pin.Model(model)
    for i in range(len(out.frames)):
        frame = out.frames[i]
        frame.name = prefix + frame.name
        out.frames[i] = frame
    for i in range(len(out.names)):
        out.names[i] = prefix + out.names[i]
    return out


def _add_environment(geometry, environment: Environment, universe_from_world) -> tuple[str, ...]:
    """The floor and boxes added to ``geometry``, fixed to Pinocchio's universe (placed by
    ``universe_from_world``: the inverse of robot 1's URDF root in the world); their names."""
    import pinocchio as pin

    names = []
    for name, shape, pose in environment.objects():
        placement = _se3(universe_from_world @ pose)
        geometry.addGeometryObject(pin.GeometryObject(name, 0, 0, placement, shape))
        names.append(name)
    return tuple(names)


def _with_pairs(geometry, pairs: list[tuple[int, int]]):
    import pinocchio as pin

    for i, j in pairs:
        geometry.addCollisionPair(pin.CollisionPair(i, j))
    return geometry


@cache
def _arm(robot: Robot) -> _Arm:
    if robot.visual is not None:
        built = _urdf_model(robot)
    elif robot.collision_radius is not None:
        built = _capsule_model(robot)
    else:
        raise NoCollisionModel(
            f"{robot.name} has no collision model (no URDF and no [collision] radius)"
        )
    model, geometry, bodies, names, kind, study_q, q0, offsets, srdf = built
    root = np.eye(4) if robot.visual is None else np.asarray(robot.visual.base, dtype=float)
    arm = _Arm(
        robot,
        model,
        geometry,
        bodies,
        names,
        kind,
        study_q,
        q0,
        offsets,
        root,
        _disabled_pairs(srdf, model),
    )
    _check_axes(arm)
    return arm


def _urdf_model(robot: Robot):
    """The arm's URDF as a Pinocchio model with its collision meshes' convex hulls."""
    import coal
    import pinocchio as pin

    from .meshes import urdf_file

    where = f"{robot.name} visual"
    path = urdf_file(robot.visual, where)
    try:
        model = pin.buildModelFromUrdf(str(path))
        geometry = pin.buildGeomFromUrdf(
            model,
            str(path),
            pin.GeometryType.COLLISION,
            package_dirs=[str(p) for p in path.parents],
        )
    except (ValueError, RuntimeError) as exc:
        raise InputError(
            f"{where}: urdf", str(path), f"collision meshes do not load ({exc})"
        ) from None
    for obj in geometry.geometryObjects:
        if isinstance(obj.geometry, coal.BVHModelBase):
            obj.geometry.buildConvexHull(True, "Qt")
            obj.geometry = obj.geometry.convex
    study = [model.getJointId(name) for name in robot.visual.joints]
    if any(j >= model.njoints for j in study):
        raise InputError(f"{where}: joints", list(robot.visual.joints), "not all in the URDF")
    held = dict(robot.held)
    q0 = np.zeros(model.nq)
    for j in range(1, model.njoints):
        value = held.get(model.names[j], 0.0)
        q0[model.joints[j].idx_q] = (
            value if "Prismatic" in model.joints[j].shortname() else (np.radians(value))
        )
    bodies = tuple(_body(model, obj.parentJoint, study) for obj in geometry.geometryObjects)
    names = tuple(model.frames[obj.parentFrame].name for obj in geometry.geometryObjects)
    study_q = np.array([model.joints[j].idx_q for j in study])
    srdf = _srdf_beside(path)
    kind = f"{path.name} collision meshes (convex hulls)" + (f", {srdf.name}" if srdf else "")
    return model, geometry, bodies, names, kind, study_q, q0, np.zeros(robot.n), srdf


def _body(model, joint: int, study: list[int]) -> int:
    """The last study joint (1-based) supporting Pinocchio joint ``joint``; 0: the base."""
    supports = set(model.supports[joint])
    return max((k for k, j in enumerate(study, start=1) if j in supports), default=0)


def _srdf_beside(urdf: Path) -> Path | None:
    """The SRDF a ROS description package keeps for this URDF: ``../srdf/<stem>.srdf``, the
    stem without a ``_robot`` suffix (example-robot-data's ur5_robot.urdf -> ur5.srdf)."""
    folder = urdf.parent.parent / "srdf"
    for stem in (urdf.stem, urdf.stem.removesuffix("_robot")):
        if (folder / f"{stem}.srdf").is_file():
            return folder / f"{stem}.srdf"
    return None


def _capsule_model(robot: Robot):
    """A Pinocchio chain of the arm's joints with a capsule around every grasp segment."""
    import coal
    import pinocchio as pin

    model = pin.Model()
    geometry = pin.GeometryModel()
    parent, placement = 0, np.asarray(robot.base, dtype=float)
    for k, joint in enumerate(robot.joints, start=1):
        jmodel = pin.JointModelRevoluteUnaligned(np.asarray(joint.axis, dtype=float))
        parent = model.addJoint(parent, jmodel, _se3(placement), joint.name)
        placement = np.eye(4)
        for transform in joint.after:
            placement = placement @ np.asarray(transform, dtype=float)
        assert parent == k  # Pinocchio numbers the chain's joints 1..n, as the study does
    names = []
    for seg in robot.segments():
        start, end = np.asarray(seg.start), np.asarray(seg.end)
        shape = coal.Capsule(robot.collision_radius, float(np.linalg.norm(end - start)))
        frame = np.eye(4)
        frame[:3, :3] = _z_along(end - start)
        frame[:3, 3] = (start + end) / 2.0
        name = f"segment {seg.label}"
        geometry.addGeometryObject(pin.GeometryObject(name, seg.body, 0, _se3(frame), shape))
        names.append(name)
    bodies = tuple(seg.body for seg in robot.segments())
    kind = f"capsules of radius {robot.collision_radius:g} m around the grasp segments"
    study_q = np.arange(robot.n)
    return (
        model,
        geometry,
        bodies,
        tuple(names),
        kind,
        study_q,
        np.zeros(robot.n),
        (robot.offsets_rad),
        None,
    )


def _z_along(direction: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is the unit ``direction`` (coal's capsules lie along z)."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _se3(matrix: np.ndarray):
    import pinocchio as pin

    return pin.SE3(np.ascontiguousarray(matrix[:3, :3]), np.ascontiguousarray(matrix[:3, 3]))


def _check_axes(out: _Arm) -> None:
    """InputError unless every study joint's axis line is the arm's at random configurations: a
    URDF whose joints are not the arm's would check other shapes than the solved arm's."""
    import pinocchio as pin

    robot, model, root = out.robot, out.model, out.root
    data = model.createData()
    v_index = {model.joints[j].idx_q: model.joints[j].idx_v for j in range(1, model.njoints)}
    for q in np.random.default_rng(11).uniform(-np.pi, np.pi, (3, robot.n)):
        pin.computeJointJacobians(model, data, out.pin_q(q[None])[0])
        for k, iq in enumerate(out.study_q, start=1):
            joint = next(j for j in range(1, model.njoints) if model.joints[j].idx_q == iq)
            origin = root[:3, :3] @ data.oMi[joint].translation + root[:3, 3]
            jac = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.WORLD)
            direction = root[:3, :3] @ jac[3:, v_index[iq]]
            point, axis = robot.joint_axis(k, q)
            if (
                np.linalg.norm(direction - axis) > AXIS_TOL
                or np.linalg.norm(np.cross(origin - point, axis)) > AXIS_TOL
            ):
                raise InputError(
                    f"{robot.name} visual: joints",
                    model.names[joint],
                    f"does not lie on joint {k}'s axis (check joints and base_rpy_deg)",
                )


def _disabled_pairs(srdf: Path | None, model) -> frozenset:
    """The link pairs an SRDF's ``disable_collisions`` entries name; InputError where the SRDF does
    not parse or names a link the URDF (Pinocchio ``model``) lacks: a pair never checked would
    otherwise hide a typo."""
    if srdf is None:
        return frozenset()
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(srdf).getroot()
    except ET.ParseError as exc:
        raise InputError("srdf", str(srdf), f"does not parse ({exc})") from None
    links = {frame.name for frame in model.frames}
    pairs = []
    for entry in root.iter("disable_collisions"):
        pair = (entry.get("link1"), entry.get("link2"))
        for name in pair:
            if name not in links:
                where = f"srdf {srdf.name}: disable_collisions"
                raise InputError(where, name, "is not a link of the URDF")
        pairs.append(frozenset(pair))
    return frozenset(pairs)
