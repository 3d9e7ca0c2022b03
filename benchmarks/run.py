"""`make bench`: speed figures with the machine's description (FULL=1 adds the paper-scale PUMA
study).

Every figure is measured here, in this run; nothing is copied from elsewhere.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import textwrap
import time
from functools import partial
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]


# the SIMD extensions that matter for the tracker's double-precision arithmetic
ISA_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512vl")


def lane_instructions() -> str:
    """What the compiler made of PUMA IK's lane newton step: its vector arithmetic instructions by
    register width, packed (…pd) against scalar (…sd). Compiled afresh (that function alone), since
    numba cannot show the assembly of cached code."""
    import re
    import types as pytypes
    from collections import Counter

    from coopws import api
    from coopws.numerics.codegen import kernel_source
    from coopws.numerics.systems import ik_system

    module = pytypes.ModuleType("lane_asm")
    exec(
        compile(
            kernel_source(ik_system(api.load_robot("puma3"))).replace("cache=True", "cache=False"),
            "lane_asm",
            "exec",
        ),
        module.__dict__,
    )
    module.param_lanes_newton.compile(module.SIGNATURES["param_lanes_newton"])
    asm = "\n".join(module.param_lanes_newton.inspect_asm().values())
    kinds = Counter()
    for op, operands in re.findall(r"^\s+(v\w+?(?:pd|sd))\s+(.*)$", asm, re.M):
        width = "zmm" if "zmm" in operands else "ymm" if "ymm" in operands else "xmm"
        kinds["scalar" if op.endswith("sd") else f"packed {width}"] += 1
    return ", ".join(f"{k} {v}" for k, v in sorted(kinds.items()))


def machine() -> str:
    from coopws.numerics.kernel_runtime import LANES

    cpu, flags = "unknown CPU", set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and cpu == "unknown CPU":
                cpu = line.split(":", 1)[1].strip()
            elif line.startswith("flags") and not flags:
                flags = set(line.split(":", 1)[1].split())
    except OSError:
        pass
    isa = " ".join(f for f in ISA_FLAGS if f in flags) or "unknown"
    return (
        f"{cpu}; ISA {isa}; tracker lanes {LANES} (paths per lane block; lane newton step's double "
        f"arithmetic: {lane_instructions()}); {os.cpu_count()} cores; "
        f"numba {numba.__version__} ({numba.config.NUMBA_NUM_THREADS} threads); "
        f"numpy {np.__version__}; "
        f"Python {platform.python_version()}; {platform.platform()}"
    )


def timed(fn, repeat=3):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def first_run_compile() -> float:
    script = "from coopws import api; api.solve_points('puma3', [[0.3, 0.2, 0.1]])"
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "COOPWS_CACHE": cache, "NUMBA_CACHE_DIR": os.path.join(cache, "numba")}
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", script], env=env, check=True, capture_output=True)
        return time.perf_counter() - t


def _first_use_arms(kind: str, rng) -> tuple[list[str], list[float]]:
    """Two random arms of one structure (general 3R, or planar 2R) as robot files, and a point the
    second reaches (FK of a configuration inside its limits)."""
    from tests import oracle_pieper
    from tests.support import arm_toml, planar_toml, random_arm, random_limits

    if kind == "3R":
        arms = [random_arm(rng) for _ in range(2)]
        texts = [arm_toml(arm, f"first-use-{k}") for k, arm in enumerate(arms)]
        q = np.radians([(lo + hi) / 2 for *_, lo, hi in arms[1]["rows"]])
        return texts, list(oracle_pieper.fk(arms[1], q))
    arms = [
        {"links": [(float(rng.uniform(0.3, 1.2)), 0.0, *random_limits(rng)) for _ in range(2)]}
        for _ in range(2)
    ]
    texts = [planar_toml(arm, f"first-use-{k}") for k, arm in enumerate(arms)]
    q = np.radians([(lo + hi) / 2 for *_, lo, hi in arms[1]["links"]])
    return texts, list(oracle_pieper.planar_fk(arms[1], q))


def first_use_figures(figures: dict) -> None:
    """Wall time of `coopws solve` on a new arm (process start, imports, system, kernels, start
    solve, the answer): with another arm of its structure already in the cache, after `make install`
    (the shared trackers and the position arms' shared kernels compiled:
    ``first_use.compile_at_install``), and with every cache empty (coopws's and numba's: the
    trackers compile too)."""
    coopws = str(Path(sys.executable).with_name("coopws"))
    installed = "from coopws.numerics.first_use import compile_at_install; compile_at_install()"
    for kind in ("3R", "2R"):
        texts, point = _first_use_arms(kind, np.random.default_rng(7))
        with tempfile.TemporaryDirectory() as tmp:
            files = [Path(tmp) / f"arm{k}.toml" for k in range(2)]
            for file, text in zip(files, texts):
                file.write_text(text)
            solve = [coopws, "solve", "--json", "--", str(files[1]), *map(str, point)]
            for label in ("structure_cached", "after_make_install", "empty_cache"):
                cache = Path(tmp) / label
                env = {**os.environ, "COOPWS_CACHE": str(cache)}
                if label == "structure_cached":  # another arm of the same structure first
                    other = [coopws, "solve", str(files[0]), *map(str, point)]
                    subprocess.run(other, env=env, check=True, capture_output=True)
                    _both_tiers_compiled(cache, files[0])
                else:
                    env["NUMBA_CACHE_DIR"] = str(cache / "numba")
                if label == "after_make_install":
                    subprocess.run([sys.executable, "-c", installed], env=env, check=True)
                began = time.perf_counter()
                subprocess.run(solve, env=env, check=True, capture_output=True)
                figures[f"first_use_{kind}_{label}_s"] = time.perf_counter() - began
                _both_tiers_compiled(cache, files[1])  # the tier left to the background


def _both_tiers_compiled(cache: Path, arm: Path, timeout_s: float = 600.0) -> None:
    """Wait until both tiers' kernels of ``arm`` are compiled in ``cache`` (a ready stamp, or a
    failure's report): the tier a first use leaves to a background process would slow the next
    figure."""
    from coopws import api
    from coopws.numerics.kernels import kernel_path
    from coopws.numerics.systems import ik_system

    own = ik_system(api.load_robot(str(arm)))
    stems = [cache / "kernels" / kernel_path(s).stem for s in (own, own.shared())]
    deadline = time.monotonic() + timeout_s
    while not all(
        stem.with_suffix(".ready").exists() or stem.with_suffix(".failed").exists()
        for stem in stems
    ):
        if time.monotonic() > deadline:
            raise RuntimeError(f"background compiles still running after {timeout_s:.0f} s")
        time.sleep(0.2)


def study_run(config: Path, label: str) -> dict:
    """`coopws precompute` end to end in a child process: interpreter start, imports and the start
    solves included (a fresh start-solve cache), with a warm kernel cache and a cold output
    directory."""
    from coopws.files import cache_dir

    with tempfile.TemporaryDirectory() as out, tempfile.TemporaryDirectory() as cache:
        os.symlink(cache_dir() / "kernels", Path(cache) / "kernels")
        # VmHWM, not ru_maxrss: a forked child inherits its parent's ru_maxrss on Linux
        code = textwrap.dedent(f"""
            import re, sys
            from coopws.cli.main import main
            rc = main(["precompute", {str(config)!r}, "--out", {out!r}, "--quiet"])
            status = open("/proc/self/status").read()
            print("MAXRSS", re.search(r"VmHWM:\\s+(\\d+)", status).group(1))
            sys.exit(rc)
        """)
        began = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            env={**os.environ, "COOPWS_CACHE": cache},
        )
        seconds = time.perf_counter() - began
        values = dict(
            line.split() for line in proc.stdout.splitlines() if line.startswith("MAXRSS")
        )
        meta = json.loads(next(Path(out).glob("*/metadata.json")).read_text())
    checks = meta.get("collisions", {})
    return {
        "study": label,
        "seconds": seconds,
        "peak_mb": int(values["MAXRSS"]) / 1024,
        "paths": meta["paths"],
        "samples": meta["samples"],
        **(
            {
                "configurations_checked": checks["configurations_checked"],
                "check_seconds": checks["check_seconds"],
                "us_per_configuration_checked": checks["us_per_configuration"],
            }
            if checks.get("checked")
            else {}
        ),
    }


def with_and_without_collisions(config: Path, label: str) -> list[dict]:
    """``study_run`` of a study with [collisions] (``enabled = true``) and of the same study with
    them off, one after the other in this run, so that the two times share the machine's load."""
    text = config.read_text()
    assert "\nenabled = true\n" in text, f"{config} has no [collisions] enabled = true"
    with tempfile.TemporaryDirectory() as folder:
        without = Path(folder) / config.name
        without.write_text(text.replace("\nenabled = true\n", "\nenabled = false\n"))
        runs = [study_run(without, f"{label}, without collisions")]
    runs.append(study_run(config, f"{label}, with collisions (floor at z = 0)"))
    return runs


def general_arm_figures(figures: dict) -> None:
    """µs per path for a general 3R arm: the oracle tests' first random arm (twists off 90°)."""
    from coopws.model.robot_files import parse_robot
    from coopws.numerics.solve import Solver
    from coopws.numerics.systems import ik_system
    from tests import oracle_pieper
    from tests.support import arm_toml, draw_points, random_arm

    rng = np.random.default_rng(1000)
    arm = random_arm(rng)
    robot = parse_robot(arm_toml(arm, "general3r"), "general3r.toml")
    solver = Solver(ik_system(robot), seed=0)
    targets = draw_points(rng, arm, oracle_pieper.fk, [r[4:6] for r in arm["rows"]], 20_000, 3)
    solver.solve(targets[:100])
    numba.set_num_threads(1)
    seconds, result = timed(partial(solver.solve, targets, retry=False))
    figures["general3r_ik_us_per_path_1core"] = seconds / result.paths * 1e6
    figures["general3r_ik_mean_steps"] = float(result.steps.mean())
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def real_arm_figures(figures: dict) -> None:
    """µs per path for each built-in real arm (1 core), on 2·10^4 targets: half the FK of in-limit
    configurations, half uniform in the forward-kinematics box."""
    from coopws.errors import InputError
    from coopws.model.robot_files import builtin_names, load_robot
    from coopws.numerics.solve import Solver
    from coopws.numerics.systems import ik_system

    for name in builtin_names():
        if name in ("planar2", "puma3"):
            continue
        try:
            robot = load_robot(name)
        except InputError:  # a URDF arm whose optional extra is not installed
            continue
        if robot.task == "pose":  # a 6-axis pose arm: benchmarks.pose times its IK
            continue
        rng = np.random.default_rng(7)
        lim = robot.limits_rad
        reached = robot.fk(rng.uniform(lim[:, 0], lim[:, 1], (10_000, robot.n)))
        box = robot.fk_bounds()
        targets = np.vstack([reached, rng.uniform(box[:, 0], box[:, 1], (10_000, robot.dim))])
        solver = Solver(ik_system(robot), seed=0)
        solver.solve(targets[:100])
        numba.set_num_threads(1)
        seconds, result = timed(partial(solver.solve, targets, retry=False))
        figures[f"{name}_ik_us_per_path_1core"] = seconds / result.paths * 1e6
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def main() -> None:
    from benchmarks.pose import pose_figures
    from coopws import api
    from coopws.counts.postfailure import Grasp, decomposed
    from coopws.numerics.solve import Solver
    from coopws.numerics.start import start_solution
    from coopws.numerics.systems import coupled_system, ik_system
    from tests import oracles

    print("machine:", machine())
    figures = {}
    figures["first_run_compile_s"] = first_run_compile()
    first_use_figures(figures)

    for name, robot, half, dim in (("planar", "planar2", 2.0, 2), ("puma", "puma3", 0.9, 3)):
        solver = Solver(ik_system(api.load_robot(robot)), seed=0)
        targets = np.random.default_rng(0).uniform(-half, half, (20_000, dim))
        solver.solve(targets[:100])
        for threads in (1, numba.config.NUMBA_NUM_THREADS):
            numba.set_num_threads(threads)
            seconds, result = timed(partial(solver.solve, targets, retry=False))
            figures[f"{name}_ik_us_per_path_{threads}core"] = seconds / result.paths * 1e6
            figures[f"{name}_ik_us_per_sample_{threads}core"] = seconds / targets.shape[0] * 1e6
        figures[f"{name}_ik_mean_steps"] = float(result.steps.mean())

    general_arm_figures(figures)
    real_arm_figures(figures)
    pose_figures(figures)

    puma = api.load_robot("puma3")
    targets = np.random.default_rng(0).uniform(-0.9, 0.9, (20_000, 3))

    seconds, sol = timed(lambda: api.solve_points(puma, targets))
    figures["m1_samples_per_s"] = targets.shape[0] / seconds
    ik1 = sol.counts
    solver2 = api.solver_for(ik_system(puma))
    seconds, _ = timed(lambda: decomposed(puma, ik1, Grasp(0.9, 0.5, "3"), solver2, puma))
    figures["mf_samples_per_s_one_cell_reusing_m1"] = targets.shape[0] / seconds
    seconds, _ = timed(lambda: oracles.puma3(targets))
    figures["closed_form_oracle_samples_per_s"] = targets.shape[0] / seconds
    # the same 2·10^4 targets: all solutions of one point by homotopy against the closed form
    figures["puma_ik_us_per_sample_over_closed_form_oracle_1core"] = figures[
        "puma_ik_us_per_sample_1core"
    ] / (seconds / targets.shape[0] * 1e6)

    system = coupled_system(puma, "3", puma, 180.0)
    api.solver_for(system)  # kernels compiled and cached
    t = time.perf_counter()
    start = start_solution(system, seed=0, use_cache=False)
    figures["puma_coupled_start_solve_s"] = time.perf_counter() - t
    figures["puma_coupled_start_solutions"] = f"{start.count} of {start.stats['paths']}"

    planar_points = np.random.default_rng(1).uniform(-2, 2, (1_000_000, 2))
    seconds, sol = timed(lambda: api.solve_points("planar2", planar_points), repeat=1)
    figures["planar_W1_samples_per_s_at_1e6"] = planar_points.shape[0] / seconds
    planar = api.load_robot("planar2")
    seconds, _ = timed(
        lambda: decomposed(
            planar, sol.counts, Grasp(1.606, 0.406, "2"), api.solver_for(ik_system(planar)), planar
        ),
        repeat=1,
    )
    figures["planar_wf_one_cell_samples_per_s_at_1e6"] = planar_points.shape[0] / seconds

    try:
        from benchmarks.viewer import (
            mesh_update_timing_ms,
            pose_pair_update_timing_ms,
            update_timing_ms,
        )

        figures["viewer_update_ms_puma_pair"] = update_timing_ms()
        figures["viewer_update_ms_ur5_pair_meshes"] = mesh_update_timing_ms()
        figures["viewer_update_ms_ur5_pose_pair_meshes"] = pose_pair_update_timing_ms()
    except ImportError:
        pass

    studies = [
        study_run(
            ROOT / "precompute" / "planar2.toml", "planar2 (paper 2D study, N=1e4, full grids)"
        )
    ]
    studies += with_and_without_collisions(
        ROOT / "precompute" / "small" / "ur5.toml", "ur5 helped by ur5 or ur10 (small: N=2000, 8x8)"
    )
    figures["ur5_small_collisions_time_over_without"] = (
        studies[-1]["seconds"] / studies[-2]["seconds"]
    )
    figures["ur5_small_us_per_configuration_checked"] = studies[-1]["us_per_configuration_checked"]
    studies += with_and_without_collisions(
        ROOT / "precompute" / "small" / "ur5-pose-failure.toml",
        "ur5-pose held by ur5-pose or ur10-pose (small pose study: N=400, 4x3, 2 rolls)",
    )
    figures["ur5_pose_small_collisions_time_over_without"] = (
        studies[-1]["seconds"] / studies[-2]["seconds"]
    )
    figures["ur5_pose_small_us_per_configuration_checked"] = studies[-1][
        "us_per_configuration_checked"
    ]
    if os.environ.get("FULL"):
        studies.append(
            study_run(
                ROOT / "precompute" / "puma.toml", "puma (paper scale: 7.68e6 post-failure points)"
            )
        )
        studies += with_and_without_collisions(
            ROOT / "precompute" / "ur5.toml", "ur5 helped by ur5 or ur10 (paper scale)"
        )
    figures["studies"] = studies
    try:  # the heaviest site page in headless Chromium (make chromium)
        from .pages import page_figures

        figures.update({f"page_render_{k}": v for k, v in page_figures().items()})
    except Exception as exc:  # no chromium or playwright here: say so, keep the other figures
        figures["page_render"] = f"not measured ({exc.__class__.__name__}: {exc})"
    figures["bench_peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    for key, value in figures.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    print_issue_table(figures, studies)


def print_issue_table(figures: dict, studies: list[dict]) -> None:
    """The figures of the tracker's speed targets (issue 10) in one block."""
    rows = [
        ("PUMA IK parameter homotopy, µs per path, 1 core", figures["puma_ik_us_per_path_1core"]),
        ("planar IK, µs per path, 1 core", figures["planar_ik_us_per_path_1core"]),
    ]
    rows += [(f"study {s['study']}, whole process, s", s["seconds"]) for s in studies]
    rows += [
        ("first-run compile, s", figures["first_run_compile_s"]),
        (
            "PUMA IK µs per sample (all 4 paths of a point), 1 core, over the closed-form oracle's",
            figures["puma_ik_us_per_sample_over_closed_form_oracle_1core"],
        ),
    ]
    print("targets (issue 10):")
    for label, value in rows:
        print(f"  {label}: {value:.3g}")


if __name__ == "__main__":
    main()
