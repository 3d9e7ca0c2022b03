"""Start solve: all finite nonsingular solutions at seeded random complex parameters p*.

A projective total-degree homotopy with the gamma trick (∏ deg f_i paths), or for a system with a
witness (``PolynomialSystem.witness``) its one solution at its own p*, then completeness confirmed
by monodromy loops p* -> p1 -> p2 -> p* (new solutions are added until several loops in a row find
nothing new). A system with a ``root_bound`` and a ``sample`` (the position IK) moves one sampled
configuration to p* and loops until the set reaches the bound, which proves it complete: no
total-degree run, whose kernels and tracker a first use would otherwise compile; a set that stays
below the bound (a special arm) is completed by the total-degree run. Results are cached on disk,
keyed by the system's digest and the seed.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..files import atomic_write, cache_dir, exclusive
from ..sourcedigest import source_digest
from .kernels import kernel_tier, kernels_for, tiered
from .systems import path_rows
from .tracker import ReturnCode, TrackerOptions
from .tracking import refine, track

if TYPE_CHECKING:
    from .systems import PolynomialSystem

# the code a start solve runs (besides the system itself, in its digest): a change there is a new
# solve
START_MODULES = (
    "numerics.start",
    "numerics.chains",
    "numerics.coupled_witness",
    "numerics.coupled_pose",
)  # and imports
# Most total-degree paths end at singular points at infinity: stop them early (AT_INFINITY,
# MIN_STEP at 1e-9); a lost finite solution would be found again by the monodromy loops.
TOTAL_DEGREE_OPTIONS = TrackerOptions(
    initial_step=0.02,
    max_step=0.2,
    min_step=1e-9,
    max_steps=300,
    predictor_tol=1e-3,
    corrector_tol=1e-6,
    infinity_tol=1e-5,
    cond_max=1e12,
)
# a start grown from one witness: every loop must have had the chance to permute all solutions
WITNESS_QUIET_LOOPS, WITNESS_MAX_LOOPS = 6, 200
SAMPLE_TRIES = 5  # sampled configurations to move to p* before the total-degree run takes over
LOOP_OPTIONS = TrackerOptions(
    predictor_tol=1e-6, corrector_tol=1e-8, max_step=0.1, max_steps=4000, cond_max=1e12
)
# a system with a probe keeps the best of this many points as its p*: on six random 6R arms a first
# point's paths took 18.5–23.9 steps per path, the best of six 13.6–21.0 (BENCHMARKS.md, session
# 20); on eight position arms, probed as their studies sample, 16–33 % fewer (session 21)
START_CANDIDATES, PROBE_TARGETS = 6, 100


@dataclass
class StartSolution:
    """The start of every parameter homotopy of a system: its finite nonsingular solutions at p*.

    Attributes
    ----------
    digest : str
        The system's content digest.
    seed : int
        The seed p* was drawn from.
    p_star : (n_params,) complex128
        The random complex parameter point.
    solutions : (k, n) complex128
        All finite nonsingular solutions at p* (k = the generic root count).
    stats : dict
        The total-degree run's and the monodromy loops' statistics.
    """

    digest: str
    seed: int
    p_star: np.ndarray
    solutions: np.ndarray
    stats: dict = field(default_factory=dict)

    @property
    def count(self) -> int:
        """k, the number of start solutions (paths per target)."""
        return self.solutions.shape[0]


def random_point(rng: np.random.Generator, size: int) -> np.ndarray:
    """(size,) complex128 with independent standard complex normal entries (unit variance)."""
    return (rng.standard_normal(size) + 1j * rng.standard_normal(size)) / np.sqrt(2.0)


def generic_params(system: PolynomialSystem, rng: np.random.Generator) -> np.ndarray:
    """A random complex parameter point: the witness's (a pose the arm nearly reaches: a standard
    normal position far from a small arm has solutions of large norm, ill-conditioned), else
    ``random_point``."""
    if system.witness is not None:
        return system.witness(rng)[0]
    return random_point(rng, len(system.params))


def total_degree_starts(degrees, r: np.ndarray) -> np.ndarray:
    """Solutions of x_i^{d_i} = x0^{d_i} on the patch r·(x, x0) = 1: one per root-of-unity tuple."""
    n = len(degrees)
    roots = [np.exp(2j * np.pi * np.arange(d) / d) for d in degrees]
    grid = np.array(list(itertools.product(*roots)), dtype=np.complex128).reshape(-1, n)
    x0 = 1.0 / (r[n] + grid @ r[:n])
    return np.ascontiguousarray(np.hstack([grid * x0[:, None], x0[:, None]]))


def distinct(points: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Indices of the first occurrence of every distinct point (relative max-norm tolerance)."""
    keep: list[int] = []
    for i, p in enumerate(points):
        scale = 1.0 + np.abs(p).max()
        if all(np.abs(points[j] - p).max() > tol * scale for j in keep):
            keep.append(i)
    return np.array(keep, dtype=np.int64)


def _refine_at(homotopy, x: np.ndarray, p: np.ndarray, options: TrackerOptions):
    """Newton-refine x at parameters p with the parameter homotopy; returns (x, info)."""
    return refine(homotopy, x, np.concatenate([p, p]), options)


def _nonsingular(x: np.ndarray, info: np.ndarray) -> np.ndarray:
    good = info[:, 0] == ReturnCode.SUCCESS
    x = x[good]
    return x[distinct(x)] if x.shape[0] else x


def solve_total_degree(
    system: PolynomialSystem,
    p_star: np.ndarray,
    rng: np.random.Generator,
    options: TrackerOptions = TOTAL_DEGREE_OPTIONS,
) -> tuple[np.ndarray, dict]:
    """Finite nonsingular solutions at p* from one total-degree run, and the run's path
    statistics."""
    kernels = kernels_for(system)
    n = system.n
    gamma = np.exp(2j * np.pi * rng.random())
    r = random_point(rng, n + 1)
    starts = total_degree_starts(system.degrees, r)
    data = np.concatenate([[gamma], r, p_star])[None, :]
    began = time.perf_counter()
    X, info = track(kernels.total_degree, starts, data, replace(options, homogeneous_index=n))
    X, info = X[0], info[0]
    reached = info[:, 0] == ReturnCode.SUCCESS
    scale = np.abs(X).max(axis=1)
    finite = reached & (np.abs(X[:, n]) > 1e-8 * scale)
    affine = X[finite, :n] / X[finite, n:]
    x, refined = _refine_at(kernels.param, affine, p_star, options)
    solutions = _nonsingular(x, refined)
    codes = ReturnCode.counts(info[:, 0])
    stats = {
        "paths": int(starts.shape[0]),
        "seconds": time.perf_counter() - began,
        "codes": codes,
        "finite_endpoints": int(finite.sum()),
        "nonsingular_solutions": int(solutions.shape[0]),
        "duplicate_endpoints": int(
            np.count_nonzero(refined[:, 0] == ReturnCode.SUCCESS) - solutions.shape[0]
        ),
        "mean_steps": float(info[:, 1].mean()),
    }
    return solutions, stats


def monodromy_complete(
    system: PolynomialSystem,
    p_star: np.ndarray,
    solutions: np.ndarray,
    rng: np.random.Generator,
    quiet_loops: int = 3,
    max_loops: int = 30,
    bound: int | None = None,
) -> tuple[np.ndarray, dict]:
    """Close the solution set under monodromy loops; stop after ``quiet_loops`` loops find nothing
    new, or once the set has ``bound`` solutions (a root bound: there are no more)."""
    homotopy = kernels_for(system).param
    loops = quiet = added = 0
    while (
        quiet < quiet_loops
        and loops < max_loops
        and solutions.shape[0]
        and (bound is None or solutions.shape[0] < bound)
    ):
        loops += 1
        p1, p2 = generic_params(system, rng), generic_params(system, rng)
        x = solutions
        for a, b in ((p_star, p1), (p1, p2), (p2, p_star)):
            xs, info = track(homotopy, x, np.concatenate([a, b])[None, :], LOOP_OPTIONS)
            x = xs[0][info[0, :, 0] == ReturnCode.SUCCESS]
        x, info = _refine_at(homotopy, x, p_star, LOOP_OPTIONS)
        merged = np.vstack([solutions, x[info[:, 0] == ReturnCode.SUCCESS]])
        merged = merged[distinct(merged)]
        if merged.shape[0] > solutions.shape[0]:
            added += merged.shape[0] - solutions.shape[0]
            solutions, quiet = merged, 0
        else:
            quiet += 1
    return solutions, {"monodromy_loops": loops, "monodromy_added": added}


def sampled(system: PolynomialSystem) -> bool:
    """The start grows from a sample within a root bound (``_solve_start``), not from a
    total-degree run."""
    return system.root_bound is not None and system.sample is not None


def _moved_sample(system: PolynomialSystem, p_star: np.ndarray, rng: np.random.Generator):
    """One nonsingular solution at p* (1, n), or none (0, n): a sampled configuration moved from the
    target it reaches to p* by the parameter homotopy (another sample where a path fails)."""
    homotopy = kernels_for(system).param
    for _ in range(SAMPLE_TRIES):
        p, x = system.sample(rng)
        xs, info = track(homotopy, x[None, :], np.concatenate([p, p_star])[None, :], LOOP_OPTIONS)
        if info[0, 0, 0] == ReturnCode.SUCCESS:
            refined, codes = _refine_at(homotopy, xs[0], p_star, LOOP_OPTIONS)
            moved = _nonsingular(refined, codes)
            if moved.shape[0]:
                return moved
    return np.empty((0, system.n), dtype=complex)


def _from_witness(system: PolynomialSystem, rng: np.random.Generator):
    """p* and the solutions the system's witness knows there (one, or all of them; refined and
    distinct), and the statistics."""
    p_star, x = system.witness(rng)
    x = np.atleast_2d(x)
    refined, info = _refine_at(kernels_for(system).param, x, p_star, LOOP_OPTIONS)
    solutions = _nonsingular(refined, info)
    if solutions.shape[0] < x.shape[0]:
        raise RuntimeError(
            f"{system.name}: {x.shape[0] - solutions.shape[0]} of the witness's {x.shape[0]} "
            "solutions are not distinct regular solutions"
        )
    return p_star, solutions, {"paths": 0, "witness": int(x.shape[0])}


def _probe_cost(system: PolynomialSystem, p: np.ndarray, solutions: np.ndarray, probes):
    """Step attempts per path from (p, solutions) to the probe targets, as a solve tracks them; a
    target with a failed path counts twice (its retry tracks every path again)."""
    options = TrackerOptions(initial_step=system.initial_step)
    _, info = track(kernels_for(system).param, solutions, path_rows(system, p, probes), options)
    failed = np.any(info[..., 0] != ReturnCode.SUCCESS, axis=1)
    return float((info[..., 1].sum(axis=1) * (1 + failed)).sum() / info[..., 1].size)


def _best_start(system: PolynomialSystem, p_star, solutions, rng: np.random.Generator):
    """Of p* and START_CANDIDATES - 1 more points of its kind (witness points, else random complex
    ones; the solutions moved to each, all of them regular and distinct), the one of the lowest
    ``_probe_cost``; and the costs, in order (None: a point the solutions did not all reach)."""
    probes = system.probe(rng, PROBE_TARGETS)
    best = (_probe_cost(system, p_star, solutions, probes), p_star, solutions)
    costs = [best[0]]
    homotopy = kernels_for(system).param
    for _ in range(START_CANDIDATES - 1):
        p = generic_params(system, rng)
        moved, info = track(homotopy, solutions, np.concatenate([p_star, p])[None, :], LOOP_OPTIONS)
        regular = np.all(info[0, :, 0] == ReturnCode.SUCCESS)
        if not regular or distinct(moved[0]).size < solutions.shape[0]:
            costs.append(None)
            continue
        costs.append(_probe_cost(system, p, moved[0], probes))
        if costs[-1] < best[0]:
            best = (costs[-1], p, moved[0])
    return best[1], best[2], {"start_candidate_costs": costs}


def start_path(system: PolynomialSystem, seed: int) -> Path:
    """Where the start solutions of ``system`` at the seed's p* are cached."""
    return cache_dir() / "starts" / f"{system.digest}_seed{seed}_{source_digest(START_MODULES)}.npz"


def start_solution(
    system: PolynomialSystem, seed: int = 0, use_cache: bool = True
) -> StartSolution:
    """The start solutions of ``system`` at the seed's p*, from the disk cache when present (a
    process that finds another solving the same system waits for its result).

    Keyed by the system's content, the seed and the code that solves (``START_MODULES``: start
    and its imports)."""
    if not use_cache:
        return _solve_start(system, seed)
    path = start_path(system, seed)
    if path.exists():  # no lock to read a finished entry (the cache may be read-only)
        return _load_start(system, seed, path)
    with exclusive(path.with_suffix(".lock")):
        if path.exists():  # another process solved it while this one waited
            return _load_start(system, seed, path)
        result = _solve_start(system, seed)
        path.parent.mkdir(parents=True, exist_ok=True)

        def write(tmp):
            with tmp.open("wb") as f:  # a file, not a name: np.savez would append ".npz" to it
                np.savez(
                    f,
                    p_star=result.p_star,
                    solutions=result.solutions,
                    stats=json.dumps(result.stats),
                )

        atomic_write(path, write)
    return result


def _load_start(system: PolynomialSystem, seed: int, path: Path) -> StartSolution:
    with np.load(path) as z:
        return StartSolution(
            system.digest, seed, z["p_star"], z["solutions"], json.loads(str(z["stats"]))
        )


def _solve_start(system: PolynomialSystem, seed: int) -> StartSolution:
    """Solve the start system at the seed's p*: total degree then monodromy, or from the
    system's witness by monodromy."""
    rng = np.random.default_rng([seed, 0xC00B])
    began = time.perf_counter()
    if system.witness is None:
        p_star = random_point(rng, len(system.params))
        solutions, stats = np.empty((0, system.n), dtype=complex), {"paths": 0}
        if sampled(system):
            solutions, loop_stats = monodromy_complete(
                system,
                p_star,
                _moved_sample(system, p_star, rng),
                rng,
                WITNESS_QUIET_LOOPS,
                WITNESS_MAX_LOOPS,
                system.root_bound,
            )
            stats.update(sampled=int(solutions.shape[0] > 0), root_bound=system.root_bound)
        if system.root_bound is None or solutions.shape[0] < system.root_bound:
            found, total_degree_stats = solve_total_degree(system, p_star, rng)
            merged = np.vstack([solutions, found])
            if "sampled" in stats:  # the loops before the total-degree run, kept beside the later
                stats.update({f"sample_{k}": v for k, v in loop_stats.items()})
            stats.update(total_degree_stats)
            merged = merged[distinct(merged)]
            solutions, loop_stats = monodromy_complete(system, p_star, merged, rng)
    else:
        p_star, solutions, stats = _from_witness(system, rng)
        solutions, loop_stats = monodromy_complete(
            system, p_star, solutions, rng, WITNESS_QUIET_LOOPS, WITNESS_MAX_LOOPS
        )
        # a factor's count is its shared form's too: whichever is compiled counts
        expected = math.prod(
            start_solution(tiered(f, kernel_tier())[0], seed).count for f in system.factors
        )
        if system.factors and solutions.shape[0] < expected:  # the loops stopped short
            if kernels_for(system).total_degree is None:  # a written system has no such run
                raise RuntimeError(
                    f"{system.name}: {solutions.shape[0]} start solutions of {expected}"
                )
            found, total_degree_stats = solve_total_degree(system, p_star, rng)
            merged = np.vstack([solutions, found])
            solutions = merged[distinct(merged)]
            stats.update(total_degree_stats, witness_short_of=expected)
    if system.probe is not None:
        p_star, solutions, candidate_stats = _best_start(system, p_star, solutions, rng)
        stats.update(candidate_stats)
    stats.update(loop_stats, seconds=time.perf_counter() - began)
    stats["solutions"] = int(solutions.shape[0])
    return StartSolution(system.digest, seed, p_star, solutions, stats)
