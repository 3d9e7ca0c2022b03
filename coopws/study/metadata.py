"""Writing a finished dataset: its tables (``tables``), then ``metadata.json`` (format version,
config, resolved robots, polynomial systems, path counts, versions, timings, host)."""

from __future__ import annotations

import json
import os
import platform
import socket
from dataclasses import asdict
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np

from .. import __version__
from ..files import atomic_write
from ..model.collision import collision_model
from ..model.robots import robot_to_dict
from ..numerics.solve import solver_for
from ..numerics.systems import ik_system
from .config import StudyConfig
from .schema import FORMAT_VERSION
from .tables import study_tables


def write_dataset(
    study: StudyConfig,
    directory: Path,
    data: dict[str, np.ndarray],
    maps_data: dict[str, np.ndarray],
    seconds: float,
    run: dict,
) -> None:
    """The tables reduced from the stacked chunks ``data`` (samples) and ``maps_data`` (maps), each
    written atomically as parquet, then ``metadata.json`` last (``seconds``: the run's wall time;
    ``run``: how many chunks it reused)."""
    for name, frame in study_tables(study, data, maps_data).items():
        atomic_write(
            directory / f"{name}.parquet", lambda tmp, f=frame: f.to_parquet(tmp, index=False)
        )
    meta = metadata(study, data, maps_data, seconds, run)
    atomic_write(
        directory / "metadata.json", lambda tmp: tmp.write_text(json.dumps(meta, indent=1))
    )


def metadata(
    study: StudyConfig,
    data: dict[str, np.ndarray],
    maps_data: dict[str, np.ndarray],
    seconds: float,
    run: dict,
) -> dict:
    """The contents of ``metadata.json``."""
    retried = _by_table(data, maps_data, "retried1", "retried2", "retried_f", "retried_cells")
    chunk_seconds = float(
        data["seconds"].sum() + (maps_data["seconds"].sum() if maps_data else 0.0)
    )
    paths = int(data["paths"].sum()) + (int(maps_data["paths"].sum()) if maps_data else 0)
    out = {
        "format_version": FORMAT_VERSION,
        "study": study.name,
        "dataset": study.dataset_name,
        "digest": study.digest,
        "config": study.content(),
        "notes": list(study.notes),
        "volume": study.volume,
        "samples": int(data["m1"].shape[0]),
        "failure_cases": _failure_cases(study.r1),
        "robots": {
            "robot1": robot_to_dict(study.r1),
            "robot2": [robot_to_dict(r) for r in study.r2],
        },
        "systems": _systems(study),
        "paths": paths,
        # samples, then the map grids (singular configurations on the slice planes fail most)
        "failed_paths": {
            **_by_table(data, maps_data, "failed1", "failed2", "failed_f", "failed_cells"),
            "targets_retried": sum(retried.values()),
        },
        "singular_paths": _by_table(
            data, maps_data, "singular1", "singular2", "singular_f", "singular_cells"
        ),
        "targets_retried": retried,
        "versions": {
            pkg: _version(pkg)
            for pkg in ("coopws", "numpy", "numba", "sympy", "scipy", "pandas", "pyarrow")
        },
        "timings": {"wall_seconds": seconds, "chunk_seconds": chunk_seconds},
        "run": run,  # how this run came about (chunks reused from an earlier, interrupted run)
        "host": {
            "hostname": socket.gethostname(),
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
        },
    }
    if study.collisions is not None:
        out["collisions"] = _collisions(study, data, maps_data)
    return out


def _collisions(study: StudyConfig, data: dict, maps_data: dict) -> dict:
    """What the free counts assume (the geometry of each arm, the environment, the grasp-contact
    rule) and what the checks cost, or why there are none."""
    c = study.collisions
    out = {
        "checked": c.checked,
        "unchecked": c.unchecked,
        "headline": c.headline if c.checked else "all",
        "floor_z": c.floor_z,
        "obstacles": [asdict(b) for b in c.obstacles],
    }
    if not c.checked:
        return out
    arms = {study.robot1: study.r1, **dict(zip(study.robot2, study.r2))}
    out["models"] = {name: collision_model(robot).kind for name, robot in arms.items()}
    checked = int(data["checked"].sum()) + (int(maps_data["checked"].sum()) if maps_data else 0)
    seconds = float(data["check_seconds"].sum()) + (
        float(maps_data["check_seconds"].sum()) if maps_data else 0.0
    )
    out["configurations_checked"] = checked
    out["check_seconds"] = seconds
    out["us_per_configuration"] = seconds / checked * 1e6 if checked else None
    return out


def _systems(study: StudyConfig) -> list[dict]:
    """Each distinct arm's IK system and its start solutions, as recorded in the metadata."""
    return [
        system_record(solver_for(ik_system(robot), study.seed, long_run=True))
        for robot in {study.robot1: study.r1, **dict(zip(study.robot2, study.r2))}.values()
    ]


def system_record(solver) -> dict:
    """The metadata's record of a run's system and its start solutions: the arm's own equations,
    whichever tier ran ($COOPWS_KERNELS; the shared tier's are the same with every number a
    coefficient, and sympy took 108 s for a 6R arm's degrees in that form, 0.3 s in this)."""
    system, start = solver.exact, solver.start
    return {
        "name": system.name,
        "equations": [str(e) for e in system.equations],
        "unknowns": [str(u) for u in system.unknowns],
        "params": [str(p) for p in system.params],
        "coefficients": dict(system.coefficients),  # the arm's numbers the equations name
        "degrees": list(system.degrees),
        "total_degree": system.total_degree,
        "start_solutions": start.count,
        "start_stats": start.stats,
    }


def _by_table(
    data: dict, maps_data: dict, robot1: str, wcap: str, wf: str, maps_robot2: str
) -> dict[str, int]:
    """A count summed per place it arises: the samples (robot 1, robot 2 for W∩ and for Wf) and
    the maps."""
    return {
        "robot1": int(data[robot1].sum()),
        "robot2_wcap": int(data[wcap].sum()),
        "robot2_wf": int(data[wf].sum()),
        "maps_robot1": int(maps_data[robot1].sum()) if maps_data else 0,
        "maps_robot2": int(maps_data[maps_robot2].sum()) if maps_data else 0,
    }


def _version(pkg: str) -> str:
    return __version__ if pkg == "coopws" else importlib_metadata.version(pkg)


def _failure_cases(robot) -> list[dict]:
    """Per joint of robot 1: its graspable segments, or why it has none."""
    by_body: dict[int, list[str]] = {}
    for seg in robot.segments():
        by_body.setdefault(seg.body, []).append(seg.label)
    return [
        {
            "joint": k,
            "segments": by_body.get(k, []),
            "graspable": k in by_body,
            **({} if k in by_body else {"reason": "no segment of non-zero length on this body"}),
        }
        for k in range(1, robot.n + 1)
    ]
