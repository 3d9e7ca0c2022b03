"""Target poses of pose arms: rows (x, y, z, qw, qx, qy, qz), metres and a unit quaternion
(scalar first, Hamilton convention: the rotation matrix of ``scipy.spatial.transform.Rotation``).

Every way in (rows, positions with rotation matrices, roll-pitch-yaw) is checked here, once: a
quaternion off unit norm by more than ``UNIT_TOL`` is refused, not normalised (it is a mistake in
the input, and normalising would hide it).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

POSE_COLUMNS = ("x", "y", "z", "qw", "qx", "qy", "qz")
UNIT_TOL = 1e-6
ORTHONORMAL_TOL = 1e-6


def check_poses(rows, where: str = "pose") -> np.ndarray:
    """Poses as a (T, 7) float array; InputError naming ``where`` and the first bad row."""
    try:
        poses = np.atleast_2d(np.asarray(rows, dtype=float))
    except (TypeError, ValueError):
        raise InputError(where, rows, "must be numbers") from None
    if poses.ndim != 2 or poses.shape[1] != len(POSE_COLUMNS):
        raise InputError(where, np.shape(rows), "a pose has 7 numbers: x y z qw qx qy qz")
    bad = ~np.isfinite(poses).all(axis=1)
    if bad.any():
        raise InputError(where, poses[np.argmax(bad)].tolist(), "must be finite numbers")
    off = np.abs(np.linalg.norm(poses[:, 3:], axis=1) - 1.0)
    if (off > UNIT_TOL).any():
        row = int(np.argmax(off > UNIT_TOL))
        raise InputError(
            f"{where} quaternion" + (f" (row {row + 1})" if len(poses) > 1 else ""),
            poses[row, 3:].tolist(),
            f"must have unit norm (|q| = {np.linalg.norm(poses[row, 3:]):.9g}, off by more than "
            f"{UNIT_TOL:g})",
        )
    return poses


def poses_from(positions, rotations, where: str = "rotation") -> np.ndarray:
    """Rows from positions (T, 3) and rotation matrices (T, 3, 3), or a scipy ``Rotation``."""
    from scipy.spatial.transform import Rotation

    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    if isinstance(rotations, Rotation):
        quat = np.atleast_2d(rotations.as_quat())
    else:
        matrices = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
        if not np.isfinite(matrices).all():
            raise InputError(where, "non-finite entries", "must be finite numbers")
        error = np.abs(matrices @ np.swapaxes(matrices, 1, 2) - np.eye(3)).max(axis=(1, 2))
        flipped = np.linalg.det(matrices) < 0
        if (error > ORTHONORMAL_TOL).any() or flipped.any():
            row = int(np.argmax((error > ORTHONORMAL_TOL) | flipped))
            raise InputError(
                where, matrices[row].tolist(), "must be a rotation matrix (orthonormal, det +1)"
            )
        quat = Rotation.from_matrix(matrices).as_quat()
    if quat.shape[0] != positions.shape[0]:
        raise InputError(
            where, quat.shape[0], f"needs one rotation per position ({positions.shape[0]})"
        )
    return check_poses(np.hstack([positions, quat[:, [3, 0, 1, 2]]]))


def quaternion_from_rpy(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """(qw, qx, qy, qz) of R = Rz(yaw) · Ry(pitch) · Rx(roll), degrees (URDF's fixed axes)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_euler("xyz", [roll_deg, pitch_deg, yaw_deg], degrees=True).as_quat()
    return np.array([w, x, y, z])


def rotation_matrices(poses: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotation matrices of checked pose rows."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(poses[:, [4, 5, 6, 3]]).as_matrix()


def pose_errors(frames: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position error in metres, rotation error in radians) of tool frames (..., 4, 4) against
    pose rows broadcast to them: |p − p_target| and the angle of R_targetᵀ R."""
    target = rotation_matrices(np.atleast_2d(poses).reshape(-1, 7)).reshape(
        np.shape(poses)[:-1] + (3, 3)
    )
    position = np.linalg.norm(frames[..., :3, 3] - np.asarray(poses)[..., :3], axis=-1)
    relative = np.einsum("...ji,...jk->...ik", target, frames[..., :3, :3])
    cosine = np.clip((np.trace(relative, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    sine = (
        np.linalg.norm(
            np.stack(
                [
                    relative[..., 2, 1] - relative[..., 1, 2],
                    relative[..., 0, 2] - relative[..., 2, 0],
                    relative[..., 1, 0] - relative[..., 0, 1],
                ],
                axis=-1,
            ),
            axis=-1,
        )
        / 2.0
    )
    return position, np.arctan2(sine, cosine)


def quaternions_from_cube(u) -> np.ndarray:
    """(N, 4) unit quaternions (qw, qx, qy, qz) from points u (N, 3) of [0, 1)^3 by Shoemake's map
    ("Uniform random rotations", Graphics Gems III, 1992), which carries the uniform measure of the
    cube to the Haar measure of SO(3): so a low-discrepancy u (scrambled Sobol) gives uniform
    orientations with that sequence's lower variance."""
    u = np.asarray(u, dtype=float)
    a, b = np.sqrt(1.0 - u[:, 0]), np.sqrt(u[:, 0])
    turn2, turn3 = 2.0 * np.pi * u[:, 1], 2.0 * np.pi * u[:, 2]
    return np.stack([b * np.cos(turn3), a * np.sin(turn2), a * np.cos(turn2), b * np.sin(turn3)], 1)
