"""Reachability maps of pose arms: per voxel of the arm's box, the share of poses it reaches (the
reachability index of capability maps and Reuleaux), the mean multiplicity m, the mean number of
postures (configurations counted modulo 2π), and from the same samples |W1| in R^3 × SO(3).

Sampling: in each voxel, K poses with the position uniform in the voxel and the orientation uniform
in SO(3) (the Haar measure; scipy's ``Rotation.random``), from a generator seeded by the map's seed
and the voxel block, so the map does not depend on how or where the blocks ran. The map's values
are voxel averages over those K poses. |W1| = ∫∫ m dx dR with dR the Haar probability measure (so
m³) is the stratified estimate V_voxel · Σ_v mean_v with SE² = V_voxel² · Σ_v s_v² / K (with
``sampler = "sobol"``, per voxel K/R points of R scrambled 6-D Sobol replicates, orientations by
Shoemake's map: the SE is the spread of the R replicate maps' |W1|, as for positions); voxels whose
nearest point lies beyond the arm's reach (a rigorous bound) hold nothing and are not solved, nor
are the sampled poses that ``model.reach_bound`` proves unreachable (m = 0 without a path).
The dexterous volume counts the voxels where all K sampled poses are reached (an estimate that
grows toward the true one with K, stated beside it).

``reach_map(config, out)`` writes ``out/<robot>-reach-<digest>/``: blocks of voxels as ``.npz``
under ``chunks/`` (atomic: a killed run loses nothing and a rerun resumes), then ``reach.parquet``
(one row per voxel) and ``metadata.json`` last (a map without it is unfinished).
"""

from __future__ import annotations

import hashlib
import json
import math
import resource
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..counts.multiplicity import pose_counts
from ..errors import InputError
from ..files import atomic_write
from ..model.poses import quaternions_from_cube, rotation_matrices
from ..model.reach_bound import unreachable_poses
from ..model.robots import Robot, robot_to_dict
from ..numerics.pose_systems import pose_system
from ..numerics.solve import solver_for
from ..sourcedigest import source_digest
from .metadata import system_record
from .resumable import load_units, run_units

REACH_MODULES = ("study.reach",)  # and its imports: the numerics a map's values come from
BLOCK_VOXELS = 128


@dataclass(frozen=True)
class ReachConfig:
    """A reachability map: the pose arm, the voxel edge (metres), K poses per voxel, the seed, and
    the sampler: "mc", or "sobol" (R = ``replicates`` scrambled 6-D Sobol sequences per block of
    voxels, K/R consecutive points of each per voxel, a power of 2; the SE of |W1| is the spread of
    the R replicate maps)."""

    robot: Robot
    voxel: float
    orientations: int
    seed: int = 0
    sampler: str = "mc"
    replicates: int = 1

    def __post_init__(self):
        if self.robot.task != "pose":
            raise InputError(
                "robot", self.robot.name, "a reachability map needs a pose arm (task = 'pose')"
            )
        if not (isinstance(self.voxel, float) and math.isfinite(self.voxel) and self.voxel > 0):
            raise InputError("--voxel", self.voxel, "must be a positive length in metres")
        if self.voxel < 0.005 * self.robot.reach():
            raise InputError(
                "--voxel",
                self.voxel,
                f"over 200 voxels per reach ({self.robot.reach():.3g} m) along each axis: "
                "8 million voxels or more",
            )
        if isinstance(self.orientations, bool) or not 1 <= int(self.orientations) <= 100_000:
            raise InputError("--orientations", self.orientations, "must be an integer in [1, 1e5]")
        if isinstance(self.seed, bool) or int(self.seed) < 0:
            raise InputError("--seed", self.seed, "must be a non-negative integer")
        if self.sampler not in ("mc", "sobol"):
            raise InputError("--sampler", self.sampler, "must be 'mc' or 'sobol'")
        if self.sampler == "mc" and self.replicates != 1:
            raise InputError("--replicates", self.replicates, "replicates are for --sampler sobol")
        if self.sampler == "sobol":
            R, K = int(self.replicates), int(self.orientations)
            if R < 2:
                raise InputError("--replicates", R, "a Sobol standard error needs at least 2")
            per = K // R
            if per * R != K or per & (per - 1):
                raise InputError(
                    "--orientations", K, f"with --sampler sobol: {R} replicates × a power of 2"
                )

    def content(self) -> dict:
        """What the map's values depend on (the robot's kinematics, not its name)."""
        return {
            "robot": self.robot.digest_fields(),
            "voxel": self.voxel,
            "orientations": int(self.orientations),
            "seed": int(self.seed),
            "block_voxels": BLOCK_VOXELS,
            "code": source_digest(REACH_MODULES),
            # Monte Carlo keeps the digest it had before the sampler could be chosen
            **(
                {"sampler": "sobol", "replicates": self.replicates}
                if self.sampler == "sobol"
                else {}
            ),
        }

    @property
    def name(self) -> str:
        """The map's directory name, "<robot>-reach-<digest>"."""
        digest = hashlib.sha256(json.dumps(self.content(), sort_keys=True).encode()).hexdigest()
        return f"{self.robot.name}-reach-{digest[:12]}"


@dataclass(frozen=True)
class Grid:
    """The voxels: lower corner ``lo`` (3,), edge ``voxel``, ``shape`` (nx, ny, nz); ``solved``
    (V,) marks the voxels within reach, in C order of (i, j, k)."""

    lo: np.ndarray
    voxel: float
    shape: tuple[int, int, int]
    solved: np.ndarray

    @property
    def centres(self) -> np.ndarray:
        """(V, 3) voxel centres, metres."""
        axes = [self.lo[d] + (np.arange(n) + 0.5) * self.voxel for d, n in enumerate(self.shape)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

    @property
    def indices(self) -> np.ndarray:
        """(V, 3) the voxels' (i, j, k)."""
        return np.stack(np.unravel_index(np.arange(int(np.prod(self.shape))), self.shape), axis=1)


def voxel_grid(config: ReachConfig) -> Grid:
    """The voxels covering ±reach on every axis, those whose nearest point is within reach marked
    for solving."""
    reach = config.robot.reach()
    n = int(math.ceil(2 * reach / config.voxel))
    lo = np.full(3, -n * config.voxel / 2)
    grid = Grid(lo, config.voxel, (n, n, n), np.zeros(n**3, dtype=bool))
    nearest = np.linalg.norm(grid.centres, axis=1) - config.voxel * math.sqrt(3) / 2
    return Grid(lo, config.voxel, (n, n, n), nearest <= reach)


def blocks(grid: Grid) -> list[np.ndarray]:
    """The solved voxels' indices in blocks of ``BLOCK_VOXELS``, in a fixed order."""
    solved = np.flatnonzero(grid.solved)
    return [solved[i : i + BLOCK_VOXELS] for i in range(0, solved.size, BLOCK_VOXELS)]


def sample_poses(config: ReachConfig, grid: Grid, block: int, voxels: np.ndarray) -> np.ndarray:
    """(len(voxels) · K, 7) pose rows: K per voxel, position uniform in it, orientation uniform
    (Sobol: per voxel K/R consecutive points of each of R scrambled 6-D sequences, orientations by
    Shoemake's map)."""
    K = int(config.orientations)
    corner = np.repeat(grid.centres[voxels] - config.voxel / 2, K, axis=0)
    if config.sampler == "sobol":
        from scipy.stats import qmc

        R = int(config.replicates)
        # one scrambled sequence per replicate and block: its consecutive runs of K/R points (a
        # power of 2) are nets, one per voxel (a Sobol object per voxel cost ~1 ms each)
        per, n = K // R, voxels.size * (K // R)
        rngs = np.random.default_rng([int(config.seed), 0x5EAC, block, 0x50B]).spawn(R)
        runs = [
            qmc.Sobol(6, scramble=True, seed=g).random_base2(math.ceil(math.log2(n)))[:n]
            for g in rngs
        ]
        u = np.stack([r.reshape(voxels.size, per, 6) for r in runs], axis=1).reshape(-1, 6)
        return np.hstack([corner + config.voxel * u[:, :3], quaternions_from_cube(u[:, 3:])])
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng([int(config.seed), 0x5EAC, block])
    positions = corner + config.voxel * rng.random((voxels.size * K, 3))
    quat = Rotation.random(voxels.size * K, random_state=rng).as_quat()
    return np.hstack([positions, quat[:, [3, 0, 1, 2]]])


def compute_block(config: ReachConfig, grid: Grid, block: int, voxels: np.ndarray) -> dict:
    """One block's per-voxel sums: reached poses, Σm, Σm², Σ postures, Σ postures², failed paths;
    the block's poses proven unreachable (not tracked), paths and seconds."""
    began = time.perf_counter()
    K = int(config.orientations)
    poses = sample_poses(config, grid, block, voxels)
    # poses proven unreachable keep m = 0 untracked; the samples do not depend on the test
    live = ~unreachable_poses(config.robot, poses[:, :3], rotation_matrices(poses))
    result = solver_for(pose_system(config.robot), config.seed, long_run=True).solve(poses[live])
    counts, _ = pose_counts(result, config.robot, poses[live])
    m, postures, failed = (np.zeros(poses.shape[0]) for _ in range(3))
    m[live], postures[live], failed[live] = counts.m, counts.postures, counts.failed
    m, postures = m.reshape(-1, K), postures.reshape(-1, K)
    R = int(config.replicates)
    return {
        # per voxel and Sobol replicate (R = 1 for Monte Carlo): the replicate maps' sums
        "m_rep": m.reshape(-1, R, K // R).sum(axis=2),
        "postures_rep": postures.reshape(-1, R, K // R).sum(axis=2),
        "voxels": voxels,
        "reached": (m > 0).sum(axis=1),
        "m_sum": m.sum(axis=1),
        "m_sq": (m * m).sum(axis=1),
        "postures_sum": postures.sum(axis=1),
        "postures_sq": (postures * postures).sum(axis=1),
        "failed": failed.reshape(-1, K).sum(axis=1).astype(np.int64),
        "culled": np.array(int((~live).sum())),
        "paths": np.array(result.paths),
        "seconds": np.array(time.perf_counter() - began),
    }


def reach_map(
    config: ReachConfig,
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    quiet: bool = False,
) -> Path:
    """Compute (or finish) the map under ``out``; returns its directory. ``scheduler``: None (this
    process, ``workers`` numba threads), ``local`` (a Dask LocalCluster) or a scheduler address."""
    from .run import check_writable, connect

    out = Path(out)
    check_writable(out)
    directory = out / config.name
    if (directory / "metadata.json").exists():
        print(f"coopws reach: map complete: {directory.name}; nothing computed", file=sys.stderr)
        return directory
    began = time.perf_counter()
    dask = connect(scheduler, workers) if scheduler is not None else None
    grid = voxel_grid(config)
    every = blocks(grid)
    reused = run_units(
        directory,
        "reach",
        [(compute_block, config, grid, b, voxels) for b, voxels in enumerate(every)],
        verb="reach",
        label=config.robot.name,
        workers=workers,
        dask=dask,
        warm_up=lambda: solver_for(pose_system(config.robot), config.seed, long_run=True),
        quiet=quiet,
    )
    _finish(config, grid, directory, time.perf_counter() - began, reused)
    return directory


def summary(config: ReachConfig, grid: Grid, sums: dict) -> tuple[dict, dict]:
    """(the per-voxel columns, the map's figures) from the blocks' sums."""
    K = int(config.orientations)
    V = int(np.prod(grid.shape))
    columns = {name: np.zeros(V) for name in ("reached", "m_sum", "m_sq", "postures_sum")}
    columns["postures_sq"] = np.zeros(V)
    failed = np.zeros(V, dtype=np.int64)
    for name in columns:
        columns[name][sums["voxels"]] = sums[name]
    failed[sums["voxels"]] = sums["failed"]
    cell = grid.voxel**3

    def estimate(total, squares):
        mean = total / K
        var = np.maximum(squares / K - mean**2, 0.0) * K / max(K - 1, 1)
        return float(cell * mean.sum()), float(cell * math.sqrt((var / K).sum()))

    w1, w1_se = estimate(columns["m_sum"], columns["m_sq"])
    w1_postures, w1_postures_se = estimate(columns["postures_sum"], columns["postures_sq"])
    if config.sampler == "sobol":  # the R replicate maps' |W1|: their spread is the SE
        w1, w1_se = _replicate_estimate(sums["m_rep"], cell, K)
        w1_postures, w1_postures_se = _replicate_estimate(sums["postures_rep"], cell, K)
    dexterous = columns["reached"] == K
    figures = {
        "w1_m3": w1,
        "w1_se_m3": w1_se,
        "w1_postures_m3": w1_postures,
        "w1_postures_se_m3": w1_postures_se,
        "reachable_volume_m3": float(cell * (columns["reached"] > 0).sum()),
        "dexterous_volume_m3": float(cell * dexterous.sum()),
        "dexterous_orientations": K,
        "voxels": V,
        "voxels_solved": int(grid.solved.sum()),
        "failed_paths": int(failed.sum()),
        "paths": int(sums["paths"].sum()),
        "poses_culled": int(sums["culled"].sum()),
    }
    table = {
        "reach_fraction": columns["reached"] / K,
        "mean_m": columns["m_sum"] / K,
        "mean_postures": columns["postures_sum"] / K,
        "dexterous": dexterous,
        "failed_paths": failed,
        "solved": grid.solved,
    }
    return table, figures


def _replicate_estimate(rep_sums: np.ndarray, cell: float, K: int) -> tuple[float, float]:
    """(mean, SE) of |W1| over the R replicate maps from the per-voxel replicate sums (V, R)."""
    R = rep_sums.shape[1]
    maps = cell * rep_sums.sum(axis=0) / (K // R)
    return float(maps.mean()), float(maps.std(ddof=1) / math.sqrt(R))


def _finish(config, grid, directory: Path, seconds: float, reused: int) -> None:
    import pandas as pd

    sums = load_units(directory, "reach")
    table, figures = summary(config, grid, sums)
    ijk, centres = grid.indices, grid.centres
    frame = pd.DataFrame(
        {
            "i": ijk[:, 0],
            "j": ijk[:, 1],
            "k": ijk[:, 2],
            "x": centres[:, 0],
            "y": centres[:, 1],
            "z": centres[:, 2],
            **table,
        }
    )
    atomic_write(directory / "reach.parquet", lambda tmp: frame.to_parquet(tmp, index=False))
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    # the parent's solver: its warm-up's; on a Dask run, or with every block reused, made here
    # (this machine's caches, else a first use: kernels compiled, the start solved)
    solver = solver_for(pose_system(config.robot), config.seed, long_run=True)
    metadata = {
        "kind": "reach",
        "robot": robot_to_dict(config.robot),
        "voxel_m": config.voxel,
        "orientations": int(config.orientations),
        "seed": int(config.seed),
        "sampler": config.sampler,
        "replicates": int(config.replicates),
        "grid": {"lo_m": grid.lo.tolist(), "shape": list(grid.shape)},
        "figures": figures,
        "seconds": seconds,
        "compute_seconds": float(sums["seconds"].sum()),
        "blocks": len(sums["paths"]),
        "blocks_reused": reused,
        "peak_rss_mb": peak_mb,
        "content": config.content(),
        "systems": [system_record(solver)],
        "assumptions": (
            "poses sampled per voxel: position uniform in the voxel, orientation uniform (Haar); "
            "m counts every in-limit joint-angle representative, postures one per configuration "
            "modulo 2π; joint limits only (no collisions)"
        ),
    }
    atomic_write(
        directory / "metadata.json", lambda tmp: tmp.write_text(json.dumps(metadata, indent=1))
    )
