"""Ω_λ over a grasp grid and the comparison of helper arms (README, Conventions: "Measures").

Pure statistics over per-sample counts, beside ``measures`` (which they build on): for one count
(m_f or n_pairs), segment and helper, Ω_λ on the (ψ, δ, a) grid (a pose study's: (ψ, δ, a, φ))
with its optimum and the cells tied with it; and, across helpers, the rank of each helper's optimum
on the same samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .measures import OmegaCells, estimate


@dataclass(frozen=True)
class OmegaGrid:
    """Ω_λ on a (Y, D, A[, P]) grid of (ψ, δ, a[, φ]) cells for one λ.

    ``value``, ``se``, ``diff_se`` (Y, D, A[, P]): the estimate, its standard error and the
    standard error of the paired difference to the optimum (all in the units of |S|, e.g. m² or
    m³); ``tied`` (same shape) bool: within 2 SE of the optimum; ``best``: the optimum's index;
    ``at_best`` (N,): the per-sample integrand of Ω at the optimum (to rank helpers on the same
    samples).
    """

    lam: float
    value: np.ndarray
    se: np.ndarray
    tied: np.ndarray
    diff_se: np.ndarray
    best: tuple[int, ...]
    at_best: np.ndarray


def omega_grids(
    counts: np.ndarray,
    gap: np.ndarray,
    lams,
    volume: float,
    replicate: np.ndarray | None = None,
    feasible: np.ndarray | None = None,
) -> list[OmegaGrid]:
    """Ω_λ for every λ of ``lams`` from ``counts`` (N, Y, D, *cells) (m_f or n_pairs per sample
    and cell: cells (A,) of a, or (A, P) of a and the socket roll φ) and ``gap`` (N, Y, D) (m1
    outside W∩ per sample and (ψ, δ)); ``replicate`` (N,) labels Sobol replicates (None: Monte
    Carlo); ``feasible`` (Y, D, *cells) bool: the cells the optimum and its ties are taken among
    (default: all)."""
    n, Y, D = counts.shape[:3]
    shape = counts.shape[1:]
    # the cells of one (ψ, δ) row share its gap: (a[, φ]) flattened within the row
    cells = OmegaCells(counts.reshape(n, Y * D, -1), gap.reshape(-1, Y * D), volume, replicate)
    flat = None if feasible is None else np.asarray(feasible, dtype=bool).ravel()
    grids = []
    for lam in lams:
        value, se, best, tied, dse = cells.optimum(lam, flat)
        value, se, tied, dse = (x.reshape(shape) for x in (value, se, tied, dse))
        at = tuple(int(i) for i in np.unravel_index(best, shape))
        at_best = (1.0 - lam) * counts[(slice(None), *at)] + lam * gap[:, at[0], at[1]]
        grids.append(OmegaGrid(lam, value, se, tied, dse, at, at_best))
    return grids


def rank_helpers(
    at_best: np.ndarray, volume: float, replicate: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Rank (1 = best) of each helper's optimum Ω from ``at_best`` (N, H), and whether it is tied
    with the best helper's (H,) bool: the paired difference on the same samples is within 2 SE, as
    for the cells tied with an optimum."""
    value, _ = estimate(at_best, volume, replicate)
    order = np.argsort(-value, kind="stable")
    rank = np.empty(value.size, dtype=np.int64)
    rank[order] = np.arange(1, value.size + 1)
    diff, diff_se = estimate(at_best[:, order[:1]] - at_best, volume, replicate)
    return rank, diff <= 2.0 * diff_se
