"""Homotopy continuation: polynomial systems (sympy) -> generated numba kernels -> the tracker
(scalar and SIMD lanes) -> the start solve at random complex p* -> the parameter homotopy to every
target (``solve.Solver``). Pure functions over arrays; caches are content-addressed on disk.
"""

# before any module of the package defines a cached function: numba's cache keyed by import closures
from . import numba_cache  # noqa: F401
