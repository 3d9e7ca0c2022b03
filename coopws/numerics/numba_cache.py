"""numba's on-disk cache keyed by the code a function is made of, not by its own file alone.

numba reuses a cached function while its source file's time stamp and size are unchanged, even when
a function it inlines from another module has changed (the lane tracker inlines the step rules of
``tracker``, the lane block's accessors of ``kernel_runtime``): an edit there would keep running the
old machine code. For coopws's own modules the source stamp also holds the digest of the module's
import closure (``sourcedigest.source_digest``), so an edit anywhere in it compiles anew. The
generated kernels need none of this: their file names hold their generator's digest.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from numba.core.caching import CacheImpl

from ..sourcedigest import PACKAGE, source_digest

_NUMBAS_OWN = tuple(CacheImpl._locator_classes)


@cache
def _module_name(py_file: str) -> str | None:
    """The module of ``py_file`` relative to the package ("numerics.lanes"), None outside it."""
    try:
        relative = Path(py_file).resolve().relative_to(PACKAGE.resolve())
    except ValueError:
        return None
    parts = relative.with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


class ClosureStampedLocator:
    """numba's own locator for the file (the cache's place), its source stamp extended by the
    digest of the module's import closure."""

    def __init__(self, inner, module: str):
        self._inner, self._module = inner, module
        self._py_file = inner._py_file  # numba's warnings name it

    def ensure_cache_path(self):
        """numba's: the cache directory exists and is writable."""
        self._inner.ensure_cache_path()

    def get_cache_path(self):
        """numba's: where the file's cache lives."""
        return self._inner.get_cache_path()

    def get_disambiguator(self):
        """numba's: what tells apart files of one name."""
        return self._inner.get_disambiguator()

    def get_source_stamp(self):
        """numba's stamp of the file, and the digest of the module's import closure: a cached index
        with another stamp is discarded."""
        return self._inner.get_source_stamp(), source_digest((self._module,))

    @classmethod
    def from_function(cls, py_func, py_file):
        """The locator of a function defined in a coopws module, None for any other."""
        module = _module_name(py_file)
        if module is None:
            return None
        for locator in _NUMBAS_OWN:
            inner = locator.from_function(py_func, py_file)
            if inner is not None:
                return cls(inner, module)
        return None


if ClosureStampedLocator not in CacheImpl._locator_classes:
    CacheImpl._locator_classes.insert(0, ClosureStampedLocator)
