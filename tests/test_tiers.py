"""The two tiers of an arm's kernels (``kernels.tiered``): the program every arm of its kind shares
(every 6-joint pose arm; every 3-joint, or planar 2-joint, position arm), which answers a new arm
at once, and the arm's own sparser one, compiled aside. Both give the same endpoints; the choice
between them follows what is compiled and $COOPWS_KERNELS; studies run the arm's own."""

import pickle
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from coopws import api
from coopws.counts.multiplicity import ik_counts
from coopws.errors import InputError
from coopws.model.robot_files import parse_robot
from coopws.numerics import kernels, solve
from coopws.numerics.kernels import (
    compile_in_background,
    failed_compile,
    kernel_path,
    kernel_tier,
    kernels_ready,
    tiered,
)
from coopws.numerics.pose_systems import pose_system
from coopws.numerics.solve import Solver
from coopws.numerics.systems import coupled_system, ik_system
from coopws.numerics.tracker import ReturnCode
from coopws.study import chunks, metadata, run
from coopws.study.config import parse_study

from . import oracle_pose as oracle
from .oracle_pose import pose_rows
from .support import SMALL, arm_toml, random_arm

ROBOTS = Path(__file__).resolve().parents[1] / "coopws" / "data" / "robots"


def _random_pose_arm(seed):
    rng = np.random.default_rng(seed)
    return parse_robot(arm_toml(random_arm(rng, joints=6), f"tiers6r{seed}"), "tiers6r.toml")


def test_every_six_joint_arm_shares_one_program_in_the_shared_tier():
    """The shared form of a UR, an IRB 120, a PUMA, a URDF arm and a random general 6R is one
    structure (one kernel module); their own forms, with right angles written in, differ."""
    arms = [api.load_robot(n) for n in ("ur5-pose", "irb120-pose", "puma560-pose")]
    arms += [api.load_robot("ur5-urdf-pose"), _random_pose_arm(3)]
    shared = {kernel_path(pose_system(r, shared=True)) for r in arms}
    own = {kernel_path(pose_system(r)) for r in arms}
    assert len(shared) == 1 and len(own) == len(arms)
    # the same equations: every entry of the arm's transforms is data, its zeros included
    ur5 = pose_system(arms[0])
    assert len(ur5.shared().coefficients) == 96 > len(ur5.coefficients)
    assert {v for _, v in ur5.shared().coefficients} >= {0.0, 1.0}


def _random_position_arm(seed):
    """A random 3R arm with a zero offset and a right-angle twist: zeros of its own."""
    arm = random_arm(np.random.default_rng(seed))
    _, a, _, offset, lo, hi = arm["rows"][1]
    arm["rows"][1] = (90.0, a, 0.0, offset, lo, hi)
    return parse_robot(arm_toml(arm, f"tiers3r{seed}"), "tiers3r.toml")


def test_every_position_arm_of_a_kind_shares_one_program_in_the_shared_tier():
    """The shared form of every 3-joint arm (the PUMA, the UR5, the IRB 120, a URDF arm, a random
    arm with zeros of its own) is one structure, the planar 2-joint arms' another; their own forms
    differ, and the shared form holds the arm's zeros as coefficients."""
    arms = [api.load_robot(n) for n in ("puma3", "ur5", "irb120", "ur5-urdf")]
    arms += [_random_position_arm(1)]
    assert len({kernel_path(ik_system(r, shared=True)) for r in arms}) == 1
    assert len({kernel_path(ik_system(r)) for r in arms}) == len(arms)
    planar = [api.load_robot("planar2"), parse_robot(PLANAR_ARM, "planar.toml")]
    assert len({kernel_path(ik_system(r).shared()) for r in planar}) == 1
    puma = ik_system(arms[0]).shared()
    assert len(puma.coefficients) == 81 and {v for _, v in puma.coefficients} >= {0.0}


PLANAR_ARM = """name = "planar-other"
convention = "standard"
planar = true
[[joints]]
alpha_deg = 0.0
a = 0.7
d = 0.0
min_deg = -150.0
max_deg = 150.0
[[joints]]
alpha_deg = 0.0
a = 0.45
d = 0.0
offset_deg = 30.0
min_deg = -90.0
max_deg = 160.0
"""


@pytest.mark.parametrize("name", ["puma3", "random3r", "planar2"])
def test_the_two_tiers_of_a_position_arm_give_the_same_endpoints_and_counts(name):
    """2,000 uniform points: the same p*, start solutions, codes and m; endpoints equal to 1e-12,
    or to their condition number times the unit roundoff where that is larger."""
    robot = _random_position_arm(2) if name == "random3r" else api.load_robot(name)
    own = ik_system(robot)
    a, b = Solver(own), Solver(own.shared())
    np.testing.assert_array_equal(a.start.p_star, b.start.p_star)
    np.testing.assert_allclose(a.start.solutions, b.start.solutions, rtol=0, atol=1e-12)
    reach = float(np.abs(robot.fk(np.zeros(robot.n))).max()) + 0.5
    points = np.random.default_rng(4).uniform(-reach, reach, (2000, robot.dim))
    ra, rb = a.solve(points), b.solve(points)
    _assert_same_endpoints(ra, rb, successes=0.5)
    np.testing.assert_array_equal(ik_counts(ra, robot).m, ik_counts(rb, robot).m)


def _assert_same_endpoints(ra, rb, successes):
    """The same codes, more than ``successes`` of them SUCCESS, and endpoints equal to 1e-12 or
    to the condition number times the unit roundoff; returns how far each endpoint moved."""
    np.testing.assert_array_equal(ra.codes, rb.codes)
    ok = ra.codes == ReturnCode.SUCCESS
    assert ok.sum() > successes * ok.size
    moved = np.abs(ra.x - rb.x).max(axis=-1)[ok]
    np.testing.assert_array_less(moved, np.maximum(1e-12, ra.cond[ok] * np.finfo(float).eps))
    return moved


def test_a_study_runs_the_arms_own_kernels(monkeypatch, tmp_path):
    """Every solver a position study asks for (its chunks, its warm-up, its metadata) is a long
    run's: one program per arm for every chunk, whatever is compiled."""
    asked = []
    for module in (chunks, run, metadata):
        real = module.solver_for
        monkeypatch.setattr(
            module,
            "solver_for",
            lambda system, seed=0, long_run=False, real=real: (
                asked.append((system.name, long_run)) or real(system, seed, long_run)
            ),
        )
    maps = {"resolution": 3, "cells": SMALL["maps"]["cells"]}  # the maps' helper solver too
    config = parse_study(SMALL | {"samples": 60, "chunk_size": 30, "maps": maps})
    run.precompute(config, tmp_path, quiet=True)
    assert asked and all(long_run for _, long_run in asked), asked


def test_the_two_tiers_give_the_same_endpoints():
    """ur5-pose at 300 FK poses of in-limit configurations and 300 poses in its box x SO(3): the
    same codes, and endpoints equal to 1e-12, or to their condition number times the unit roundoff
    where that is larger (the programs evaluate the same polynomials in another order, so a refined
    endpoint moves by its forward error: a few of these poses are within 1e-5 of a singularity)."""
    rows, conv, tool = oracle.load_arm(ROBOTS / "ur5-pose.toml")
    T, _ = oracle.random_targets(rows, conv, tool, 600, np.random.default_rng(11))
    params = pose_rows(T)
    own = pose_system(api.load_robot("ur5-pose"))
    a, b = Solver(own), Solver(own.shared())
    np.testing.assert_allclose(a.start.p_star, b.start.p_star, rtol=0, atol=0)
    np.testing.assert_allclose(a.start.solutions, b.start.solutions, rtol=0, atol=1e-12)
    moved = _assert_same_endpoints(a.solve(params), b.solve(params), successes=0.9)
    assert np.quantile(moved, 0.99) < 1e-13
    assert 0 < np.count_nonzero(api.solve_poses("ur5-pose", params).counts.m)


def _stamp(system):
    path = kernel_path(system)
    path.parent.mkdir(parents=True, exist_ok=True)
    kernels._ready(path).touch()


def test_auto_runs_the_compiled_tier_and_compiles_the_other_aside(monkeypatch, tmp_path):
    """auto: the arm's own kernels once compiled; else the shared ones where those are, its own
    compiled aside; else its own now and the shared ones aside. specialised and shared choose
    always; a coupled system has one tier."""
    monkeypatch.setenv("COOPWS_CACHE", str(tmp_path))
    own = pose_system(_random_pose_arm(4))
    shared = own.shared()
    assert tiered(own, "auto") == (own, shared)
    _stamp(shared)
    assert tiered(own, "auto") == (shared, own)
    assert tiered(own, "specialised") == (own, None) and tiered(own, "shared") == (shared, None)
    _stamp(own)
    assert tiered(own, "auto") == (own, None)
    planar = ik_system(api.load_robot("planar2"))
    assert tiered(planar, "shared") == (planar.shared(), None)
    coupled = coupled_system(api.load_robot("planar2"), "2", api.load_robot("planar2"), 0.0)
    assert tiered(coupled, "shared") == (coupled, None)


def test_kernel_tier_reads_the_environment_and_refuses_other_values(monkeypatch):
    monkeypatch.delenv("COOPWS_KERNELS", raising=False)
    assert kernel_tier() == "auto" and kernel_tier("specialised") == "specialised"
    monkeypatch.setenv("COOPWS_KERNELS", "shared")
    assert kernel_tier("specialised") == "shared"
    monkeypatch.setenv("COOPWS_KERNELS", "fast")
    with pytest.raises(InputError, match="COOPWS_KERNELS.*auto, specialised, shared.*'fast'"):
        kernel_tier()


def test_a_bad_tier_is_one_line_and_exit_2(tmp_path):
    env = {"COOPWS_KERNELS": "fastest", "COOPWS_CACHE": str(tmp_path), "PATH": "/usr/bin:/bin"}
    args = ["solve", "ur5-pose", "0.3", "0.1", "0.4", "--rpy", "0", "90", "0"]
    proc = subprocess.run(
        [sys.executable, "-m", "coopws", *args], capture_output=True, text=True, env=env
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "COOPWS_KERNELS" in proc.stderr, proc.stderr
    assert "fastest" in proc.stderr and not (tmp_path / "kernels").exists()
    out = tmp_path / "maps"
    reach = ["reach", "ur5-pose", "--voxel", "0.5", "--orientations", "2", "--out", str(out)]
    proc = subprocess.run(
        [sys.executable, "-m", "coopws", *reach], capture_output=True, text=True, env=env
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "COOPWS_KERNELS" in proc.stderr
    assert not out.exists(), list(out.rglob("*"))


def test_long_runs_ask_for_the_arms_own_kernels_and_answers_for_either(monkeypatch):
    """Studies and maps (``long_run``) run one program per arm; a single answer takes what is
    compiled; $COOPWS_KERNELS overrides both."""
    asked = []
    monkeypatch.setattr(solve, "_prepared", lambda system, seed, tier: asked.append(tier))
    monkeypatch.delenv("COOPWS_KERNELS", raising=False)
    system = pose_system(_random_pose_arm(6))
    solve.solver_for(system, seed=1, long_run=True)
    solve.solver_for(system, seed=2)
    monkeypatch.setenv("COOPWS_KERNELS", "shared")
    solve.solver_for(system, seed=3, long_run=True)
    assert asked == ["specialised", "auto", "shared"]


def test_an_arm_whose_two_forms_are_one_program_compiles_nothing_aside(monkeypatch, tmp_path):
    monkeypatch.setenv("COOPWS_CACHE", str(tmp_path))
    own = pose_system(_random_pose_arm(4))
    same = replace(own, shared=lambda: own)
    assert tiered(same, "auto") == (same, None)


def test_a_pose_system_reaches_the_background_process_whole():
    """What ``compile_in_background`` pickles to its process: the same digest, structure and
    shared form on the other side."""
    own = pose_system(api.load_robot("ur5-pose"))
    back = pickle.loads(pickle.dumps(own))
    assert back.digest == own.digest and kernel_path(back) == kernel_path(own)
    assert kernel_path(back.shared()) == kernel_path(own.shared())


def test_a_new_arm_answers_with_the_shared_kernels_and_compiles_its_own_aside(monkeypatch, capsys):
    """With the shared kernels compiled and the arm's own not, the solver runs the shared form,
    says so, and hands the arm's own system to the background compile; its answer is the
    closed-form-free FK check's: every in-limit configuration that generated the pose."""
    arm = _random_pose_arm(5)
    own = pose_system(arm)
    assert not kernels_ready(own)
    Solver(own.shared())  # the shared kernels compiled (the suite's tier)
    aside = []
    monkeypatch.setattr(solve, "compile_in_background", lambda s: aside.append(s) or s)
    solver = solve._prepared(own, 0, "auto")
    assert solver.system.digest == own.shared().digest and aside == [own]
    assert "compiling its own kernels in the background" in capsys.readouterr().err
    q = np.array([[0.3, -0.4, 0.5, 0.2, -0.6, 0.1]])
    T = arm.fk_pose(q)
    result = solver.solve(pose_rows(T))
    ok = result.codes[0] == ReturnCode.SUCCESS
    angles = np.angle(result.x[0, ok][:, 0::2] + 1j * result.x[0, ok][:, 1::2])
    wrapped = (angles - (q + arm.offsets_rad) + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(wrapped).max(axis=1).min() < 1e-8


def test_the_background_compile_leaves_the_kernels_ready(monkeypatch, tmp_path):
    """A process of its own generates and compiles the kernels from the pickled system and leaves
    the ready stamp; this process then loads them."""
    monkeypatch.setenv("COOPWS_CACHE", str(tmp_path))
    system = ik_system(api.load_robot("planar2"))
    assert compile_in_background(system).wait(timeout=600) == 0
    assert kernels_ready(system) and failed_compile(system) is None
    assert kernels.kernels_for(system).param is not None


def test_a_failed_background_compile_leaves_its_report_and_is_not_started_again(
    monkeypatch, tmp_path, capsys
):
    """The helper's error goes to the report; while the report is there, a new arm answers with
    the shared kernels, names the report and starts no other helper."""
    report = tmp_path / "k.failed"
    proc = subprocess.run(
        [sys.executable, "-c", kernels._COMPILE_IN_BACKGROUND, str(report)],
        input=pickle.dumps("not a system"),
        capture_output=True,
    )
    assert proc.returncode != 0 and "AttributeError" in report.read_text()
    arm = _random_pose_arm(5)
    own = pose_system(arm)
    Solver(own.shared())
    kernel_path(own).parent.mkdir(parents=True, exist_ok=True)
    kernel_path(own).with_suffix(".failed").write_text("Traceback: numba said no")
    started = []
    monkeypatch.setattr(solve, "compile_in_background", lambda s: started.append(s) or s)
    solver = solve._prepared(own, 0, "auto")
    assert solver.system.digest == own.shared().digest and started == []
    err = capsys.readouterr().err
    assert "failed before" in err and str(kernel_path(own).with_suffix(".failed")) in err
    kernel_path(own).with_suffix(".failed").unlink()
    solve._prepared(own, 0, "auto")
    assert started == [own]
