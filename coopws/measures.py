"""Workspace measures with standard errors, Ω_λ, its optimum and the statistically tied cells.

Pure functions over per-sample arrays. Every estimate is |S| · mean(values); its standard
error is |S| · std/√N for Monte Carlo, and the spread of the replicate means for scrambled
Sobol (R randomised replicates). The same samples serve every (δ, a, segment) cell, so
differences between cells are paired and precise.
"""
from __future__ import annotations

import numpy as np


def estimate(values: np.ndarray, volume: float, replicate: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(value, se) of |S|·E[values] over axis 0; ``replicate`` (N,) labels Sobol replicates."""
    values = np.asarray(values, dtype=np.float64)
    n = values.shape[0]
    if replicate is None:
        mean = values.mean(axis=0)
        se = values.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else np.full_like(mean, np.inf)
        return volume * mean, volume * se
    labels = np.unique(replicate)
    means = np.stack([values[replicate == r].mean(axis=0) for r in labels])
    se = means.std(axis=0, ddof=1) / np.sqrt(labels.size) if labels.size > 1 else np.full_like(means[0], np.inf)
    return volume * means.mean(axis=0), volume * se


def wcap_values(m1: np.ndarray, m2: np.ndarray) -> dict[str, np.ndarray]:
    """Per-sample integrands of |W∩| (m1 on W1 ∩ W2), its area and ∫ min(m1, m2); m2 (N, ...)."""
    m1b = m1.reshape(m1.shape + (1,) * (m2.ndim - 1))
    both = (m1b > 0) & (m2 > 0)
    return {"wcap": np.where(both, m1b, 0), "wcap_area": both.astype(np.int64), "wcap_min": np.minimum(m1b, m2)}


def omega_values(lam: float, wf: np.ndarray, m1: np.ndarray, wcap: np.ndarray) -> np.ndarray:
    """Per-sample Ω_λ integrand: (1 - λ) m_f + λ (m1 - m1·[in W∩]), broadcast over the cells.

    ``wf`` (N, D, A, ...) over δ then a; ``wcap`` (N, D) per δ.
    """
    extra = wf.ndim - 2
    m1b = m1.reshape((-1,) + (1,) * (wf.ndim - 1))
    capb = wcap.reshape(wcap.shape + (1,) * extra)
    return (1.0 - lam) * wf + lam * (m1b - capb)


def optimum_and_ties(omega_samples: np.ndarray, volume: float, replicate: np.ndarray | None = None):
    """Best cell of Ω (over all axes after the first) and the cells tied with it.

    Returns (value, se, flat index of the best cell, tied mask, paired-difference se).
    Tied: the paired (same-sample) difference to the best cell is within 2 SE.
    """
    N = omega_samples.shape[0]
    flat = omega_samples.reshape(N, -1)
    value, se = estimate(flat, volume, replicate)
    best = int(np.argmax(value))
    diff_value, diff_se = estimate(flat[:, best : best + 1] - flat, volume, replicate)
    tied = diff_value <= 2.0 * diff_se  # "<=": identical cells (difference and its SE 0) are tied
    tied[best] = True
    shape = omega_samples.shape[1:]
    return value.reshape(shape), se.reshape(shape), best, tied.reshape(shape), diff_se.reshape(shape)


def convergence(m1: np.ndarray, volume: float, replicate: np.ndarray | None = None, points: int = 12):
    """|W1| with its SE using the first n samples (of each replicate), n = 10^2 … N (log-spaced)."""
    if replicate is None:
        N = m1.shape[0]
        ns = np.unique(np.round(np.logspace(2, np.log10(N), points)).astype(int)) if N > 100 else np.array([N])
        rows = [(n, *estimate(m1[:n], volume)) for n in ns]
    else:
        labels = np.unique(replicate)
        per = min(int(np.count_nonzero(replicate == r)) for r in labels)
        ns = np.unique(np.round(np.logspace(np.log10(min(100, per)), np.log10(per), points)).astype(int))
        rows = []
        for n in ns:
            take = np.concatenate([np.flatnonzero(replicate == r)[:n] for r in labels])
            rows.append((n * labels.size, *estimate(m1[take], volume, replicate[take])))
    return np.array([r[0] for r in rows]), np.array([float(r[1]) for r in rows]), np.array([float(r[2]) for r in rows])
