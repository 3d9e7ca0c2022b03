"""Closed-form inverse kinematics, written independently of the solver (trigonometry only).

Each oracle returns every real solution as joint angles (radians), (T, k, n) with NaN rows
where a solution does not exist, and the distance of the target to the nearest degenerate
configuration (to explain any mismatch).
"""
from __future__ import annotations

import numpy as np


def in_limits(q: np.ndarray, limits_deg) -> np.ndarray:
    """Every joint of q inside [min, max] modulo 2π (NaN rows are never inside)."""
    lim = np.radians(np.asarray(limits_deg, dtype=float))
    lo, hi = lim[:, 0], lim[:, 1]
    k = np.ceil((lo - q) / (2 * np.pi))
    rep = q + 2 * np.pi * k
    return np.all(rep <= hi, axis=-1)


def planar2(points: np.ndarray, l1: float = 1.0, l2: float = 1.0):
    x, y = points[:, 0], points[:, 1]
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    ok = np.abs(c2) <= 1.0
    q = np.full((points.shape[0], 2, 2), np.nan)
    for k, sign in enumerate((1.0, -1.0)):
        q2 = sign * np.arccos(np.clip(c2, -1, 1))
        q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        q[ok, k, 0], q[ok, k, 1] = q1[ok], q2[ok]
    margin = np.minimum(np.abs(np.abs(c2) - 1.0), np.hypot(x, y))
    return q, margin


# The paper's PUMA (modified DH, wrist centre): lateral offset d, upper arm a2, forearm (a3, d4).
PUMA_D, PUMA_A2, PUMA_A3, PUMA_D4 = 0.2435 - 0.0934, 0.4318, 0.0203, 0.4331


def puma3(points: np.ndarray):
    """x = c1 R - d s1, y = s1 R + d c1; (R, z) reached by a 2-link arm (a2; forearm a3, d4)."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    T = points.shape[0]
    q = np.full((T, 4, 3), np.nan)
    r2 = x * x + y * y - PUMA_D**2
    forearm2 = PUMA_A3**2 + PUMA_D4**2
    margin = np.abs(r2)
    k = 0
    for r_sign in (1.0, -1.0):
        R = r_sign * np.sqrt(np.maximum(r2, 0.0))
        q1 = np.arctan2(y, x) - np.arctan2(PUMA_D, R)
        rho = np.hypot(R, z)
        K = (rho * rho + PUMA_A2**2 - forearm2) / (2 * PUMA_A2)
        ratio = K / np.maximum(rho, 1e-300)
        margin = np.minimum(margin, np.abs(np.abs(ratio) - 1.0))
        phi = np.arctan2(z, R)
        for s in (1.0, -1.0):
            q2 = -phi + s * np.arccos(np.clip(ratio, -1, 1))
            Rp, zp = R - PUMA_A2 * np.cos(q2), z + PUMA_A2 * np.sin(q2)
            cu = (-PUMA_A3 * Rp + PUMA_D4 * zp) / forearm2
            su = (PUMA_D4 * Rp + PUMA_A3 * zp) / forearm2
            q3 = np.arctan2(su, cu) - q2
            ok = (r2 >= 0) & (np.abs(ratio) <= 1.0)
            q[ok, k, 0], q[ok, k, 1], q[ok, k, 2] = q1[ok], q2[ok], q3[ok]
            k += 1
    return q, margin
