"""The work units of Algorithm 1 and what they return: a chunk of samples or of map grid points.

Each unit is a pure function of the study config and its points, so units run anywhere (this
process, a Dask worker) and a killed run resumes from the chunks already written. A chunk's fields
are either per point (concatenated over chunks, in index order) or per chunk (kept one per chunk
and summed by the reducer); ``stack`` joins stored chunks by that rule.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from ..counts.collisions import cells_pair_free, m_free
from ..counts.multiplicity import ik_counts
from ..counts.postfailure import Grasp, cell_points, decomposed, decomposed_cells
from ..model.collision import collision_model, pair_model
from ..model.placement import pose_matrix, to_local
from ..numerics.solve import solver_for
from ..numerics.systems import ik_system
from .config import StudyConfig


class Chunk:
    """What both kinds share: their arrays for storage, their failed paths, their point count."""

    FAILED: tuple[str, ...] = ()

    def arrays(self) -> dict[str, np.ndarray]:
        """The fields as numpy arrays, by name (a study without collisions has no free counts)."""
        return {k: np.asarray(v) for k, v in asdict(self).items() if v is not None}

    @property
    def failed_paths(self) -> int:
        """Failed paths in this chunk, summed over the ``FAILED`` fields."""
        return sum(int(np.sum(getattr(self, k))) for k in self.FAILED)

    @property
    def points(self) -> int:
        """Sample points in this chunk."""
        return int(np.shape(self.m1)[0])


def _per_point():
    return field(metadata={"per": "point"})


def _per_chunk():
    return field(metadata={"per": "chunk"})


def _free(per: str):
    """A collision-free count's field: None in a study without collisions."""
    return field(default=None, metadata={"per": per})


@dataclass(frozen=True)
class SamplesChunk(Chunk):
    """Algorithm 1 on T samples: H helpers, Y yaws, D deltas, A grasp positions, G segments."""

    m1: np.ndarray = _per_point()  # (T,) robot 1's in-limit configurations
    out1: np.ndarray = _per_point()  # (T,) real ones outside the limits
    failed1: np.ndarray = _per_point()  # (T,) robot 1's failed paths
    singular1: np.ndarray = _per_point()  # (T,) robot 1's paths to a singular endpoint
    m2: np.ndarray = _per_point()  # (T, H, Y, D) robot 2's, at the sample (for W∩)
    m_f: np.ndarray = _per_point()  # (T, H, Y, D, A, G) held configurations
    n_pairs: np.ndarray = _per_point()  # (T, H, Y, D, A, G) pairs
    failed2: np.ndarray = _per_chunk()  # (H, Y, D)
    singular2: np.ndarray = _per_chunk()  # (H, Y, D)
    failed_f: np.ndarray = _per_chunk()  # (H, Y, D, A, G)
    singular_f: np.ndarray = _per_chunk()  # (H, Y, D, A, G)
    paths: int = _per_chunk()
    retried1: int = _per_chunk()  # targets re-solved from a second start
    retried2: int = _per_chunk()
    retried_f: int = _per_chunk()
    seconds: float = _per_chunk()
    m1_free: np.ndarray | None = _free("point")  # (T,) robot 1's collision-free configurations
    m2_free: np.ndarray | None = _free("point")  # (T, H, Y, D) robot 2's, alone at the sample
    m_f_free: np.ndarray | None = _free("point")  # (T, H, Y, D, A, G) held by a free pair
    n_pairs_free: np.ndarray | None = _free("point")  # (T, H, Y, D, A, G) free pairs
    checked: int | None = _free("chunk")  # configurations (and pairs) checked
    check_seconds: float | None = _free("chunk")  # the checks' time

    FAILED = ("failed1", "failed2", "failed_f")


@dataclass(frozen=True)
class MapsChunk(Chunk):
    """T map grid points: robot 1's counts, and m_f, n_pairs for each of the C map cells."""

    m1: np.ndarray = _per_point()  # (T,)
    out1: np.ndarray = _per_point()  # (T,)
    failed1: np.ndarray = _per_point()  # (T,)
    singular1: np.ndarray = _per_point()  # (T,)
    m_f: np.ndarray = _per_point()  # (T, C)
    n_pairs: np.ndarray = _per_point()  # (T, C)
    failed_cells: np.ndarray = _per_point()  # (T, C) robot 2's failed paths
    singular_cells: np.ndarray = _per_point()  # (T, C) robot 2's paths to a singular endpoint
    paths: int = _per_chunk()
    retried1: int = _per_chunk()
    retried_cells: int = _per_chunk()
    seconds: float = _per_chunk()
    m1_free: np.ndarray | None = _free("point")  # (T,)
    m_f_free: np.ndarray | None = _free("point")  # (T, C)
    n_pairs_free: np.ndarray | None = _free("point")  # (T, C)
    checked: int | None = _free("chunk")
    check_seconds: float | None = _free("chunk")

    FAILED = ("failed1", "failed_cells")


CHUNK_TYPES = {"samples": SamplesChunk, "maps": MapsChunk}


def stack(kind: str, stored: list) -> dict[str, np.ndarray]:
    """Stored chunks of one kind (mappings of arrays, in index order) joined: per-point fields
    concatenated, per-chunk fields stacked along a new first axis."""
    if not stored:
        return {}
    out = {}
    for f in fields(CHUNK_TYPES[kind]):
        if f.name not in stored[0]:  # a free count of a study without collisions
            continue
        arrays = [np.asarray(part[f.name]) for part in stored]
        out[f.name] = np.concatenate(arrays) if f.metadata["per"] == "point" else np.stack(arrays)
    return out


class Checks:
    """The collision checks of one chunk in the study's environment: the time they take and how
    many configurations (and pairs) they check."""

    def __init__(self, study: StudyConfig):
        self.environment = study.checked_environment()
        self.configurations, self.seconds = 0, 0.0

    def robot_alone(self, robot, counts, delta: float = 0.0, yaw2_deg: float = 0.0):
        """(m_free (T,), free (T, S)) of ``robot`` based at Tx(δ)·Rz(ψ)."""
        began = time.perf_counter()
        model = collision_model(robot, self.environment.seen_from(delta, yaw2_deg))
        out = m_free(model, counts)
        self.configurations += int((counts.weight > 0).sum())
        self.seconds += time.perf_counter() - began
        return out

    def pairs(self, r1, r2, grasps: list[Grasp], c1, free1, cells) -> tuple:
        """(m_f_free, n_pairs_free) (C, T) of the C ``grasps`` by helper ``r2`` from robot 2's
        solutions ``cells.solved`` ((C, T, S1), or (T, S1) for one grasp) and ``cells.ik2``."""
        began = time.perf_counter()
        models = [
            pair_model(r1, r2, g.delta, g.yaw2_deg, g.on(r1).body, self.environment) for g in grasps
        ]
        solved = cells.solved.reshape((len(grasps),) + c1.weight.shape)
        m_f_free, n_pairs_free, checked = cells_pair_free(models, c1, free1, solved, cells.ik2)
        self.configurations += checked
        self.seconds += time.perf_counter() - began
        return m_f_free, n_pairs_free

    def fields(self, m1_free, **counts) -> dict:
        """A chunk's collision-free fields: the counts (m1_free as int16, as m1) and the checks'
        cost."""
        return {
            "m1_free": m1_free.astype(np.int16),
            **counts,
            "checked": self.configurations,
            "check_seconds": self.seconds,
        }


# size: Algorithm 1's sample step in order: robot 1, W∩ per δ, Wf per cell (and their free counts)
def compute_samples(study: StudyConfig, points: np.ndarray) -> SamplesChunk:
    """Algorithm 1 on a chunk of samples: m1; m2 per (helper, ψ, δ); m_f and n_pairs per (helper, ψ,
    δ, a, segment); with [collisions], each one's collision-free count beside it."""
    r1 = study.r1
    res1 = solver_for(ik_system(r1), study.seed, long_run=True).solve(points)
    c1 = ik_counts(res1, r1)
    T = points.shape[0]
    H, Y, D, A, G = (
        len(study.r2),
        len(study.yaw2_deg),
        len(study.delta),
        len(study.a),
        len(study.segments),
    )
    m2 = np.zeros((T, H, Y, D), dtype=np.int16)
    inside = c1.m > 0  # W∩ ⊂ W1: robot 2 only matters where robot 1 reaches
    failed2, singular2 = np.zeros((H, Y, D), dtype=np.int64), np.zeros((H, Y, D), dtype=np.int64)
    m_f, n_pairs = (
        np.zeros((T, H, Y, D, A, G), dtype=np.int16),
        np.zeros((T, H, Y, D, A, G), dtype=np.int16),
    )
    failed_f, singular_f = (
        np.zeros((H, Y, D, A, G), dtype=np.int64),
        np.zeros((H, Y, D, A, G), dtype=np.int64),
    )
    checks = Checks(study) if study.checked_environment() is not None else None
    if checks is not None:
        m1_free, free1 = checks.robot_alone(r1, c1)
        m2_free, m_f_free, n_pairs_free = np.zeros_like(m2), np.zeros_like(m_f), np.zeros_like(m_f)
    retried2 = retried_f = 0
    paths = res1.paths
    frames1 = r1.body_frames(c1.q)
    # infeasible cells are not tracked (their counts stay 0): the feasible cells' targets, and so
    # their numbers, are the same as without the check
    lever = study.lever_ok().T.ravel()  # (G·A,) in the grasps' segment-major order
    apart = study.footprint_ok()  # (H, D)
    grasp_points = None  # the same for every δ, ψ and helper: computed with the first cells
    for h, r2 in enumerate(study.r2):
        solver2 = solver_for(ik_system(r2), study.seed, long_run=True)
        for y, yaw in enumerate(study.yaw2_deg):
            for d, delta in enumerate(study.delta):
                if not apart[h, d]:
                    continue
                res = solver2.solve(to_local(points[inside], pose_matrix(delta, yaw)))
                counts = ik_counts(res, r2)
                m2[inside, h, y, d] = counts.m
                failed2[h, y, d], singular2[h, y, d] = counts.failed.sum(), counts.singular.sum()
                retried2 += int(res.retried.sum())
                paths += res.paths
                grasps = [Grasp(delta, a, label, yaw) for label in study.segments for a in study.a]
                grasps = [g for g, ok in zip(grasps, lever) if ok]
                if grasp_points is None:
                    grasp_points = cell_points(r1, frames1, grasps)
                pf = decomposed_cells(
                    r1, c1, grasps, solver2, r2, grasp_points, keep_counts=checks is not None
                )
                m_f[:, h, y, d] = _cells(pf.m_f, lever, G, A)
                n_pairs[:, h, y, d] = _cells(pf.n_pairs, lever, G, A)
                failed_f[h, y, d] = _cells(pf.failed.sum(axis=1), lever, G, A)
                singular_f[h, y, d] = _cells(pf.singular.sum(axis=1), lever, G, A)
                retried_f += pf.retried
                paths += pf.paths
                if checks is not None:
                    m2_free[inside, h, y, d] = checks.robot_alone(r2, counts, delta, yaw)[0]
                    held, pairs = checks.pairs(r1, r2, grasps, c1, free1, pf)
                    m_f_free[:, h, y, d] = _cells(held, lever, G, A)
                    n_pairs_free[:, h, y, d] = _cells(pairs, lever, G, A)
    free = {}
    if checks is not None:
        free = checks.fields(
            m1_free=m1_free, m2_free=m2_free, m_f_free=m_f_free, n_pairs_free=n_pairs_free
        )
    return SamplesChunk(
        c1.m.astype(np.int16),
        c1.out_of_limits.astype(np.int16),
        c1.failed.astype(np.int16),
        c1.singular.astype(np.int16),
        m2,
        m_f,
        n_pairs,
        failed2,
        singular2,
        failed_f,
        singular_f,
        paths,
        int(c1.retried.sum()),
        retried2,
        retried_f,
        0.0,
        **free,
    )


def _cells(values: np.ndarray, tracked: np.ndarray, G: int, A: int) -> np.ndarray:
    """``values`` (K, ...) of the K cells tracked, of the (G·A,) segment-major ``tracked``, as
    (..., A, G) with 0 at the cells not tracked."""
    out = np.zeros((G * A,) + values.shape[1:], dtype=values.dtype)
    out[tracked] = values
    return np.moveaxis(out.reshape((G, A) + values.shape[1:]), (0, 1), (-1, -2))


def compute_maps(study: StudyConfig, points: np.ndarray) -> MapsChunk:
    """Maps on grid points: m1 and the out-of-limit count, and m_f, n_pairs for every map cell;
    with [collisions], each one's collision-free count beside it."""
    r1 = study.r1
    res1 = solver_for(ik_system(r1), study.seed, long_run=True).solve(points)
    c1 = ik_counts(res1, r1)
    m_f = np.zeros((points.shape[0], len(study.map_cells)), dtype=np.int16)
    n_pairs, failed_cells, singular_cells = (
        np.zeros_like(m_f),
        np.zeros_like(m_f),
        np.zeros_like(m_f),
    )
    checks = Checks(study) if study.checked_environment() is not None else None
    if checks is not None:
        m1_free, free1 = checks.robot_alone(r1, c1)
        m_f_free, n_pairs_free = np.zeros_like(m_f), np.zeros_like(m_f)
    retried_cells = 0
    paths = res1.paths
    frames1 = r1.body_frames(c1.q)
    for j, (_, grasp) in enumerate(study.map_cells):
        r2 = grasp.robot2  # the helper's model, resolved by the config
        pf = decomposed(
            r1, c1, grasp, solver_for(ik_system(r2), study.seed, long_run=True), r2, frames1=frames1
        )
        # decomposed counts robot 1's paths too: keep robot 2's here
        m_f[:, j], n_pairs[:, j], failed_cells[:, j] = pf.m_f, pf.n_pairs, pf.failed - c1.failed
        singular_cells[:, j] = pf.singular - c1.singular
        retried_cells += pf.retried - int(c1.retried.sum())
        paths += pf.paths - c1.weight.size
        if checks is not None:
            held, pairs = checks.pairs(r1, r2, [grasp], c1, free1, pf)
            m_f_free[:, j], n_pairs_free[:, j] = held[0], pairs[0]
    free = {}
    if checks is not None:
        free = checks.fields(m1_free=m1_free, m_f_free=m_f_free, n_pairs_free=n_pairs_free)
    return MapsChunk(
        c1.m.astype(np.int16),
        c1.out_of_limits.astype(np.int16),
        c1.failed.astype(np.int16),
        c1.singular.astype(np.int16),
        m_f,
        n_pairs,
        failed_cells,
        singular_cells,
        paths,
        int(c1.retried.sum()),
        retried_cells,
        0.0,
        **free,
    )


COMPUTE = {"samples": compute_samples, "maps": compute_maps}
