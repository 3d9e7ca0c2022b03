"""URDFs: a robot TOML's sub-chain of a URDF (joints, tip, held joints, limits) and a .urdf file
given directly, read into ``Robot``. URDFs are parsed with yourdfpy (the library under
``viser.extras.ViserUrdf``); a packaged URDF comes from the ``coopws[arms]`` extra.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import importlib.util
import io
import logging
import math
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import InputError, finite
from . import units
from .chain_checks import check_chain, vector, with_declared_segments
from .robots import (
    Joint,
    Robot,
    Visual,
    as_mat4,
    rotation_about,
    translation,
    unit_axis,
)

EXTRA = "coopws[arms]"  # the optional extra of the built-in arms that name a package


# ---- URDF ---------------------------------------------------------------------------------------
def _read_urdf(path: Path):
    import yourdfpy

    if path.name.endswith(".xacro"):
        raise InputError(
            "urdf", str(path), "a .xacro file must be expanded first (xacro FILE > robot.urdf)"
        )
    if not path.is_file():
        raise InputError("urdf", str(path), "no such file")
    quiet = logging.getLogger("yourdfpy")
    level, quiet.level = quiet.level, logging.CRITICAL
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            urdf = yourdfpy.URDF.load(
                str(path),
                build_scene_graph=False,
                load_meshes=False,
                build_collision_scene_graph=False,
                load_collision_meshes=False,
            )
    except InputError:
        raise
    except Exception as exc:  # yourdfpy raises whatever its XML layer raised
        problem = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        raise InputError("urdf", str(path), f"not a readable URDF ({problem})") from None
    finally:
        quiet.level = level
    if not urdf.robot.joints:
        raise InputError("urdf", str(path), "has no joints")
    return urdf


class _Tree:
    """The URDF's joint tree: which joint has a link as its child, which joints leave a link."""

    def __init__(self, urdf, where: str):
        self.joints = {j.name: j for j in urdf.robot.joints}
        self.parent_joint = {j.child: j for j in urdf.robot.joints}
        self.children: dict[str, list] = {}
        for j in urdf.robot.joints:
            self.children.setdefault(j.parent, []).append(j)
        roots = {j.parent for j in urdf.robot.joints} - set(self.parent_joint)
        if len(roots) != 1:
            raise InputError(where, sorted(roots), "a URDF needs exactly one root link")
        self.root = roots.pop()
        self.links = {link.name for link in urdf.robot.links} | set(self.parent_joint) | {self.root}

    def path_to(self, link: str) -> list:
        """The joints from the root to ``link``, in order."""
        out = []
        while link in self.parent_joint:
            joint = self.parent_joint[link]
            out.append(joint)
            link = joint.parent
        return out[::-1]

    def leaves_below(self, link: str) -> list[str]:
        kids = self.children.get(link, [])
        if not kids:
            return [link]
        return [leaf for j in kids for leaf in self.leaves_below(j.child)]


def _urdf_path(data: dict, filename: str, folder: Path) -> Path:
    if "urdf" not in data:
        raise InputError(f"{filename}: urdf", None, "is missing (the URDF's path)")
    rel = data["urdf"]
    if not isinstance(rel, str) or not rel:
        raise InputError(f"{filename}: urdf", rel, "must be a path")
    if "urdf_package" not in data:
        path = Path(rel) if Path(rel).is_absolute() else folder / rel
        if not path.is_file():
            raise InputError(f"{filename}: urdf", rel, f"no such file ({path})")
        return path
    package = data["urdf_package"]
    if not isinstance(package, str) or not package:
        raise InputError(
            f"{filename}: urdf_package", package, "must be the name of an installed package"
        )
    path = packaged_file(package, rel, filename)
    if not path.is_file():
        raise InputError(f"{filename}: urdf", rel, f"no such file inside package {package}")
    return path


def packaged_file(package: str, rel: str, filename: str) -> Path:
    """``rel`` inside an importable package, or among the files of an installed distribution (a
    cmeel wheel such as example-robot-data installs its data outside any importable package)."""
    try:
        module = importlib.util.find_spec(package)
    except (
        ImportError,
        ValueError,
    ):  # a dotted name whose parent is missing, or not a module name at all
        module = None
    if module is not None:
        return Path(str(resources.files(package).joinpath(rel)))
    try:
        dist = importlib.metadata.distribution(package)
    except (importlib.metadata.PackageNotFoundError, ValueError):
        raise InputError(
            f"{filename}: urdf_package",
            package,
            f"is not installed: pip install '{EXTRA}' (the optional "
            "extra that installs the packages the built-in arms name)",
        ) from None
    if rel not in {str(f) for f in dist.files or ()}:
        raise InputError(
            f"{filename}: urdf", rel, f"is not among the files of the distribution {package}"
        )
    return Path(str(dist.locate_file(rel)))


# size: one pass over a URDF sub-chain's fields in file order, each checked where read
def urdf_subchain(data: dict, filename: str, folder: Path, name: str, source: str) -> Robot:
    """The arm a robot TOML cuts from a URDF: 2 (planar), 3 or (``task = "pose"``) 6 named joints
    on the path from the root to ``tip``, the other joints on it held at their ``hold`` values (0
    unless given), optional ``limits`` (degrees), ``tip_point`` (metres, in the tip's frame) and a
    pose arm's ``tip_rpy_deg``; InputError naming ``filename`` and the field."""
    path = _urdf_path(data, filename, folder)
    urdf = _read_urdf(path)
    tree = _Tree(urdf, f"{filename}: urdf")
    names = data.get("joints")
    if not isinstance(names, list) or not all(isinstance(j, str) for j in names):
        raise InputError(
            f"{filename}: joints", names, "must be a list of the URDF's joint names, base to tip"
        )
    task = data.get("task", "position")
    if task not in ("position", "pose"):
        raise InputError(f"{filename}: task", task, "must be 'position' or 'pose'")
    counts = (6,) if task == "pose" else (2, 3)
    if len(names) not in counts or len(set(names)) != len(names):
        raise InputError(
            f"{filename}: joints",
            names,
            "a pose arm needs exactly 6 distinct study joints"
            if task == "pose"
            else "must name 2 (planar) or 3 (spatial) distinct joints",
        )
    tip = data.get("tip")
    if not isinstance(tip, str) or tip not in tree.links:
        raise InputError(f"{filename}: tip", tip, "must name a link of the URDF")
    path_joints = tree.path_to(tip)
    on_path = [j.name for j in path_joints]
    for j in names:
        if j not in tree.joints:
            raise InputError(f"{filename}: joints", j, "no such joint in the URDF")
        if j not in on_path:
            raise InputError(
                f"{filename}: joints",
                j,
                f"is not on the path from the root {tree.root!r} to the tip {tip!r}",
            )
    if sorted(names, key=on_path.index) != names:
        raise InputError(
            f"{filename}: joints",
            names,
            f"must be in path order, base to tip: {sorted(names, key=on_path.index)}",
        )
    for j in names:
        if tree.joints[j].type not in ("revolute", "continuous"):
            raise InputError(
                f"{filename}: joints",
                j,
                f"is a {tree.joints[j].type} joint; study joints must be revolute or continuous",
            )
    hold = data.get("hold", {})
    if not isinstance(hold, dict):
        raise InputError(f"{filename}: hold", hold, "must be a table joint = value")
    for j, v in hold.items():
        if j not in on_path or j in names:
            raise InputError(f"{filename}: hold", j, "is not a held joint on the root-to-tip path")
        finite(v, f"{filename}: hold.{j}")
        if tree.joints[j].type in ("revolute", "continuous"):  # a prismatic hold is metres
            units.check_angle(v, f"{filename}: hold.{j}")
    limits = data.get("limits", {})
    if not isinstance(limits, dict):
        raise InputError(
            f"{filename}: limits", limits, "must be a table joint = [min_deg, max_deg]"
        )
    for j, v in limits.items():
        if j not in names:
            raise InputError(f"{filename}: limits", j, "is not one of the study joints")
        if (
            not isinstance(v, list)
            or len(v) != 2
            or finite(v[0], f"{filename}: limits.{j}") > finite(v[1], f"{filename}: limits.{j}")
        ):
            raise InputError(
                f"{filename}: limits.{j}", v, "must be [min_deg, max_deg] with min <= max"
            )
        units.check_range(float(v[0]), float(v[1]), f"{filename}: limits.{j}")
    tip_point = vector(data.get("tip_point", [0.0, 0.0, 0.0]), f"{filename}: tip_point")
    tool = _tool_rotation(data, task, filename)
    robot = _chain_from_path(
        path_joints,
        names,
        hold,
        limits,
        (tip_point, tool),
        name,
        source,
        f"URDF {path.name}",
        len(names) == 2,
        f"{filename}: joints",
    )
    package = data.get("urdf_package", "")
    visual = Visual(data["urdf"] if package else str(path.resolve()), package, tuple(names))
    return with_declared_segments(replace(robot, visual=visual, task=task), data, filename)


def _tool_rotation(data: dict, task: str, filename: str) -> np.ndarray | None:
    """A pose arm's tool orientation in the tip link's frame from ``tip_rpy_deg`` (URDF's fixed
    axes: Rz(yaw)·Ry(pitch)·Rx(roll), degrees) as a 4x4; None for a position arm, which has none."""
    if "tip_rpy_deg" not in data:
        return np.eye(4) if task == "pose" else None
    if task != "pose":
        raise InputError(
            f"{filename}: tip_rpy_deg", data["tip_rpy_deg"], "needs task = 'pose' (an orientation)"
        )
    roll, pitch, yaw = (
        math.radians(v) for v in vector(data["tip_rpy_deg"], f"{filename}: tip_rpy_deg")
    )
    return (
        rotation_about((0.0, 0.0, 1.0), yaw)
        @ rotation_about((0.0, 1.0, 0.0), pitch)
        @ rotation_about((1.0, 0.0, 0.0), roll)
    )


def urdf_robot(path: Path) -> Robot:
    """A .urdf given directly: 2 or 3 revolute movable joints on one root-to-leaf path."""
    urdf = _read_urdf(path)
    tree = _Tree(urdf, str(path))
    movable = [j for j in urdf.robot.joints if j.type != "fixed"]
    prismatic = [j.name for j in movable if j.type not in ("revolute", "continuous")]
    if prismatic:
        raise InputError(
            str(path),
            prismatic,
            "a URDF given directly may only have revolute joints (a robot TOML can hold others)",
        )
    if len(movable) not in (2, 3):
        raise InputError(
            str(path),
            [j.name for j in movable],
            "needs 2 or 3 revolute joints (a robot TOML can choose a sub-chain)",
        )
    last = max(
        movable, key=lambda j: len(tree.path_to(j.child))
    )  # the deepest, whatever the file's order
    ordered = [j.name for j in tree.path_to(last.child) if j.type != "fixed"]
    if len(ordered) != len(movable):
        raise InputError(
            str(path),
            [j.name for j in movable],
            "the movable joints are not on one root-to-leaf path; a robot TOML must choose",
        )
    leaves = tree.leaves_below(last.child)
    if len(leaves) != 1:
        raise InputError(
            str(path),
            sorted(leaves),
            "several leaf links below the last joint; a robot TOML must choose the tip",
        )
    robot = _chain_from_path(
        tree.path_to(leaves[0]),
        ordered,
        {},
        {},
        ((0.0, 0.0, 0.0), None),
        urdf.robot.name or path.stem,
        "",
        f"URDF {path.name}",
        len(ordered) == 2,
        str(path),
    )
    robot = replace(robot, visual=Visual(str(path.resolve()), "", tuple(ordered)))
    check_chain(robot, str(path))
    return robot


def _motion(joint, value: float) -> np.ndarray:
    """A held joint's transform at its hold value (degrees for revolute, metres for prismatic)."""
    axis = joint.axis if joint.axis is not None else np.array([1.0, 0.0, 0.0])
    if joint.type in ("revolute", "continuous"):
        return rotation_about(unit_axis(axis, joint.name), math.radians(value))
    if joint.type == "prismatic":
        return translation(*(np.asarray(unit_axis(axis, joint.name)) * value))
    if joint.type == "fixed":
        return np.eye(4)
    raise InputError("urdf joint", joint.name, f"type {joint.type!r} cannot be held rigid")


# size: the chain built link by link, each link's checks beside it
def _chain_from_path(
    path_joints, names, hold, limits, tip, name, source, kind, planar, where
) -> Robot:
    """Fold the root-to-tip joints into a chain: base joints into ``base``, held and fixed joints
    after a study joint into its body (their origins are vertices), the tip link's frame into
    ``tip_point``. ``tip`` is (tip_point, tool): a pose arm's tool (a 4x4 rotation in the tip
    link's frame) makes the tool frame the chain's last frame, so ``tip_point`` becomes 0."""
    tip_point, tool = tip
    base, carry, bodies, study, held = np.eye(4), np.eye(4), [], [], []
    for joint in path_joints:
        origin = np.asarray(joint.origin if joint.origin is not None else np.eye(4), dtype=float)
        if joint.name in names:
            if not bodies:
                base = base @ origin
            else:
                bodies[-1].append(carry @ origin)
            bodies.append([])
            study.append(joint)
            carry = np.eye(4)
            continue
        value = float(hold.get(joint.name, 0.0))
        if joint.type != "fixed":
            held.append((joint.name, value))
        if not bodies:
            base = base @ origin @ _motion(joint, value)
        else:
            bodies[-1].append(carry @ origin)
            carry = _motion(joint, value)
    if tool is not None:
        bodies[-1].append(carry @ translation(*tip_point) @ tool)
        carry, tip_point = np.eye(4), (0.0, 0.0, 0.0)
    joints = []
    for joint, after in zip(study, bodies):
        axis = unit_axis(
            joint.axis if joint.axis is not None else [1.0, 0.0, 0.0], f"{where}: {joint.name} axis"
        )
        if joint.name in limits:
            lo, hi = (float(v) for v in limits[joint.name])
            continuous = False
        elif (
            joint.type == "continuous"
            or joint.limit is None
            or joint.limit.lower is None
            or joint.limit.upper is None
        ):
            lo, hi, continuous = -180.0, 180.0, True
        else:
            lo, hi, continuous = (
                math.degrees(joint.limit.lower),
                math.degrees(joint.limit.upper),
                False,
            )
            if lo > hi:
                raise InputError(f"{where}: {joint.name} limits", [lo, hi], "lower exceeds upper")
        joints.append(
            Joint(joint.name, axis, lo, hi, 0.0, continuous, tuple(as_mat4(t) for t in after))
        )
    point = (carry @ np.append(tip_point, 1.0))[:3]
    return Robot(
        name,
        planar,
        as_mat4(base),
        tuple(joints),
        tuple(0.0 if abs(v) < 1e-12 else float(v) for v in point),
        source=source,
        kind=kind,
        held=tuple(held),
    )
