"""The closed forms of ``tests/oracle_pose.py`` over N poses at once (numpy arrays, no Python loop
per pose), for the pose-failure oracle at the issue's scale (10^5 robot-2 solves). Like it,
nothing here imports coopws: the DH chains, forward kinematics, Jacobian and socket are
``oracle_pose``'s (vectorised there already); the closed forms are re-written over arrays.

- ``ur_ik_batch``: Hawkins' 8 candidates per pose (θ1, θ5 and θ3 two each).
- ``spherical_wrist_ik_batch``: Pieper's decoupling: θ3 from the eliminated trigonometric
  polynomial (its 64 samples per pose are pose-independent sums minus |p|² and p_z, the roots by
  batched companion eigenvalues), θ2 and θ1, a batched Newton on the wrist centre, the wrist
  angles from R_36 (two).
- ``_finish``: as ``oracle_pose._finish``: each candidate polished by Gauss-Newton (only those not
  already within 1e-12: the closed forms are exact to rounding), kept at pose residual ≤ 1e-9,
  wrapped, deduplicated per pose in candidate order.

Solutions come as (q (N, K, 6), keep (N, K) bool). ``composed_counts`` is the composition of the
tests (robot-1 IK, the socket, robot-2 IK) over every pose of one case.
"""

from __future__ import annotations

import math

import numpy as np

from .oracle_pose import (
    FLIP,
    RESIDUAL_TOL,
    TWO_PI,
    UR,
    _rx,
    _rz,
    base2,
    dh_fk,
    geometric_jacobian,
    sockets,
    ur_rows,
    wrap,
    wrist_geometry,
)

POLISHED = 1e-12  # a candidate already this close needs no Gauss-Newton step


def _inverse(T):
    """Inverse of rigid transforms (..., 4, 4)."""
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3], out[..., 3, 3] = Rt, 1.0
    out[..., :3, 3] = -(Rt @ T[..., :3, 3, None])[..., 0]
    return out


def _errors(T, target):
    """(..., 6) position error and rotation vector moving T onto target, and the residual
    max(|Δp|, angle): ``oracle_pose.pose_error`` over arrays (the angle by atan2, exact near 0)."""
    dp = target[..., :3, 3] - T[..., :3, 3]
    R = target[..., :3, :3] @ np.swapaxes(T[..., :3, :3], -1, -2)
    w = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1
    )
    sin = 0.5 * np.linalg.norm(w, axis=-1)
    angle = np.arctan2(sin, 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0))
    scale = np.where(sin > 1e-300, angle / np.maximum(2.0 * sin, 1e-300), 0.5)
    res = np.maximum(np.linalg.norm(dp, axis=-1), angle)
    return np.concatenate([dp, scale[..., None] * w], axis=-1), res


def _polish(rows, conv, tool, q, target, iterations=30):
    """``oracle_pose.polish`` over candidates (M, 6) at frames (M, 4, 4): (best q, residual)."""
    best_q = q.copy()
    _, best_r = _errors(dh_fk(rows, q, conv, tool), target)
    live = best_r > POLISHED
    for _ in range(iterations):
        if not live.any():
            break
        idx = np.flatnonzero(live)
        e, _ = _errors(dh_fk(rows, q[idx], conv, tool), target[idx])
        J = geometric_jacobian(rows, conv, tool, q[idx])
        dq = (np.linalg.pinv(J, rcond=1e-12) @ e[..., None])[..., 0]
        step = np.linalg.norm(dq, axis=-1)
        dq *= np.minimum(1.0, 0.5 / np.maximum(step, 1e-300))[:, None]
        q[idx] += dq
        _, r = _errors(dh_fk(rows, q[idx], conv, tool), target[idx])
        better = r < best_r[idx]
        best_q[idx[better]], best_r[idx[better]] = q[idx[better]], r[better]
        # stop where converged, or diverging from a close point (as the loop does)
        live[idx] = (best_r[idx] >= 1e-14) & ~((r > 10 * best_r[idx]) & (best_r[idx] < 1e-6))
    return best_q, best_r


def _dedupe(q, keep, tol):
    """Per pose, drop a kept candidate within ``tol`` (max wrapped joint difference) of an
    earlier kept one."""
    K = q.shape[1]
    out = keep.copy()
    for k in range(1, K):
        d = np.abs(wrap(q[:, :k] - q[:, k : k + 1])).max(axis=-1)  # (N, k)
        out[:, k] &= ~((d <= tol) & out[:, :k]).any(axis=1)
    return out


def _finish(rows, conv, tool, cand, valid, T):
    """Candidates (N, K, 6) with their mask: polished, residual ≤ 1e-9, wrapped, deduplicated."""
    N, K, _ = cand.shape
    q = np.where(valid[..., None], cand, 0.0)
    valid = valid & np.isfinite(q).all(axis=-1)
    flat = np.flatnonzero(valid)
    targets = np.broadcast_to(T[:, None], (N, K, 4, 4)).reshape(-1, 4, 4)[flat]
    polished, res = _polish(rows, conv, tool, q.reshape(-1, 6)[flat], targets)
    out = np.zeros((N * K, 6))
    out[flat] = wrap(polished)
    kept = np.zeros(N * K, dtype=bool)
    kept[flat] = res <= RESIDUAL_TOL
    out, kept = out.reshape(N, K, 6), kept.reshape(N, K)
    return out, _dedupe(out, kept, 1e-6)


def _dh(alpha, d, theta):
    """Standard DH transforms Rz(θ) Tz(d) Rx(α) (a = 0) for an array θ."""
    out = _rz(theta) @ _rx(alpha)
    out[..., 2, 3] = d
    return out


def ur_ik_batch(d1, a2, a3, d4, d5, d6, T):
    """Every real solution of a UR arm at frames T (N, 4, 4): (q (N, 8, 6), keep (N, 8))."""
    h = math.pi / 2
    p05 = (T @ np.array([0.0, 0.0, -d6, 1.0]))[:, :3]
    r = np.hypot(p05[:, 0], p05[:, 1])
    ok = r >= abs(d4) - 1e-12
    psi = np.arctan2(p05[:, 1], p05[:, 0])
    phi = np.arccos(np.minimum(1.0, d4 / np.maximum(r, 1e-300)))
    t1 = np.stack([psi + phi + h, psi - phi + h], -1)[:, :, None, None]  # (N, 2, 1, 1)
    s1, c1 = np.sin(t1), np.cos(t1)
    px, py = T[:, 0, 3, None, None, None], T[:, 1, 3, None, None, None]
    c5 = (px * s1 - py * c1 - d4) / d6
    ok = ok[:, None, None, None] & (np.abs(c5) <= 1.0 + 1e-9)
    a5 = np.arccos(np.clip(c5, -1.0, 1.0))
    t5 = np.concatenate([a5, -a5], axis=2)  # (N, 2, 2, 1)
    s5 = np.sin(t5)
    X, Y = T[:, None, None, None, :3, 0], T[:, None, None, None, :3, 1]
    w = np.stack(np.broadcast_arrays(s1, -c1, np.zeros_like(s1)), -1)  # z1 in the base
    safe = np.where(np.abs(s5) < 1e-12, 1.0, s5)
    t6 = np.where(
        np.abs(s5) < 1e-12, 0.0, np.arctan2(-(Y * w).sum(-1) / safe, (X * w).sum(-1) / safe)
    )  # wrist singular: θ6 free, polish decides
    t1b = np.broadcast_to(t1, t5.shape)
    T14 = (
        _inverse(_dh(h, d1, t1b))
        @ T[:, None, None, None]
        @ _inverse(_dh(-h, d5, t5) @ _dh(0.0, d6, t6))
    )
    qx, qy = T14[..., 0, 3], T14[..., 1, 3]
    c3 = (qx * qx + qy * qy - a2 * a2 - a3 * a3) / (2 * a2 * a3)
    ok = ok & (np.abs(c3) <= 1.0 + 1e-9)
    a3ang = np.arccos(np.clip(c3, -1.0, 1.0))
    R = T14[..., :3, :3] @ _rx(-h)[:3, :3]
    t234 = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    t3 = np.concatenate([a3ang, -a3ang], axis=3)  # (N, 2, 2, 2): the loop's order
    t2 = np.arctan2(qy, qx) - np.arctan2(a3 * np.sin(t3), a2 + a3 * np.cos(t3))
    t1, t5, t6 = (np.broadcast_to(x, t3.shape) for x in (t1, t5, t6))
    cand = np.stack([t1, t2, t3, t234 - t2 - t3, t5, t6], -1).reshape(-1, 8, 6)
    valid = np.broadcast_to(ok, t3.shape).reshape(-1, 8)
    return _finish(ur_rows(d1, a2, a3, d4, d5, d6), "standard", None, cand, valid, T)


def _lin_trig(A, B, C):
    """θ with A cos θ + B sin θ + C = 0: (..., 2) values and their mask (``_solve_lin_trig``)."""
    n = np.hypot(A, B)
    x = -C / np.maximum(n, 1e-300)
    ok = (n >= 1e-14) & (np.abs(x) <= 1.0 + 1e-6)
    base, da = np.arctan2(B, A), np.arccos(np.clip(x, -1.0, 1.0))
    return np.stack([base + da, base - da], -1), np.stack([ok, ok], -1)


def _abc(f):
    """(A, B, C) of f(θ) = A cos θ + B sin θ + C from f at 0, π and π/2 (``oracle_pose._abc``)."""
    f0, fpi, fh = f(0.0), f(math.pi), f(math.pi / 2)
    C = 0.5 * (f0 + fpi)
    return 0.5 * (f0 - fpi), fh - C, C


def _trig_roots(values, degree=4):
    """Real roots (N, 2·degree) of trigonometric polynomials known by samples (N, S), with their
    mask: ``oracle_pose._trig_roots`` with the companion eigenvalues batched (its rare trimmed
    polynomials, a leading coefficient below 1e-13, by np.roots one by one)."""
    N, S = values.shape
    c = np.fft.fft(values, axis=1) / S
    coeff = c[:, [k % S for k in range(-degree, degree + 1)]]
    coeff = coeff / np.abs(coeff).max(axis=1, keepdims=True)
    poly = coeff[:, ::-1]
    roots = np.full((N, 2 * degree), np.nan + 0j)
    full = np.abs(poly[:, 0]) >= 1e-13
    companion = np.zeros((int(full.sum()), 2 * degree, 2 * degree), dtype=complex)
    companion[:, 0, :] = -poly[full, 1:] / poly[full, :1]
    companion[:, np.arange(1, 2 * degree), np.arange(2 * degree - 1)] = 1.0
    roots[full] = np.linalg.eigvals(companion)
    for i in np.flatnonzero(~full):
        p = poly[i]
        while len(p) > 1 and abs(p[0]) < 1e-13:
            p = p[1:]
        found = np.roots(p) if len(p) > 1 else np.zeros(0)
        roots[i, : found.size] = found
    ok = np.abs(np.abs(roots) - 1.0) < 1e-3
    return np.angle(np.where(ok, roots, 1.0)), ok


def spherical_wrist_ik_batch(rows, conv, tool, T):
    """Every real solution of a 6R arm with a spherical wrist at frames T (N, 4, 4):
    (q (N, K, 6), keep (N, K))."""
    (base, after, offsets), c_tool, c_f4 = wrist_geometry(rows, conv, tool)
    p1 = (np.linalg.inv(base) @ (T @ np.append(c_tool, 1.0))[..., None])[:, :3, 0]  # (N, 3)
    C1, C2, C3 = after[0], after[1], after[2]

    def u_of(t2, t3):
        return (C1 @ _rz(t2) @ C2 @ _rz(t3) @ C3 @ c_f4)[..., :3]

    def abc(t3):  # |u|² and u_z as A c2 + B s2 + C at θ3: pose-independent
        sq = _abc(lambda t2: (u_of(np.full_like(t3, t2), t3) ** 2).sum(-1))
        uz = _abc(lambda t2: u_of(np.full_like(t3, t2), t3)[..., 2])
        return sq, uz

    pp, pz = (p1**2).sum(-1), p1[:, 2]
    samples = np.arange(64) * TWO_PI / 64
    (A1, B1, k1), (A2, B2, k2) = abc(samples)
    K1, K2 = k1 - pp[:, None], k2 - pz[:, None]  # (N, 64)
    eliminated = (B1 * K2 - B2 * K1) ** 2 + (A1 * K2 - A2 * K1) ** 2 - (A1 * B2 - A2 * B1) ** 2
    t3, ok3 = _trig_roots(eliminated)  # (N, 8)
    (A1, B1, k1), (A2, B2, k2) = abc(t3)
    K1, K2 = k1 - pp[:, None], k2 - pz[:, None]
    first, ok_a = _lin_trig(A1, B1, K1)
    second, ok_b = _lin_trig(A2, B2, K2)
    det = A1 * B2 - A2 * B1
    safe = np.where(np.abs(det) > 1e-12, det, 1.0)
    both = np.arctan2((-A1 * K2 + A2 * K1) / safe, (-K1 * B2 + K2 * B1) / safe)
    t2 = np.concatenate([first, second, both[..., None]], -1)  # (N, 8, 5)
    ok = ok3[..., None] & np.concatenate([ok_a, ok_b, (np.abs(det) > 1e-12)[..., None]], -1)
    t3 = np.broadcast_to(t3[..., None], t2.shape)
    u = u_of(t2, t3)
    P = p1[:, None, None]
    t = np.stack([np.arctan2(P[..., 1], P[..., 0]) - np.arctan2(u[..., 1], u[..., 0]), t2, t3], -1)
    t = t.reshape(t.shape[0], -1, 3)
    P = p1[:, None]

    def pos_res(t, P):  # the wrist centre's error of arm angles t (..., 3)
        centre = np.concatenate([u_of(t[..., 1], t[..., 2]), np.ones(t.shape[:-1] + (1,))], -1)
        return (_rz(t[..., 0]) @ centre[..., None])[..., :3, 0] - P

    ok = ok.reshape(t.shape[:2])
    t, P = t[ok], np.broadcast_to(P, ok.shape + (3,))[ok]  # the candidates, flat
    live = np.ones(t.shape[0], dtype=bool)
    for _ in range(20):  # Newton on the 3 position equations
        idx = np.flatnonzero(live)
        e = pos_res(t[idx], P[idx])
        live[idx] = np.linalg.norm(e, axis=-1) >= 1e-15
        idx, e = idx[live[idx]], e[live[idx]]
        if not idx.size:
            break
        J = np.stack(
            [
                (pos_res(t[idx] + dt, P[idx]) - pos_res(t[idx] - dt, P[idx])) / 2e-7
                for dt in 1e-7 * np.eye(3)
            ],
            -1,
        )
        t[idx] -= (np.linalg.pinv(J, rcond=1e-12) @ e[..., None])[..., 0]
    close = np.linalg.norm(pos_res(t, P), axis=-1) < 1e-7
    arms = np.zeros(ok.shape + (3,))
    arms[ok] = t
    ok[ok] = close
    t = wrap(np.where(ok[..., None], arms, 0.0))
    ok = _dedupe(t, ok, 1e-7)

    # the wrist: M = Rz(θ4) K4 Rz(θ5) K5 Rz(θ6) from R_36
    F4 = base @ _rz(t[..., 0]) @ C1 @ _rz(t[..., 1]) @ C2 @ _rz(t[..., 2]) @ C3
    K4, K5, K6 = after[3][:3, :3], after[4][:3, :3], after[5][:3, :3]
    M = np.swapaxes(F4[..., :3, :3], -1, -2) @ T[:, None, :3, :3] @ K6.T
    v, w, zz = M[..., 2], K5[:, 2], K4.T[:, 2]
    A, B, C = _abc(lambda t5: float(zz @ (_rz(t5)[:3, :3] @ w)))
    t5, ok5 = _lin_trig(np.full(v.shape[:-1], A), np.full(v.shape[:-1], B), C - v[..., 2])
    y = K4 @ _rz(t5)[..., :3, :3] @ w  # (N, K, 2, 3)
    flat = np.hypot(y[..., 0], y[..., 1]) < 1e-12
    vv = v[..., None, :]
    t4 = np.where(flat, 0.0, np.arctan2(vv[..., 1], vv[..., 0]) - np.arctan2(y[..., 1], y[..., 0]))
    Nm = (
        np.swapaxes(_rz(t4)[..., :3, :3] @ K4 @ _rz(t5)[..., :3, :3] @ K5, -1, -2)
        @ M[..., None, :, :]
    )
    t6 = np.arctan2(Nm[..., 1, 0], Nm[..., 0, 0])
    arm = np.broadcast_to(t[..., None, :], t5.shape + (3,))
    cand = np.concatenate([arm, np.stack([t4, t5, t6], -1)], -1) - offsets
    valid = ok[..., None] & ok5
    N = T.shape[0]
    return _finish(rows, conv, tool, cand.reshape(N, -1, 6), valid.reshape(N, -1), T)


def solutions_batch(arm, T):
    """Every real solution of a built-in pose arm (name, rows, convention, tool) at frames T."""
    name, rows, conv, tool = arm
    if name in UR:
        return ur_ik_batch(*UR[name], T)
    return spherical_wrist_ik_batch(rows, conv, tool, T)


def in_limit_counts(q, rows):
    """Per solution (..., 6): Π over joints of #{k : q_j + 2πk ∈ [min_j, max_j]}."""
    lo = np.radians([r["min_deg"] for r in rows])
    hi = np.radians([r["max_deg"] for r in rows])
    kmin = np.ceil((lo - q - 1e-12) / TWO_PI)
    kmax = np.floor((hi - q + 1e-12) / TWO_PI)
    return np.maximum(0, kmax - kmin + 1).prod(axis=-1).astype(np.int64)


def composed_counts(arm1, arm2, solutions1, case, delta):
    """(m_f, n_pairs) per pose (N,) of one case (segment, a, roll φ, ψ): robot 1's solutions
    (q (N, K, 6), keep), the socket of every in-limit one off the failed joint's axis, robot 2's
    closed-form IK at the mated socket frame in its base Tx(δ)·Rz(ψ)."""
    q1, keep1 = solutions1
    segment, a, roll, yaw = case
    pose, k = np.nonzero(keep1)
    q = q1[pose, k]
    w1 = in_limit_counts(q, arm1[1])
    frames, nothing = sockets(arm1, q, int(segment), a, roll)
    held = (w1 > 0) & ~nothing
    targets = _inverse(base2(delta, yaw)) @ frames[held] @ FLIP
    q2, keep2 = solutions_batch(arm2, targets)
    m2 = np.where(keep2, in_limit_counts(q2, arm2[1]), 0).sum(axis=1)
    m_f, n_pairs = np.zeros(q1.shape[0], dtype=np.int64), np.zeros(q1.shape[0], dtype=np.int64)
    np.add.at(m_f, pose[held], w1[held] * (m2 >= 1))
    np.add.at(n_pairs, pose[held], w1[held] * m2)
    return m_f, n_pairs
