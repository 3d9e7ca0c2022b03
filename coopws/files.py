"""Where coopws keeps its caches, and writing files so that no reader, and no rerun after a kill,
ever sees one half-written."""

from __future__ import annotations

import os
import threading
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
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}-{threading.get_ident()}")  # per writer
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def exclusive(lock: Path, wait: bool = True) -> Iterator[bool]:
    """Run the block holding an exclusive lock on the file ``lock`` (created if missing), so that
    processes needing the same cache entry at once compute it once: the others wait, then read it.
    Where there is no lock to take (no flock, as on Windows; a read-only cache; a file system
    without locks, as some network mounts) the block runs unlocked: the work may then be done
    twice, never half-written (``atomic_write``). Never nest two blocks on one file in one process:
    the second would wait on the first. With ``wait=False`` the block runs at once and is given
    False where another holds the lock (True otherwise)."""
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        handle = open(lock, "a")  # closing it releases the lock
    except OSError:
        yield True
        return
    with handle:
        try:
            if fcntl is not None:
                fcntl.flock(handle, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        except OSError:
            pass
        yield True


def held_elsewhere(lock: Path) -> bool:
    """Whether another process (or another open handle) holds the lock on ``lock`` now; False where
    there are no locks to take (``exclusive``). Not for a lock another thread of this process may
    hold: on NFS, flock is emulated by POSIX locks, which belong to the process, and the probe
    would release the other thread's lock (``solve.solver_for`` keeps first uses to one thread)."""
    with exclusive(lock, wait=False) as free:
        return not free
