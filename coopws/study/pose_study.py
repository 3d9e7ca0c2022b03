"""Pose fault-tolerance studies: |W1|, |W∩|(δ), |Wf|(δ, a, φ) in R³ × SO(3) and Ω_λ (README, "Pose
fault tolerance studies").

Samples: N poses, position uniform in robot 1's box S and orientation uniform in SO(3): Monte Carlo
(scipy's ``Rotation.random`` from a seeded generator) or R scrambled 6-D Sobol replicates mapped to
SO(3) by Shoemake's map (``model.poses.quaternions_from_cube``); every measure is |S| · mean over
them (the Haar probability measure on SO(3), so m³), its SE |S| · std/√N (Sobol: the spread of the
R replicate means, as for positions). The same samples serve every cell and
helper, so the statistics of the position studies apply unchanged: ``study.tables`` builds the
wcap, wf, omega and optimum tables, once per roll φ, and the optimum over the rolls too.

Per sample pose X: m1 = robot 1's in-limit configurations at X; m2 (W∩) = robot 2's at the same
tool frame X, robot 2's base at Tx(δ)·Rz(ψ); m_f and n_pairs by decomposition at the mated socket
frames (``counts.posefailure``), robot 2 solved only at robot 1's in-limit configurations.

``pose_study(config, out)`` writes ``out/<name>-<digest>/``: chunks of samples as ``.npz`` under
``chunks/`` (atomic; a killed run resumes), ``counts.npz`` (every per-sample count), the parquet
tables, and ``metadata.json`` last.
"""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ..counts.measures import wcap_values
from ..counts.multiplicity import pose_counts
from ..counts.posefailure import pose_decomposed
from ..counts.postfailure import scatter_counts
from ..files import atomic_write
from ..model.placement import frames_to_local, pose_matrix
from ..model.poses import POSE_COLUMNS, poses_from, quaternions_from_cube, rotation_matrices
from ..model.reach_bound import unreachable_poses
from ..model.robots import robot_to_dict
from ..numerics.pose_systems import pose_system
from ..numerics.solve import solver_for
from .chunks import Checks
from .metadata import _collisions, _failure_cases, _version, system_record
from .pose_config import KIND, PoseStudyConfig
from .resumable import load_units, run_units
from .tables import free_integrands, omega_tables, wcap_table, wf_table

ASSUMPTIONS = (
    "poses uniform in robot 1's box × SO(3) (orientations by the Haar probability measure, so the "
    "measures are in m³); W∩: robot 2 reaches the same tool frame; Wf: robot 2's tool frame mates "
    "the socket (socket · Rx(180°)) on the failed joint's segment at P(a), rolled by φ about it; "
    "robot 2's base at Tx(δ)·Rz(ψ); m counts every in-limit joint-angle representative; "
)
# the assumptions' end: without [collisions] (or unchecked), and with them checked
LIMITS = {
    False: "joint limits only (no collisions)",
    True: "joint limits, and the *_free counts collision-free: each arm against itself, the "
    "floor and boxes, the arms against each other except robot 1's grasped body against robot "
    "2's last two bodies (the socket)",
}
FREE = ("m1_free", "m2_free", "m_f_free", "n_pairs_free")  # the per-sample free counts


def sample_poses(config: PoseStudyConfig) -> tuple[np.ndarray, np.ndarray | None]:
    """(N, 7) pose rows, position uniform in the box and orientation uniform in SO(3), and their
    Sobol replicate labels (N,) (None for Monte Carlo). Sobol: R scrambled 6-D sequences, the last
    three coordinates mapped to SO(3) by Shoemake's measure-preserving map."""
    lo, hi = np.array(config.box).T
    if config.sampler == "mc":
        from scipy.spatial.transform import Rotation

        rng = np.random.default_rng([config.seed, 0x9053])
        positions = lo + rng.random((config.samples, 3)) * (hi - lo)
        quat = Rotation.random(config.samples, random_state=rng).as_quat()
        return np.hstack([positions, quat[:, [3, 0, 1, 2]]]), None
    from scipy.stats import qmc

    per = config.samples // config.replicates
    rngs = np.random.default_rng([config.seed, 0x9053, 0x50B]).spawn(config.replicates)
    u = np.vstack([qmc.Sobol(6, scramble=True, seed=rng).random(per) for rng in rngs])
    rows = np.hstack([lo + u[:, :3] * (hi - lo), quaternions_from_cube(u[:, 3:])])
    return rows, np.repeat(np.arange(config.replicates), per)


def _frames(rows: np.ndarray) -> np.ndarray:
    """(T, 4, 4) tool frames of pose rows."""
    frames = np.tile(np.eye(4), (rows.shape[0], 1, 1))
    frames[:, :3, :3], frames[:, :3, 3] = rotation_matrices(rows), rows[:, :3]
    return frames


# size: the sample step in order: robot 1, W∩ per (helper, ψ, δ), Wf per cell
def compute_chunk(config: PoseStudyConfig, rows: np.ndarray) -> dict[str, np.ndarray]:
    """One chunk of T sample poses: per sample m1, postures1, failed1; m2 (T, H, Y, D); m_f and
    n_pairs (T, H, Y, D, A, G, P); robot 2's failed paths per cell (1, H, Y, D[, A, G, P]), paths
    and seconds (1,) (every array concatenates along axis 0 over chunks); with [collisions] the
    free counts of ``FREE`` beside them and the checks' ``checked`` and ``check_seconds`` (1,)."""
    began = time.perf_counter()
    r1 = config.r1
    # poses proven beyond reach (``model.reach_bound``) have m = 0 without a path
    live = ~unreachable_poses(r1, rows[:, :3], rotation_matrices(rows))
    res1 = solver_for(pose_system(r1), config.seed, long_run=True).solve(rows[live])
    c1 = scatter_counts(pose_counts(res1, r1, rows[live])[0], live)
    T = rows.shape[0]
    H, Y, D = len(config.r2), len(config.yaw2_deg), len(config.delta)
    A, G, P = len(config.a), len(config.segments), len(config.roll_deg)
    m2 = np.zeros((T, H, Y, D), dtype=np.int32)
    m_f = np.zeros((T, H, Y, D, A * G * P), dtype=np.int32)
    n_pairs = np.zeros_like(m_f)
    failed2 = np.zeros((1, H, Y, D), dtype=np.int64)
    failed_f = np.zeros((1, H, Y, D, A * G * P), dtype=np.int64)
    paths = res1.paths
    checks = Checks(config) if config.checked_environment() is not None else None
    if checks is not None:
        m1_free, free1 = checks.robot_alone(r1, c1)
        m2_free, m_f_free, n_pairs_free = np.zeros_like(m2), np.zeros_like(m_f), np.zeros_like(m_f)
    inside = c1.m > 0  # W∩ ⊂ W1, and Wf needs an in-limit robot-1 configuration
    frames = _frames(rows[inside])
    for h, r2 in enumerate(config.r2):
        solver2 = solver_for(pose_system(r2), config.seed, long_run=True)
        for y, yaw in enumerate(config.yaw2_deg):
            for d, delta in enumerate(config.delta):
                local = frames_to_local(frames, pose_matrix(delta, yaw))
                near = ~unreachable_poses(r2, local[:, :3, 3], local[:, :3, :3])
                targets = poses_from(local[near, :3, 3], local[near, :3, :3])
                res2 = solver2.solve(targets)
                c2, _ = pose_counts(res2, r2, targets)
                m2[np.flatnonzero(inside)[near], h, y, d] = c2.m
                if checks is not None:
                    alone = checks.robot_alone(r2, c2, delta, yaw)[0]
                    m2_free[np.flatnonzero(inside)[near], h, y, d] = alone
                failed2[0, h, y, d] = c2.failed.sum()
                paths += res2.paths
                for c, grasp in enumerate(config.grasps(h, yaw, delta)):
                    pf = pose_decomposed(r1, c1, grasp, solver2, r2)
                    m_f[:, h, y, d, c], n_pairs[:, h, y, d, c] = pf.m_f, pf.n_pairs
                    # the decomposition counts robot 1's paths too: keep robot 2's here
                    failed_f[0, h, y, d, c] = (pf.failed - c1.failed).sum()
                    paths += pf.paths - c1.weight.size
                    if checks is not None:
                        held, pairs = checks.pairs(r1, r2, [grasp], c1, free1, pf)
                        m_f_free[:, h, y, d, c], n_pairs_free[:, h, y, d, c] = held[0], pairs[0]
    shape = (H, Y, D, A, G, P)
    free = {}
    if checks is not None:
        free = checks.fields(
            m1_free=m1_free,
            m2_free=m2_free,
            m_f_free=m_f_free.reshape((T, *shape)),
            n_pairs_free=n_pairs_free.reshape((T, *shape)),
        )
        free = {k: np.atleast_1d(v) for k, v in free.items()}
    return {
        "m1": c1.m.astype(np.int32),
        "postures1": c1.postures.astype(np.int32),
        "failed1": c1.failed.astype(np.int32),
        "m2": m2,
        "m_f": m_f.reshape((T, *shape)),
        "n_pairs": n_pairs.reshape((T, *shape)),
        "failed2": failed2,
        "failed_f": failed_f.reshape((1, *shape)),
        "paths": np.array([paths]),
        "seconds": np.array([time.perf_counter() - began]),
        **free,
    }


def pose_study(
    config: PoseStudyConfig,
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    quiet: bool = False,
) -> Path:
    """Compute (or finish) the study's dataset under ``out``; returns its directory.
    ``scheduler``: None (this process, ``workers`` numba threads), ``local`` (a Dask
    LocalCluster) or a scheduler address."""
    from .run import check_writable, connect

    out = Path(out)
    check_writable(out)
    directory = out / config.dataset_name
    if (directory / "metadata.json").exists():
        print(
            f"coopws precompute: dataset complete: {directory.name}; nothing computed",
            file=sys.stderr,
        )
        return directory
    began = time.perf_counter()
    dask = connect(scheduler, workers) if scheduler is not None else None
    rows, replicate = sample_poses(config)
    size = config.chunk_size
    units = [(compute_chunk, config, rows[i : i + size]) for i in range(0, rows.shape[0], size)]

    def warm_up():
        for robot in (config.r1, *config.r2):
            solver_for(pose_system(robot), config.seed, long_run=True)

    reused = run_units(
        directory,
        "samples",
        units,
        verb="precompute",
        label=config.name,
        workers=workers,
        dask=dask,
        warm_up=warm_up,
        quiet=quiet,
    )
    data = load_units(directory, "samples")
    write_pose_dataset(
        config, directory, (rows, replicate), data, time.perf_counter() - began, reused
    )
    return directory


def pose_tables(
    config: PoseStudyConfig, samples, data: dict[str, np.ndarray]
) -> dict[str, pd.DataFrame]:
    """The samples table and the position studies' wcap, wf, omega and optimum tables, the last
    three with a ``roll`` column (one block per φ, in the config's order: the site's per-φ maps),
    and ``optimum_overall``: each helper's optimum over (ψ, δ, a, φ), ranked among the helpers;
    the omega rows carry its ties (``tied_overall``, ``diff_se_overall``, ``is_optimum_overall``).
    ``samples`` is ``sample_poses``'s (rows, replicate labels or None)."""
    rows, rep = samples
    m1 = data["m1"].astype(np.int64)
    cap = wcap_values(m1, data["m2"].astype(np.int64))
    free, gap_free = free_integrands(data)
    samples = pd.DataFrame(rows, columns=list(POSE_COLUMNS))
    for key in ("m1", "postures1", "failed1", "m1_free"):
        if key in data:
            samples[key] = data[key]
    if rep is not None:
        samples["replicate"] = rep
    tables = {"samples": samples, "wcap": wcap_table(config, m1, cap, rep, free)}
    blocks = {"wf": [], "omega": [], "optimum": []}
    for p, roll in enumerate(config.roll_deg):
        keys = ("m_f", "n_pairs", "failed_f", "m_f_free", "n_pairs_free")
        at = {key: data[key][..., p] for key in keys if key in data}
        at["singular_f"] = np.zeros_like(at["failed_f"])  # pose counts keep no singular tally
        omega, optimum = omega_tables(config, at, m1, cap["wcap"], rep, gap_free)
        for name, frame in (("wf", wf_table(config, at, rep)), ("omega", omega)):
            blocks[name].append(frame.assign(roll=roll))
        blocks["optimum"].append(optimum.assign(roll=roll))
    for name, frames in blocks.items():
        tables[name] = pd.concat(frames, ignore_index=True)
    overall, tables["optimum_overall"] = omega_tables(
        config, data, m1, cap["wcap"], rep, gap_free, cells=("yaw2", "delta", "a", "roll")
    )
    keys = ["robot2", "count", "lam", "segment", "yaw2", "delta", "a", "roll"]
    ties = overall[[*keys, "tied", "diff_se", "is_optimum"]].rename(
        columns=lambda c: c if c in keys else f"{c}_overall"
    )
    tables["omega"] = tables["omega"].merge(ties, on=keys, how="left", validate="one_to_one")
    return tables


def write_pose_dataset(
    config: PoseStudyConfig,
    directory: Path,
    samples: tuple,
    data: dict[str, np.ndarray],
    seconds: float,
    reused: int,
) -> None:
    """``counts.npz`` (the per-sample counts), the parquet tables, then ``metadata.json`` last;
    ``samples`` is ``sample_poses``'s (rows, replicate labels or None)."""
    rows = samples[0]

    def write_counts(tmp: Path) -> None:
        with tmp.open("wb") as f:
            np.savez(
                f,
                poses=rows,
                **{k: data[k] for k in ("m1", "postures1", "m2")},
                m_f=data["m_f"],
                n_pairs=data["n_pairs"],
                **{k: data[k] for k in FREE if k in data},
            )

    atomic_write(directory / "counts.npz", write_counts)
    for name, frame in pose_tables(config, samples, data).items():
        atomic_write(
            directory / f"{name}.parquet", lambda tmp, f=frame: f.to_parquet(tmp, index=False)
        )
    meta = pose_metadata(config, rows, data, seconds, reused)
    atomic_write(
        directory / "metadata.json", lambda tmp: tmp.write_text(json.dumps(meta, indent=1))
    )


def pose_metadata(
    config: PoseStudyConfig, rows: np.ndarray, data: dict, seconds: float, reused: int
) -> dict:
    """The contents of ``metadata.json``."""
    meta = {
        "kind": KIND,
        "study": config.name,
        "dataset": config.dataset_name,
        "digest": config.digest,
        "config": config.content(),
        "notes": list(config.notes),
        "volume": config.volume,
        "samples": int(rows.shape[0]),
        "counts_axes": ["sample", "robot2", "yaw2", "delta", "a", "segment", "roll"],
        "failure_cases": _failure_cases(config.r1),
        "holds_nothing": [
            s for s in config.segments if config.r1.holds_nothing(config.r1.segment(s), 0.5)
        ],
        "robots": {
            "robot1": robot_to_dict(config.r1),
            "robot2": [robot_to_dict(r) for r in config.r2],
        },
        # the parent's solvers: its warm-up's; on a Dask run, or with every chunk reused, made here
        # (this machine's caches, else a first use: kernels compiled, the start solved)
        "systems": [
            system_record(solver_for(pose_system(robot), config.seed, long_run=True))
            for robot in {r.name: r for r in (config.r1, *config.r2)}.values()
        ],
        "paths": int(data["paths"].sum()),
        "failed_paths": {
            "robot1": int(data["failed1"].sum()),
            "robot2_wcap": int(data["failed2"].sum()),
            "robot2_wf": int(data["failed_f"].sum()),
        },
        "assumptions": ASSUMPTIONS + LIMITS[config.checked_environment() is not None],
        "versions": {pkg: _version(pkg) for pkg in ("coopws", "numpy", "numba", "scipy")},
        "timings": {"wall_seconds": seconds, "chunk_seconds": float(data["seconds"].sum())},
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "run": {"chunks": int(data["seconds"].size), "chunks_reused": reused},
    }
    if config.collisions is not None:
        meta["collisions"] = _collisions(config, data, {})
    return meta
