"""Robot files: DH tables and URDF sub-chains (TOML), and URDF files given directly, read into
``Robot``: a robot by name or path (``load_robot``), dispatched to ``dh_files`` or ``urdf_files``.

Every check happens once, on reading (``chain_checks`` holds the shared ones): a bad file gives one
``InputError`` naming the file, the field and the value.
"""

from __future__ import annotations

import tomllib
from functools import cache
from importlib import resources
from pathlib import Path

from ..errors import InputError
from . import units
from .chain_checks import check_chain, unknown_keys
from .dh_files import dh_robot
from .robots import (
    Robot,
)
from .urdf_files import urdf_robot, urdf_subchain

_DH_KEYS = {
    "name",
    "task",
    "convention",
    "planar",
    "source",
    "joints",
    "tool",
    "segments",
    "visual",
    "box",
    "collision",
}
_URDF_KEYS = {
    "name",
    "urdf",
    "urdf_package",
    "joints",
    "tip",
    "tip_point",
    "tip_rpy_deg",
    "task",
    "hold",
    "limits",
    "source",
    "segments",
    "box",
}


def builtin_names() -> list[str]:
    """The names of the robots shipped in coopws/data/robots, sorted."""
    return sorted(
        p.name[:-5]
        for p in resources.files("coopws.data.robots").iterdir()
        if p.name.endswith(".toml")
    )


def load_robot(spec) -> Robot:
    """A robot by built-in name, or from a robot TOML (DH table or URDF sub-chain) or .urdf file."""
    if isinstance(spec, Robot):
        return spec
    spec = str(spec)
    if spec in builtin_names():
        return _builtin_robot(spec)
    path = Path(spec)
    if path.name.endswith(".xacro"):
        raise InputError(
            "robot", spec, "a .xacro file must be expanded first (xacro FILE > robot.urdf)"
        )
    if not path.is_file():
        raise InputError(
            "robot", spec, f"not a built-in robot ({', '.join(builtin_names())}) and no such file"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (UnicodeDecodeError, OSError) as exc:
        raise InputError(
            "robot", spec, f"unreadable robot file ({exc.__class__.__name__})"
        ) from None
    if path.suffix.lower() == ".urdf":
        return urdf_robot(path)
    return parse_robot(text, str(path), path.parent)


@cache
def _builtin_robot(name: str) -> Robot:
    """A built-in robot, parsed and checked once per process (its checks take 26 ms: a
    ``solve_poses`` call of 10^4 poses spent 0.35 µs per path on them)."""
    resource = resources.files("coopws.data.robots").joinpath(name + ".toml")
    with resources.as_file(resource) as path:
        return parse_robot(resource.read_text(encoding="utf-8"), name + ".toml", Path(path).parent)


def parse_robot(text: str, filename: str, folder: Path = Path(".")) -> Robot:
    """A robot from a robot TOML's text; ``filename`` names it, ``folder`` anchors its paths."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(filename, None, f"not valid TOML: {exc}") from None
    name = data.get("name", Path(filename).stem)
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{filename}: name", name, "must be a non-empty string")
    source = data.get("source", "")
    if not isinstance(source, str):
        raise InputError(f"{filename}: source", source, "must be a string")
    if "urdf" in data or "urdf_package" in data:
        unknown_keys(data, _URDF_KEYS, filename)
        robot = urdf_subchain(data, filename, folder, name, source)
    else:
        unknown_keys(data, _DH_KEYS, filename)
        robot = dh_robot(data, filename, folder, name, source)
    check_chain(robot, filename)
    if "box" not in data:
        return robot
    robot = robot.with_box(data["box"], f"{filename}: box")
    units.check_box(robot, robot.declared_box, f"{filename}: box")
    return robot
