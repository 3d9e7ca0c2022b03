"""Scrambled Sobol poses on R³ × SO(3): Shoemake's map from the cube is Haar-uniform (against the
Haar law of the rotation angle and scipy's ``Rotation.random``), a pose study's Sobol samples
estimate a known integral within their standard error (smaller than Monte Carlo's), a Sobol
reachability map's poses lie in their voxels with Haar orientations, and a bad sampler is
refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from coopws import api
from coopws.counts.measures import estimate
from coopws.model.poses import quaternions_from_cube
from coopws.study.pose_config import parse_pose_study
from coopws.study.pose_study import sample_poses

from .support import haar_angle_cdf, reach_map_poses, rotation_angles

STUDY = {
    "kind": "pose-failure",
    "name": "sobol-pose",
    "robot1": "ur5-pose",
    "box": [[-1.0, 1.0], [-1.0, 1.0], [-0.9, 1.1]],
    "samples": 4096,
    "seed": 11,
    "delta": [0.8],
    "a": [0.5],
    "segments": ["3"],
    "lam": [0.0],
}


def matrices(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices by scipy (scalar last there)."""
    return Rotation.from_quat(quat_wxyz[:, [1, 2, 3, 0]]).as_matrix()


def test_shoemakes_map_is_haar_uniform():
    u = np.random.default_rng(2024).random((20000, 3))
    quat = quaternions_from_cube(u)
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)
    assert np.abs(matrices(quat).mean(axis=0)).max() < 0.02  # E[R] = 0 under Haar (SE ~0.004)
    assert stats.kstest(rotation_angles(quat), haar_angle_cdf).pvalue > 0.01
    scipy_haar = Rotation.random(20000, random_state=np.random.default_rng(5)).as_quat()
    scipy_angles = rotation_angles(scipy_haar[:, [3, 0, 1, 2]])
    assert stats.ks_2samp(rotation_angles(quat), scipy_angles).pvalue > 0.01
    # the same tests see a map that is not measure-preserving: quaternion angles uniform in u
    naive = np.stack(
        [np.cos(math.pi * u[:, 0] / 2), np.sin(math.pi * u[:, 0] / 2), 0 * u[:, 0], 0 * u[:, 0]], 1
    )
    assert stats.kstest(rotation_angles(naive), haar_angle_cdf).pvalue < 1e-6


def test_sobol_poses_estimate_a_known_integral_within_their_se():
    """f(x, R) = x-coordinate share + R_zz² has mean 1/2 + 1/3 over the box × Haar: the Sobol
    estimate is within 3 SE of it, its SE below Monte Carlo's at the same N."""
    exact = 0.5 + 1.0 / 3.0
    se = {}
    for sampler in ("mc", "sobol"):
        config = parse_pose_study({**STUDY, "sampler": sampler}, "sobol.toml")
        rows, replicate = sample_poses(config)
        assert rows.shape == (4096, 7) and (replicate is None) == (sampler == "mc")
        lo, hi = config.box[0]
        f = (rows[:, 0] - lo) / (hi - lo) + matrices(rows[:, 3:])[:, 2, 2] ** 2
        value, se[sampler] = estimate(f, 1.0, replicate)
        assert abs(value - exact) <= 3 * se[sampler], (sampler, value, se[sampler])
        low, high = np.array(config.box).T
        assert ((rows[:, :3] >= low) & (rows[:, :3] < high)).all()
    assert np.bincount(replicate).tolist() == [512] * 8  # the default 8 replicates
    assert se["sobol"] < se["mc"] / 4, se


def test_the_mc_digest_is_unchanged_and_sobol_has_its_own():
    mc = parse_pose_study(dict(STUDY), "a.toml")
    sobol = parse_pose_study({**STUDY, "sampler": "sobol"}, "a.toml")
    assert "sampler" not in mc.content() and sobol.content()["sampler"] == "sobol"
    assert mc.digest != sobol.digest


@pytest.mark.parametrize(
    "change, field, value",
    [
        ({"sampler": "halton"}, "sampler", "halton"),
        ({"sampler": "sobol", "replicates": 1}, "replicates", "1"),
        ({"replicates": 4}, "replicates", "4"),  # replicates are Sobol's
    ],
)
def test_a_bad_sampler_is_refused_naming_it(change, field, value):
    with pytest.raises(api.InputError) as refused:
        parse_pose_study({**STUDY, **change}, "bad.toml")
    message = str(refused.value)
    assert f"bad.toml: {field}" in message and value in message and "\n" not in message


def test_a_sobol_reach_map_draws_its_poses_in_their_voxels_with_haar_orientations():
    from coopws.model.robot_files import load_robot
    from coopws.study.reach import ReachConfig, blocks, sample_poses, voxel_grid

    config = ReachConfig(load_robot("ur5-pose"), 0.3, 16, seed=5, sampler="sobol", replicates=4)
    poses, offset = reach_map_poses(config)
    grid = voxel_grid(config)
    every = blocks(grid)
    assert ((offset >= 0) & (offset < 0.3)).all()
    assert stats.kstest(rotation_angles(poses[:, 3:]), haar_angle_cdf).pvalue > 0.01
    # each voxel's 4 replicates of 4 points: 4 distinct runs, none repeated across voxels
    assert np.unique(poses[:, 0]).size == poses.shape[0]
    again = sample_poses(config, grid, 0, every[0])
    np.testing.assert_array_equal(again, poses[: again.shape[0]])  # seeded by map seed and block
