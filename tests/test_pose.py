"""Pose arms (6 joints, position and orientation) against oracles that share no code with coopws:
closed-form IK (UR: Hawkins; spherical wrists: Pieper), forward kinematics of random general 6R
arms, and a published arm with 16 real solutions (``tests/oracle_pose.py``)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.spatial.transform import Rotation

from coopws import api
from coopws.model.robot_files import load_robot, parse_robot
from coopws.numerics import start
from coopws.numerics.coupled_pose import coupled_pose_system
from coopws.numerics.kernels import kernel_path, kernel_tier, tiered
from coopws.numerics.pose_systems import QUATERNION_PARAMS
from coopws.numerics.solve import Solver
from coopws.numerics.systems import align_even_params
from coopws.numerics.tracker import TrackerOptions
from coopws.study.pose_config import parse_pose_study

from . import oracle_pose as oracle
from .oracle_pose import NEAR_LIMIT, NEAR_SINGULAR, limit_distance, oracle_solutions, pose_rows
from .oracle_pose_batch import in_limit_counts, solutions_batch
from .support import arm_toml, random_arm, run_cli, same_endpoint_sets


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, count",
    [("ur5-pose", 2000), ("ur10-pose", 2000), ("irb120-pose", 800), ("puma560-pose", 800)],
)
def test_real_pose_arms_match_the_closed_form(name, count):
    rows, conv, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / f"{name}.toml")
    rng = np.random.default_rng(abs(hash(name)) % 2**32)
    T, _ = oracle.random_targets(rows, conv, tool, count, rng)
    sol = api.solve_poses(name, pose_rows(T))
    assert sol.counts.failed.sum() == 0
    q, keep = solutions_batch((name, rows, conv, tool), T)
    per_solution = np.where(keep, in_limit_counts(q, rows), 0)
    np.testing.assert_array_equal(
        sol.counts.postures[sol.counts.m == per_solution.sum(axis=1)],
        (per_solution > 0).sum(axis=1)[sol.counts.m == per_solution.sum(axis=1)],
    )
    mismatches = []
    for t in np.flatnonzero(sol.counts.m != per_solution.sum(axis=1)):
        q_t, sigma = oracle_solutions(name, rows, conv, tool, T[t])  # the loop form has the flags
        flagged = (len(q_t) and sigma.min() < NEAR_SINGULAR) or limit_distance(
            q_t, rows
        ) < NEAR_LIMIT
        mismatches.append((t, int(sol.counts.m[t]), int(per_solution[t].sum()), bool(flagged)))
    assert all(flagged for *_, flagged in mismatches), mismatches
    assert len(mismatches) <= max(1, count // 1000), mismatches
    # every counted configuration reaches the target, by the oracle's own forward kinematics
    real = sol.counts.real
    t_idx, s_idx = np.nonzero(real)
    frames = oracle.dh_fk(rows, sol.counts.q[t_idx, s_idx], conv, tool)
    errors = [oracle.pose_residual(F, T[t]) for F, t in zip(frames, t_idx)]
    assert max(errors) <= 1e-9


def oracle_arm(arm):
    """The oracle's (rows, tool) of a ``support.random_arm`` (modified DH)."""
    rows = [
        dict(alpha_deg=alpha, a=a, d=d, offset_deg=offset, min_deg=lo, max_deg=hi)
        for alpha, a, d, offset, lo, hi in arm["rows"]
    ]
    alpha, a, d, theta = arm["tool"]
    return rows, dict(alpha_deg=alpha, a=a, d=d, theta_deg=theta)


@pytest.mark.slow
def test_general_6r_arms_find_every_configuration_that_generated_a_target():
    rng = np.random.default_rng(20261218)
    for k in range(10):
        arm = random_arm(rng, joints=6)
        robot = parse_robot(arm_toml(arm, f"general6r-{k}"), f"general6r-{k}.toml")
        rows, tool = oracle_arm(arm)
        q = oracle.random_in_limit_configurations(rows, 1000, rng)
        T = oracle.dh_fk(rows, q, "modified", tool)
        sol = api.solve_poses(robot, pose_rows(T))
        assert sol.result.x.shape[1] == 16, robot.name  # the general 6R's root count
        assert sol.counts.failed.sum() == 0, robot.name
        sigma = np.array(
            [
                np.linalg.svd(
                    oracle.geometric_jacobian(rows, "modified", tool, qi), compute_uv=False
                )[-1]
                for qi in q
            ]
        )
        for t in range(len(q)):
            found = sol.counts.q[t][sol.counts.real[t]]
            gap = (
                np.abs(np.angle(np.exp(1j * (found - q[t])))).max(axis=1).min() if len(found) else 9
            )
            assert gap <= 1e-6 or sigma[t] < NEAR_SINGULAR, (robot.name, t, gap, sigma[t])
        t_idx, s_idx = np.nonzero(sol.counts.real)
        frames = oracle.dh_fk(rows, sol.counts.q[t_idx, s_idx], "modified", tool)
        assert max(oracle.pose_residual(F, T[t]) for F, t in zip(frames, t_idx)) <= 1e-9


def test_general_6r_arms_share_one_program_and_right_angles_get_their_own():
    rng = np.random.default_rng(5)
    arms = [
        parse_robot(arm_toml(random_arm(rng, joints=6), f"g{k}"), f"g{k}.toml") for k in range(3)
    ]
    paths = {kernel_path(api.pose_system(a)) for a in arms}
    assert len(paths) == 1
    ur5, ur10 = (kernel_path(api.pose_system(load_robot(n))) for n in ("ur5-pose", "ur10-pose"))
    assert ur5 == ur10 and ur5 not in paths


def ur5_and_a_general_6r(seed: int, count: int) -> list:
    """(system of the suite's tier, FK poses of in-limit configurations) of the ur5-pose arm and of
    a random general 6R."""
    rng = np.random.default_rng(seed)
    arm = random_arm(rng, joints=6)
    rows, tool = oracle_arm(arm)
    q = oracle.random_in_limit_configurations(rows, count, rng)
    general = (
        parse_robot(arm_toml(arm, f"general6r-{seed}"), f"general6r-{seed}.toml"),
        pose_rows(oracle.dh_fk(rows, q, "modified", tool)),
    )
    ur5 = oracle.load_arm(oracle.BUILTIN_ROBOTS / "ur5-pose.toml")
    q = oracle.random_in_limit_configurations(ur5[0], count, rng)
    ur5_poses = pose_rows(oracle.dh_fk(ur5[0], q, *ur5[1:]))
    return [
        (tiered(api.pose_system(robot), kernel_tier())[0], poses)
        for robot, poses in ((load_robot("ur5-pose"), ur5_poses), general)
    ]


def test_pose_paths_start_with_a_smaller_first_step_to_the_same_endpoints():
    for system, poses in ur5_and_a_general_6r(17, 200):
        chosen = Solver(system)
        first = chosen.solve(poses)
        position_step = Solver(system, options=TrackerOptions(), start=chosen.start).solve(poses)
        assert chosen.options.initial_step < TrackerOptions().initial_step
        assert first.steps.mean() < 0.97 * position_step.steps.mean(), system.name
        assert same_endpoint_sets(first, position_step), system.name
    study = {
        "kind": "pose-failure",
        "name": "step",
        "robot1": "ur5-pose",
        "box": [[-1.0, 1.0], [-1.0, 1.0], [-0.9, 1.1]],
        "samples": 64,
        "delta": [0.8],
        "a": [0.5],
        "segments": ["3"],
        "lam": [0.0],
    }
    recorded = parse_pose_study(study, "step.toml").content()["numerics"]["tracker"]
    assert recorded["initial_step"] == chosen.options.initial_step


def test_a_quaternion_and_its_negative_take_one_path_the_nearer_sign():
    for system, poses in ur5_and_a_general_6r(23, 150):
        solver = Solver(system)
        negated = poses.copy()
        negated[:, 3:] *= -1.0
        given, opposite = solver.solve(poses), solver.solve(negated)
        assert np.array_equal(given.x, opposite.x) and np.array_equal(given.steps, opposite.steps)
        unaligned = Solver(replace(system, even_params=()), start=solver.start).solve(poses)
        assert given.steps.mean() < 0.95 * unaligned.steps.mean(), system.name
        assert same_endpoint_sets(given, unaligned), system.name


def test_the_sign_alignment_turns_only_the_farther_rows():
    p_star = np.array([9.0, 9.0, 9.0, 0.6 + 0.3j, 0.8j, 0.0, 0.0])
    rows = np.array(
        [[1, 2, 3, 1, 0, 0, 0], [1, 2, 3, -1, 0, 0, 0], [1, 2, 3, 0, -1, 0, 0], p_star, -p_star]
    )  # the complex rows need the hermitian product: p*'s own q·q has a negative real part
    aligned = align_even_params(p_star, rows, QUATERNION_PARAMS)
    assert np.array_equal(aligned[:, :3], rows[:, :3])
    expected = [[1, 0, 0, 0], [1, 0, 0, 0], [0, -1, 0, 0], p_star[3:], p_star[3:]]
    assert np.array_equal(aligned[:, 3:], expected)
    assert align_even_params(p_star, rows, ()) is rows


@pytest.mark.parametrize("coupled", [False, True])
def test_pose_equations_are_even_in_the_quaternion(coupled):
    """The premise of ``even_params``: q and −q give the same equations (sympy's own evaluation)."""
    ur5 = api.load_robot("ur5-pose")
    system = (
        coupled_pose_system(ur5, "3", api.load_robot("irb120-pose"), 180.0, 90.0)
        if coupled
        else api.pose_system(ur5)
    )
    rng = np.random.default_rng(5)
    symbols = system.unknowns + system.params + tuple(sp.Symbol(k) for k, _ in system.coefficients)
    evaluate = sp.lambdify(symbols, list(system.equations), "numpy")
    x = rng.standard_normal(system.n) + 1j * rng.standard_normal(system.n)
    p = rng.standard_normal(len(system.params)) + 1j * rng.standard_normal(len(system.params))
    k = [v for _, v in system.coefficients]
    flipped = p.copy()
    flipped[list(system.even_params)] *= -1.0
    value, value_flipped = np.array(evaluate(*x, *p, *k)), np.array(evaluate(*x, *flipped, *k))
    assert np.abs(value).max() > 1e-3
    np.testing.assert_allclose(value_flipped, value, rtol=1e-12, atol=1e-12)
    assert system.even_params == QUATERNION_PARAMS
    assert [str(system.params[i]) for i in system.even_params] == ["qw", "qx", "qy", "qz"]


def test_a_pose_arms_probe_poses_are_the_tool_frames_of_uniform_angles():
    """The start's probe targets: the oracle's FK of the angles the probe draws first from its
    generator (uniform in [−π, π)), unit quaternions scalar first, either sign."""
    rows, convention, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / "puma560-pose.toml")
    probes = api.pose_system(load_robot("puma560-pose")).probe(np.random.default_rng(3), 40)
    theta = np.random.default_rng(3).uniform(-np.pi, np.pi, (40, 6))
    expected = pose_rows(oracle.dh_fk(rows, theta, convention, tool))
    assert probes.shape == (40, 7) and np.isrealobj(probes)
    np.testing.assert_allclose(probes[:, :3], expected[:, :3], atol=1e-12)
    sign = np.sign(np.sum(probes[:, 3:] * expected[:, 3:], axis=1))[:, None]
    np.testing.assert_allclose(probes[:, 3:], sign * expected[:, 3:], atol=1e-12)


def test_the_start_keeps_the_witness_point_of_the_fewest_steps(monkeypatch):
    rng = np.random.default_rng(100)
    arm = random_arm(rng, joints=6)
    rows, tool = oracle_arm(arm)
    robot = parse_robot(arm_toml(arm, "general6r-start"), "general6r-start.toml")
    system = tiered(api.pose_system(robot), kernel_tier())[0]
    poses = pose_rows(
        oracle.dh_fk(rows, oracle.random_in_limit_configurations(rows, 300, rng), "modified", tool)
    )
    chosen = start.start_solution(system, use_cache=False)
    costs = chosen.stats["start_candidate_costs"]
    assert len(costs) == start.START_CANDIDATES and chosen.count == 16
    monkeypatch.setattr(start, "START_CANDIDATES", 1)
    first = start.start_solution(system, use_cache=False)
    assert first.stats["start_candidate_costs"] == costs[:1] and first.count == 16
    assert not np.array_equal(chosen.p_star, first.p_star)  # this arm's first point is not its best
    best, plain = (Solver(system, start=s).solve(poses) for s in (chosen, first))
    assert best.steps.mean() < 0.85 * plain.steps.mean()
    assert same_endpoint_sets(best, plain)


class _FakeTrack:
    """``start.track`` stand-in: each call's data recorded; a move to a candidate point (one row)
    returns the next of ``moves`` (x, codes), a probe run 10 steps per path with SUCCESS but for
    the targets in ``failed``."""

    def __init__(self, moves, failed=()):
        self.moves, self.failed, self.data = list(moves), set(failed), []

    def __call__(self, homotopy, starts, data, options):
        self.data.append(data)
        if data.shape[0] == 1:
            x, codes = self.moves.pop(0)
            info = np.zeros((1, len(x), 5))
            info[0, :, 0] = codes
            return x[None], info
        info = np.zeros((data.shape[0], starts.shape[0], 5))
        info[..., 1] = 10.0
        for t in self.failed:
            info[t, 0, 0] = 2  # one path of target t failed
        return np.zeros(info.shape[:2] + (starts.shape[1],), complex), info


def test_the_probe_cost_counts_a_failed_target_twice_and_tracks_the_aligned_sign(monkeypatch):
    system = api.pose_system(load_robot("ur5-pose"))
    probes = system.probe(np.random.default_rng(4), 5)
    probes[1, 3:] *= -1.0
    fake = _FakeTrack([], failed={2})
    monkeypatch.setattr(start, "track", fake)
    p = np.array([0.1, 0.2, 0.3, 0.5 + 0.1j, 0.5, -0.5j, 0.5])
    cost = start._probe_cost(system, p, np.zeros((8, 12), complex), probes)
    assert cost == (10 * 8 * 4 + 2 * 10 * 8) / 40
    (data,) = fake.data
    assert np.array_equal(data[:, 7:], align_even_params(p, probes, QUATERNION_PARAMS))
    assert not np.array_equal(data[:, 7:], probes)  # one of them was turned


def test_a_candidate_start_some_path_missed_or_merged_is_skipped(monkeypatch):
    system = api.pose_system(load_robot("ur5-pose"))
    solutions = np.arange(24, dtype=complex).reshape(2, 12)
    merged = np.vstack([solutions[0], solutions[0] + 1e-9])
    moves = [(solutions, [0, 2]), (merged, [0, 0]), (solutions + 1, [0, 0])]
    monkeypatch.setattr(start, "track", _FakeTrack(moves))
    monkeypatch.setattr(start, "START_CANDIDATES", 4)
    monkeypatch.setattr(start, "_probe_cost", lambda system, p, x, probes: 9.0 - x.real.min())
    rng = np.random.default_rng(0)
    p_star = system.witness(rng)[0]
    chosen, kept, stats = start._best_start(system, p_star, solutions, rng)
    assert stats["start_candidate_costs"] == [9.0, None, None, 8.0]
    assert np.array_equal(kept, solutions + 1) and not np.array_equal(chosen, p_star)


def test_the_16_solution_arm_gives_16():
    import tomllib

    text = (Path(__file__).parent / "data" / "manseur_doty.toml").read_text()
    data = tomllib.loads(text)
    T = np.array(data["target"]["matrix"])[None]
    arm = parse_robot(text.split("\n[target]")[0], "manseur_doty.toml")  # the arm without its pose
    sol = api.solve_poses(arm, pose_rows(T))
    assert int(sol.counts.n_real[0]) == 16 and int(sol.counts.failed[0]) == 0
    found = np.degrees(sol.counts.q[0][sol.counts.real[0]])
    for published in data["target"]["solutions_deg"]:
        gap = np.abs((found - published + 180) % 360 - 180).max(axis=1).min()
        assert gap < 0.02, published


def test_a_pose_given_as_matrices_or_rows_or_rpy_is_the_same_pose():
    robot = load_robot("ur5-pose")
    q = np.array([[0.3, -1.1, 1.4, -0.6, 1.2, 0.4]])
    T = robot.fk_pose(q)
    by_rows = api.solve_poses(robot, pose_rows(T))
    by_matrix = api.solve_poses(robot, T[:, :3, 3], T[:, :3, :3])
    assert by_rows.counts.m.tolist() == by_matrix.counts.m.tolist()
    roll, pitch, yaw = Rotation.from_matrix(T[0, :3, :3]).as_euler("xyz", degrees=True)
    out = run_cli(
        "solve",
        "ur5-pose",
        *map(str, T[0, :3, 3]),
        "--rpy",
        str(roll),
        str(pitch),
        str(yaw),
        "--json",
    )
    record = json.loads(out.stdout)
    assert record["m"] == int(by_rows.counts.m[0]) and record["failed_paths"] == 0
    assert record["postures"] == int(by_rows.counts.postures[0])
    angles = np.radians([c["joints_deg"] for c in record["configurations"]])
    assert np.abs(np.angle(np.exp(1j * (angles - q)))).max(axis=1).min() < 1e-8
    assert max(c["orientation_residual_rad"] for c in record["configurations"]) < 1e-9


GOOD_ROWS = [(90, 0, 0.3), (0, 0.4, 0), (90, 0, 0), (-90, 0, 0.4), (90, 0, 0), (0, 0, 0.1)]


def arm_text(name: str, rows) -> str:
    """A pose arm's standard-DH TOML from (alpha_deg, a, d) rows."""
    joints = "\n".join(
        f"[[joints]]\nalpha_deg = {a}\na = {l}\nd = {d}\nmin_deg = -170.0\nmax_deg = 170.0\n"
        for a, l, d in rows
    )
    return f'name = "{name}"\ntask = "pose"\nconvention = "standard"\n' + joints


@pytest.mark.parametrize(
    "args, field",
    [
        (["0.3", "0.2", "0.4", "--quat", "1", "0", "0", "0.01"], "--quat quaternion"),
        (["0.3", "0.2", "0.4", "--rpy", "0", "nan", "0"], "--rpy"),
        (["0.3", "0.2", "0.4"], "--quat"),
        (["0.3", "0.2", "--quat", "1", "0", "0", "0"], "coords"),
    ],
)
def test_bad_pose_input_is_one_line_exit_2(args, field):
    out = run_cli("solve", "ur5-pose", *args)
    assert out.returncode == 2 and out.stdout == ""
    assert len(out.stderr.strip().splitlines()) == 1 and field in out.stderr, out.stderr


def test_bad_pose_files_and_csvs(tmp_path):
    cases = {
        "five": (GOOD_ROWS[:5], "exactly 6"),
        "seven": (GOOD_ROWS + [(0, 0.1, 0)], "exactly 6"),
        # α5 = a5 = 0: joints 5 and 6 on one axis, the 6x6 Jacobian loses a rank everywhere
        "coaxial": (GOOD_ROWS[:4] + [(0, 0, 0), (0, 0, 0.1)], "degenerate"),
    }
    for stem, (rows, needle) in cases.items():
        path = tmp_path / f"{stem}.toml"
        path.write_text(arm_text(stem, rows))
        out = run_cli("solve", str(path), "0.3", "0.2", "0.4", "--quat", "1", "0", "0", "0")
        assert out.returncode == 2 and needle in out.stderr, (stem, out.stderr)
        assert len(out.stderr.splitlines()) == 1, out.stderr
    good = parse_robot(arm_text("good", GOOD_ROWS), "good.toml")  # the rows themselves are fine
    assert good.task == "pose" and good.n == 6
    csv = tmp_path / "poses.csv"
    csv.write_text("x,y,z,qw,qx,qy\n0.3,0.2,0.4,1,0,0\n")
    out = run_cli("solve", "ur5-pose", "--points", str(csv))
    assert out.returncode == 2 and "qz" in out.stderr and len(out.stderr.splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [f"{s}.toml" for s in cases] + ["poses.csv"]
    )  # nothing written


def test_a_position_arm_refuses_an_orientation():
    out = run_cli("solve", "ur5", "0.3", "0.2", "0.4", "--quat", "1", "0", "0", "0")
    assert out.returncode == 2 and "position arm" in out.stderr
    with pytest.raises(api.InputError, match="position arm"):
        api.solve_poses("ur5", [[0.3, 0.2, 0.4, 1, 0, 0, 0]])


@pytest.mark.parametrize("norm, refused", [(1 + 2e-6, True), (1 - 2e-6, True), (1 + 5e-7, False)])
def test_a_quaternion_off_unit_norm_by_more_than_1e_6_is_refused_not_normalised(norm, refused):
    """README, "Pose arms": |q| off 1 by more than 1e-6 (either side) is refused in one line
    naming the quaternion; within it the row is kept as given, not normalised."""
    from coopws.model.poses import check_poses

    row = [0.3, 0.2, 0.4, *(norm * np.array([0.6, 0.0, 0.8, 0.0]))]
    if refused:
        with pytest.raises(api.InputError, match="pose quaternion.*must have unit norm"):
            check_poses([row])
    else:
        assert check_poses([row]).tolist() == [row]


@pytest.mark.parametrize("column", [1, 4])
def test_a_pose_row_with_a_non_finite_number_is_refused(column):
    """A NaN position or quaternion entry is refused (|q| = NaN is never 'off by more than')."""
    from coopws.model.poses import check_poses

    row = [0.3, 0.2, 0.4, 1.0, 0.0, 0.0, 0.0]
    row[column] = float("nan")
    with pytest.raises(api.InputError, match="must be finite"):
        check_poses([[0.3, 0.2, 0.4, 1.0, 0.0, 0.0, 0.0], row])


def test_pose_arm_tool_frames_are_the_dh_tables_tool_frames():
    """The tool frame of a DH pose arm, [tool] row included (its θ too: irb120-pose's 180°, a
    random arm's in modified DH), is the oracle's own DH product of the file's rows."""
    rng = np.random.default_rng(31)
    q = rng.uniform(-np.pi, np.pi, (50, 6))
    for name in ("ur5-pose", "irb120-pose", "puma560-pose"):
        rows, conv, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / f"{name}.toml")
        frames = load_robot(name).fk_pose(q)
        np.testing.assert_allclose(frames, oracle.dh_fk(rows, q, conv, tool), atol=1e-12)
    for k in range(3):
        arm = random_arm(rng, joints=6)
        rows, tool = oracle_arm(arm)
        robot = parse_robot(arm_toml(arm, f"tool{k}"), f"tool{k}.toml")
        np.testing.assert_allclose(
            robot.fk_pose(q), oracle.dh_fk(rows, q, "modified", tool), atol=1e-12
        )


def test_irb120_pose_tool0_is_abbs_calibration_frame():
    """ABB's figures: at the calibration position tool0 sits at (374, 0, 630) mm with z along
    axis 6 (forward, +x) and x down; the [tool] row's θ = 180° makes the x axis point down."""
    frame = load_robot("irb120-pose").fk_pose(np.zeros(6))
    np.testing.assert_allclose(frame[:3, 3], [0.374, 0.0, 0.630], atol=1e-12)
    np.testing.assert_allclose(frame[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)


def test_a_pose_csv_is_read_by_column_name(tmp_path):
    """--points of a pose arm: columns x, y, z, qw, qx, qy, qz by name, in any order in the file."""
    robot = load_robot("ur5-pose")
    q = np.array([0.3, -1.1, 1.4, -0.6, 1.2, 0.4])
    (row,) = pose_rows(robot.fk_pose(q[None]))
    assert abs(row[3] - row[4]) > 0.1  # qw and qx differ: a swap would show
    order = ["qz", "x", "qx", "z", "qw", "y", "qy"]
    at = dict(zip(["x", "y", "z", "qw", "qx", "qy", "qz"], row))
    csv = tmp_path / "poses.csv"
    csv.write_text(",".join(order) + "\n" + ",".join(repr(float(at[c])) for c in order) + "\n")
    out = run_cli("solve", "ur5-pose", "--points", str(csv), "--json")
    assert out.returncode == 0, out.stderr
    record = json.loads(out.stdout)
    np.testing.assert_allclose([record["pose"][c] for c in at], row, atol=0)
    angles = np.radians([c["joints_deg"] for c in record["configurations"]])
    assert np.abs(np.angle(np.exp(1j * (angles - q)))).max(axis=1).min() < 1e-8


def test_rotation_matrices_that_are_not_rotations_are_refused():
    """Targets given as matrices must be rotations: a mirror (det −1) or a matrix off orthonormal
    by more than 1e-6 is refused, not turned into the nearest rotation."""
    from coopws.model.poses import poses_from

    R = Rotation.from_euler("xyz", [30.0, -50.0, 70.0], degrees=True).as_matrix()
    np.testing.assert_allclose(
        poses_from([[0.3, 0.2, 0.4]], R[None])[0, 3:],
        Rotation.from_matrix(R).as_quat()[[3, 0, 1, 2]],
        atol=1e-15,
    )
    for bad in (R @ np.diag([1.0, 1.0, -1.0]), R * (1 + 1e-4)):
        with pytest.raises(api.InputError, match="must be a rotation matrix"):
            poses_from([[0.3, 0.2, 0.4]], bad[None])


@pytest.mark.parametrize("shift, reaches", [(1.15e-6, True), (1.3e-6, False)])
def test_the_pose_check_is_relative_to_the_frames_size(shift, reaches):
    """An endpoint reaches its target when every entry of the tool frame is within 1e-6 ·
    max(1, |frame|) of the target's: a UR10 configuration whose tool sits 1.2 m out, the target
    shifted along x by 1.15e-6 m (inside 1.2e-6) or 1.3e-6 m (outside)."""
    from coopws.numerics.chains import reaches_target

    rows, conv, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / "ur10-pose.toml")
    q = np.array([0.0, -0.1, 0.05, 0.0, 0.4, 0.0])
    (frame,) = oracle.dh_fk(rows, q[None], conv, tool)
    assert 1.15 < np.abs(frame[:3, 3]).max() < 1.25  # the frame's largest entry
    target = pose_rows(frame[None])
    target[0, 0] += shift
    x = np.column_stack([np.cos(q), np.sin(q)]).reshape(1, 1, 12)
    chain = tuple(load_robot("ur10-pose").z_chain())
    assert reaches_target(chain, x.astype(complex), target.astype(complex))[0, 0] == reaches


def test_the_pose_check_takes_each_endpoint_to_its_own_target_and_nan_reaches_none():
    from coopws.numerics.chains import reaches_target

    rows, conv, tool = oracle.load_arm(oracle.BUILTIN_ROBOTS / "ur5-pose.toml")
    q = np.array([[0.3, -1.1, 1.4, -0.6, 1.2, 0.4], [-0.7, -0.4, 0.9, 1.1, -0.3, 2.0]])
    targets = pose_rows(oracle.dh_fk(rows, q, conv, tool))
    cs = np.stack([np.cos(q), np.sin(q)], axis=-1).reshape(2, 12)
    x = np.array([[cs[0], np.full(12, np.nan)], [cs[1], cs[0]]], complex)  # (2 targets, 2 paths)
    chain = tuple(load_robot("ur5-pose").z_chain())
    assert reaches_target(chain, x, targets.astype(complex)).tolist() == [
        [True, False],
        [True, False],
    ]

    from coopws.numerics.chains import _within

    huge = np.full((2, 3, 4), 1e160, complex)
    huge[1, :, :3] = np.eye(3) * 1e160
    goal = np.zeros((1, 3, 4), complex)
    goal[0, :, :3] = np.eye(3)
    assert _within(huge, goal, 2, 1e-6).tolist() == [False, False]  # squares would overflow
    assert _within(huge, huge[1:], 2, 1e-6).tolist() == [False, True]
