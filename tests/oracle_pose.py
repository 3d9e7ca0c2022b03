"""Independent oracles for 6-axis pose inverse kinematics (position and orientation of 6R arms).

Nothing here imports coopws: the transforms, the forward kinematics, the Jacobian and the solvers
are this
file's own, so that a bug in coopws cannot hide behind a shared helper.

- ``dh_fk``: forward kinematics from a DH table. Standard DH (Denavit-Hartenberg 1955, as in Spong,
  Hutchinson
  and Vidyasagar): T_k = Rz(θ_k) Tz(d_k) Tx(a_k) Rx(α_k); modified DH (Craig, "Introduction to
  Robotics"):
  T_k = Rx(α_{k-1}) Tx(a_{k-1}) Rz(θ_k) Tz(d_k); θ_k = q_k + offset_k; an optional tool row in the
  same
  convention after the last joint. Vectorised over q of shape (..., 6).
- ``geometric_jacobian``: the 6x6 spatial Jacobian (linear velocity of the tool origin over angular
  velocity),
  column k = (z_k × (p_tool − o_k), z_k) from the joint axes of the same FK.
- ``ur_ik``: the closed-form 8-solution IK of the UR arms, K. P. Hawkins, "Analytic Inverse
  Kinematics for the
  Universal Robots UR-5/UR-10 Arms" (Georgia Tech, 2013): θ1 from the wrist-2 point p05 (two), θ5
  from
  p06·z1 (two), θ6 from the base z1 axis seen in frame 6, then the planar 3R (θ2, θ3, θ4) in frame 1
  (two
  elbows). The formulas were re-derived here for the DH frames of ``dh_fk`` (θ3 from |p14| in the
  x-y plane
  of frame 1).
- ``spherical_wrist_ik``: Pieper's decoupling (D. L. Pieper, "The kinematics of manipulators under
  computer
  control", Stanford 1968) for any 6R arm whose last three axes meet in one point: the wrist centre
  from T;
  the position IK of the first three joints for ARBITRARY first three DH rows, by eliminating θ2
  from the two
  θ1-free equations |u|² = |p|² and u_z = p_z (each A c2 + B s2 + C = 0) and θ3 from the resulting
  trigonometric polynomial (coefficients by FFT of samples, roots via np.roots in z = e^{iθ3}); then
  the wrist
  angles from R_36 (two solutions, the wrist flip).
- every solution of the closed forms is polished by Gauss-Newton against ``dh_fk`` and kept only if
  its pose
  residual (max of the position error in metres and the rotation error angle in radians) is ≤ 1e-9;
  with each
  solution the smallest singular value of ``geometric_jacobian`` is returned as a conditioning flag.
- ``in_limit_count`` / ``distinct_postures``: the counts the coopws pose IK reports (in-limit
  configurations,
  counting every 2π representative inside a range wider than 360°; and postures modulo 2π).
- ``random_in_limit_configurations`` / ``random_pose_box`` / ``random_targets``: target draws (half
  FK of
  in-limit configurations, half a uniform box × uniform SO(3) from scipy's Rotation.random).
"""

from __future__ import annotations

import math
import tomllib
import zlib
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

RESIDUAL_TOL = 1e-9
TWO_PI = 2.0 * math.pi


# -----------------------------------------------------------------------------------------------
# transforms


def _rz(theta):
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros(theta.shape + (4, 4))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    out[..., 3, 3] = 1.0
    return out


def _rx(alpha):
    c, s = math.cos(alpha), math.sin(alpha)
    out = np.eye(4)
    out[1, 1], out[1, 2], out[2, 1], out[2, 2] = c, -s, s, c
    return out


def _tx(a):
    out = np.eye(4)
    out[0, 3] = a
    return out


def _tz(d):
    out = np.eye(4)
    out[2, 3] = d
    return out


def _chain(rows, convention="standard", tool=None):
    """The arm as B · Π_k Rz(θ_k) C_k: returns (B, [C_1..C_6], offsets in rad)."""
    if convention not in ("standard", "modified"):
        raise ValueError(f"unknown convention {convention!r}")
    n = len(rows)
    offsets = np.array([math.radians(r.get("offset_deg", 0.0)) for r in rows])
    alpha = [math.radians(r["alpha_deg"]) for r in rows]
    a = [float(r["a"]) for r in rows]
    d = [float(r["d"]) for r in rows]
    if convention == "standard":
        base = np.eye(4)
        after = [_tz(d[k]) @ _tx(a[k]) @ _rx(alpha[k]) for k in range(n)]
        if tool is not None:
            after[-1] = after[-1] @ (
                _rz(math.radians(tool.get("theta_deg", 0.0)))
                @ _tz(tool.get("d", 0.0))
                @ _tx(tool.get("a", 0.0))
                @ _rx(math.radians(tool.get("alpha_deg", 0.0)))
            )
    else:
        base = _rx(alpha[0]) @ _tx(a[0])
        after = [
            _tz(d[k]) @ (_rx(alpha[k + 1]) @ _tx(a[k + 1]) if k + 1 < n else np.eye(4))
            for k in range(n)
        ]
        if tool is not None:
            after[-1] = after[-1] @ (
                _rx(math.radians(tool.get("alpha_deg", 0.0)))
                @ _tx(tool.get("a", 0.0))
                @ _rz(math.radians(tool.get("theta_deg", 0.0)))
                @ _tz(tool.get("d", 0.0))
            )
    return base, after, offsets


def _frames(chain, theta):
    """Frames F_k just before each Rz(θ_k) (their z axis and origin are joint k's axis) and the tool
    frame."""
    base, after, _ = chain
    theta = np.asarray(theta, dtype=float)
    T = np.broadcast_to(base, theta.shape[:-1] + (4, 4)).copy()
    before = []
    for k in range(theta.shape[-1]):
        before.append(T)
        T = T @ _rz(theta[..., k]) @ after[k]
    return before, T


def dh_fk(rows, q, convention="standard", tool=None):
    """4x4 tool frame(s) for joint values q (radians), shape (..., 6) -> (..., 4, 4)."""
    chain = _chain(rows, convention, tool)
    q = np.asarray(q, dtype=float)
    return _frames(chain, q + chain[2])[1]


def geometric_jacobian(rows, convention, tool, q):
    """6x6 geometric Jacobian at q: rows 0-2 the tool origin's velocity, rows 3-5 the angular
    velocity (base)."""
    chain = _chain(rows, convention, tool)
    q = np.asarray(q, dtype=float)
    before, T = _frames(chain, q + chain[2])
    p = T[..., :3, 3]
    cols = []
    for F in before:
        z, o = F[..., :3, 2], F[..., :3, 3]
        cols.append(np.concatenate([np.cross(z, p - o), z], axis=-1))
    return np.stack(cols, axis=-1)


def _rot_log(R):
    """Rotation vector of R (axis × angle), robust near π."""
    cos = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    angle = math.acos(cos)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-6:
        return 0.5 * w
    if math.pi - angle < 1e-4:
        # R ≈ 2nn^T − I: axis from the largest diagonal of (R + I)/2
        B = (R + np.eye(3)) / 2.0
        i = int(np.argmax(np.diag(B)))
        n = B[:, i] / math.sqrt(max(B[i, i], 1e-300))
        if np.dot(n, w) < 0:
            n = -n
        return angle * n
    return angle / (2.0 * math.sin(angle)) * w


def pose_error(T, target):
    """6-vector (position error, rotation vector) that moves T onto target, in the base frame."""
    dp = target[:3, 3] - T[:3, 3]
    dw = _rot_log(target[:3, :3] @ T[:3, :3].T)
    return np.concatenate([dp, dw])


def pose_residual(T, target):
    """max(|Δp| in metres, rotation error angle in radians)."""
    e = pose_error(T, target)
    return max(float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:])))


def polish(rows, convention, tool, q, target, iterations=30):
    """Gauss-Newton (least squares steps) on the pose equations; returns (q, residual)."""
    q = np.array(q, dtype=float)
    best_q, best_r = q.copy(), pose_residual(dh_fk(rows, q, convention, tool), target)
    for _ in range(iterations):
        if best_r < 1e-14:
            break
        e = pose_error(dh_fk(rows, q, convention, tool), target)
        J = geometric_jacobian(rows, convention, tool, q)
        dq = np.linalg.lstsq(J, e, rcond=1e-12)[0]
        step = np.linalg.norm(dq)
        if step > 0.5:
            dq *= 0.5 / step
        q = q + dq
        r = pose_residual(dh_fk(rows, q, convention, tool), target)
        if r < best_r:
            best_q, best_r = q.copy(), r
        elif r > 10 * best_r and best_r < 1e-6:
            break
    return best_q, best_r


def wrap(q):
    """Angles into (−π, π]."""
    q = np.asarray(q, dtype=float)
    w = np.mod(q + math.pi, TWO_PI) - math.pi
    return np.where(w <= -math.pi, w + TWO_PI, w)


def _angle_distance(q1, q2):
    return float(np.max(np.abs(wrap(np.asarray(q1) - np.asarray(q2)))))


def dedupe(solutions, tol=1e-6):
    out = []
    for s in solutions:
        if all(_angle_distance(s, t) > tol for t in out):
            out.append(s)
    return out


def _finish(rows, convention, tool, candidates, target, tol=RESIDUAL_TOL):
    """Polish, keep residual ≤ tol, wrap, dedupe; returns (q (k, 6), sigma_min (k,), residual
    (k,))."""
    kept = []
    for c in candidates:
        if not np.all(np.isfinite(c)):
            continue
        q, r = polish(rows, convention, tool, c, target)
        if r <= tol:
            kept.append((wrap(q), r))
    sols, res = [], []
    for q, r in kept:
        if all(_angle_distance(q, s) > 1e-6 for s in sols):
            sols.append(q)
            res.append(r)
    if not sols:
        return np.zeros((0, 6)), np.zeros(0), np.zeros(0)
    sols = np.array(sols)
    sig = np.array(
        [
            np.linalg.svd(geometric_jacobian(rows, convention, tool, s), compute_uv=False)[-1]
            for s in sols
        ]
    )
    return sols, sig, np.array(res)


# ----------------------------------------------------------------------------------------------
# TOML files


def load_arm(path):
    """(rows, convention, tool) from a coopws robot TOML (read with tomllib, no coopws code)."""
    with open(path, "rb") as f:
        data = tomllib.load(f)
    rows = [dict(j) for j in data["joints"]]
    return (
        rows,
        data.get("convention", "standard"),
        (dict(data["tool"]) if "tool" in data else None),
    )


# ---------------------------------------------------------------------------------------- UR IK


def ur_rows(d1, a2, a3, d4, d5, d6, limit_deg=360.0):
    alphas = (90.0, 0.0, 0.0, 90.0, -90.0, 0.0)
    a = (0.0, a2, a3, 0.0, 0.0, 0.0)
    d = (d1, 0.0, 0.0, d4, d5, d6)
    return [
        dict(alpha_deg=alphas[k], a=a[k], d=d[k], min_deg=-limit_deg, max_deg=limit_deg)
        for k in range(6)
    ]


def _dh_std(alpha, a, d, theta):
    return _rz(theta) @ _tz(d) @ _tx(a) @ _rx(alpha)


def ur_ik(d1, a2, a3, d4, d5, d6, T, return_residuals=False):
    """All real IK solutions of a UR arm (Hawkins 2013) at tool pose T (4x4, frame 6).

    Returns (q (k, 6) in (−π, π], sigma_min (k,)): sigma_min is the smallest singular value of the
    geometric
    Jacobian at each solution (near 0: a singular posture, where solutions merge or the count
    drops)."""
    T = np.asarray(T, dtype=float)
    rows = ur_rows(d1, a2, a3, d4, d5, d6)
    h = math.pi / 2
    p05 = T @ np.array([0.0, 0.0, -d6, 1.0])
    r = math.hypot(p05[0], p05[1])
    candidates = []
    if r < abs(d4) - 1e-12:
        return (np.zeros((0, 6)), np.zeros(0)) + ((np.zeros(0),) if return_residuals else ())
    psi = math.atan2(p05[1], p05[0])
    phi = math.acos(min(1.0, d4 / r))
    X, Y = T[:3, 0], T[:3, 1]
    for t1 in (psi + phi + h, psi - phi + h):
        s1, c1 = math.sin(t1), math.cos(t1)
        c5 = (T[0, 3] * s1 - T[1, 3] * c1 - d4) / d6
        if abs(c5) > 1.0 + 1e-9:
            continue
        a5 = math.acos(max(-1.0, min(1.0, c5)))
        for t5 in (a5, -a5):
            s5 = math.sin(t5)
            w = np.array([s1, -c1, 0.0])  # z1 in the base
            if abs(s5) < 1e-12:
                t6 = 0.0  # wrist singular: θ6 free, polish decides
            else:
                t6 = math.atan2(-(Y @ w) / s5, (X @ w) / s5)
            A1 = _dh_std(h, 0.0, d1, t1)
            A5 = _dh_std(-h, 0.0, d5, t5)
            A6 = _dh_std(0.0, 0.0, d6, t6)
            T14 = np.linalg.inv(A1) @ T @ np.linalg.inv(A5 @ A6)
            px, py = T14[0, 3], T14[1, 3]
            c3 = (px * px + py * py - a2 * a2 - a3 * a3) / (2 * a2 * a3)
            if abs(c3) > 1.0 + 1e-9:
                continue
            a3ang = math.acos(max(-1.0, min(1.0, c3)))
            # R14 = Rz(θ2+θ3+θ4) Rx(π/2)
            R = T14[:3, :3] @ _rx(-h)[:3, :3]
            t234 = math.atan2(R[1, 0], R[0, 0])
            for t3 in (a3ang, -a3ang):
                t2 = math.atan2(py, px) - math.atan2(a3 * math.sin(t3), a2 + a3 * math.cos(t3))
                t4 = t234 - t2 - t3
                candidates.append(np.array([t1, t2, t3, t4, t5, t6]))
    sols, sig, res = _finish(rows, "standard", None, candidates, T)
    return (sols, sig, res) if return_residuals else (sols, sig)


# ---------------------------------------------------------------------------------- spherical wrist
# IK


def _line_intersection(points, dirs):
    """Least-squares point closest to the lines (p_i, d_i); returns (point, max distance)."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for p, d in zip(points, dirs):
        d = d / np.linalg.norm(d)
        P = np.eye(3) - np.outer(d, d)
        A += P
        b += P @ p
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    dist = max(
        float(np.linalg.norm((np.eye(3) - np.outer(d, d) / (d @ d)) @ (x - p)))
        for p, d in zip(points, dirs)
    )
    return x, dist


def wrist_centre(rows, convention, tool, q=None):
    """The common point of axes 4, 5, 6 at configuration q (default a generic one), and the miss
    distance
    (0 for a spherical wrist). The distance is the max over the three axes of their distance to the
    point."""
    chain = _chain(rows, convention, tool)
    if q is None:
        q = np.array([0.3, -0.7, 1.1, 0.4, 0.9, -0.5])
    before, _ = _frames(chain, np.asarray(q, dtype=float) + chain[2])
    pts = [before[k][:3, 3] for k in (3, 4, 5)]
    dirs = [before[k][:3, 2] for k in (3, 4, 5)]
    # parallel consecutive wrist axes have no unique common point
    for i, j in ((0, 1), (1, 2)):
        if np.linalg.norm(np.cross(dirs[i], dirs[j])) < 1e-9:
            return None, math.inf
    return _line_intersection(pts, dirs)


def is_spherical(rows, convention, tool, tol=1e-9):
    rng = np.random.default_rng(7)
    for _ in range(3):
        _, dist = wrist_centre(rows, convention, tool, rng.uniform(-math.pi, math.pi, 6))
        if not dist <= tol:
            return False
    return True


def _trig_roots(f, degree, samples=64):
    """Real roots in (−π, π] of a trigonometric polynomial f(θ) of the given degree, known by
    samples."""
    th = np.arange(samples) * TWO_PI / samples
    vals = np.array([f(t) for t in th])
    c = np.fft.fft(vals) / samples  # c[k] ≈ coefficient of e^{ikθ}
    coeff = np.array([c[k % samples] for k in range(-degree, degree + 1)])  # k = −N..N
    scale = np.max(np.abs(coeff))
    if scale == 0:
        raise ValueError("the eliminated polynomial vanishes identically (degenerate arm or pose)")
    coeff = coeff / scale
    # Σ_k c_k z^k = 0, times z^N: polynomial of degree 2N in z, highest power first
    poly = coeff[::-1]
    while len(poly) > 1 and abs(poly[0]) < 1e-13:
        poly = poly[1:]
    roots = np.roots(poly) if len(poly) > 1 else np.zeros(0)
    out = [math.atan2(z.imag, z.real) for z in roots if abs(abs(z) - 1.0) < 1e-3]
    return out


def _solve_lin_trig(A, B, C):
    """θ with A cos θ + B sin θ + C = 0 (0, 1 or 2 values; near-tangent clipped)."""
    n = math.hypot(A, B)
    if n < 1e-14:
        return []
    x = -C / n
    if abs(x) > 1.0 + 1e-6:
        return []
    base = math.atan2(B, A)
    da = math.acos(max(-1.0, min(1.0, x)))
    return [base + da, base - da]


def _abc(g):
    """(A, B, C) of g(θ) = A cos θ + B sin θ + C from three samples."""
    f0, fpi, fh = g(0.0), g(math.pi), g(math.pi / 2)
    C = 0.5 * (f0 + fpi)
    return 0.5 * (f0 - fpi), fh - C, C


def wrist_geometry(rows, convention, tool):
    """(the chain, the wrist centre in the tool frame, the centre in frame F4 (before Rz(θ4)),
    which depends on θ1..θ3 only) of a spherical wrist; ValueError when the axes do not meet."""
    chain = _chain(rows, convention, tool)
    c_world, dist = wrist_centre(rows, convention, tool)
    if not dist <= 1e-9:
        raise ValueError("the last three axes do not meet in one point")
    q_ref = np.array([0.3, -0.7, 1.1, 0.4, 0.9, -0.5])
    before, Tref = _frames(chain, q_ref + chain[2])
    c_tool = (np.linalg.inv(Tref) @ np.append(c_world, 1.0))[:3]
    return chain, c_tool, np.linalg.inv(before[3]) @ np.append(c_world, 1.0)


def spherical_wrist_ik(rows, convention, tool, T, return_residuals=False):
    """All real IK solutions of a 6R arm with a spherical wrist (Pieper) at tool pose T.

    Returns (q (k, 6) in (−π, π], sigma_min (k,)). Works for arbitrary first three DH rows."""
    T = np.asarray(T, dtype=float)
    (base, after, offsets), c_tool, c_f4 = wrist_geometry(rows, convention, tool)
    target_c = T @ np.append(c_tool, 1.0)
    p1 = (np.linalg.inv(base) @ target_c)[:3]  # in the frame of joint 1's rotation
    C1, C2, C3 = after[0], after[1], after[2]

    def u_of(t2, t3):
        return (C1 @ _rz(t2) @ C2 @ _rz(t3) @ C3 @ c_f4)[:3]

    pp, pz = float(p1 @ p1), float(p1[2])

    def eqs_abc(t3):
        A1, B1, K1 = _abc(lambda t2: float(u_of(t2, t3) @ u_of(t2, t3)) - pp)
        A2, B2, K2 = _abc(lambda t2: float(u_of(t2, t3)[2]) - pz)
        return (A1, B1, K1), (A2, B2, K2)

    def eliminated(t3):
        (A1, B1, K1), (A2, B2, K2) = eqs_abc(t3)
        return (B1 * K2 - B2 * K1) ** 2 + (A1 * K2 - A2 * K1) ** 2 - (A1 * B2 - A2 * B1) ** 2

    def pos_res(t):
        t1, t2, t3 = t
        return (_rz(t1) @ np.append(u_of(t2, t3), 1.0))[:3] - p1

    arm = []
    for t3 in _trig_roots(eliminated, 4):
        (A1, B1, K1), (A2, B2, K2) = eqs_abc(t3)
        t2s = list(_solve_lin_trig(A1, B1, K1)) + list(_solve_lin_trig(A2, B2, K2))
        det = A1 * B2 - A2 * B1
        if abs(det) > 1e-12:
            c2 = (-K1 * B2 + K2 * B1) / det
            s2 = (-A1 * K2 + A2 * K1) / det
            t2s.append(math.atan2(s2, c2))
        for t2 in t2s:
            u = u_of(t2, t3)
            t1 = math.atan2(p1[1], p1[0]) - math.atan2(u[1], u[0])
            t = np.array([t1, t2, t3])
            for _ in range(20):  # Newton on the 3 position equations
                e = pos_res(t)
                if np.linalg.norm(e) < 1e-15:
                    break
                J = np.zeros((3, 3))
                for k in range(3):
                    dt = np.zeros(3)
                    dt[k] = 1e-7
                    J[:, k] = (pos_res(t + dt) - pos_res(t - dt)) / 2e-7
                t = t - np.linalg.lstsq(J, e, rcond=1e-12)[0]
            if np.linalg.norm(pos_res(t)) < 1e-7:
                arm.append(t)
    arm = dedupe([wrap(a) for a in arm], tol=1e-7)

    candidates = []
    for t1, t2, t3 in arm:
        F4 = base @ _rz(t1) @ C1 @ _rz(t2) @ C2 @ _rz(t3) @ C3
        K4, K5, K6 = after[3][:3, :3], after[4][:3, :3], after[5][:3, :3]
        M = F4[:3, :3].T @ T[:3, :3] @ K6.T  # = Rz(θ4) K4 Rz(θ5) K5 Rz(θ6)
        v = M[:, 2]
        w = K5[:, 2]
        zz = K4.T[:, 2]  # e3 · K4 x = (K4^T e3) · x
        A, B, C = _abc(lambda t5, zz=zz, w=w: float(zz @ (_rz(t5)[:3, :3] @ w)))
        for t5 in _solve_lin_trig(A, B, C - v[2]):
            y = K4 @ _rz(t5)[:3, :3] @ w
            if math.hypot(y[0], y[1]) < 1e-12:
                t4 = 0.0
            else:
                t4 = math.atan2(v[1], v[0]) - math.atan2(y[1], y[0])
            N = (_rz(t4)[:3, :3] @ K4 @ _rz(t5)[:3, :3] @ K5).T @ M
            t6 = math.atan2(N[1, 0], N[0, 0])
            candidates.append(np.array([t1, t2, t3, t4, t5, t6]) - offsets)
    sols, sig, res = _finish(rows, convention, tool, candidates, T)
    return (sols, sig, res) if return_residuals else (sols, sig)


# -----------------------------------------------------------------------------------------------
# counting


def in_limit_count(q_solutions, rows):
    """Σ over solutions of Π over joints of #{k : q_j + 2πk ∈ [min_j, max_j]}."""
    total = 0
    for q in np.atleast_2d(q_solutions):
        prod = 1
        for qj, r in zip(q, rows):
            lo, hi = math.radians(r["min_deg"]), math.radians(r["max_deg"])
            eps = 1e-12
            kmin = math.ceil((lo - qj - eps) / TWO_PI)
            kmax = math.floor((hi - qj + eps) / TWO_PI)
            prod *= max(0, kmax - kmin + 1)
        total += prod
    return total


def distinct_postures(q_solutions, tol=1e-6):
    """Number of solutions distinct modulo 2π in each joint."""
    return len(dedupe(list(np.atleast_2d(q_solutions)), tol)) if len(q_solutions) else 0


# ------------------------------------------------------------------------------------------------
# targets


def random_in_limit_configurations(rows, n, rng):
    lo = np.radians([r["min_deg"] for r in rows])
    hi = np.radians([r["max_deg"] for r in rows])
    return rng.uniform(lo, hi, size=(n, len(rows)))


def random_pose_box(box, n, rng):
    """n poses: position uniform in box [[xmin, xmax], [ymin, ymax], [zmin, zmax]], orientation
    uniform."""
    from scipy.spatial.transform import Rotation

    box = np.asarray(box, dtype=float)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 3] = rng.uniform(box[:, 0], box[:, 1], size=(n, 3))
    T[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
    return T


def reach_box(rows, convention, tool, rng, samples=2000, margin=0.05):
    """A box around the FK of random configurations (for random_pose_box)."""
    q = rng.uniform(-math.pi, math.pi, size=(samples, 6))
    p = dh_fk(rows, q, convention, tool)[:, :3, 3]
    lo, hi = p.min(axis=0) - margin, p.max(axis=0) + margin
    return np.stack([lo, hi], axis=1)


def random_targets(rows, convention, tool, n, rng, box=None):
    """n targets: the first half FK of in-limit configurations, the second half box × SO(3)."""
    n_fk = n // 2
    q = random_in_limit_configurations(rows, n_fk, rng)
    T_fk = dh_fk(rows, q, convention, tool)
    if box is None:
        box = reach_box(rows, convention, tool, rng)
    return np.concatenate([T_fk, random_pose_box(box, n - n_fk, rng)]), q


# ---- the pose failure composed: the socket and robot 2's base, in this module's own terms ----
BUILTIN_ROBOTS = Path(__file__).resolve().parent.parent / "coopws" / "data" / "robots"
FLIP = np.diag([1.0, -1.0, -1.0, 1.0])  # the mate: robot 2's tool frame = socket · Rx(180°)


def arm(name):
    """(name, rows, convention, tool) of a built-in pose arm, read by the oracle."""
    return (name, *load_arm(BUILTIN_ROBOTS / f"{name}.toml"))


def sockets(arm1, q, k, a, roll_deg):
    """(N, 4, 4) socket frames at robot-1 solutions q (N, 6) on segment k, and (N,) bool: the grasp
    point is on joint k's axis. Standard DH: segment k runs from the origin of DH frame k − 1 (on
    joint k's axis, its z) to that of frame k; x along it, z0 = unit(x × axis k), rolled by φ."""
    _, rows, conv, tool = arm1
    assert conv == "standard"
    chain = _chain(rows, conv, tool)
    before, _ = _frames(chain, np.asarray(q) + chain[2])
    start, end, axis = before[k - 1][..., :3, 3], before[k][..., :3, 3], before[k - 1][..., :3, 2]
    x = (end - start) / np.linalg.norm(end - start, axis=-1)[..., None]
    z0 = np.cross(x, axis)
    assert (np.linalg.norm(z0, axis=-1) > 0.5).all()  # segments 2 and 3 cross their joint's axis
    z0 /= np.linalg.norm(z0, axis=-1)[..., None]
    y0 = np.cross(z0, x)
    c, s = math.cos(math.radians(roll_deg)), math.sin(math.radians(roll_deg))
    frames = np.tile(np.eye(4), x.shape[:-1] + (1, 1))
    frames[..., :3, 0], frames[..., :3, 1], frames[..., :3, 2] = x, c * y0 + s * z0, c * z0 - s * y0
    point = start + a * (end - start)
    frames[..., :3, 3] = point
    return frames, np.linalg.norm(np.cross(point - start, axis), axis=-1) <= 1e-12


DELTA = 0.8  # robot 2's base distance in the pose-failure checks


def targets(name1, n):
    """n target frames of a built-in pose arm, the same in every run (a seed from its name)."""
    rng = np.random.default_rng(zlib.crc32(name1.encode()))
    return random_targets(*arm(name1)[1:], n, rng)[0]


def base2(delta, yaw_deg):
    """Robot 2's base Tx(δ)·Rz(ψ)."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return np.array([[c, -s, 0, delta], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


# ---- the built-in pose arms' closed forms and the flags that explain a mismatch ----
UR = {
    "ur5-pose": (0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823),
    "ur10-pose": (0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922),
}
NEAR_SINGULAR = 1e-5  # smallest singular value of the 6x6 Jacobian at an oracle solution
NEAR_LIMIT = 1e-7  # radians from a joint limit


def pose_rows(T: np.ndarray) -> np.ndarray:
    """(T, 7) rows from 4x4 frames, by scipy's quaternion (not coopws's)."""
    quat = Rotation.from_matrix(T[:, :3, :3]).as_quat()
    return np.hstack([T[:, :3, 3], quat[:, [3, 0, 1, 2]]])


def limit_distance(q: np.ndarray, rows) -> float:
    """Radians from the nearest joint limit over every 2π representative of solutions q (k, 6)."""
    best = math.inf
    for sol in np.atleast_2d(q):
        for qj, r in zip(sol, rows):
            for bound in (math.radians(r["min_deg"]), math.radians(r["max_deg"])):
                d = (bound - qj) % (2 * math.pi)
                best = min(best, d, 2 * math.pi - d)
    return best


def oracle_solutions(name, rows, conv, tool, T):
    """The closed-form solutions of a built-in pose arm at frames T: Hawkins' for the UR arms,
    Pieper's for the spherical wrists."""
    if name in UR:
        return ur_ik(*UR[name], T)
    return spherical_wrist_ik(rows, conv, tool, T)


def flagged_counts(name, frames):
    """(N,) in-limit solution counts of a built-in pose arm at frames (N, 4, 4) by its closed form,
    and (N,) bool: a solution there is near a singular configuration or a joint limit (where a
    count may differ)."""
    rows, conv, tool = load_arm(BUILTIN_ROBOTS / f"{name}.toml")
    counts, flags = np.zeros(len(frames), dtype=int), np.zeros(len(frames), dtype=bool)
    for t, T in enumerate(frames):
        q, sigma = oracle_solutions(name, rows, conv, tool, T)
        if len(q):
            counts[t] = in_limit_count(q, rows)
            flags[t] = np.min(sigma) < NEAR_SINGULAR or limit_distance(q, rows) < NEAR_LIMIT
    return counts, flags
