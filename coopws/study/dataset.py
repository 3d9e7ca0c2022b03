"""Reading a finished study dataset: ``load_dataset(path)`` gives its metadata and its tables.

A dataset directory (written by ``study.run.precompute``) holds ``metadata.json`` and one parquet
file per table of ``schema.TABLES``. ``metadata.json`` carries ``format_version``: a dataset of
another version (or none) is refused with one line naming both versions, to be recomputed. A pose
study's (``study.pose_study``, ``"kind": "pose-failure"``) holds the tables of ``POSE_TABLES``;
``load_any_dataset`` reads either kind.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..errors import InputError
from ..model.robots import robot_from_dict
from .pose_config import KIND as POSE_KIND
from .schema import FORMAT_VERSION, TABLES, schema_problem

# a pose study's tables (``study.pose_study``): the position studies' with a ``roll`` column
POSE_TABLES = ("samples", "wcap", "wf", "omega", "optimum", "optimum_overall")


@dataclass(frozen=True)
class Dataset:
    """A finished study dataset: its metadata, its tables and where it lies (``load_dataset``)."""

    meta: dict
    tables: dict[str, pd.DataFrame]
    path: Path

    @property
    def name(self) -> str:
        """The study's name."""
        return self.meta["study"]

    @property
    def robot1(self) -> str:
        """Robot 1 (the failing arm), as the study names it."""
        return self.meta["config"]["robot1"]

    @property
    def robot2(self) -> tuple[str, ...]:
        """The helper arms, as the study names them."""
        return tuple(self.meta["config"]["robot2"])

    @property
    def compares_helpers(self) -> bool:
        """True when the study compares more than one helper arm."""
        return len(self.robot2) > 1

    @property
    def dim(self) -> int:
        """The task space's dimension (2: planar, 3: spatial)."""
        return len(self.meta["config"]["box"])

    def models(self) -> dict:
        """Every arm of the study by the name the study gives it, as the dataset recorded it."""
        robots = self.meta["robots"]
        return {
            self.robot1: robot_from_dict(robots["robot1"]),
            **{name: robot_from_dict(d) for name, d in zip(self.robot2, robots["robot2"])},
        }

    @property
    def is_pose(self) -> bool:
        """True for a pose fault-tolerance study (its tables have a ``roll`` column)."""
        return self.meta.get("kind") == POSE_KIND


def _metadata(path: Path) -> dict:
    """The metadata of a finished dataset directory; InputError (one line) when it is not one or
    is unfinished."""
    if not path.is_dir():
        raise InputError("dataset", str(path), "no such dataset directory")
    meta_path = path / "metadata.json"
    if not meta_path.is_file():
        if (path / "chunks").is_dir():
            raise InputError(
                "dataset",
                str(path),
                "unfinished (chunks but no metadata.json yet): rerun coopws precompute",
            )
        raise InputError("dataset", str(path), "not a coopws dataset (no metadata.json)")
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError("dataset", str(path), f"unreadable ({exc.__class__.__name__})") from None
    if not isinstance(meta, dict):
        raise InputError("dataset", str(path), "not a coopws dataset (metadata.json)")
    return meta


def _tables(path: Path, names) -> dict[str, pd.DataFrame]:
    """The named parquet tables; InputError naming a missing one (an older coopws wrote fewer)."""
    for name in names:
        if not (path / f"{name}.parquet").is_file():
            raise InputError(
                "dataset",
                str(path),
                f"has no {name}.parquet (an older coopws): rerun coopws precompute",
            )
    try:
        return {name: pd.read_parquet(path / f"{name}.parquet") for name in names}
    except (OSError, ValueError) as exc:
        raise InputError("dataset", str(path), f"unreadable ({exc.__class__.__name__})") from None


def load_any_dataset(path) -> Dataset:
    """A finished position study (``load_dataset``) or pose study (``Dataset.is_pose``)."""
    path = Path(path)
    meta = _metadata(path)
    if meta.get("kind") == POSE_KIND:
        return Dataset(meta, _tables(path, POSE_TABLES), path)
    return load_dataset(path)


def load_dataset(path) -> Dataset:
    """A finished dataset; InputError (one line) when ``path`` is not one, is unfinished, or was
    written in another format version than this coopws reads (``schema.FORMAT_VERSION``)."""
    path = Path(path)
    meta = _metadata(path)
    if meta.get("kind") == POSE_KIND:
        raise InputError(
            "dataset", str(path), f"is a pose study (kind = {POSE_KIND!r}), not a position study"
        )
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        written = "no format_version" if version is None else f"format_version {version!r}"
        raise InputError(
            "dataset",
            str(path),
            f"{written} in metadata.json; this coopws reads format_version {FORMAT_VERSION}: "
            "rerun coopws precompute",
        )
    tables = _tables(path, TABLES)
    for name, frame in tables.items():
        problem = schema_problem(name, frame)
        if problem:
            raise InputError("dataset", str(path), f"{name}.parquet: {problem}")
    return Dataset(meta, tables, path)
