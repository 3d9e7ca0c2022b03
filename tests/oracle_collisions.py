"""A second opinion on coopws's collision verdicts that shares no code with coopws.model.collision:
the UR5's URDF collision meshes as python-fcl convex hulls (trimesh's), posed by yourdfpy's own
forward kinematics, a helper UR5 at Tx(δ)·Rz(ψ), a floor and boxes, and the pairs that count
written out by hand from the README's rules ("Collisions")."""

import math
import xml.etree.ElementTree as ET
from functools import cache, partial
from itertools import combinations

import numpy as np

from coopws import api
from coopws.model.meshes import urdf_file

STUDY_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint")
# The UR5's bodies: 0 base_link, 1 shoulder_link, 2 upper_arm_link, 3 the forearm and the wrist
# links (wrist joints held at 0). Its own pairs: bodies two or more apart, less ur5.srdf's
# base_link/upper_arm_link; the floor: bodies 2 and 3 (joint 1 is vertical).
BODY3 = ("forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link", "ee_link")
BODY = {"base_link": 0, "shoulder_link": 1, "upper_arm_link": 2, **dict.fromkeys(BODY3, 3)}
OWN_PAIRS = [(a, b) for a in ("base_link", "shoulder_link") for b in BODY3]
FLOORED = ("upper_arm_link",) + BODY3
URDF_ROOT = np.diag([-1.0, -1.0, 1.0, 1.0])  # base_link is UR's DH base turned 180° about z


def tx_rz(x: float, yaw_deg: float) -> np.ndarray:
    """Tx(x)·Rz(yaw) as a 4x4."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return np.array([[c, -s, 0.0, x], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0, 0, 0, 1.0]])


@cache
def _hulls(robot: str):
    """yourdfpy's URDF of ``robot`` (a built-in name) with its collision scene, and per link
    (scene node, fcl convex hull, the hull's vertices as homogeneous rows)."""
    import fcl
    import trimesh
    import yourdfpy

    path = urdf_file(api.load_robot(robot).visual, robot)
    urdf = yourdfpy.URDF.load(
        str(path),
        filename_handler=partial(yourdfpy.filename_handler_magic, dir=path.parent),
        build_scene_graph=False,
        load_meshes=False,
        build_collision_scene_graph=True,
        load_collision_meshes=True,
    )
    scene = urdf.collision_scene
    shapes = {}
    for node in scene.graph.nodes_geometry:
        geometry = scene.geometry[scene.graph[node][1]]
        link = scene.graph.transforms.parents[node]
        if isinstance(geometry, trimesh.Trimesh):
            hull = geometry.convex_hull
            faces = np.hstack([np.full((len(hull.faces), 1), 3), hull.faces]).ravel()
            convex = fcl.Convex(hull.vertices, len(hull.faces), faces)
            shapes[link] = (node, convex, np.c_[hull.vertices, np.ones(len(hull.vertices))])
    return urdf, shapes


def ur5_objects(q, root: np.ndarray) -> dict:
    """Every UR5 link's fcl object and the height of its hull's lowest vertex (metres) at study
    angles q (radians), the arm's root frame at ``root`` (4x4) in the world."""
    return arm_objects("ur5", STUDY_JOINTS, q, root)


def arm_objects(robot: str, joints, q, root: np.ndarray) -> dict:
    """``ur5_objects`` of the URDF of ``robot`` with ``joints`` at q (radians)."""
    import fcl

    urdf, shapes = _hulls(robot)
    urdf.update_cfg(dict(zip(joints, q)))
    out = {}
    for link, (node, shape, vertices) in shapes.items():
        pose = root @ URDF_ROOT @ urdf.collision_scene.graph.get(node)[0]
        lowest = float((vertices @ pose[2]).min())
        out[link] = (fcl.CollisionObject(shape, fcl.Transform(pose[:3, :3], pose[:3, 3])), lowest)
    return out


class _Contacts:
    """The floor (z <= ``floor_z``; None: none) and boxes (centre, size, yaw_deg) of a scene, and
    its verdicts from ``pairs(q1, q2)``: every counted pair of fcl objects, each with its height
    above the floor for a floor pair (else None: python-fcl's distance to a half-space crashes)."""

    def __init__(self, floor_z=None, boxes=()):
        import fcl

        self.environment, self.floor_z = [], floor_z
        if floor_z is not None:
            floor = fcl.Halfspace(np.array([0.0, 0.0, 1.0]), floor_z)
            self.environment.append(("floor", fcl.CollisionObject(floor, fcl.Transform())))
        for centre, size, yaw in boxes:
            pose = tx_rz(0.0, yaw)
            shape = fcl.Box(*size)
            obj = fcl.CollisionObject(shape, fcl.Transform(pose[:3, :3], np.asarray(centre)))
            self.environment.append(("box", obj))

    def against_environment(self, links: dict, floored):
        """The pairs of an arm's ``links`` with the boxes (all) and the floor (``floored``)."""
        for name, obj in self.environment:
            for link, (posed, lowest) in links.items():
                if name == "box":
                    yield posed, obj, None
                elif link in floored:
                    yield posed, obj, lowest - self.floor_z

    def free(self, q1, q2=None) -> bool:
        """No counted pair in contact."""
        import fcl

        return not any(
            fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult())
            for a, b, _ in self.pairs(q1, q2)
        )

    def contact_gap(self, q1, q2=None) -> float:
        """Metres from contact: the deepest penetration of the pairs in contact, else the least
        distance between the pairs."""
        import fcl

        depths, distances = [], []
        for a, b, above_floor in self.pairs(q1, q2):
            result = fcl.CollisionResult()
            request = fcl.CollisionRequest(num_max_contacts=16, enable_contact=True)
            if fcl.collide(a, b, request, result):
                depths += [abs(c.penetration_depth) for c in result.contacts] or [0.0]
            elif above_floor is not None:
                distances.append(above_floor)
            else:
                distances.append(fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult()))
        return max(depths) if depths else min(distances)


class Scene(_Contacts):
    """The UR5 as robot 1 in the world; optionally a floor at z = ``floor_z``, boxes (centre,
    size, yaw_deg) and a helper UR5 at Tx(δ)·Rz(ψ) (``helper`` = (δ, ψ degrees)) grasping robot
    1's body 3 (the forearm: segment 3), so robot 1's body 3 and the helper's body 3 (its last)
    are not checked against each other."""

    def __init__(self, floor_z=None, boxes=(), helper=None):
        super().__init__(floor_z, boxes)
        self.helper_root = None if helper is None else tx_rz(*helper)

    def pairs(self, q1, q2=None):
        """Every counted pair at robot 1's q1 and the helper's q2 (radians)."""
        arms = [ur5_objects(q1, np.eye(4))]
        if self.helper_root is not None:
            arms.append(ur5_objects(q2, self.helper_root))
        for links in arms:
            for a, b in OWN_PAIRS:
                if a in links and b in links:
                    yield links[a][0], links[b][0], None
            yield from self.against_environment(links, FLOORED)
        if len(arms) == 2:
            for a, (obj1, _) in arms[0].items():
                for b, (obj2, _) in arms[1].items():
                    if not (BODY[a] == 3 and BODY[b] == 3):
                        yield obj1, obj2, None


# A 6-axis UR's bodies (every joint a study joint): link k moves with joint k, ee_link with the
# flange (tool0 carries no geometry). Its own pairs: bodies two or more apart, less the SRDF's
# disabled pairs (the UR5's ur5.srdf; the UR10 ships none); the floor: bodies 2 to 6.
POSE_JOINTS = STUDY_JOINTS + ("wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
POSE_LINKS = ("base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link")
POSE_BODY = {**{link: k for k, link in enumerate(POSE_LINKS)}, "wrist_2_link": 5}
POSE_BODY |= {"wrist_3_link": 6, "ee_link": 6}
SRDF = {"ur5-pose": "ur5.srdf", "ur10-pose": None}
SOCKET = (5, 6)  # the helper's wrist 2 (joint 6's housing) and flange: the socket's contact


@cache
def srdf_disabled(robot: str) -> frozenset:
    """The link pairs the arm's SRDF (beside its URDF's folder, in ../srdf/) disables."""
    if SRDF[robot] is None:
        return frozenset()
    path = urdf_file(api.load_robot(robot).visual, robot).parent.parent / "srdf" / SRDF[robot]
    return frozenset(
        frozenset((e.get("link1"), e.get("link2")))
        for e in ET.parse(path).getroot().iter("disable_collisions")
    )


class PoseScene(_Contacts):
    """Robot 1, a 6-axis UR (``robot1``, e.g. "ur5-pose"), and a 6-axis UR helper ``robot2`` at
    Tx(δ)·Rz(ψ) (``helper`` = (δ, ψ degrees)) clamping the socket on robot 1's body ``grasped``,
    so that body and the helper's SOCKET bodies are not checked against each other; a floor and
    boxes as for Scene."""

    def __init__(self, robot1, robot2, helper, grasped: int, floor_z=None, boxes=()):
        super().__init__(floor_z, boxes)
        self.robots, self.grasped = (robot1, robot2), grasped
        self.helper_root = tx_rz(*helper)

    def pairs(self, q1, q2=None):
        """Every counted pair at robot 1's q1 and the helper's q2 (radians, six each)."""
        roots = (np.eye(4), self.helper_root)
        arms = [
            arm_objects(robot, POSE_JOINTS, q, root)
            for robot, q, root in zip(self.robots, (q1, q2), roots)
        ]
        for robot, links in zip(self.robots, arms):
            off = srdf_disabled(robot)
            for a, b in combinations(links, 2):
                if abs(POSE_BODY[a] - POSE_BODY[b]) >= 2 and frozenset((a, b)) not in off:
                    yield links[a][0], links[b][0], None
            yield from self.against_environment(links, [k for k in links if POSE_BODY[k] >= 2])
        for a, (obj1, _) in arms[0].items():
            for b, (obj2, _) in arms[1].items():
                if not (POSE_BODY[a] == self.grasped and POSE_BODY[b] in SOCKET):
                    yield obj1, obj2, None


def pair_agreement(n: int, seed: int = 5) -> dict:
    """coopws's pair verdicts against the Scene's at n configuration pairs of the UR5 and a UR5
    helper at δ = 0.5 m, ψ = 180° grasping segment 3 (the forearm) at a = 0.5, a floor at
    z = -0.1 m and a box between them. Robot 1's angles are uniform; robot 2's are uniform in half
    the pairs and in the other half one of its IK solutions at robot 1's P(a), where the grasp
    contact is always touching (uniform ones hardly ever test it). Returns the share agreeing, the
    contact gaps (metres) of the disagreements, the share free, the share whose first colliding
    pair is a robot 1-robot 2 one (both arms free of themselves: coopws checks their own pairs
    first) and the share that holds the grasp."""
    box = api.Box((0.25, 0.0, 0.3), (0.1, 0.3, 0.2), 30.0)
    grasp = api.Grasp(delta=0.5, a=0.5, segment="3")
    ur5 = api.load_robot("ur5")
    rng = np.random.default_rng(seed)
    q1, q2 = rng.uniform(-math.pi, math.pi, (2, n, 3))
    held = np.zeros(n, dtype=bool)
    half = n // 2
    grasp_point = ur5.grasp_point(ur5.segment("3"), 0.5, ur5.body_frames(q1[:half]))
    local = np.linalg.solve(tx_rz(0.5, 180.0), np.c_[grasp_point, np.ones(half)].T).T[:, :3]
    counts = api.solve_points(ur5, local).counts
    for t in np.flatnonzero(counts.real.any(axis=1)):
        q2[t], held[t] = counts.q[t, np.argmax(counts.real[t])], True
    ours, first = api.pair_collision_free(ur5, q1, q2, grasp, floor_z=-0.1, obstacles=[box])
    scene = Scene(-0.1, [(box.centre, box.size, box.yaw_deg)], helper=(0.5, 180.0))
    theirs = np.array([scene.free(a, b) for a, b in zip(q1, q2)])
    differ = np.flatnonzero(ours != theirs)
    between = [
        f is not None and f[0].startswith("robot1/") and f[1].startswith("robot2/") for f in first
    ]
    return {
        "share": 1.0 - differ.size / n,
        "gaps": [scene.contact_gap(q1[i], q2[i]) for i in differ],
        "free": float(ours.mean()),
        "between": float(np.mean(between)),
        "held": float(held.mean()),
    }


POSE_BOX = api.Box((0.3, -0.3, 0.3), (0.15, 0.3, 0.3), 20.0)  # beside robot 1, in the helper's way


def pose_pair_agreement(poses: int, seed: int = 7, floor_z: float = -0.1) -> dict:
    """coopws's socket-pair verdicts (``api.solve_pose_failure`` with collisions) against the
    PoseScene's at every in-limit posture pair of ``poses`` random reachable poses of ur5-pose
    (the tool frames of uniform joint angles), held on segment 3 at a = 0.5 by a ur10-pose at
    δ = 0.8 m, ψ = 180°, and on segment 2 at a = 0.7 by a ur5-pose (half the poses each), both
    rolled by φ = 0°, a floor at ``floor_z`` and POSE_BOX. Returns the pairs checked, the share
    agreeing, the contact gaps (metres) of the disagreements, the share free and the share whose
    first colliding pair is a robot 1-robot 2 one."""
    from coopws.model.poses import poses_from

    ur5 = api.load_robot("ur5-pose")
    q = np.random.default_rng(seed).uniform(-math.pi, math.pi, (poses, 6))
    frames = ur5.fk_pose(q)
    rows = poses_from(frames[:, :3, 3], frames[:, :3, :3])
    half = poses // 2
    cases = [("ur10-pose", "3", 0.5, rows[:half]), ("ur5-pose", "2", 0.7, rows[half:])]
    ours, theirs, gaps, between = [], [], [], []
    for helper, segment, a, part in cases:
        grasp = api.Grasp(0.8, a, segment, robot2=api.load_robot(helper), roll_deg=0.0)
        res = api.solve_pose_failure(ur5, part, grasp, floor_z=floor_z, obstacles=[POSE_BOX])
        box = (POSE_BOX.centre, POSE_BOX.size, POSE_BOX.yaw_deg)
        scene = PoseScene("ur5-pose", helper, (0.8, 180.0), int(segment), floor_z, [box])
        for t in range(part.shape[0]):
            for p in res.posture_pairs(t):
                if p.w1 * p.w2 == 0:
                    continue
                ours.append(p.collision_free)
                theirs.append(scene.free(p.q1, p.q2))
                first = p.first_collision
                between.append(first is not None and first[1].startswith("robot2/"))
                between[-1] &= first is not None and first[0].startswith("robot1/")
                if ours[-1] != theirs[-1]:
                    gaps.append(scene.contact_gap(p.q1, p.q2))
    return {
        "pairs": len(ours),
        "share": 1.0 - len(gaps) / max(len(ours), 1),
        "gaps": gaps,
        "free": float(np.mean(ours)),
        "between": float(np.mean(between)),
    }
