"""A pose arm's chain M_0 · Rz(θ_1) · M_1 ⋯ Rz(θ_6) · M_6 (``Robot.z_chain``) evaluated in complex
numbers at (c, s) pairs: its witness (a generic complex parameter point with one solution there,
from which the start solve grows the whole solution set by monodromy) and the full pose check of
endpoints (the square system's six task equations also hold at points that reach another pose)."""

from __future__ import annotations

import numba
import numpy as np

WITNESS_IMAG = 0.5  # spread of the witness angles' imaginary parts
_SQUARE_SAFE = 1e150  # a squared modulus below this leaves room for the pose check's products


def tool_frames(chain, cs: np.ndarray) -> np.ndarray:
    """The top three rows (..., 3, 4) of the tool frames, complex, at (c, s) pairs (..., 12),
    interleaved as the unknowns."""
    cs = np.asarray(cs, dtype=complex)
    lead = cs.shape[:-1]
    transforms = np.ascontiguousarray(np.array(chain, dtype=complex))
    flat = np.ascontiguousarray(cs.reshape(-1, cs.shape[-1]))
    return _frames(transforms, flat).reshape(lead + (3, 4))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _frames(transforms, cs):
    """M_0 · Rz(θ_1) · M_1 ⋯ Rz(θ_6) · M_6's top rows at each row of cs (N, 12): numpy's batched
    products of small matrices cost a call per matrix (about 1.5 µs per ur5-pose path)."""
    out = np.empty((cs.shape[0], 3, 4), np.complex128)
    row = np.empty(4, np.complex128)
    for p in range(cs.shape[0]):
        frame = out[p]
        frame[:, :] = transforms[0, :3, :]
        for k in range(6):
            c, s = cs[p, 2 * k], cs[p, 2 * k + 1]
            after = transforms[k + 1]
            for i in range(3):
                # · Rz(θ): columns 0 and 1 rotate; then · M_k
                col0, col1 = frame[i, 0], frame[i, 1]
                frame[i, 0] = c * col0 + s * col1
                frame[i, 1] = c * col1 - s * col0
                for j in range(4):
                    acc = 0j
                    for m in range(4):
                        acc += frame[i, m] * after[m, j]
                    row[j] = acc
                frame[i, :] = row
    return out


def quaternion_rotations(quat: np.ndarray) -> np.ndarray:
    """R(q) (..., 3, 3) of quaternions (..., 4) of any non-zero (complex) norm, scalar first."""
    w, x, y, z = np.moveaxis(np.asarray(quat), -1, 0)
    n = w * w + x * x + y * y + z * z
    rows = [
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2) / n[..., None, None]


def reaches_target(chain, x: np.ndarray, params: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """(T, S) bool: endpoint x[t, s] (T, S, 12) puts the tool frame at target params[t] (x, y, z,
    qw, qx, qy, qz): every entry of frame − T within tol · max(1, |frame|)."""
    frames = tool_frames(chain, x)
    target = np.zeros(params.shape[:-1] + (3, 4), dtype=complex)
    target[..., :3] = quaternion_rotations(params[..., 3:])
    target[..., 3] = params[..., :3]
    flat = frames.reshape(-1, 3, 4)
    return _within(flat, np.ascontiguousarray(target), x.shape[1], tol).reshape(x.shape[:2])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _within(frames, target, paths, tol):
    """frames[k] (N, 3, 4) within tol · max(1, |frame|) of target[k // paths] in every entry, in
    one pass and in squared moduli (numpy's temporaries and square roots cost about 0.5 µs per
    ur5-pose path)."""
    out = np.empty(frames.shape[0], np.bool_)
    for k in range(frames.shape[0]):
        goal = target[k // paths]
        error2, scale2 = 0.0, 1.0
        for i in range(3):
            for j in range(4):
                z, gap = frames[k, i, j], frames[k, i, j] - goal[i, j]
                gap2 = gap.real * gap.real + gap.imag * gap.imag
                if gap2 > error2 or gap2 != gap2:  # NaN is no pose: it stays NaN
                    error2 = gap2
                scale2 = max(scale2, z.real * z.real + z.imag * z.imag)
        if scale2 <= _SQUARE_SAFE:
            out[k] = error2 <= tol * tol * scale2
            continue
        error, scale = 0.0, 1.0  # squares this large may have overflowed: compare the moduli
        for i in range(3):
            for j in range(4):
                gap = abs(frames[k, i, j] - goal[i, j])
                if gap > error or gap != gap:
                    error = gap
                scale = max(scale, abs(frames[k, i, j]))
        out[k] = error <= tol * scale
    return out


def random_complex_angles(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(cos θ, sin θ) (n,) complex of n random complex angles near the real ones: |cos θ| grows as
    cosh(Im θ), and a chain multiplies n of them."""
    theta = rng.uniform(-np.pi, np.pi, n) + 1j * WITNESS_IMAG * rng.standard_normal(n)
    return np.cos(theta), np.sin(theta)


def pose_witness(chain: tuple[np.ndarray, ...], rng: np.random.Generator):
    """(p, x) for the pose system of the arm whose tool frame is M_0 · Rz(θ_1) · M_1 ⋯ Rz(θ_6) ·
    M_6 (``Robot.z_chain``): p = (position, quaternion at a random complex scale), x = the (c, s)
    of the random complex θ."""
    c, s = random_complex_angles(rng, 6)
    frame = np.asarray(chain[0], dtype=complex)
    for k in range(6):
        turn = np.eye(4, dtype=complex)
        turn[:2, :2] = [[c[k], -s[k]], [s[k], c[k]]]
        frame = frame @ turn @ np.asarray(chain[k + 1])
    return pose_row(frame, rng), np.column_stack([c, s]).ravel()


def pose_probe(chain: tuple[np.ndarray, ...], rng: np.random.Generator, count: int) -> np.ndarray:
    """(count, 7) real poses the arm reaches: the tool frames of uniform joint angles (no limits),
    each with its unit quaternion (scalar first)."""
    from scipy.spatial.transform import Rotation  # scipy's import is a tenth of a first use

    theta = rng.uniform(-np.pi, np.pi, (count, 6))
    cs = np.stack([np.cos(theta), np.sin(theta)], axis=-1).reshape(count, 12)
    frames = tool_frames(chain, cs).real
    xyzw = Rotation.from_matrix(frames[:, :, :3]).as_quat()
    return np.column_stack([frames[:, :, 3], xyzw[:, 3], xyzw[:, :3]])


def pose_row(frame: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(7,) complex: the position and a quaternion of a complex frame [R | p] (3 or 4 rows), the
    quaternion at a random complex scale."""
    R = frame[:3, :3]
    w = np.sqrt(1.0 + np.trace(R)) / 2.0  # a complex rotation has complex quaternions too
    quat = np.array([4 * w * w, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (4 * w)
    # the equations ignore the quaternion's scale: a unit norm and a random phase, as the targets'
    # unit quaternions (a small or a large |q*| lengthens the paths: up to twice the steps)
    scale = np.exp(2j * np.pi * rng.random()) / np.linalg.norm(quat)
    return np.concatenate([frame[:3, 3], scale * quat])
