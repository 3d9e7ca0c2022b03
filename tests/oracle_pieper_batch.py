"""``oracle_pieper.ik3`` over N targets at once (numpy arrays, no Python loop per target), for the
helper studies' compositions (10^5 robot-2 solves). Like it, nothing here imports coopws; the
frames are re-written over arrays and the reduction is the same: the polynomial in u (θ3 = φ +
2·atan(u)) from the same coefficients, its roots as batched companion eigenvalues sorted as
``numpy.polynomial`` sorts them, θ2 and θ1 from each root, Newton polish, residual ≤ 1e-9,
deduplication in candidate order, and the same flags. Targets whose leading coefficient (nearly)
vanishes, where the degree drops, go to the loop oracle.

``composed_counts`` is the helper composition of ``support`` (robot-1 IK → grasp → robot-2 IK)
over many cells and targets, with every robot-2 solve in one batch.
"""

from __future__ import annotations

import math

import numpy as np

from . import oracle_pieper as loop
from .oracle_pieper import REAL_ROOT

TWO_PI = 2 * np.pi


def _mul(p, q):
    """Product of polynomials given as coefficient arrays (..., n) and (..., k), lowest first."""
    p, q = np.broadcast_arrays(p[..., :, None], q[..., None, :])
    n, k = p.shape[-2], q.shape[-1]
    out = np.zeros(p.shape[:-2] + (n + k - 1,))
    for i in range(n):
        out[..., i : i + k] += p[..., i, :] * q[..., i, :]
    return out


def _add(*polys):
    width = max(p.shape[-1] for p in polys)
    shape = np.broadcast_shapes(*(p.shape[:-1] for p in polys)) + (width,)
    out = np.zeros(shape)
    for p in polys:
        out[..., : p.shape[-1]] += p
    return out


def _value(poly, u):
    """Horner: ``poly`` (n,) or (N, n) at u (N, K)."""
    poly = poly if poly.ndim == 2 else poly[None, :]
    out = np.zeros(u.shape)
    for c in range(poly.shape[-1] - 1, -1, -1):
        out = out * u + poly[:, c, None]
    return out


def _frame(alpha, a, theta, d):
    """Rx(α) Tx(a) Rz(θ) Tz(d) for θ of shape (M,)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    c, s = np.cos(theta), np.sin(theta)
    T = np.zeros(theta.shape + (4, 4))
    T[:, 0, 0], T[:, 0, 1], T[:, 0, 3] = c, -s, a
    T[:, 1, 0], T[:, 1, 1], T[:, 1, 2], T[:, 1, 3] = ca * s, ca * c, -sa, -sa * d
    T[:, 2, 0], T[:, 2, 1], T[:, 2, 2], T[:, 2, 3] = sa * s, sa * c, ca, ca * d
    T[:, 3, 3] = 1.0
    return T


def frames(arm, q):
    """Craig's frames 1..3 and the tool frame at joint angles q (M, 3), each (M, 4, 4)."""
    out, T = [], np.broadcast_to(np.eye(4), (len(q), 4, 4))
    for k, (alpha, a, d, offset, _, _) in enumerate(arm["rows"]):
        T = T @ _frame(math.radians(alpha), a, q[:, k] + math.radians(offset), d)
        out.append(T)
    alpha, a, d, theta = arm["tool"]
    out.append(T @ _frame(math.radians(alpha), a, np.full(len(q), math.radians(theta)), d))
    return out


def fk(arm, q):
    return frames(arm, q)[-1][:, :3, 3]


def jacobian(arm, q):
    fs = frames(arm, q)
    p = fs[-1][:, :3, 3]
    return np.stack([np.cross(f[:, :3, 2], p - f[:, :3, 3]) for f in fs[:3]], axis=2)


def representatives(q, limits_deg):
    """How many q_j + 2πk lie in every joint's [min, max], for q (..., 3)."""
    lo, hi = np.radians(np.asarray(limits_deg, dtype=float)).T
    per_joint = np.floor((hi - q) / TWO_PI) - np.ceil((lo - q) / TWO_PI) + 1
    return np.prod(np.maximum(per_joint, 0), axis=-1).astype(int)


def limit_distance(q, limits_deg):
    lo, hi = np.radians(np.asarray(limits_deg, dtype=float)).T
    gaps = [np.abs(np.angle(np.exp(1j * (q - bound)))) for bound in (lo, hi)]
    return np.minimum(*gaps).min(axis=-1)


def _polish(arm, q, target, iters=8):
    """Newton on the position, per candidate only while its residual is ≥ 1e-14 (as the loop)."""
    for _ in range(iters):
        r = fk(arm, q) - target
        busy = np.abs(r).max(axis=1) >= 1e-14
        if not busy.any():
            break
        q = q.copy()
        step = np.linalg.pinv(jacobian(arm, q[busy])) @ r[busy][:, :, None]
        q[busy] -= step[:, :, 0]
    return q, np.abs(fk(arm, q) - target).max(axis=1)


def _roots(poly):
    """Roots of each row of ``poly`` (N, n + 1), lowest coefficient first, as companion eigenvalues,
    sorted as ``numpy.polynomial`` sorts them."""
    n = poly.shape[1] - 1
    companion = np.zeros((len(poly), n, n))
    companion[:, 1:, :-1] = np.eye(n - 1)
    companion[:, :, -1] = -poly[:, :-1] / poly[:, -1:]
    return np.sort(np.linalg.eigvals(companion), axis=1)


def ik3(arm, targets, phi=0.7318):
    """Every real solution at each target: q (N, K, 3), keep (N, K), m (N,) and whether a flag
    (close roots, near a limit, singular) explains a mismatch (N,)."""
    targets = np.asarray(targets, dtype=float)
    (al0, a0, d1, off1, *_), (al1, a1, d2, off2, *_), (al2, a2, d3, off3, *_) = arm["rows"]
    al1, al2 = math.radians(al1), math.radians(al2)
    ca0, sa0 = math.cos(math.radians(al0)), math.sin(math.radians(al0))
    shifted = targets - np.array([a0, 0.0, 0.0])
    x, y, z = (
        shifted[:, 0],
        ca0 * shifted[:, 1] + sa0 * shifted[:, 2],
        -sa0 * shifted[:, 1] + ca0 * shifted[:, 2],
    )
    R, Z = x * x + y * y + (z - d1) ** 2, z - d1
    t_al, t_a, t_d, _ = arm["tool"]
    w = np.array(
        [t_a, -math.sin(math.radians(t_al)) * t_d, math.cos(math.radians(t_al)) * t_d + d3]
    )
    cph, sph = math.cos(phi), math.sin(phi)
    C, S, D = np.array([cph, -2 * sph, -cph]), np.array([sph, 2 * cph, -sph]), np.array([1.0, 0, 1])
    sa1, ca1, sa2, ca2 = math.sin(al1), math.cos(al1), math.sin(al2), math.cos(al2)
    f1 = a2 * D + w[0] * C - w[1] * S
    f2 = ca2 * (w[0] * S + w[1] * C) - sa2 * w[2] * D
    f3 = sa2 * (w[0] * S + w[1] * C) + ca2 * w[2] * D
    norm_f = (a2 * a2 + w @ w) * D + 2 * a2 * (w[0] * C - w[1] * S)
    A = (R - a1 * a1 - d2 * d2)[:, None] * D - norm_f - 2 * d2 * f3
    B = Z[:, None] * D - ca1 * (f3 + d2 * D)
    general = abs(a1) > 1e-12 and abs(sa1) > 1e-12
    if general:
        poly = _add(
            _mul(A, A) / (4 * a1 * a1), _mul(B, B) / (sa1 * sa1), -(_mul(norm_f, D) - _mul(f3, f3))
        )
    else:
        poly = A if abs(a1) <= 1e-12 else B
    dropped = np.abs(poly[:, -1]) <= 1e-9 * np.abs(poly).max(axis=1)
    poly[dropped, -1] = 1.0  # those targets are the loop's
    roots = _roots(poly)
    i, j = np.triu_indices(roots.shape[1], 1)
    gaps = np.abs(roots[:, i] - roots[:, j]) / np.maximum(1.0, np.abs(roots[:, i]))
    close = gaps.min(axis=1) < 1e-6 if len(i) else np.zeros(len(targets), bool)
    real = np.abs(roots.imag) <= REAL_ROOT * np.maximum(1.0, np.abs(roots))
    u = roots.real
    th3 = phi + 2 * np.arctan(u)
    Dv = _value(D, u)
    F1, F2, F3 = (_value(f, u) / Dv for f in (f1, f2, f3))
    rho2 = F1 * F1 + F2 * F2
    real &= rho2 >= 1e-24
    Av, Bv = _value(A, u) / Dv, _value(B, u) / Dv
    if general:
        choices = [(Av / (2 * a1), Bv / sa1, real)]
    else:
        value = Bv / sa1 if abs(a1) <= 1e-12 else Av / (2 * a1)
        rest = rho2 - value * value
        other = np.sqrt(np.maximum(rest, 0.0))
        ok = real & (rest >= 0)
        pairs = (
            [(other, value), (-other, value)]
            if abs(a1) <= 1e-12
            else [(value, other), (value, -other)]
        )
        choices = [(al, be, ok) for al, be in pairs]
    # candidates in the loop's order: root by root, each root's choices in turn
    per_root = len(choices)
    N, K = u.shape[0], u.shape[1] * per_root
    alpha_v, beta_v, valid = (
        np.stack([c[i] for c in choices], axis=2).reshape(N, K) for i in range(3)
    )
    rep = lambda v: np.repeat(v, per_root, axis=1)  # noqa: E731
    F1, F2, F3, rho2, th3 = rep(F1), rep(F2), rep(F3), rep(rho2), rep(th3)
    with np.errstate(invalid="ignore", divide="ignore"):
        c2 = (F1 * alpha_v + F2 * beta_v) / rho2
        s2 = (F1 * beta_v - F2 * alpha_v) / rho2
    th2 = np.arctan2(s2, c2)
    h0, h1, h2 = a1 + c2 * F1 - s2 * F2, s2 * F1 + c2 * F2, F3 + d2
    th1 = np.arctan2(y, x)[:, None] - np.arctan2(ca1 * h1 - sa1 * h2, h0)
    q = np.stack([th1, th2, th3], axis=2) - np.radians([off1, off2, off3])
    valid &= np.isfinite(q).all(axis=2)
    flat = valid.reshape(-1)
    q_flat = q.reshape(-1, 3)
    polished, residual = _polish(arm, q_flat[flat], np.repeat(targets, K, axis=0)[flat])
    q_flat[flat] = polished
    flat[np.flatnonzero(flat)[residual > 1e-9]] = False
    valid = flat.reshape(N, K)
    keep = np.zeros_like(valid)
    for k in range(K):
        duplicate = np.zeros(N, bool)
        for e in range(k):
            gap = np.abs(np.angle(np.exp(1j * (q[:, k] - q[:, e])))).max(axis=1)
            duplicate |= keep[:, e] & (gap < 1e-7)
        close |= valid[:, k] & duplicate
        keep[:, k] = valid[:, k] & ~duplicate
    limits = [row[4:6] for row in arm["rows"]]
    kept = q[keep]
    near = np.zeros(keep.shape)
    near[keep] = limit_distance(kept, limits) < 1e-6
    sigma = np.linalg.svd(jacobian(arm, kept), compute_uv=False) if len(kept) else np.zeros((0, 3))
    singular = np.zeros(keep.shape)
    singular[keep] = sigma[:, -1] <= 1e-3 * sigma[:, 0]
    m = np.where(keep, representatives(q, limits), 0).sum(axis=1)
    explained = close | near.any(axis=1) | singular.any(axis=1)
    for t in np.flatnonzero(dropped):
        sols, m[t], flags = loop.ik3(arm, targets[t], phi)
        keep[t] = False
        keep[t, : len(sols)] = True
        q[t, : len(sols)] = sols
        explained[t] = any(flags.values())
    return q, keep, m, explained


def chain_points(arm, q):
    """Chain points A_1..A_4 (modified DH: each frame's origin moved back by d along its z), the
    task point and the joint axes, each (M, ·, 3)."""
    fs = frames(arm, q)
    ds = [row[2] for row in arm["rows"]] + [arm["tool"][2]]
    pts = np.stack([f[:, :3, 3] - d * f[:, :3, 2] for f, d in zip(fs, ds)], axis=1)
    axes = np.stack([f[:, :3, 2] for f in fs], axis=1)
    return pts, fs[-1][:, :3, 3], axes


def composed_counts(arm1, arm2, cells, targets):
    """m_f, n_pairs and whether a flag explains a mismatch, each (targets, cells), for cells
    (segment label, a, δ, ψ in degrees): robot 1's in-limit solutions, the grasp on the segment
    (none on the failed joint's axis), robot 2's IK at the grasp in its base frame."""
    q1, keep1, _, explained1 = ik3(arm1, targets)
    w1 = np.where(keep1, representatives(q1, [r[4:6] for r in arm1["rows"]]), 0)
    t_of, k_of = np.nonzero(w1)
    pts, ee, axes = chain_points(arm1, q1[t_of, k_of])
    T, C = len(targets), len(cells)
    explained = np.repeat(explained1[:, None], C, axis=1)
    locals_, where = [], []
    for c, (label, a, delta, yaw_deg) in enumerate(cells):
        k = 3 if label == "tool" else int(label)
        start, end = (pts[:, 3], ee) if label == "tool" else (pts[:, k - 1], pts[:, k])
        grasp = start + a * (end - start)
        off_axis = np.linalg.norm(
            np.cross(grasp - pts[:, k - 1], axes[:, k - 1]), axis=1
        ) > 1e-12 * np.maximum(1.0, np.linalg.norm(end - start, axis=1))
        psi = math.radians(yaw_deg)
        rel = grasp[off_axis] - np.array([delta, 0.0, 0.0])
        cp, sp = math.cos(psi), math.sin(psi)
        locals_.append(
            np.stack(
                [cp * rel[:, 0] + sp * rel[:, 1], -sp * rel[:, 0] + cp * rel[:, 1], rel[:, 2]],
                axis=1,
            )
        )
        where.append((np.flatnonzero(off_axis), np.full(off_axis.sum(), c)))
    held = np.concatenate([w for w, _ in where])
    cell = np.concatenate([c for _, c in where])
    _, _, m2, explained2 = ik3(arm2, np.concatenate(locals_))
    m_f, n_pairs = np.zeros((T, C), int), np.zeros((T, C), int)
    rows = t_of[held]
    np.add.at(m_f, (rows, cell), w1[t_of, k_of][held] * (m2 >= 1))
    np.add.at(n_pairs, (rows, cell), w1[t_of, k_of][held] * m2)
    np.logical_or.at(explained, (rows, cell), explained2)
    return m_f, n_pairs, explained
