"""Reachability maps of pose arms: |W1| in R^3 × SO(3) against the area formula computed with the
oracle's own Jacobian (∫∫ m dx dR = ∫ |det J(q)| dq / 8π² over the joint box, every in-limit
representative counted; 8π² the volume of SO(3) in the angular-velocity metric), resume,
refusals."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from coopws.errors import InputError
from coopws.model.robot_files import load_robot
from coopws.study.reach import ReachConfig, reach_map

from . import oracle_pose as oracle
from .support import haar_angle_cdf, reach_map_poses, rotation_angles

ROBOTS = Path(__file__).parent.parent / "coopws" / "data" / "robots"


def area_formula(name: str, one_turn: bool, samples: int = 400_000) -> tuple[float, float]:
    """(∫ |det J| dq / 8π², its MC standard error) over the joint limits (or one turn per joint:
    the postures' count, for arms whose limits span at least a turn)."""
    rows, conv, tool = oracle.load_arm(ROBOTS / f"{name}.toml")
    lo = np.radians([r["min_deg"] for r in rows])
    hi = np.radians([r["max_deg"] for r in rows])
    if one_turn:
        lo, hi = np.full(6, -math.pi), np.full(6, math.pi)
    rng = np.random.default_rng(11)
    values = np.concatenate(
        [
            np.abs(
                np.linalg.det(
                    oracle.geometric_jacobian(rows, conv, tool, rng.uniform(lo, hi, (50_000, 6)))
                )
            )
            for _ in range(samples // 50_000)
        ]
    )
    scale = np.prod(hi - lo) / (8 * math.pi**2)
    return scale * values.mean(), scale * values.std() / math.sqrt(values.size)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur5-pose", "irb120-pose"])
def test_w1_of_the_map_matches_the_area_formula(name, tmp_path):
    config = ReachConfig(load_robot(name), 0.2, 12, seed=3)
    directory = reach_map(config, tmp_path, quiet=True)
    figures = json.loads((directory / "metadata.json").read_text())["figures"]
    assert figures["failed_paths"] == 0
    exact, exact_se = area_formula(name, one_turn=False)
    se = math.hypot(figures["w1_se_m3"], exact_se)
    assert abs(figures["w1_m3"] - exact) <= 4 * se, (figures["w1_m3"], exact, se)
    if name == "ur5-pose":  # ±360° on every joint: postures = m / 2^6
        turn, turn_se = area_formula(name, one_turn=True)
        assert abs(figures["w1_postures_m3"] - turn) <= 4 * math.hypot(
            figures["w1_postures_se_m3"], turn_se
        )
        assert figures["w1_m3"] == pytest.approx(64 * figures["w1_postures_m3"])
    table = pd.read_parquet(directory / "reach.parquet")
    assert table["reach_fraction"].between(0, 1).all()
    assert (table.loc[~table["solved"], "reach_fraction"] == 0).all()
    # the reachable voxels lie within the arm's reach, and the centre of the workspace is reached
    reached = table[table["reach_fraction"] > 0]
    assert (
        np.linalg.norm(reached[["x", "y", "z"]], axis=1) <= load_robot(name).reach() + 0.2
    ).all()
    assert figures["dexterous_volume_m3"] <= figures["reachable_volume_m3"]


@pytest.mark.slow
def test_a_sobol_map_matches_the_area_formula_within_its_replicate_se(tmp_path):
    """Scrambled Sobol (4 replicates of 4 poses per voxel, orientations by Shoemake's map): |W1|
    within 4 SE of the area formula, with the SE from the spread of the replicate maps."""
    config = ReachConfig(load_robot("ur5-pose"), 0.3, 16, seed=5, sampler="sobol", replicates=4)
    directory = reach_map(config, tmp_path, quiet=True)
    meta = json.loads((directory / "metadata.json").read_text())
    figures = meta["figures"]
    assert figures["failed_paths"] == 0 and meta["sampler"] == "sobol"
    exact, exact_se = area_formula("ur5-pose", one_turn=False)
    se = math.hypot(figures["w1_se_m3"], exact_se)
    assert 0 < figures["w1_se_m3"] and abs(figures["w1_m3"] - exact) <= 4 * se, (figures, exact)
    assert figures["w1_m3"] == pytest.approx(64 * figures["w1_postures_m3"])
    assert config.name != ReachConfig(load_robot("ur5-pose"), 0.3, 16, seed=5).name


def test_a_rerun_resumes_and_gives_the_same_map(tmp_path):
    config = ReachConfig(load_robot("ur5-pose"), 0.3, 4, seed=1)
    directory = reach_map(config, tmp_path, quiet=True)
    first = pd.read_parquet(directory / "reach.parquet")
    chunks = sorted((directory / "chunks").glob("*.npz"))
    assert len(chunks) >= 2
    # a killed run: metadata and table not written, one block missing
    (directory / "metadata.json").unlink()
    (directory / "reach.parquet").unlink()
    chunks[-1].unlink()
    again = reach_map(config, tmp_path, quiet=True)
    assert again == directory
    pd.testing.assert_frame_equal(first, pd.read_parquet(directory / "reach.parquet"))
    meta = json.loads((directory / "metadata.json").read_text())
    assert meta["blocks_reused"] == len(chunks) - 1
    # another seed is another map
    other = ReachConfig(load_robot("ur5-pose"), 0.3, 4, seed=2)
    assert other.name != config.name


@pytest.mark.parametrize(
    "args, field",
    [
        (["ur5-pose", "--voxel", "0"], "--voxel"),
        (["ur5-pose", "--voxel", "0.001"], "--voxel"),
        (["ur5-pose", "--orientations", "0"], "--orientations"),
        (["ur5", "--voxel", "0.2"], "robot"),
        (["ur5-pose", "--sampler", "halton"], "--sampler"),
    ],
)
def test_bad_reach_input_is_one_line_exit_2(args, field, tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "coopws", "reach", *args, "--out", str(tmp_path / "maps")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 2 and out.stdout == "", out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and field in out.stderr, out.stderr
    assert not (tmp_path / "maps").exists() or not any((tmp_path / "maps").iterdir())


def test_config_refusals():
    ur5 = load_robot("ur5-pose")
    with pytest.raises(InputError, match="orientations"):
        ReachConfig(ur5, 0.1, True)
    with pytest.raises(InputError, match="--voxel"):
        ReachConfig(ur5, float("nan"), 10)
    for orientations, kwargs, field in [
        (16, {"sampler": "halton"}, "--sampler: must be 'mc' or 'sobol'"),
        (16, {"sampler": "sobol", "replicates": 1}, "--replicates"),
        (12, {"sampler": "sobol", "replicates": 8}, "--orientations"),  # not 8 × a power of 2
        (24, {"sampler": "sobol", "replicates": 4}, "--orientations"),  # 4 × 6: 6 is not a power
        (16, {"replicates": 4}, "--replicates"),  # replicates are Sobol's
    ]:
        with pytest.raises(InputError, match=field):
            ReachConfig(ur5, 0.3, orientations, **kwargs)


@pytest.mark.parametrize("sampler", ["mc", "sobol"])
def test_the_map_figures_are_voxel_means_with_their_standard_errors(sampler):
    """``summary`` from per-voxel sums, against numpy on the poses' counts themselves: |W1| =
    voxel³ Σ_v mean of voxel v's K counts, SE = voxel³ √(Σ_v s_v² / K) with s_v² the sample
    variance (ddof 1); Sobol: the mean of the R replicate maps and their spread / √R; postures
    alike."""
    from types import SimpleNamespace

    from coopws.study.reach import Grid, summary

    rng = np.random.default_rng(7)
    V, K, R = 6, 8, 2 if sampler == "sobol" else 1
    m = rng.integers(0, 9, (V, K)).astype(float)
    m[0] = 0.0  # a voxel reached by no pose
    m[1] = 0.0
    m[1, 3] = 2.0  # and one reached by a single pose
    postures = np.ceil(m / 2)
    sums = {
        "voxels": np.arange(V),
        "reached": (m > 0).sum(axis=1),
        "m_sum": m.sum(axis=1),
        "m_sq": (m * m).sum(axis=1),
        "postures_sum": postures.sum(axis=1),
        "postures_sq": (postures * postures).sum(axis=1),
        "m_rep": m.reshape(V, R, K // R).sum(axis=2),
        "postures_rep": postures.reshape(V, R, K // R).sum(axis=2),
        "failed": np.zeros(V, dtype=np.int64),
        "culled": np.array([0]),
        "paths": np.array([V * K]),
    }
    grid = Grid(np.zeros(3), 0.5, (2, 3, 1), np.ones(V, dtype=bool))
    config = SimpleNamespace(orientations=K, sampler=sampler, replicates=R)
    table, figures = summary(config, grid, sums)
    # the map's columns: shares and means over the voxel's K poses, dexterous where all K reach
    np.testing.assert_array_equal(table["reach_fraction"], (m > 0).mean(axis=1))
    np.testing.assert_array_equal(table["mean_m"], m.mean(axis=1))
    np.testing.assert_array_equal(table["mean_postures"], postures.mean(axis=1))
    np.testing.assert_array_equal(table["dexterous"], (m > 0).all(axis=1))
    assert table["reach_fraction"][1] == 1 / K
    cell = 0.5**3
    for counts, key in ((m, "w1"), (postures, "w1_postures")):
        if sampler == "mc":
            value = cell * counts.mean(axis=1).sum()
            se = cell * math.sqrt((counts.var(axis=1, ddof=1) / K).sum())
        else:
            maps = cell * counts.reshape(V, R, K // R).mean(axis=2).sum(axis=0)
            value, se = maps.mean(), maps.std(ddof=1) / math.sqrt(R)
        assert figures[f"{key}_m3"] == pytest.approx(value, rel=1e-12)
        assert figures[f"{key}_se_m3"] == pytest.approx(se, rel=1e-12)
    assert figures["reachable_volume_m3"] == pytest.approx(5 * cell)
    assert figures["dexterous_volume_m3"] == pytest.approx(cell * ((m > 0).sum(axis=1) == K).sum())


def test_the_voxel_grid_is_centred_on_the_base_and_solves_every_voxel_touching_the_reach():
    """The grid: n = ⌈2·reach / voxel⌉ voxels per axis, symmetric about the base, voxel (i, j, k)
    centred at lo + (i + ½)·voxel; every voxel whose cube meets the reach ball (its nearest point,
    clipped per axis, within reach) is solved, none whose centre is beyond reach + ½ diagonal."""
    from coopws.study.reach import voxel_grid

    config = ReachConfig(load_robot("ur5-pose"), 0.3, 4, seed=1)
    reach, v = config.robot.reach(), 0.3
    grid = voxel_grid(config)
    n = math.ceil(2 * reach / v)
    assert grid.shape == (n, n, n) and n * v >= 2 * reach
    np.testing.assert_allclose(grid.lo, -n * v / 2)
    ijk = grid.indices
    np.testing.assert_allclose(grid.centres, -n * v / 2 + (ijk + 0.5) * v, atol=1e-12)
    np.testing.assert_allclose(grid.centres.sum(axis=0), 0.0, atol=1e-9)  # symmetric
    centres = grid.centres
    nearest = np.linalg.norm(np.clip(0.0, centres - v / 2, centres + v / 2), axis=1)
    touching = nearest <= reach
    assert touching.sum() < touching.size  # corners beyond reach exist
    assert grid.solved[touching].all()
    assert (np.linalg.norm(centres[grid.solved], axis=1) <= reach + v * math.sqrt(3) / 2).all()


def test_monte_carlo_map_poses_lie_in_their_voxels_with_haar_orientations():
    """Monte Carlo: voxel v's K poses are uniform in its cube [centre ± voxel/2] (their offsets
    from the lower corner fill [0, voxel)), with unit quaternions of the Haar law (the rotation
    angle's density (1 − cos θ)/π)."""
    from scipy import stats

    config = ReachConfig(load_robot("ur5-pose"), 0.3, 8, seed=4)
    poses, offset = reach_map_poses(config)
    assert ((offset >= 0) & (offset < 0.3)).all()
    assert offset.min() < 0.01 and offset.max() > 0.29  # the whole cube, not half of it
    np.testing.assert_allclose(offset.mean(), 0.15, atol=0.01)
    np.testing.assert_allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0, atol=1e-12)
    assert stats.kstest(rotation_angles(poses[:, 3:]), haar_angle_cdf).pvalue > 0.01


def test_a_block_counts_each_voxels_poses_as_the_closed_form_does():
    """``compute_block`` against Hawkins' closed form on the block's own poses: per voxel,
    reached = #poses with m ≥ 1 and Σm = Σ in-limit solutions (UR5: 2^6 per posture), poses
    near a singularity or limit left out."""
    from scipy.spatial.transform import Rotation

    from coopws.study.reach import blocks, compute_block, sample_poses, voxel_grid

    K = 4
    config = ReachConfig(load_robot("ur5-pose"), 0.3, K, seed=1)
    grid = voxel_grid(config)
    b = 1
    voxels = blocks(grid)[b]
    poses = sample_poses(config, grid, b, voxels)
    frames = np.tile(np.eye(4), (poses.shape[0], 1, 1))
    frames[:, :3, :3] = Rotation.from_quat(poses[:, [4, 5, 6, 3]]).as_matrix()
    frames[:, :3, 3] = poses[:, :3]
    counts, flags = oracle.flagged_counts("ur5-pose", frames)
    counts, flags = counts.reshape(-1, K), flags.reshape(-1, K).any(axis=1)
    sums = compute_block(config, grid, b, voxels)
    assert ((counts > 0).sum(axis=1) > 0).any() and (counts.sum(axis=1) == 0).any()
    assert (counts > 0).any(axis=1).sum() > (counts > 0).all(axis=1).sum()  # partly reached
    np.testing.assert_array_equal(sums["voxels"], voxels)
    np.testing.assert_array_equal(sums["reached"][~flags], (counts > 0).sum(axis=1)[~flags])
    np.testing.assert_array_equal(sums["m_sum"][~flags], counts.sum(axis=1)[~flags])
    np.testing.assert_array_equal(sums["m_sq"][~flags], (counts**2).sum(axis=1)[~flags])
    np.testing.assert_array_equal(64 * sums["postures_sum"][~flags], sums["m_sum"][~flags])
    assert sums["m_rep"].shape == (voxels.size, 1)
    np.testing.assert_array_equal(sums["m_rep"][:, 0], sums["m_sum"])
