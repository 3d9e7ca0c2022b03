"""Running a study into its dataset: work units scheduled here or on Dask, resumed after a kill.

``precompute(study, out)`` writes ``out/<name>-<digest>/``. Each work unit's result is an
``.npz`` under ``chunks/`` written atomically, so a killed run loses nothing and a rerun
skips what is done. The tables are reduced from the chunks in a fixed order (``tables``), so the
dataset does not depend on how (or where, or in how many runs) the units were computed.
``metadata.json`` is written last: a dataset without it is unfinished.
"""

from __future__ import annotations

import itertools
import logging
import os
import shutil
import socket
import sys
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numba
import numpy as np

from ..errors import InputError, RunFault
from ..files import atomic_write
from ..numerics.solve import solver_for
from ..numerics.systems import ik_system
from .chunks import COMPUTE, stack
from .config import StudyConfig, map_grids, sample_points
from .metadata import write_dataset


def units(study: StudyConfig) -> list[tuple[str, int, np.ndarray]]:
    """(kind, index, points (T, dim)) for every work unit, in a fixed order."""
    points, _ = sample_points(study)
    size = study.chunk_size
    out = [
        ("samples", k, points[i : i + size]) for k, i in enumerate(range(0, points.shape[0], size))
    ]
    if study.map_cells or study.slices or len(study.box) == 2:
        grid = np.vstack([g["points"] for g in map_grids(study)])
        out += [
            ("maps", k, grid[i : i + size]) for k, i in enumerate(range(0, grid.shape[0], size))
        ]
    return out


def work(study: StudyConfig, kind: str, points: int) -> int:
    """A unit's work for the progress bar, in cell-points: each of its ``points`` once for robot 1,
    and once per post-failure cell (samples: every feasible (ψ, δ) W∩ cell and (ψ, δ, segment, a) Wf
    cell of every helper; maps: every map cell), so the bar and its ETA follow the cost."""
    if kind == "maps":
        return points * (1 + len(study.map_cells))
    wcap = len(study.yaw2_deg) * int(study.footprint_ok().sum())
    return points * (1 + wcap * (1 + int(study.lever_ok().sum())))


def run_unit(study: StudyConfig, kind: str, points: np.ndarray):
    """One work unit (a SamplesChunk or a MapsChunk) on ``points`` (T, dim), timed."""
    began = time.perf_counter()
    result = COMPUTE[kind](study, points)
    return replace(result, seconds=time.perf_counter() - began)


def _chunk_path(directory: Path, kind: str, index: int) -> Path:
    return directory / "chunks" / f"{kind}_{index:05d}.npz"


def check_writable(out: Path) -> None:
    """InputError ("--out") unless ``out`` can be made and written to."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".probe{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise InputError("--out", str(out), f"not writable ({exc.strerror})") from None


def precompute(
    study: StudyConfig,
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    quiet: bool = False,
) -> Path:
    """Compute (or finish) the study's dataset under ``out``; returns its directory. ``workers``:
    threads (local) or Dask workers; ``scheduler``: None (this process), ``local`` (a Dask
    LocalCluster) or a scheduler address."""
    out = Path(out)
    created = next((p for p in [out, *out.parents][::-1] if not p.exists()), None)  # made here
    check_writable(out)
    directory = out / study.dataset_name
    if (directory / "metadata.json").exists():  # say so: a silent return reads as "Dask ran"
        n = len(units(study))
        print(
            f"coopws precompute: dataset complete: reused {n} of {n} chunks of "
            f"{directory.name}; nothing computed",
            file=sys.stderr,
            flush=True,
        )
        return directory
    began = time.perf_counter()
    try:
        dask = connect(scheduler, workers) if scheduler is not None else None  # before any output
    except InputError:
        if created is not None:
            shutil.rmtree(created)  # made by this call and still empty: leave nothing behind
        raise
    todo, run = _resume(study, directory)
    if scheduler is None:
        _warm_up(study)  # before the progress bar: a first use says so on stderr
    store, bar = _store(
        study, directory, sum(work(study, kind, p.shape[0]) for kind, _, p in todo), quiet
    )
    if scheduler is None:
        _run_local(study, todo, store, _threads(workers))
    else:
        _run_dask(*dask, study, todo, store, directory)
    bar.close()
    data = stack("samples", _load(directory, "samples"))
    maps_data = stack("maps", _load(directory, "maps"))
    write_dataset(study, directory, data, maps_data, time.perf_counter() - began, run)
    return directory


def _threads(workers: int | None) -> int:
    """Numba threads per unit: all of them, or ``workers`` (at most numba's maximum)."""
    if not workers:
        return numba.get_num_threads()
    return max(1, min(workers, numba.config.NUMBA_NUM_THREADS))


def _store(study: StudyConfig, directory: Path, total: int, quiet: bool):
    """(store(kind, k, result), progress bar): ``store`` writes one unit's chunk atomically and
    advances the bar over ``total`` points."""
    from tqdm import tqdm

    # cell-points (``work``); tqdm shows the rate and the ETA, the postfix paths/s
    bar = tqdm(
        total=total,
        unit=" cell·pt",
        unit_scale=True,
        disable=quiet,
        desc=study.name,
        dynamic_ncols=True,
    )
    stats = {"paths": 0, "failed": 0}
    start_clock = time.perf_counter()

    def write_chunk(tmp: Path, result) -> None:
        """The unit's arrays as one .npz at ``tmp`` (renamed into place by ``atomic_write``)."""
        with tmp.open("wb") as f:
            np.savez(f, **result.arrays())

    def store(kind: str, k: int, result) -> None:
        """Unit (kind, k)'s chunk written, the progress bar advanced by its work."""
        (directory / "chunks").mkdir(parents=True, exist_ok=True)
        atomic_write(_chunk_path(directory, kind, k), lambda tmp: write_chunk(tmp, result))
        stats["paths"] += int(result.paths)
        stats["failed"] += result.failed_paths
        bar.update(work(study, kind, result.points))
        elapsed = max(time.perf_counter() - start_clock, 1e-9)
        bar.set_postfix(paths_per_s=f"{stats['paths'] / elapsed:.3g}", failed=stats["failed"])

    return store, bar


def _run_local(study: StudyConfig, todo: list, store, threads: int) -> None:
    """The units in this process, two at a time given two threads or more: one unit's Python (grasp
    points, counts) runs while the other's paths are tracked, which holds no GIL. They are stored in
    order, as one at a time would be (a killed run leaves the first units finished); the tracking of
    each runs on ``threads`` threads."""

    def run(kind, k, pts):
        """One unit on this worker thread, with ``threads`` numba threads."""
        numba.set_num_threads(threads)  # numba's thread count is per thread
        return kind, k, run_unit(study, kind, pts)

    in_flight = 2 if threads > 1 else 1
    queue = iter(todo)
    with ThreadPoolExecutor(in_flight, thread_name_prefix="coopws-unit") as pool:
        # one unit more than the threads waits in the pool, for a thread whose unit ends first
        running = deque(pool.submit(run, *unit) for unit in itertools.islice(queue, in_flight + 1))
        while running:
            store(*running.popleft().result())
            running.extend(pool.submit(run, *unit) for unit in itertools.islice(queue, 1))


def _resume(study: StudyConfig, directory: Path) -> tuple[list, dict]:
    """The work units not finished yet, and how many were: a rerun after a kill reuses the chunks
    written."""
    for stale in (directory / "chunks").glob(".*.tmp*"):  # killed between a write and its rename
        stale.unlink()
    every = units(study)
    todo = [
        (kind, k, pts) for kind, k, pts in every if not _chunk_path(directory, kind, k).exists()
    ]
    run = {"chunks": len(every), "chunks_reused": len(every) - len(todo)}
    if run["chunks_reused"]:
        print(
            f"coopws precompute: resuming {directory.name}: reused {run['chunks_reused']} of "
            f"{run['chunks']} finished chunks",
            file=sys.stderr,
            flush=True,
        )
    return todo, run


def _warm_up(study: StudyConfig) -> None:
    """Start solves before the progress bar starts (they are cached on disk per system and seed)."""
    for robot in (study.r1, *study.r2):
        solver_for(ik_system(robot), study.seed, long_run=True)


def connect(scheduler: str, workers: int | None):
    """(client, cluster): ``local`` starts a LocalCluster, anything else is a scheduler address."""
    from dask.distributed import Client, LocalCluster

    if scheduler == "local":
        cluster = LocalCluster(
            n_workers=workers or os.cpu_count(),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        return Client(cluster), cluster
    try:
        _refuses_at_once(scheduler)
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        why = " ".join(str(exc).split())  # one line
        kind = f"{exc.__class__.__name__}: {why}" if why else exc.__class__.__name__
        problem = f"cannot reach the Dask scheduler ({kind})"
        raise InputError("--scheduler", scheduler, problem) from None
    # a lost scheduler is reported by one line (RunFault), not by the client's logged tracebacks
    for handler in logging.getLogger("distributed").handlers:
        handler.setLevel(logging.CRITICAL)
    return client, None


def _refuses_at_once(scheduler: str) -> None:
    """Raise OSError at once where nothing listens at a tcp:// address (ValueError for one without
    a port, as the client would): the client retries a refused connection for its whole timeout.
    A tls:// address is left to the client (a probe would log a failed handshake there)."""
    from distributed.comm.addressing import parse_address, parse_host_port

    scheme, location = parse_address(scheduler)
    if scheme == "tcp":
        with socket.create_connection(parse_host_port(location), timeout=10.0):
            pass


def _run_dask(client, cluster, study, todo, store, directory) -> None:
    """The study's units on the Dask workers of ``client``, stored as they finish."""
    tasks = {(kind, k): (run_unit, study, kind, pts) for kind, k, pts in todo}
    run_on_dask(client, cluster, tasks, lambda key, result: store(*key, result), directory)


def run_on_dask(client, cluster, tasks: dict, store, directory: Path) -> None:
    """Every task ``key -> (function, *args)`` on the Dask workers of ``client``, each result
    stored by ``store(key, result)`` as it finishes (RunFault when the run breaks off: what is
    stored stays for a rerun); the client and its cluster are closed after."""
    from concurrent.futures import CancelledError

    from dask.distributed import as_completed
    from distributed.scheduler import KilledWorker

    try:
        futures = {client.submit(fn, *args, pure=False): key for key, (fn, *args) in tasks.items()}
        for future in as_completed(futures):
            try:
                result = future.result()
            except (OSError, TimeoutError, CancelledError, KilledWorker) as exc:  # OSError: comm
                raise RunFault(
                    f"the Dask run broke off ({exc.__class__.__name__}: lost the scheduler or too "
                    f"many workers); the finished chunks are kept in {directory}: rerun to resume"
                ) from None
            store(futures[future], result)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _load(directory: Path, kind: str) -> list:
    """Every stored chunk of one kind, in index order (the names are zero-padded)."""
    return [np.load(p) for p in sorted((directory / "chunks").glob(f"{kind}_*.npz"))]
