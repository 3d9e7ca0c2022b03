"""Kernel and start-solution caches are keyed by content: the system and the code that made them."""

import os
import shutil
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import numpy as np
import pytest

from coopws.files import cache_dir
from coopws.model.robot_files import load_robot
from coopws.numerics import codegen, kernels, start
from coopws.numerics.codegen import KERNEL_MODULES
from coopws.numerics.kernels import kernels_for
from coopws.numerics.start import START_MODULES, start_solution
from coopws.numerics.structure import split
from coopws.numerics.systems import ik_system
from coopws.sourcedigest import PACKAGE, import_closure, source_digest
from coopws.study.config import DATA_MODULES


@pytest.mark.parametrize(
    "module, code_edit",
    [
        ("numerics.homotopies", ("repr(float(expr))", "repr(float(expr) + 0.0)")),
        ("numerics.codegen", ("UNROLL_MAX = 7", "UNROLL_MAX = 8")),
        ("numerics.tracker", ("\nimport ", "\nimport math as _edited\nimport ")),
        ("numerics.start", ("max_steps=300", "max_steps=301")),
        ("numerics.solve", ("DUPLICATE_TOL = 1e-7", "DUPLICATE_TOL = 2e-7")),
    ],
)
def test_a_code_edit_changes_the_cache_key_and_a_docstring_edit_does_not(
    tmp_path, module, code_edit
):
    for name in ("docs", "code"):
        shutil.copytree(PACKAGE, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    rel = Path(*module.split(".")).with_suffix(".py")
    source = (PACKAGE / rel).read_text()
    old, new = code_edit
    doc = source.index('"""')  # the module docstring, after a leading "# size:" comment if any
    assert source.count(old) >= 1
    (tmp_path / "docs" / rel).write_text(source[:doc] + '"""Edited. ' + source[doc + 3 :])
    (tmp_path / "code" / rel).write_text(source.replace(old, new, 1))
    # the start solve runs the kernels and the tracker; the kernels do not run the tracker or the
    # solve
    expected = {
        "kernels": {"numerics.homotopies", "numerics.codegen"},
        "starts": {"numerics.homotopies", "numerics.codegen", "numerics.tracker", "numerics.start"},
    }
    for cache, roots in {"kernels": KERNEL_MODULES, "starts": START_MODULES}.items():
        here = source_digest(roots)
        assert source_digest(roots, tmp_path / "docs") == here
        assert (source_digest(roots, tmp_path / "code") != here) == (module in expected[cache]), (
            cache,
            module,
        )


def test_a_new_module_the_numerics_import_is_in_the_digest_without_a_list(tmp_path):
    """No hand-kept list: a module that codegen starts to import joins the kernel, start and data
    digests (two copies of the package, one with the new module imported)."""
    for name in ("before", "after"):
        shutil.copytree(PACKAGE, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "after" / "numerics" / "newpiece.py").write_text(
        '"""A new piece."""\nSCALE = 2.0\n'
    )
    codegen_file = tmp_path / "after" / "numerics" / "codegen.py"
    source = codegen_file.read_text()
    anchor = "from .unrolled_lu import UnrolledLU\n"
    assert anchor in source
    codegen_file.write_text(source.replace(anchor, anchor + "from .newpiece import SCALE\n"))
    for roots in (KERNEL_MODULES, START_MODULES, DATA_MODULES):
        assert "numerics.newpiece" in import_closure(roots, tmp_path / "after")
        assert "numerics.newpiece" not in import_closure(roots, tmp_path / "before")
        assert source_digest(roots, tmp_path / "after") != source_digest(roots, tmp_path / "before")
    # the kernels depend on the generator, not on the robot model that builds the systems
    assert not any(m.startswith("model") for m in import_closure(KERNEL_MODULES))
    # the site, the viewer and the CLI are in no data digest
    assert not any(m.startswith(("report", "viewer", "cli")) for m in import_closure(DATA_MODULES))


def test_the_cache_files_are_named_by_system_and_code():
    """Kernels by the system's structure and the generating code; start solutions by the system
    itself, the seed and the solving code."""
    system = ik_system(load_robot("planar2"))
    structure = split(system).structure.digest
    assert structure != system.digest
    assert (
        kernels_for(system).path
        == cache_dir() / "kernels" / f"k_{structure}_{source_digest(KERNEL_MODULES)}.py"
    )
    start_solution(system, seed=0)
    assert (
        cache_dir() / "starts" / f"{system.digest}_seed0_{source_digest(START_MODULES)}.npz"
    ).is_file()
    # no hand-bumped version constants left to forget
    assert not hasattr(codegen, "CODEGEN_VERSION") and not hasattr(start, "START_VERSION")
    assert (
        source_digest(KERNEL_MODULES) in Path(kernels_for(system).path).read_text().splitlines()[0]
    )


def test_a_first_use_says_so_on_stderr_and_a_second_is_silent(tmp_path):
    """A fresh cache: one line on stderr naming what is prepared and where it is cached; stdout
    stays the JSON record. The second run finds everything cached and prints nothing on stderr."""
    import json
    import os
    import subprocess
    import sys

    coopws = str(Path(sys.executable).with_name("coopws"))
    env = {**os.environ, "COOPWS_CACHE": str(tmp_path / "cache")}
    runs = [
        subprocess.run(
            [coopws, "solve", "planar2", "1.2", "0.5", "--json"],
            capture_output=True,
            text=True,
            env=env,
            check=True,
        )
        for _ in range(2)
    ]
    first, second = runs
    assert json.loads(first.stdout)["m"] == json.loads(second.stdout)["m"] == 2
    lines = first.stderr.splitlines()
    assert (
        len(lines) == 1
        and "first use" in lines[0]
        and "once" in lines[0]
        and str(tmp_path / "cache") in lines[0]
    )
    assert second.stderr == ""


def _at_once(call, count=2):
    """``call()`` in ``count`` threads started together; their results."""
    barrier = threading.Barrier(count)
    results = [None] * count

    def run(i):
        barrier.wait()
        results[i] = call()

    threads = [threading.Thread(target=run, args=(i,)) for i in range(count)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return results


def test_processes_needing_one_start_solve_at_once_solve_it_once(tmp_path, monkeypatch):
    """The second caller waits for the first's start solve and reads it (a lock file per entry;
    threads here, whose separate opens of the lock file exclude each other as processes do)."""
    monkeypatch.setenv("COOPWS_CACHE", str(tmp_path))
    system = ik_system(load_robot("planar2"))
    solved = []
    solve = start._solve_start

    def counted(*args):
        solved.append(threading.get_ident())
        time.sleep(0.5)  # long enough for the other thread to arrive meanwhile
        return solve(*args)

    monkeypatch.setattr(start, "_solve_start", counted)
    first, second = _at_once(lambda: start_solution(system, seed=7))
    assert len(solved) == 1
    np.testing.assert_array_equal(first.solutions, second.solutions)


def test_processes_needing_one_uncompiled_structure_at_once_compile_it_in_turn(monkeypatch):
    """No two callers compile a structure's kernels at the same time: the second waits for the
    first (then loads numba's cache, which the first has written). A waiter's share from the other
    end (tested below) is left out: it overlaps by design."""
    system = ik_system(load_robot("planar2"))
    spans = []
    compile_ = kernels._compile
    monkeypatch.setattr(kernels, "compile_aside", lambda path, no_total_degree: None)

    def timed(*args, **kwargs):
        begin = time.monotonic()
        time.sleep(0.3)
        out = compile_(*args, **kwargs)
        spans.append((begin, time.monotonic()))
        return out

    monkeypatch.setattr(kernels, "_compile", timed)
    monkeypatch.setattr(kernels, "_LOADED", {})  # as in a fresh process
    _at_once(lambda: kernels_for(system))
    (b1, e1), (b2, e2) = sorted(spans)
    assert e1 <= b2


def test_a_finished_start_is_read_without_the_lock(monkeypatch):
    """A cached start solution is read without taking its lock file (a read-only cache, a shared
    one on a file system without locks)."""
    system = ik_system(load_robot("planar2"))
    first = start_solution(system, seed=0)

    def no_lock(path):
        raise AssertionError(f"locked {path} to read a finished entry")

    monkeypatch.setattr(start, "exclusive", no_lock)
    np.testing.assert_array_equal(start_solution(system, seed=0).solutions, first.solutions)


def test_numbas_cache_recompiles_a_function_when_a_module_it_inlines_from_changes(tmp_path):
    """numba alone checks only a cached function's own file: the lane tracker would keep the old
    machine code of tracker.py's step rules it inlines. A copy of the package with two probe
    modules, b's cached function inlining a's helper: after an edit of a alone, b answers anew."""
    package = tmp_path / "copy" / "coopws"
    shutil.copytree(PACKAGE, package, ignore=shutil.ignore_patterns("__pycache__"))
    helper = "import numba\n\n\n@numba.njit(inline='always')\ndef scale(x):\n    return {} * x\n"
    (package / "numerics" / "probe_a.py").write_text(helper.format("2.0"))
    (package / "numerics" / "probe_b.py").write_text(
        "import numba\n\nfrom .probe_a import scale\n\n\n"
        "@numba.njit(cache=True)\ndef twice(x):\n    return scale(x)\n"
    )
    env = {
        **os.environ,
        "PYTHONPATH": str(package.parent),
        "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
        "COOPWS_CACHE": str(tmp_path / "cache"),
    }
    probe = (
        "from coopws.numerics.probe_b import twice; "
        "print(twice(1.0), sum(twice.stats.cache_hits.values()))"
    )

    def answer():
        command = [sys.executable, "-c", probe]
        run = subprocess.run(command, env=env, cwd=package.parent, capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        return run.stdout.split(maxsplit=1)

    assert answer()[0] == "2.0"
    assert answer() == ["2.0", "1\n"]  # from the cache
    (package / "numerics" / "probe_a.py").write_text(helper.format("3.0"))
    assert answer()[0] == "3.0"


def _held(lock: Path):
    """The lock held through a handle of its own, as another process would hold it."""
    import fcntl

    handle = open(lock, "a")
    fcntl.flock(handle, fcntl.LOCK_EX)
    return handle


def test_a_process_waiting_for_another_one_compiling_a_structure_compiles_from_the_other_end(
    tmp_path, monkeypatch
):
    """While another process holds a structure's compile lock, ``kernels_for`` compiles the
    parameter homotopy's functions from the last one back (the claims leave it those the other
    has not reached) instead of idling, then waits and loads; with the lock free it takes no such
    share."""
    monkeypatch.setenv("COOPWS_CACHE", str(tmp_path))
    monkeypatch.setattr(kernels, "_LOADED", {})
    shares = []
    monkeypatch.setattr(
        kernels,
        "compile_aside",
        lambda path, no_total_degree: shares.append((path, no_total_degree)),
    )
    system = ik_system(load_robot("planar2"))
    path = kernels.kernel_path(system)
    path.parent.mkdir(parents=True)
    holder = _held(path.with_suffix(".lock"))
    waiting = threading.Thread(target=kernels_for, args=(system,))
    waiting.start()
    deadline = time.monotonic() + 30
    while not shares and time.monotonic() < deadline:
        time.sleep(0.05)
    assert waiting.is_alive()  # its share done, it waits for the lock
    holder.close()
    waiting.join(120)
    assert shares == [(path, True)] and kernels.kernels_ready(system)
    monkeypatch.setattr(kernels, "_LOADED", {})
    path.with_suffix(".ready").unlink()
    kernels_for(system)
    assert shares == [(path, True)]


def _fake_kernel_module(tmp_path, compiled):
    """A kernel module's stand-in: ``param_endpoint`` calls ``param_factor``; compiling a function
    records its name in ``compiled``."""
    source = "def param_factor(B): pass\ndef param_endpoint(B): param_factor(B)\n"
    source += "def param_velocity(B): pass\n"
    namespace = {}
    exec(source, namespace)

    class Dispatcher:
        def __init__(self, name):
            self.py_func, self.name = namespace[name], name

        def compile(self, signature):
            compiled.append(self.name)

    names = ["param_factor", "param_endpoint", "param_velocity"]
    module = types.SimpleNamespace(
        __file__=str(tmp_path / "k_fake.py"), SIGNATURES=dict.fromkeys(names, "sig")
    )
    for name in names:
        setattr(module, name, Dispatcher(name))
    return module


@pytest.mark.parametrize("reverse", [False, True])
def test_a_function_another_process_is_compiling_is_left_to_it_and_its_callers_wait_for_it(
    tmp_path, reverse
):
    """Two processes sharing a structure's compile (a first use and its helper, a waiter from the
    other end) never compile one function twice: a function whose claim is held elsewhere is
    skipped, as is a caller of it (numba would compile the callee with it); both are loaded once the
    claim is free, the callee first."""
    compiled = []
    module = _fake_kernel_module(tmp_path, compiled)
    holder = _held(tmp_path / "k_fake.param_factor.lock")
    compiling = threading.Thread(
        target=kernels._compile, args=(module, "param_", reverse), daemon=True
    )
    try:
        compiling.start()
        deadline = time.monotonic() + 10
        while not compiled and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.2)
        assert compiling.is_alive() and compiled == ["param_velocity"]
    finally:
        holder.close()
    compiling.join(10)
    assert compiled == ["param_velocity", "param_factor", "param_endpoint"]
