"""Where coopws keeps its caches, and writing files so that no reader, and no rerun after a kill,
ever sees one half-written."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows: no flock, so the blocks run unlocked
    fcntl = None


def cache_dir() -> Path:
    """The cache root (kernels, start solutions, code digests): $COOPWS_CACHE or ~/.cache/coopws."""
    root = os.environ.get("COOPWS_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "coopws"
    )
    return Path(root)


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """``write(tmp)`` to a temporary file beside ``path``, then rename it over ``path`` (atomic)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def exclusive(lock: Path) -> Iterator[None]:
    """Run the block holding an exclusive lock on the file ``lock`` (created if missing), so that
    processes needing the same cache entry at once compute it once: the others wait, then read it.
    Where there is no lock to take (no flock, as on Windows; a read-only cache; a file system
    without locks, as some network mounts) the block runs unlocked: the work may then be done
    twice, never half-written (``atomic_write``). Never nest two blocks on one file in one process:
    the second would wait on the first."""
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        handle = open(lock, "a")  # closing it releases the lock
    except OSError:
        yield
        return
    with handle:
        try:
            if fcntl is not None:
                fcntl.flock(handle, fcntl.LOCK_EX)
        except OSError:
            pass
        yield


def held_elsewhere(lock: Path) -> bool:
    """Whether another process (or another open handle) holds the lock on ``lock`` now; False where
    there are no locks to take (``exclusive``)."""
    if fcntl is None or not lock.exists():
        return False
    try:
        with open(lock, "a") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    return False
