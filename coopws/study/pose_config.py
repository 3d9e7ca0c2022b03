"""Pose fault-tolerance study configs (TOML with ``kind = "pose-failure"``), checked once here.

A pose arm (robot 1) whose joint fails is held by a pose arm (robot 2, a list compares helpers)
clamping the socket of ``model.socket`` on the failed joint's segment. The study's grid is the
position studies' (ψ, δ, a, segment) with the socket roll φ (``roll_deg``) beside it; its samples
are poses, position uniform in robot 1's box and orientation uniform in SO(3), by Monte Carlo or
scrambled Sobol replicates (``sampler``, ``replicates``: README, "Pose fault tolerance studies").
Keys are checked with the position configs' helpers (``study.config``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..counts.postfailure import Grasp
from ..errors import InputError, check_keys
from ..model import units
from ..numerics.pose_systems import POSE_INITIAL_STEP
from ..sourcedigest import source_digest
from .config import _KEYS as POSITION_KEYS
from .config import StudyConfig, _distinct, _num, read_study

KIND = "pose-failure"
# a position study's keys (its sampler choice too) less its maps, plus this kind's
_KEYS = (POSITION_KEYS - {"maps"}) | {"kind", "roll_deg"}
DATA_MODULES = ("study.pose_study",)  # and its imports: the numerics a pose study's values need


@dataclass(frozen=True)
class PoseStudyConfig:
    """A pose failure study with its robots resolved: ``base``, the keys a position study shares
    (checked by ``parse_study``; its attributes, ``robot2``, ``yaw2_deg``, ``delta``, ``a``,
    ``segments``, ``lam``, ``volume``, ..., are this config's, so that the position studies'
    tables serve it for each roll), and the socket rolls φ in degrees."""

    base: StudyConfig
    roll_deg: tuple[float, ...]

    def __getattr__(self, name):
        if name == "base":  # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.base, name)

    def content(self) -> dict:
        """Everything that determines the dataset: the shared keys, the rolls, this kind's code."""
        data = self.base.content()
        # Monte Carlo keeps the digest it had before a pose study could choose its sampler
        drop = ("sampler", "replicates") if self.base.sampler == "mc" else ()
        for key in (*drop, "map_resolution", "slices", "map_cells"):
            data.pop(key)
        data["kind"] = KIND
        data["roll_deg"] = list(self.roll_deg)
        data["numerics"]["code"] = source_digest(DATA_MODULES)
        data["numerics"]["tracker"]["initial_step"] = POSE_INITIAL_STEP
        return data

    # the position studies' digest and directory name, over this ``content()``
    digest = StudyConfig.digest
    dataset_name = StudyConfig.dataset_name

    def grasps(self, helper: int, yaw: float, delta: float) -> list[Grasp]:
        """The (a, segment, roll) cells of one (helper, ψ, δ), in array order (a, segment, roll)."""
        return [
            Grasp(delta, a, seg, yaw, self.r2[helper], roll)
            for a in self.a
            for seg in self.segments
            for roll in self.roll_deg
        ]


def is_pose_study(data: dict) -> bool:
    """True for a parsed study TOML with ``kind = "pose-failure"``; InputError for another kind
    (a position study has none)."""
    if "kind" not in data:
        return False
    if data["kind"] != KIND:
        raise InputError("kind", data["kind"], f"must be {KIND!r} (a position study has no kind)")
    return True


def load_any_study(path):
    """The study at ``path``: a PoseStudyConfig when its ``kind`` is "pose-failure", else the
    position studies' StudyConfig."""
    from pathlib import Path

    from .config import parse_study

    path = Path(path)
    data = read_study(path)
    if is_pose_study(data):
        return parse_pose_study(data, str(path), path.parent)
    return parse_study(data, str(path), path.parent)


def parse_pose_study(data: dict, filename: str = "study", folder=None) -> PoseStudyConfig:
    """A PoseStudyConfig from a parsed TOML; else InputError naming ``filename`` and the key. The
    keys a position study shares are checked by ``parse_study`` (a study without maps)."""
    from pathlib import Path

    from .config import parse_study

    def where(key):
        return f"{filename}: {key}"

    folder = Path(".") if folder is None else Path(folder)
    check_keys(data, _KEYS, where)
    shared = {k: v for k, v in data.items() if k not in ("kind", "roll_deg")}
    base = parse_study(
        {"chunk_size": 256, **shared, "maps": {"resolution": 2, "slices": []}}, filename, folder
    )
    if base.r1.task != "pose":
        raise InputError(
            where("robot1"), data["robot1"], "is a position arm: a pose study needs task = 'pose'"
        )
    listed = isinstance(data.get("robot2"), list)
    for k, (shown, robot) in enumerate(zip(base.robot2, base.r2)):
        if robot.task != "pose":
            raise InputError(
                where(f"robot2[{k + 1}]" if listed else "robot2"),
                shown,
                f"is a position arm ({robot.n} joints); robot 1 ({base.r1.name}) is a pose arm: "
                "the helper must be one too",
            )
    roll = data.get("roll_deg", [0.0])
    if not isinstance(roll, list) or not roll:
        raise InputError(where("roll_deg"), roll, "must be a non-empty list of degrees")
    rolls = _distinct(tuple(_num(v, where("roll_deg")) for v in roll), where("roll_deg"))
    for v in rolls:
        units.check_angle(v, where("roll_deg"))
    return PoseStudyConfig(base, rolls)
