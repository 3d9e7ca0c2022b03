"""Pose-arm figures: µs per path of the ur5-pose IK beside the closed-form UR IK's µs per pose, the
cost per pose after a failure of the UR5 helped by a UR5 beside the composed closed forms', the
first use of a 6-axis arm, the UR5 reachability map (0.05 m voxels, 50 orientations) with its peak
memory, and the agreement of m with the closed-form oracles on 10^4 poses per arm.

``PYTHONPATH=. .venv/bin/python -m benchmarks.pose`` (``make bench`` runs ``pose_figures``);
ORACLE=0 leaves out the agreement (about 8 minutes on one core, the spherical-wrist oracle's
Python loops), REACH=0 the map (about 5 minutes on 2 cores).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from coopws import api
from coopws.numerics.pose_systems import pose_system
from coopws.numerics.solve import Solver
from tests import oracle_pose as oracle
from tests.oracle_pose import DELTA, UR, arm, limit_distance, oracle_solutions, pose_rows
from tests.oracle_pose_batch import composed_counts, solutions_batch
from tests.test_pose_failure import expected

ROBOTS = Path(__file__).parent.parent / "coopws" / "data" / "robots"
# the figures are the arms' own kernels' (``kernels.tiered``); per_path times the shared ones beside
os.environ.setdefault("COOPWS_KERNELS", "specialised")


def per_path(figures: dict) -> None:
    """ur5-pose µs per path on one thread (10^4 FK poses, after a warm-up; ``api.solve_poses``,
    counts included), the tracking alone with the arm's own kernels and with those every 6-joint
    arm shares (``kernels.tiered``), and the closed form's µs per pose on the same poses."""
    rows, conv, tool = oracle.load_arm(ROBOTS / "ur5-pose.toml")
    rng = np.random.default_rng(1)
    T = oracle.dh_fk(rows, oracle.random_in_limit_configurations(rows, 10_000, rng), conv, tool)
    poses = pose_rows(T)
    api.solve_poses("ur5-pose", poses[:100])
    threads = numba.get_num_threads()
    for n in (1, threads):
        numba.set_num_threads(n)
        began = time.perf_counter()
        sol = api.solve_poses("ur5-pose", poses)
        seconds = time.perf_counter() - began
        figures[f"ur5-pose µs/path, {n} thread(s)"] = 1e6 * seconds / sol.result.paths
        figures[f"ur5-pose poses/s, {n} thread(s)"] = len(poses) / seconds
    figures["ur5-pose mean steps per path"] = float(sol.result.steps.mean())
    numba.set_num_threads(1)
    own = pose_system(api.load_robot("ur5-pose"))
    for label, system in (("own", own), ("shared", own.shared())):
        solver = Solver(system)
        solver.solve(poses[:100])
        began = time.perf_counter()
        result = solver.solve(poses)
        seconds = time.perf_counter() - began
        key = f"ur5-pose tracking µs/path, {label} kernels, 1 thread"
        figures[key] = 1e6 * seconds / result.paths
    numba.set_num_threads(threads)
    began = time.perf_counter()
    for t in T[:2000]:
        oracle.ur_ik(*UR["ur5-pose"], t)
    figures["closed-form UR IK µs/pose (numpy, 1 thread)"] = (
        1e6 * (time.perf_counter() - began) / 2000
    )


def post_failure_cost(figures: dict, count: int = 2000, closed_form: int = 200) -> None:
    """µs per pose after a failure on one thread, the UR5 helped by a UR5 (δ = DELTA, segment 3,
    a = 0.5, φ = 0, ψ = 180°) at FK poses of uniform in-limit configurations: ``solve_pose_failure``
    (robot 1's pose IK, the sockets, robot 2's pose IK at every in-limit robot-1 configuration in
    one batch), beside the closed forms composed the same way (tests/test_pose_failure.py's
    ``expected``: Hawkins's UR IK, the socket in numpy, the UR IK at each mated socket) on the first
    ``closed_form`` poses, and how many of those agree; and the same closed forms over every pose
    at once (tests/oracle_pose_batch.py)."""
    ur5 = arm("ur5-pose")
    q = oracle.random_in_limit_configurations(ur5[1], count, np.random.default_rng(2))
    T = oracle.dh_fk(ur5[1], q, *ur5[2:])
    poses = pose_rows(T)
    grasp = api.Grasp(DELTA, 0.5, "3", 180.0, api.load_robot("ur5-pose"), 0.0)
    api.solve_pose_failure("ur5-pose", poses[:50], grasp)  # kernels and start solves ready
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        began = time.perf_counter()
        api.solve_poses("ur5-pose", poses)
        ik1 = time.perf_counter() - began
        began = time.perf_counter()
        res = api.solve_pose_failure("ur5-pose", poses, grasp)
        seconds = time.perf_counter() - began
    finally:
        numba.set_num_threads(threads)
    began = time.perf_counter()
    counts = [
        expected(ur5, ur5, oracle.ur_ik(*UR["ur5-pose"], T[t]), ("3", 0.5, 0.0, 180.0))[:2]
        for t in range(closed_form)
    ]
    composed = time.perf_counter() - began
    began = time.perf_counter()
    m_f, n_pairs = composed_counts(ur5, ur5, solutions_batch(ur5, T), ("3", 0.5, 0.0, 180.0), DELTA)
    batch = time.perf_counter() - began
    agree = sum((int(res.m_f[t]), int(res.n_pairs[t])) == c for t, c in enumerate(counts))
    coupled_seconds, same = coupled_cost(poses[:closed_form], grasp, res)
    key = "ur5-pose + ur5-pose after a failure (segment 3, a 0.5, δ 0.8), µs/pose"
    figures[f"{key}, the coupled system (64 paths of 24 unknowns), 1 thread"] = (
        1e6 * coupled_seconds / closed_form
    )
    figures[f"{key}, coupled (m_f, n_pairs) = decomposed"] = f"{same} of {closed_form}"
    figures[f"{key}, 1 thread"] = 1e6 * seconds / count
    figures[f"{key}, of which robot 1's pose IK"] = 1e6 * ik1 / count
    figures[f"{key}, paths per pose"] = res.counts.paths / count
    figures[f"{key}, closed forms composed (numpy, 1 thread)"] = 1e6 * composed / closed_form
    figures[f"{key}, closed forms over all poses at once (numpy)"] = 1e6 * batch / count
    figures[f"{key}, held poses; (m_f, n_pairs) = closed forms'; = the vectorised ones'"] = (
        f"{int((res.m_f > 0).sum())} of {count}; {agree} of {closed_form}; "
        f"{int(((res.m_f == m_f) & (res.n_pairs == n_pairs)).sum())} of {count}"
    )


def coupled_cost(poses, grasp, decomposed) -> tuple[float, int]:
    """Seconds of ``solve_pose_failure(method="coupled")`` at ``poses`` on one thread (its kernels
    and start ready first), and at how many its counts equal the ``decomposed`` result's."""
    api.solve_pose_failure("ur5-pose", poses[:2], grasp, method="coupled")
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        began = time.perf_counter()
        res = api.solve_pose_failure("ur5-pose", poses, grasp, method="coupled")
        seconds = time.perf_counter() - began
    finally:
        numba.set_num_threads(threads)
    n = len(poses)
    same = (res.m_f == decomposed.m_f[:n]) & (res.n_pairs == decomposed.n_pairs[:n])
    return seconds, int(same.sum())


def first_use(figures: dict) -> None:
    """Seconds to the first answer of a new 6-axis arm (a random general 6R) in a fresh process,
    the trackers compiled as ``make install`` leaves them: with no kernels cached (its own compiled
    for the answer, the shared ones then in the background), and with another arm's kernels cached
    (the shared ones answer; its own compile in the background)."""
    seed_arm = (  # the random 6R arm of the seed argv[1]
        "import sys, numpy as np; sys.path.insert(0, '.'); "
        "from tests.support import arm_toml, random_arm; "
        "from coopws.model.robot_files import parse_robot; "
        "arm = parse_robot(arm_toml(random_arm(np.random.default_rng(int(sys.argv[1])), joints=6), "
        "'bench6r' + sys.argv[1]), 'bench6r.toml'); "
    )
    script = seed_arm + (
        "from coopws import api; "
        "T = arm.fk_pose(np.zeros((1, 6))); api.solve_poses(arm, T[:, :3, 3], T[:, :3, :3])"
    )
    wait = seed_arm + (  # the background compile of the seed's arm finished (its lock waited for)
        "from coopws.numerics.kernels import kernels_for; "
        "from coopws.numerics.pose_systems import pose_system; s = pose_system(arm); "
        "kernels_for(s.shared() if sys.argv[2] == 'shared' else s)"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, COOPWS_CACHE=cache)
        env.pop("COOPWS_KERNELS", None)
        warm = "from coopws.numerics.tracking import compile_trackers; compile_trackers()"
        subprocess.run([sys.executable, "-c", warm], env=env, check=True)  # as make install does
        for label, seed, aside in (
            ("no kernels cached", 1, "shared"),
            ("another arm's kernels cached", 2, "own"),
        ):
            began = time.perf_counter()
            subprocess.run([sys.executable, "-c", script, str(seed)], env=env, check=True,
                           capture_output=True)  # fmt: skip
            figures[f"first use of a 6-axis arm, {label} (s)"] = time.perf_counter() - began
            subprocess.run([sys.executable, "-c", wait, str(seed), aside], env=env, check=True)


def reach_map(figures: dict) -> None:
    """The UR5 reachability map at 0.05 m voxels and 50 orientations, in a fresh process."""
    with tempfile.TemporaryDirectory() as out:
        began = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "coopws", "reach", "ur5-pose", "--voxel", "0.05",
             "--orientations", "50", "--out", out, "--quiet"],
            check=True, capture_output=True, text=True,
        )  # fmt: skip
        seconds = time.perf_counter() - began
        meta = json.loads((Path(done.stdout.strip()) / "metadata.json").read_text())
    f = meta["figures"]
    figures["UR5 reach map 0.05 m x 50 orientations (s)"] = seconds
    figures["UR5 reach map peak memory (MB)"] = meta["peak_rss_mb"]
    figures["UR5 reach map voxels solved"] = f["voxels_solved"]
    figures["UR5 reach map paths, failed"] = f"{f['paths']}, {f['failed_paths']}"
    figures["UR5 |W1| m (m^3)"] = f"{f['w1_m3']:.5g} ± {f['w1_se_m3']:.2g}"
    figures["UR5 |W1| postures (m^3)"] = f"{f['w1_postures_m3']:.5g} ± {f['w1_postures_se_m3']:.2g}"
    figures["UR5 dexterous volume (m^3, K = 50)"] = f["dexterous_volume_m3"]


def oracle_agreement(figures: dict, count: int = 10_000) -> None:
    """Share of poses (half FK of in-limit configurations, half box x SO(3)) where m equals the
    closed-form oracle's, per arm; mismatches with and without a flag."""
    for name in ("ur5-pose", "ur10-pose", "irb120-pose", "puma560-pose"):
        rows, conv, tool = oracle.load_arm(ROBOTS / f"{name}.toml")
        rng = np.random.default_rng(7)
        T, _ = oracle.random_targets(rows, conv, tool, count, rng)
        sol = api.solve_poses(name, pose_rows(T))
        agree, flagged, unexplained = 0, 0, 0
        for t in range(count):
            q, sigma = oracle_solutions(name, rows, conv, tool, T[t])
            if int(sol.counts.m[t]) == (oracle.in_limit_count(q, rows) if len(q) else 0):
                agree += 1
            elif (len(q) and sigma.min() < 1e-5) or limit_distance(q, rows) < 1e-7:
                flagged += 1
            else:
                unexplained += 1
        figures[f"{name}: m = oracle"] = (
            f"{100 * agree / count:.3f} % of {count}; flagged {flagged}, unexplained "
            f"{unexplained}, failed paths {int(sol.counts.failed.sum())}"
        )


def pose_figures(figures: dict) -> None:
    """Every pose figure this machine is asked for (see the module docstring)."""
    per_path(figures)
    post_failure_cost(figures)
    first_use(figures)
    if os.environ.get("REACH", "1") != "0":
        reach_map(figures)
    if os.environ.get("ORACLE", "1") != "0":
        oracle_agreement(figures)


if __name__ == "__main__":
    from benchmarks.run import machine

    print("machine:", machine())
    out: dict = {}
    pose_figures(out)
    for key, value in out.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
