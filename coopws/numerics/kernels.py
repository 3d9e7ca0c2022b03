"""The generated kernels on disk and in memory: one module per structure under the cache directory,
written once (atomically), imported, and compiled by numba for the signatures it lists
(``SIGNATURES``: the parameter homotopy's at load, the rest at their first use or in the helper
process of a first use, ``first_use.prepare_first_use``); numba's ``cache=True`` keeps the machine
code beside the module, so a second run, or another arm of the same structure, compiles nothing.
``kernels_for`` binds a structure's compiled steps to one system's coefficients.

Two tiers where a system has a shared form (``PolynomialSystem.shared``: an arm's equations with
every number a coefficient, zeros included, one program for every 6-joint pose arm, another for
every 3-joint position arm, another for every planar 2-joint one): ``tiered`` picks the system whose
kernels a solver runs. A new arm answers at once with the shared kernels while its own, sparser and
faster per path (BENCHMARKS.md, session 15), compile in a process of their own for later runs
(``COOPWS_KERNELS`` chooses otherwise: ``specialised`` or ``shared`` always).
"""

from __future__ import annotations

import importlib.util
import os
import pickle
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..errors import InputError
from ..files import atomic_write, cache_dir, exclusive, held_elsewhere
from ..sourcedigest import source_digest
from .codegen import KERNEL_MODULES, kernel_source
from .structure import split

if TYPE_CHECKING:
    from .systems import PolynomialSystem


class LaneSteps(NamedTuple):
    """newton without and with the update, chord and endpoint, each over the LANES lanes of a lane
    block."""

    velocity: object
    newton: object
    chord: object
    endpoint: object


class Steps(NamedTuple):
    """One homotopy's compiled functions (see the module docstring), shared by every system of a
    structure; ``lanes`` is None where the factorisation is the dense LU."""

    newton: object
    chord: object
    endpoint: object
    lanes: LaneSteps | None


@dataclass(frozen=True, eq=False)
class Homotopy:
    """A homotopy of one system: its structure's compiled ``steps`` and the system's
    ``coefficients`` (m,) float64, which end every data row the steps read."""

    steps: Steps
    coefficients: np.ndarray

    def rows(self, data: np.ndarray) -> np.ndarray:
        """``data`` (T, d) complex, each row with the coefficients appended: (T, d + m) complex."""
        data = np.atleast_2d(np.asarray(data, dtype=np.complex128))
        tail = np.broadcast_to(
            self.coefficients.astype(np.complex128), (data.shape[0], self.coefficients.size)
        )
        return np.ascontiguousarray(np.hstack([data, tail]))


@dataclass(frozen=True)
class Kernels:
    """The compiled homotopies of one system: ``param`` (parameter homotopy), ``total_degree`` (the
    start solve's; None for a system that starts from its witness), and the generated module's
    ``path``."""

    system: PolynomialSystem
    param: Homotopy
    total_degree: Homotopy | None
    path: Path


_LOADED: dict[str, tuple[Steps, Steps]] = {}
TIERS = ("auto", "specialised", "shared")


def kernel_path(system: PolynomialSystem) -> Path:
    """Where the kernels of ``system``'s structure are cached (keyed by the structure and the
    generating code)."""
    digest = split(system).structure.digest
    return cache_dir() / "kernels" / f"k_{digest}_{source_digest(KERNEL_MODULES)}.py"


def _import_kernels(path: Path):
    """The generated module at ``path``, imported (nothing in it is compiled yet)."""
    name = f"coopws_kernels_{path.stem.removeprefix('k_')}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def _compile(module, prefix: str, reverse: bool = False) -> None:
    """Compile (or load from numba's cache) the module's ``prefix`` functions for their signatures,
    in the module's order or the reverse, each after the module's functions it calls. A function
    another process is compiling (its claim, a lock beside the module, is held) is left to it and
    loaded once the rest is done and its claim is free: two processes sharing a structure's
    compile never compile one function twice."""
    names = [name for name in module.SIGNATURES if name.startswith(prefix)]
    done: set[str] = set()

    def attempt(name: str, wait: bool) -> bool:
        # numba would compile a callee not loaded yet as part of its caller, claimed or not
        callees = set(getattr(module, name).py_func.__code__.co_names) & set(names)
        if not all(callee in done or attempt(callee, wait) for callee in callees):
            return False
        with exclusive(Path(module.__file__).with_suffix(f".{name}.lock"), wait=wait) as mine:
            if mine:
                getattr(module, name).compile(module.SIGNATURES[name])
                done.add(name)
            return mine

    left = [
        name
        for name in (names[::-1] if reverse else names)
        if name not in done and not attempt(name, wait=False)
    ]
    for name in left:
        if name not in done:
            attempt(name, wait=True)


def compile_aside(path: Path, no_total_degree: bool, from_the_end: bool = False) -> None:
    """The helper's share of a first use (``first_use.prepare_first_use``), compiled into numba's
    cache: for a total-degree start the total-degree functions of the module at ``path``, then (for
    either start) the parameter homotopy's from the last one back, while the first process compiles
    those from the first on. ``from_the_end``: the first process's turn once its own are done, the
    total-degree functions from the other end (each process loads from the cache what the other has
    finished)."""
    module = _import_kernels(Path(path))
    if not no_total_degree:
        _compile(module, "total_degree_", reverse=from_the_end)
    if not from_the_end:
        _compile(module, "param_", reverse=True)


def _ready(path: Path) -> Path:
    """The stamp a process leaves once the parameter homotopy's functions of ``path`` are in
    numba's cache."""
    return path.with_suffix(".ready")


def _stamp_ready(path: Path) -> None:
    if not _ready(path).exists():
        try:
            _ready(path).touch()
        except OSError:  # a read-only cache: the kernels are there all the same
            pass


def kernels_ready(system: PolynomialSystem) -> bool:
    """The parameter homotopy's kernels of ``system``'s structure are compiled (a process has
    loaded or compiled them since the module was written; in a read-only cache, the module is
    there)."""
    path = kernel_path(system)
    return _ready(path).exists() or (path.exists() and not os.access(path.parent, os.W_OK))


def failed_compile(system: PolynomialSystem) -> Path | None:
    """The error report a background compile of ``system``'s kernels left, if it failed (no other
    is started while it is there: delete it to try again)."""
    report = kernel_path(system).with_suffix(".failed")
    return report if report.exists() else None


# the helper of ``compile_in_background``: any error, its import's included, goes to argv[1]
_COMPILE_IN_BACKGROUND = """import sys, traceback
try:
    import os, pickle
    os.nice(10)  # the answer of the process that started it comes first
    from coopws.numerics.kernels import kernels_for
    kernels_for(pickle.load(sys.stdin.buffer))
except BaseException:
    with open(sys.argv[1], "w") as report:
        report.write(traceback.format_exc())
    raise
"""


def compile_in_background(system: PolynomialSystem) -> subprocess.Popen | None:
    """``kernels_for(system)`` (pickled to it: its kernels compiled, the ready stamp left) in a
    process of its own that outlives this one, at a lower priority; a failure leaves its report
    (``failed_compile``), a killed process nothing (the next use starts another). None where the
    cache is not writable."""
    path = kernel_path(system)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    if not os.access(path.parent, os.W_OK):
        return None
    helper = subprocess.Popen(
        [sys.executable, "-c", _COMPILE_IN_BACKGROUND, str(path.with_suffix(".failed"))],
        stdin=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # not stopped with this process or by its terminal's ^C
    )
    helper.stdin.write(pickle.dumps(system))
    helper.stdin.close()
    return helper


def kernel_tier(default: str = "auto") -> str:
    """$COOPWS_KERNELS, else ``default``: auto (``tiered``), specialised or shared."""
    tier = os.environ.get("COOPWS_KERNELS", default)
    if tier not in TIERS:
        raise InputError("COOPWS_KERNELS", tier, f"must be one of {', '.join(TIERS)}")
    return tier


def tiered(
    system: PolynomialSystem, tier: str = "auto"
) -> tuple[PolynomialSystem, PolynomialSystem | None]:
    """(the system whose kernels to run, the one to compile in the background or None) for
    ``system`` and its shared form, if it has one. ``auto``: its own kernels where they are
    compiled; else the shared ones where those are (its own compile aside); else its own now and
    the shared ones aside, for the next arm. ``specialised``: its own always; ``shared``: the shared
    form always. A pose arm with no exact zero or right angle has one program for both."""
    if system.shared is None or tier == "specialised":
        return system, None
    shared = system.shared()
    if tier == "shared":
        return shared, None
    if kernel_path(shared) == kernel_path(system):
        return system, None
    if kernels_ready(system):
        return system, None
    if kernels_ready(shared):
        return shared, system
    return system, shared


def write_kernels(system: PolynomialSystem) -> Path:
    """The path of the generated module of ``system``, written first if it is not there yet."""
    path = kernel_path(system)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists():  # atomic: concurrent workers never import a half-written file
        atomic_write(path, lambda tmp: tmp.write_text(kernel_source(system)))
    return path


def kernels_for(system: PolynomialSystem) -> Kernels:
    """The compiled kernels of ``system``: its structure's, generated and compiled on first use only
    (the parameter homotopy's now, the total-degree homotopy's at their first use: only a start
    solve needs them), with the system's coefficients. A system with the structure of one already
    compiled compiles nothing.

    Keyed by the structure and the code that generates them (``KERNEL_MODULES``: codegen and its
    imports)."""
    path = kernel_path(system)
    key = path.stem.removeprefix("k_")
    if key not in _LOADED:
        lock = path.with_suffix(".lock")
        if not kernels_ready(system) and held_elsewhere(lock):
            # another process is compiling them: take those it has not reached from the other end
            # rather than idle
            compile_aside(write_kernels(system), no_total_degree=True)
        with exclusive(lock):  # another process compiling it: wait, then load
            module = _import_kernels(write_kernels(system))
            _compile(module, "param_")
            _stamp_ready(path)

        def steps(prefix):
            if not hasattr(module, f"{prefix}_newton"):
                return None  # no total-degree homotopy: the system starts from its witness
            lanes = None
            if hasattr(module, f"{prefix}_lanes_velocity"):
                lanes = LaneSteps(
                    *(getattr(module, f"{prefix}_lanes_{f}") for f in LaneSteps._fields)
                )
            return Steps(*(getattr(module, f"{prefix}_{f}") for f in Steps._fields[:3]), lanes)

        _LOADED[key] = (steps("param"), steps("total_degree"))
    param, total_degree = _LOADED[key]
    values = split(system).values
    return Kernels(
        system,
        Homotopy(param, values),
        None if total_degree is None else Homotopy(total_degree, values),
        path,
    )
