"""Parameter homotopy: the start solutions at p* tracked to every target parameter point.

``Solver(system).solve(params)`` returns every endpoint with its return code. Two paths of a
target that land on the same point are marked DUPLICATE (a path jumped). Targets with any
failed path are re-solved from other random starts with tighter tolerances; a path that then
still stalls at the very end is given the singular endgame (``endgame``); what still fails is
counted in the result, never dropped.
"""

from __future__ import annotations

import sys
import threading
from dataclasses import dataclass
from functools import cache

import numba
import numpy as np

from ..files import cache_dir
from .endgame import singular_endgame
from .first_use import prepare_first_use
from .kernels import (
    compile_in_background,
    failed_compile,
    kernel_tier,
    kernels_for,
    kernels_ready,
    tiered,
)
from .start import (
    StartSolution,
    generic_params,
    start_path,
    start_solution,
)
from .systems import PolynomialSystem, path_rows
from .threads import TARGET_GRAIN, over_ranges
from .tracker import ReturnCode, TrackerOptions
from .tracking import track

DUPLICATE_TOL = 1e-7
RETRY_POINT_TRIES = 5
# A path that stalls late at a norm this large beside finite endpoints is on its way to a solution
# of
# larger norm still: a real one has |c|, |s| <= 1, so it counts nothing and is FAR_AWAY, not a
# failure (a general 6R arm near a pose where two of its 16 solutions leave for infinity)
FAR_FAILURE_NORM, FAR_FAILURE_T = 1e4, 0.9
# a second round from another point, tighter again: what one retry leaves is mostly a path that
# jumped (a pose system's verify finds it), which another point and smaller steps avoid
RETRY_ROUNDS = 2
_SUCCESS, _DUPLICATE = int(ReturnCode.SUCCESS), int(ReturnCode.DUPLICATE)


@dataclass
class SolveResult:
    """Every path's end at every target: T targets, S paths each (the start solutions), n unknowns.

    Attributes
    ----------
    x : (T, S, n) complex128
        The endpoints (refined at the target where the path reached t = 1).
    codes : (T, S) int64
        ``ReturnCode`` of each path (DUPLICATE set where two paths of a target met).
    residual : (T, S) float64
        max-abs-part norm of H at the refined endpoint (the max-abs norm where the singular
        endgame settled the path).
    cond : (T, S) float64
        1-norm condition number of Hx at the refined endpoint (the 2-norm one where the singular
        endgame settled the path).
    steps : (T, S) int64
        Step attempts of each path.
    retried : (T,) bool
        The target was re-solved from the second start p** (its better result kept).
    """

    x: np.ndarray
    codes: np.ndarray
    residual: np.ndarray
    cond: np.ndarray
    steps: np.ndarray
    retried: np.ndarray

    @property
    def paths(self) -> int:
        """The number of paths, T·S."""
        return int(self.codes.size)

    @property
    def no_finite(self) -> np.ndarray:
        """(T,) bool: every path of the target went to infinity (AT_INFINITY, the tracker's growth
        test): the target has no finite solution (m = 0), e.g. the z axis of an arm with a shoulder
        offset. Its paths are not failures; a path at infinity beside finite endpoints is one."""
        return np.all(self.codes == ReturnCode.AT_INFINITY, axis=1) & (self.codes.shape[1] > 0)

    @property
    def failed(self) -> np.ndarray:
        """(T,) failed paths per target (after the retry); a path that reached a singular endpoint
        is not a failure of the solver but of the target (``singular``), nor are the paths of a
        target with no finite solution (``no_finite``) and the paths FAR_AWAY."""
        bad = np.count_nonzero(
            ~np.isin(self.codes, (ReturnCode.SUCCESS, ReturnCode.SINGULAR, ReturnCode.FAR_AWAY)),
            axis=1,
        )
        return np.where(self.no_finite, 0, bad)

    @property
    def singular(self) -> np.ndarray:
        """(T,) paths per target that ended at a singular solution (e.g. a double root on the
        workspace boundary, a circle of configurations), after the retry."""
        return np.count_nonzero(self.codes == ReturnCode.SINGULAR, axis=1)

    def code_counts(self) -> dict[str, int]:
        """How many paths ended with each ``ReturnCode``, by name."""
        return ReturnCode.counts(self.codes)


@numba.njit(cache=True, nogil=True, inline="always")
def _max_modulus(z):
    """max_k |z_k| (NaN if any is), one square root (squares, unless they may have overflowed)."""
    top2 = 0.0
    for v in z:
        a2 = v.real * v.real + v.imag * v.imag
        if a2 > top2 or a2 != a2:
            top2 = a2
    if top2 <= 1e300 or top2 != top2:
        return np.sqrt(top2)
    top = 0.0
    for v in z:
        top = max(top, abs(v))
    return top


@numba.njit(cache=True, nogil=True)
def _mark_duplicates(x, codes, lo, hi):
    n_paths, n = x.shape[1:]
    for t in range(lo, hi):
        for j in range(1, n_paths):
            if codes[t, j] != _SUCCESS:
                continue
            tol = DUPLICATE_TOL * (1.0 + _max_modulus(x[t, j]))
            for i in range(j):
                if codes[t, i] != _SUCCESS:
                    continue
                same = True
                for k in range(n):  # most pairs differ in their first coordinates: stop there
                    d = x[t, i, k] - x[t, j, k]
                    # |d| >= its larger part: most coordinates are told apart without a root
                    if not (max(abs(d.real), abs(d.imag)) <= tol and abs(d) <= tol):
                        same = False
                        break
                if same:
                    codes[t, j] = _DUPLICATE
                    break


def mark_duplicates(x: np.ndarray, codes: np.ndarray) -> None:
    """Set DUPLICATE on every successful endpoint equal to an earlier successful one of the same
    target: max_k |x_ik - x_jk| <= DUPLICATE_TOL (1 + max_k |x_jk|)."""
    over_ranges(_mark_duplicates, x.shape[0], x, codes, grain=TARGET_GRAIN)


class Solver:
    """Solves ``system`` at many real (or complex) parameter points by parameter homotopy."""

    def __init__(
        self,
        system: PolynomialSystem,
        seed: int = 0,
        options: TrackerOptions | None = None,
        start: StartSolution | None = None,
        exact: PolynomialSystem | None = None,
    ):
        self.system = system
        # the sympy equations the singular endgame evaluates: for shared kernels the arm's own
        # form, the same equations with its zeros and right angles exact (a UR10's Jacobian: 0.18
        # ms a call against 3.7, lambdified in 0.7 s against 6.8)
        self.exact = exact or system
        self.seed = seed
        self.options = options or TrackerOptions(initial_step=system.initial_step)
        self.kernels = kernels_for(system)
        self.start = start or start_solution(system, seed)
        self._retry_starts: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def n_paths(self) -> int:
        """Paths per target: the start solutions at p*."""
        return self.start.count

    def _track(self, p_start, starts, params, options):
        params = np.asarray(params, dtype=np.complex128).reshape(-1, len(self.system.params))
        data = path_rows(self.system, p_start, params)
        x, info = track(self.kernels.param, starts, data, options)
        codes = info[..., 0].astype(np.int64)
        norm = np.abs(x).max(axis=-1)
        far = (
            np.isin(codes, (ReturnCode.MIN_STEP, ReturnCode.MAX_STEPS))
            & (info[..., 2] >= FAR_FAILURE_T)
            & (norm >= FAR_FAILURE_NORM)
            # where every path leaves, whether the target has no finite solution is the growth
            # test's to say (AT_INFINITY)
            & np.any(codes == _SUCCESS, axis=1, keepdims=True)
        )
        codes[far] = ReturnCode.FAR_AWAY
        # a path that reached t = 1 with its refined endpoint beyond max_norm ended at infinity,
        # whatever its growth test had seen (one such path took 21 steps, BENCHMARKS.md session 23)
        beyond = (codes == ReturnCode.DIVERGED) & (info[..., 2] >= 1.0) & (norm > options.max_norm)
        codes[beyond & np.isfinite(norm)] = ReturnCode.AT_INFINITY
        if self.system.verify is not None:
            wrong = (codes == _SUCCESS) & ~self.system.verify(x, params)
            codes[wrong] = ReturnCode.RESIDUAL
        mark_duplicates(x, codes)
        return x, codes, info

    def retry_start(self, round_: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Start solutions at the retry round's random point p**, moved there from p* (complex to
        complex) with that round's tolerances."""
        if round_ not in self._retry_starts:
            rng = np.random.default_rng([self.seed, 0xAE7, round_])
            for _ in range(RETRY_POINT_TRIES):  # a point where a start lands ill-conditioned
                p2 = generic_params(self.system, rng)
                x, codes, _ = self._track(
                    self.start.p_star, self.start.solutions, p2[None, :], self._options(round_)
                )
                if np.all(codes == ReturnCode.SUCCESS):
                    self._retry_starts[round_] = (p2, x[0])
                    return self._retry_starts[round_]
            raise RuntimeError(
                f"{self.system.name}: moving start solutions to a retry point failed "
                f"{RETRY_POINT_TRIES} times"
            )
        return self._retry_starts[round_]

    def _options(self, round_: int) -> TrackerOptions:
        options = self.options
        for _ in range(round_):
            options = options.tighter()
        return options

    def solve(self, params, retry: bool = True) -> SolveResult:
        """Track the start solutions to each row of ``params`` (T, len(system.params)), real or
        complex; with ``retry``, targets with a failed path are solved again from a new random
        start with tighter tolerances (up to ``RETRY_ROUNDS`` times, each tighter) and the better
        result kept; paths still stalled at t = 1 go through the singular endgame."""
        params = np.asarray(params, dtype=np.complex128).reshape(-1, len(self.system.params))
        x, codes, info = self._track(self.start.p_star, self.start.solutions, params, self.options)
        retried = np.zeros(codes.shape[0], dtype=bool)
        for round_ in range(1, RETRY_ROUNDS + 1 if retry else 1):
            bad = np.flatnonzero(np.any(codes != ReturnCode.SUCCESS, axis=1))
            if not bad.size:
                break
            p2, starts2 = self.retry_start(round_)
            x2, codes2, info2 = self._track(p2, starts2, params[bad], self._options(round_))
            better = np.count_nonzero(codes2 != ReturnCode.SUCCESS, axis=1) < np.count_nonzero(
                codes[bad] != ReturnCode.SUCCESS, axis=1
            )
            take = bad[better]
            x[take], codes[take], info[take] = x2[better], codes2[better], info2[better]
            retried[bad] = True
        residual, cond = info[..., 3], info[..., 4]
        if retried.any():
            rows = np.flatnonzero(retried)
            x2, codes2, residual2, cond2 = singular_endgame(
                self.exact, x[rows], codes[rows], info[rows, :, 2], params[rows], self.options
            )
            mark_duplicates(x2, codes2)
            settled = ~np.isnan(residual2)
            x[rows], codes[rows] = x2, codes2
            residual[rows] = np.where(settled, residual2, residual[rows])
            cond[rows] = np.where(settled, cond2, cond[rows])
        return SolveResult(x, codes, residual, cond, info[..., 1].astype(np.int64), retried)


_FIRST_USE = (
    threading.RLock()
)  # two threads asking for a new solver at once: one prepares it, the other waits


@cache
def solver_for(system: PolynomialSystem, seed: int = 0, long_run: bool = False) -> Solver:
    """One solver (start solve, compiled kernels) per system and seed in this process. A first use,
    which takes a while, says so on stderr (stdout stays clean for --json).

    Which kernels it runs (``kernels.tiered``): $COOPWS_KERNELS, else for a ``long_run`` (a study,
    a reachability map) the system's own, compiled first if need be (every chunk on one program),
    else ``auto``: a new arm answers at once with its kind's shared kernels where those are
    compiled."""
    with _FIRST_USE:
        return _prepared(system, seed, kernel_tier("specialised" if long_run else "auto"))


def _prepared(system: PolynomialSystem, seed: int, tier: str) -> Solver:
    chosen, aside = tiered(system, tier)
    compile_kernels = not kernels_ready(chosen)
    solve_start = not start_path(chosen, seed).exists()
    if compile_kernels or solve_start:
        work = "compiling the kernels of its structure and " if compile_kernels else ""
        print(
            f"coopws: preparing {system.name} for its first use: {work}solving its start system"
            f" (once; cached in {cache_dir()})",
            file=sys.stderr,
            flush=True,
        )
        prepare_first_use(chosen)
    solver = Solver(chosen, seed, exact=system)
    if aside is not None:
        which = "its own kernels" if aside is system else "the kernels every arm of its kind shares"
        report = failed_compile(aside)
        if report is not None:
            print(
                f"coopws: compiling {which} ({system.name}) failed before: {report} says why;"
                " delete it to try again",
                file=sys.stderr,
                flush=True,
            )
        elif compile_in_background(aside) is not None:
            print(
                f"coopws: compiling {which} in the background for later runs ({system.name})",
                file=sys.stderr,
                flush=True,
            )
    return solver
