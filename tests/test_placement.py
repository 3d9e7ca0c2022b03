"""Robot 2's placement Tx(δ)·Rz(ψ), defined once (coopws.model.placement) and used everywhere."""

import subprocess
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from coopws.model.meshes import robot2_placement
from coopws.model.placement import (
    base_pose,
    frames_to_local,
    placed,
    pose_matrix,
    to_local,
    to_world,
)
from coopws.model.robot_files import load_robot
from coopws.viewer.scene import base_pose as viewer_base_pose

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("yaw", [0.0, 37.0, 90.0, 180.0, -90.0])
def test_the_pose_is_tx_delta_then_rz_psi(yaw):
    """By hand: the base sits at (δ, 0, 0) and robot 2's x axis points along ψ."""
    pose = pose_matrix(0.7, yaw)
    psi = np.radians(yaw)
    assert np.allclose(pose[:3, 3], [0.7, 0.0, 0.0])
    assert np.allclose(pose[:3, 0], [np.cos(psi), np.sin(psi), 0.0])
    assert np.allclose(pose[:3, 2], [0.0, 0.0, 1.0])
    assert np.array_equal(robot2_placement(0.7, yaw), pose)
    position, yaw_rad = viewer_base_pose(0.7, yaw)
    assert np.allclose(position, [0.7, 0.0, 0.0]) and np.isclose(
        np.exp(1j * yaw_rad), np.exp(1j * psi)
    )


def test_to_local_inverts_to_world_one_point_or_many():
    rng = np.random.default_rng(1)
    points = rng.normal(size=(50, 3))
    world = to_world(points, 0.9, 37.0)
    assert np.allclose(to_local(world, pose_matrix(0.9, 37.0)), points, atol=1e-14)
    # one pose per point gives, point by point, exactly what each point alone gives
    yaws = rng.choice([0.0, 37.0, 180.0], 50)
    poses = np.stack([pose_matrix(0.9, y) for y in yaws])
    together = to_local(world, poses)
    alone = np.array([to_local(w[None], pose_matrix(0.9, y))[0] for w, y in zip(world, yaws)])
    assert np.array_equal(together, alone)


@pytest.mark.parametrize("yaw", [37.0, 90.0, -120.0])
def test_frames_to_local_is_the_inverse_placement_for_any_yaw(yaw):
    """A pose arm's socket frames in robot 2's root frame: (Tx(δ)·Rz(ψ))⁻¹ · F, position and
    rotation, with the pose written by hand (ψ off 0 and 180°, where Rz(ψ)ᵀ ≠ Rz(ψ))."""
    rng = np.random.default_rng(3)
    frames = np.tile(np.eye(4), (20, 1, 1))
    frames[:, :3, :3] = np.linalg.qr(rng.normal(size=(20, 3, 3)))[0]
    frames[:, :3, 3] = rng.normal(size=(20, 3))
    c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
    by_hand = np.array([[c, -s, 0, 0.7], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    expected = np.linalg.inv(by_hand) @ frames
    np.testing.assert_allclose(frames_to_local(frames, pose_matrix(0.7, yaw)), expected, atol=1e-14)


@pytest.mark.parametrize("robot", ["planar2", "puma3"])
def test_the_placed_robot_is_the_robot_seen_from_the_world(robot):
    arm = load_robot(robot)
    q = np.random.default_rng(2).uniform(-1.0, 1.0, (20, arm.n))
    moved = placed(arm, 0.8, 37.0)
    assert np.allclose(moved.fk(q), to_world(arm.fk(q), 0.8, 37.0), atol=1e-12)
    # symbolic δ through the same builder: substituting δ gives the numeric placement
    delta = sp.Symbol("delta")
    c, s = sp.symbols("c1:4"), sp.symbols("s1:4")
    ee = placed(arm, delta, 37.0).task_point_cs(c[: arm.n], s[: arm.n])
    theta = q[0] + arm.offsets_rad
    values = {delta: 0.8, **{c[j]: np.cos(theta[j]) for j in range(arm.n)}}
    values.update({s[j]: np.sin(theta[j]) for j in range(arm.n)})
    assert np.allclose([float(e.subs(values)) for e in ee[: arm.dim]], moved.fk(q[0]), atol=1e-12)


def test_the_composition_is_written_once():
    """grep: cos/sin of ψ are built into a pose in coopws.model.placement only."""
    hits = subprocess.run(
        [
            "grep",
            "-rnE",
            r"math\.cos\(psi|trig_deg\(yaw|cos\(psi\)|np\.radians\(yaw2",
            str(ROOT / "coopws"),
        ],
        capture_output=True,
        text=True,
    ).stdout.splitlines()
    assert all("model/placement.py" in h for h in hits), hits
    assert base_pose(sp.Symbol("d"), 90.0)[0][3] == sp.Symbol("d")
