"""`coopws view`: the scene matches `coopws solve`, live updates, bad input, the port, a real
browser."""

import os
import queue
import re
import signal
import socket
import subprocess
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from coopws.cli import main as cli
from coopws.counts.postfailure import Grasp
from coopws.errors import InputError
from coopws.model.poses import quaternion_from_rpy
from coopws.model.robot_files import load_robot
from coopws.viewer import app as viewer
from coopws.viewer import pose as viewer_pose
from coopws.viewer import scene as viewer_scene
from coopws.viewer import shapes as viewer_shapes

from . import oracles
from .support import CHROMIUM_ARGS, COOPWS, VIEWER_VIEWPORT, chromium_or_skip, solve_json, ur_pose

PUMA_Q, PUMA_CASE = (0.3, 0.2, 0.1), (0.9, 0.5, "3")
UR_Q, UR_Q2 = (0.3, -1.0, 1.2, -0.5, 0.8, 0.4), (-0.7, -2.0, -1.1, 0.9, -0.4, 2.5)


def failure_args(case):
    return [] if case is None else ["--delta", case[0], "--a", case[1], "--segment", case[2]]


def port_is_free(port: int) -> bool:
    probe = socket.socket()
    probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds
    try:
        probe.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        probe.close()


def expected_midpoints(robot, entry, case) -> np.ndarray:
    """Link midpoints of one `coopws solve` entry, from its joint angles by the oracle's own FK
    (tests/oracles.py: its own transforms and robot-2 base pose, nothing of the viewer's)."""
    arms = [(np.radians(entry["joints_deg"]), None)]
    if case is not None:
        arms.append((np.radians(entry["joints2_deg"]), case[0]))
    mids = []
    for q, delta in arms:
        kin = oracles.kinematics(robot.name, q)
        pts = np.array(
            [np.zeros(3)] + [kin[k] for k in sorted(k for k in kin if k[0] == "A")] + [kin["ee"]]
        )
        if delta is not None:
            pts = oracles.from_base2(pts, delta, 180.0)
        mids += [
            (p0 + p1) / 2 for p0, p1 in zip(pts[:-1], pts[1:]) if np.linalg.norm(p1 - p0) > 1e-12
        ]
    return np.array(mids)


def assert_scene_matches_solve(app, robot, record, case):
    entries = record["configurations"]
    configs = app.solution.configurations
    assert len(configs) == len(entries) > 0
    for c, e in zip(configs, entries):
        np.testing.assert_allclose(np.degrees(c.q1), e["joints_deg"], atol=1e-8)
        if case is not None:
            np.testing.assert_allclose(np.degrees(c.q2), e["joints2_deg"], atol=1e-8)
        assert c.within_limits == e["within_limits"]
    # one dropdown entry and one ghost arm (pair) per configuration, each where its angles put it
    assert len(app.gui_config.options) == len(entries)
    ghosts = np.asarray(app.nodes["/ghosts/links"].batched_positions, dtype=float)
    expected = np.vstack([expected_midpoints(robot, e, case) for e in entries])
    assert ghosts.shape == expected.shape
    np.testing.assert_allclose(ghosts, expected, atol=1e-5)
    per_config = expected.shape[0] // len(entries)
    assert np.asarray(app.nodes["/arms/links"].batched_positions).shape[0] == per_config


@pytest.fixture
def puma_pair():
    app = viewer.ViewerApp("puma3", PUMA_Q, Grasp(*PUMA_CASE), port=0)
    yield app
    app.stop()


@pytest.mark.parametrize(
    "robot, point, case",
    [
        ("puma3", PUMA_Q, PUMA_CASE),
        ("puma3", (-0.2, 0.35, 0.25), None),
        ("planar2", (1.0, 0.5), (1.5, 0.5, "2")),
        ("planar2", (-0.7, 1.1), None),
    ],
)
def test_scene_draws_one_configuration_per_solve_entry(capsys, robot, point, case):
    record = solve_json(capsys, robot, *point, *failure_args(case))
    with viewer.ViewerApp(robot, point, Grasp(*case) if case else None, port=0) as app:
        assert_scene_matches_solve(app, load_robot(robot), record, case)
        if case is not None:
            assert f"m_f = **{record['m_f']}**" in app.gui_panel.content
            assert f"n_pairs = **{record['n_pairs']}**" in app.gui_panel.content


def test_wide_joint_range_draws_every_representative(capsys, tmp_path):
    """Joint 1 in [-200°, 200°]: at (-1.95, 0) each solution stands for two configurations."""
    text = (
        Path(__file__).resolve().parent.parent / "coopws" / "data" / "robots" / "planar2.toml"
    ).read_text()
    wide = tmp_path / "wide.toml"
    wide.write_text(
        text.replace("min_deg = -120.0", "min_deg = -200.0", 1).replace(
            "max_deg = 120.0", "max_deg = 200.0", 1
        )
    )
    point, case = (-1.95, 0.0), (0.3, 0.406, "2")
    record = solve_json(capsys, wide, *point, *failure_args(case))
    assert (record["m_f"], record["n_pairs"]) == (
        4,
        8,
    )  # 2 solutions x 2 representatives, each held twice
    with viewer.ViewerApp(str(wide), point, Grasp(*case), port=0) as app:
        assert_scene_matches_solve(app, load_robot(wide), record, case)


def test_delta_through_the_gui_handle_redraws(capsys, puma_pair):
    app = puma_pair
    before = np.asarray(app.nodes["/ghosts/links"].batched_positions).copy()
    app.gui_delta.value = 1.1  # what a client's slider move does: the handle's callbacks run
    assert app.solution.grasp.delta == pytest.approx(1.1)
    np.testing.assert_allclose(app.nodes["/base2"].position[0], 1.1)
    after = np.asarray(app.nodes["/ghosts/links"].batched_positions)
    assert after.shape != before.shape or not np.allclose(after, before)
    record = solve_json(capsys, "puma3", *PUMA_Q, "--delta", 1.1, "--a", 0.5, "--segment", 3)
    assert_scene_matches_solve(app, load_robot("puma3"), record, (1.1, 0.5, "3"))
    assert "δ = 1.100" in app.gui_panel.content


def test_point_a_segment_setters_and_selection(capsys, puma_pair):
    app = puma_pair
    assert app.set_point((0.25, -0.3, 0.2)) and app.set_a(0.25) and app.set_segment("tool")
    record = solve_json(
        capsys, "puma3", 0.25, -0.3, 0.2, "--delta", 0.9, "--a", 0.25, "--segment", "tool"
    )
    assert_scene_matches_solve(app, load_robot("puma3"), record, (0.9, 0.25, "tool"))
    assert app.set_segment(None)  # back to before the failure: robot 1 alone
    record = solve_json(capsys, "puma3", 0.25, -0.3, 0.2)
    assert_scene_matches_solve(app, load_robot("puma3"), record, None)
    assert "/base2" not in app.nodes and "/points/P" not in app.nodes
    app.select(len(app.gui_config.options) - 1)
    assert app.selected_index() == len(app.gui_config.options) - 1
    app.gui_ghosts.value = False
    assert "/ghosts/links" not in app.nodes


def test_bad_input_while_running_is_a_gui_message_and_the_server_keeps_serving(puma_pair):
    app = puma_pair
    q_before = np.array(app.nodes["/points/Q"].position)
    app.gui_point[0].value = 5.0
    assert "point: outside the box" in app.gui_status.content
    np.testing.assert_allclose(
        app.nodes["/points/Q"].position, q_before
    )  # the last valid scene stays
    with urllib.request.urlopen(app.url, timeout=10) as page:
        assert page.status == 200
    app.gui_point[0].value = 0.3
    assert "error" not in app.gui_status.content
    assert not app.set_segment("9")
    assert "segment: no such segment on puma3" in app.gui_status.content
    assert not app.set_a(1.5) and "--a" in app.gui_status.content
    assert app.set_delta(0.95) and "error" not in app.gui_status.content


@pytest.mark.parametrize(
    "argv, field",
    [
        (["puma3", "5", "0", "0"], "point: outside the box"),
        (["puma3", "-0.95", "0", "0"], "point: outside the box"),
        (["puma3", "0.3", "0.2"], "point: puma3 needs 3 coordinates"),
        (
            ["puma3", "0.3", "0.2", "0.1", "--delta", "0.9", "--a", "0.5", "--segment", "9"],
            "segment: no such segment",
        ),
        (["puma3", "0.3", "0.2", "0.1", "--delta", "0.9"], "--a: is needed"),
        (
            ["puma3", "0.3", "0.2", "0.1", "--study", "/nonexistent/dataset"],
            "--study: no such dataset directory",
        ),
        (["puma3", "0.3", "0.2", "0.1", "--port", "70000"], "--port: must lie in 0..65535"),
        (
            ["puma3", "0.3", "0.2", "0.1", "--quat", "1", "0", "0", "0"],
            "--quat: puma3 is a position",
        ),
        (["puma3", "0.3", "0.2", "0.1", "--rpy", "0", "0", "0"], "--rpy: puma3 is a position"),
        (["ur5-pose", "0.3", "0.2", "0.1"], "--quat: ur5-pose is a pose arm: give the orientation"),
        (["ur5-pose", "0.3", "0.2", "--rpy", "0", "0", "0"], "coords: ur5-pose needs X Y Z"),
        (
            ["ur5-pose", "0.3", "0.2", "0.1", "--quat", "1", "0", "0.1", "0"],
            "--quat quaternion: must have unit norm",
        ),
        (["ur5-pose", "5", "0", "0", "--rpy", "0", "0", "0"], "point: outside the box"),
        (
            ["ur5-pose", "0.3", "0.2", "0.1", "--rpy", "0", "0", "0"]
            + ["--delta", "0.8", "--a", "0.5", "--segment", "9", "--roll", "0"],
            "--segment: no such segment on ur5-pose",
        ),
        (
            ["ur5-pose", "0.3", "0.2", "0.1", "--rpy", "0", "0", "0", "--roll", "30"],
            "--roll: goes with a failure",
        ),
        (
            ["ur5-pose", "0.3", "0.2", "0.1", "--rpy", "0", "0", "0", "--robot2", "puma3"]
            + [str(v) for v in failure_args(PUMA_CASE)],
            "--robot2: is a position arm",
        ),
        (
            ["puma3", *map(str, PUMA_Q), "--roll", "30"]
            + [str(v) for v in failure_args(PUMA_CASE)],
            "--roll: puma3 is a position arm: its grasp has no roll",
        ),
    ],
)
def test_bad_input_at_start_is_one_line_and_exit_2(capsys, argv, field):
    assert cli.main(["view", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coopws: error: ") and err.count("\n") == 1 and field in err


def assert_pose_scene(app, q):
    """The app shows the target frame at its pose and lists q (radians) with tiny residuals."""
    sol = app.solution
    np.testing.assert_allclose(app.nodes["/target"].position, sol.pose[:3], atol=1e-7)
    np.testing.assert_allclose(app.nodes["/target"].wxyz, sol.pose[3:], atol=1e-7)
    assert len(app.gui_config.options) == len(sol.configurations) == sol.m > 0
    assert min(np.abs(c.q1 - q).max() for c in sol.configurations) < 1e-8
    assert max(c.position_error for c in sol.configurations) < 1e-9
    assert max(c.orientation_error for c in sol.configurations) < 1e-9
    panel = app.gui_panel.content
    assert f"m = **{sol.m}** in limits, postures = **{sol.postures}**" in panel
    assert f"{sol.failed} failed paths" in panel and "before the failure" in panel
    assert panel.count("| in limits |") == sol.m  # one row per configuration, ±360° on all joints
    ghosts = np.asarray(app.nodes["/ghosts/links"].batched_positions)
    assert ghosts.shape[0] == sol.m * int(viewer_scene.link_mask(app.robot1).sum())


@pytest.fixture
def ur5_pose():
    app = viewer_pose.PoseViewerApp("ur5-pose", ur_pose(UR_Q), port=0)
    yield app
    app.stop()


def test_pose_arm_lists_the_configuration_its_pose_came_from(capsys, ur5_pose):
    app = ur5_pose
    assert_pose_scene(app, UR_Q)
    assert app.solution.postures == 8 and app.solution.failed == 0  # the UR's eight postures
    # `coopws solve` lists the same configurations
    record = solve_json(
        capsys, "ur5-pose", *app.solution.pose[:3], "--quat", *app.solution.pose[3:]
    )
    np.testing.assert_allclose(
        [np.degrees(c.q1) for c in app.solution.configurations],
        [e["joints_deg"] for e in record["configurations"]],
        atol=1e-8,
    )
    # the orientation shown as roll, pitch, yaw turns back into the target's quaternion
    rpy = [h.value for h in app.gui_rpy]
    q = quaternion_from_rpy(*rpy)
    assert abs(abs(q @ app.solution.pose[3:]) - 1) < 1e-12
    assert all(h.disabled for h in app.gui_quat) and not any(h.disabled for h in app.gui_rpy)


def test_pose_arm_set_pose_and_rpy_resolve(ur5_pose):
    app = ur5_pose
    assert app.set_pose(ur_pose(UR_Q2)), app.gui_status.content
    assert_pose_scene(app, UR_Q2)
    assert not any(h.disabled for h in app.gui_quat)
    # the same orientation as roll, pitch, yaw: the same configurations
    configs = [c.q1 for c in app.solution.configurations]
    assert app.set_rpy(*[h.value for h in app.gui_rpy]), app.gui_status.content
    np.testing.assert_allclose([c.q1 for c in app.solution.configurations], configs, atol=1e-8)
    # a GUI edit of the yaw re-solves: a new target frame, residuals still tiny
    app.gui_rpy[2].value = app.gui_rpy[2].value + 10.0
    assert "error" not in app.gui_status.content
    assert abs(app.nodes["/target"].wxyz @ np.array(ur_pose(UR_Q2))[3:]) < 1 - 1e-6
    assert max(c.orientation_error for c in app.solution.configurations) < 1e-9


def test_pose_arm_bad_input_keeps_the_last_solution(ur5_pose):
    app = ur5_pose
    before, wxyz = app.solution, np.array(app.nodes["/target"].wxyz)
    assert not app.set_pose([0.4, 0.1, 0.3, 1.0, 0.0, 0.1, 0.0])  # |q| = 1.005
    assert "pose quaternion: must have unit norm" in app.gui_status.content
    assert app.gui_status.content.count("\n") == 0 and "showing the last valid input" in (
        app.gui_status.content
    )
    assert app.solution is before
    np.testing.assert_allclose(app.nodes["/target"].wxyz, wxyz)
    with urllib.request.urlopen(app.url, timeout=10) as page:
        assert page.status == 200
    app.gui_quat[1].value = float("nan")
    assert "pose: must be finite numbers" in app.gui_status.content and app.solution is before
    assert not app.set_rpy(0.0, float("nan"), 0.0) and "pitch: must be a finite number" in (
        app.gui_status.content
    )
    assert not app.set_segment("9") and "no such segment on ur5-pose" in app.gui_status.content
    assert app.set_pose(ur_pose(UR_Q)) and "error" not in app.gui_status.content
    assert_pose_scene(app, UR_Q)


def test_the_position_viewer_refuses_a_pose_arm():
    with pytest.raises(InputError, match="robot: is a pose arm"):
        viewer.ViewerApp("ur5-pose", (0.3, 0.2, 0.1), port=0)


@pytest.mark.parametrize(
    "orientation, problem",
    [
        (["--rpy", "0", "nan", "0"], "--rpy must be finite"),
        (["--rpy", "0", "0", "0", "--quat", "1", "0", "0", "0"], "not allowed with argument"),
    ],
)
def test_bad_orientation_options_are_one_line_and_exit_2(capsys, orientation, problem):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["view", "ur5-pose", "0.3", "0.2", "0.1", *orientation])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.count("\n") == 1 and problem in err


def test_busy_port_at_start_is_an_error(capsys):
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        assert cli.main(["view", "planar2", "1", "0.5", "--port", str(port)]) == 2
        err = capsys.readouterr().err
        assert err == f"coopws: error: --port: is busy on 127.0.0.1 (got {port})\n"


@pytest.fixture(scope="module")
def planar_study(tmp_path_factory):
    from coopws.study.config import parse_study
    from coopws.study.run import precompute

    config = {
        "name": "viewer",
        "robot1": "planar2",
        "box": [[-2, 2], [-2, 2]],
        "samples": 400,
        "seed": 3,
        "chunk_size": 400,
        "delta": [1.5],
        "a": [0.5],
        "segments": ["2"],
        "lam": [0.0],
        "maps": {"resolution": 5},
    }
    return precompute(parse_study(config), tmp_path_factory.mktemp("study"), quiet=True)


def test_study_cloud_and_slice(planar_study):
    import pandas as pd

    samples = pd.read_parquet(planar_study / "samples.parquet")
    with viewer.ViewerApp(
        "planar2", (1.0, 0.5), Grasp(1.5, 0.5, "2"), study=planar_study, port=0
    ) as app:
        cloud = app.nodes["/study"]
        assert len(cloud.points) == len(samples)
        np.testing.assert_array_equal(
            cloud.colors, viewer_scene.multiplicity_rgb(samples["m1"].to_numpy())
        )
        app.gui_slice.value = "x = 0"  # |x| < 4/40
        band = np.abs(samples["x"].to_numpy()) < 0.1
        assert 0 < band.sum() < len(samples)
        np.testing.assert_allclose(
            np.asarray(app.nodes["/study"].points)[:, 0], samples["x"][band], atol=1e-6
        )
        assert f"{band.sum()} shown" in app.gui_study.content


def test_malformed_study_is_an_input_error(tmp_path, planar_study):
    import shutil

    puma = load_robot("puma3")
    with pytest.raises(InputError, match="--study: is a study of robot planar2, not of puma3"):
        viewer_scene.load_samples(planar_study, puma)
    broken = tmp_path / "broken"
    shutil.copytree(planar_study, broken)
    (broken / "metadata.json").write_text("{not json")
    with pytest.raises(InputError, match="--study: unreadable"):
        viewer_scene.load_samples(broken, load_robot("planar2"))
    (broken / "metadata.json").unlink()
    with pytest.raises(InputError, match="no metadata.json"):
        viewer_scene.load_samples(broken, load_robot("planar2"))
    import pandas as pd

    shutil.copy(planar_study / "metadata.json", broken / "metadata.json")
    pd.read_parquet(planar_study / "samples.parquet").drop(columns=["out1"]).to_parquet(
        broken / "samples.parquet"
    )
    with pytest.raises(InputError, match="--study: samples.parquet: no column 'out1'"):
        viewer_scene.load_samples(broken, load_robot("planar2"))
    (broken / "samples.parquet").write_text("not parquet")
    with pytest.raises(InputError, match="--study: unreadable"):
        viewer_scene.load_samples(broken, load_robot("planar2"))


def test_pure_helpers():
    box = load_robot("puma3").box()
    assert box.tolist() == [[-0.9, 0.9]] * 3
    pts = np.array([[0.01, 0.5, 0.0], [0.5, 0.01, 0.3], [0.1, 0.1, 0.1]])
    assert viewer_scene.slice_mask(pts, "x = 0", box).tolist() == [
        True,
        False,
        False,
    ]  # band 1.8/40 = 0.045
    assert viewer_scene.slice_mask(pts, "y = 0", box).tolist() == [False, True, False]
    assert viewer_scene.slice_mask(pts, viewer_scene.ALL_SAMPLES, box).all()
    # the unit z-cylinder rotated by each wxyz lies along its segment, including straight down
    starts = np.zeros((3, 3))
    ends = np.array([[1.0, 2.0, 2.0], [0.0, 0.0, -2.0], [0.0, 0.0, 3.0]])
    pos, wxyz, scale = viewer_shapes.cylinder_instances(starts, ends, 0.1)
    for q, e, s in zip(wxyz, ends, scale):
        w, x, y, z = q
        rz = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
        np.testing.assert_allclose(rz * s[2], e, atol=1e-12)
    np.testing.assert_allclose(pos, ends / 2)


def test_the_point_nudged_back_and_forth_updates_every_time(puma_pair):
    """What `make bench` times (benchmarks/viewer.py): each ±1 mm move re-solves and redraws."""
    base = np.array([h.value for h in puma_pair.gui_point], dtype=float)
    for k in range(6):
        target = base + [0.001 if k % 2 == 0 else 0.0, 0.0, 0.0]
        assert puma_pair.set_point(target), puma_pair.gui_status.content
        np.testing.assert_allclose([h.value for h in puma_pair.gui_point], target)


def test_stop_frees_the_port():
    app = viewer.ViewerApp("planar2", (1.0, 0.5), port=0)
    port = app.port
    with urllib.request.urlopen(app.url, timeout=10) as page:
        assert page.status == 200
    assert not port_is_free(port)
    app.stop()
    assert port_is_free(port)


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# (the signal, what the child inherits): a script's background job starts with SIGINT ignored
@pytest.mark.parametrize(
    "sig, preexec",
    [(signal.SIGINT, None), (signal.SIGTERM, None), (signal.SIGINT, _ignore_sigint)],
    ids=["ctrl-c", "sigterm", "ctrl-c-ignored-by-parent"],
)
def test_cli_serves_until_ctrl_c(sig, preexec):
    proc = subprocess.Popen(
        [COOPWS, "view", "planar2", "1", "0.5", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=preexec,
        env={**os.environ, "PYTHONFAULTHANDLER": "1"},  # a hang's threads, dumped on SIGABRT
    )
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
    try:
        deadline, port = time.monotonic() + 60, None
        while port is None and time.monotonic() < deadline:
            try:
                match = re.search(r"serving http://127\.0\.0\.1:(\d+) ", lines.get(timeout=1))
            except queue.Empty:
                assert proc.poll() is None, proc.stderr.read()
                continue
            port = int(match.group(1)) if match else None
        assert port, "the server never said where it serves"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}", timeout=10) as page:
            assert page.status == 200
        proc.send_signal(sig)
        try:
            assert proc.wait(timeout=30) == 0
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGABRT)
            proc.wait(timeout=10)
            pytest.fail(f"no stop 30 s after {sig!r}; its threads:\n{proc.stderr.read()[-4000:]}")
    finally:
        if proc.poll() is None:
            proc.kill()
    time.sleep(0.2)  # the reader thread drains what is left
    rest = []
    while not lines.empty():
        rest.append(lines.get())
    assert "coopws view: stopped\n" in rest
    assert "Traceback" not in proc.stderr.read()
    assert port_is_free(port)


def pose_text(row) -> str:
    return f"p = ({', '.join(f'{v:.3f}' for v in row[:3])}) m"


# (app, a GUI folder, a panel word, a live update, the text it shows)
BROWSER_CASES = {
    "puma3 pair": (
        lambda: viewer.ViewerApp("puma3", PUMA_Q, Grasp(*PUMA_CASE), port=0),
        "Point Q",
        "n_pairs",
        lambda app: app.set_delta(1.1),
        "δ = 1.100",
    ),
    "ur5-pose": (
        lambda: viewer_pose.PoseViewerApp("ur5-pose", ur_pose(UR_Q), port=0),
        "Target pose",
        "postures",
        lambda app: app.set_pose(ur_pose(UR_Q2)),
        pose_text(ur_pose(UR_Q2)),
    ),
    "ur5-pose pair": (
        lambda: viewer_pose.PoseViewerApp(
            "ur5-pose", ur_pose(UR_Q), Grasp(0.8, 0.5, "3", roll_deg=30.0), "ur10-pose", port=0
        ),
        "Failure and grasp",
        "n_pairs",
        lambda app: app.set_delta(0.9),
        "δ = 0.900",
    ),
}
# seconds: CI machines are loaded, and software WebGL draws two meshed arms slowly
BROWSER_WAIT = 180


@pytest.mark.browser
@pytest.mark.parametrize("case", BROWSER_CASES)
def test_headless_chromium_connects_without_console_errors(case):
    from playwright.sync_api import sync_playwright

    executable = chromium_or_skip()
    make, folder, word, change, shown = BROWSER_CASES[case]
    app = make()
    problems = []
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport=VIEWER_VIEWPORT)
                page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
                page.on("pageerror", lambda exc: problems.append(str(exc)))
                page.goto(app.url)
                deadline = time.monotonic() + BROWSER_WAIT
                while not app.server.get_clients() and time.monotonic() < deadline:
                    time.sleep(0.1)
                assert app.server.get_clients(), "the page never connected"
                page.get_by_text(folder).wait_for(timeout=1000 * BROWSER_WAIT)
                page.get_by_text(word, exact=False).first.wait_for(timeout=1000 * BROWSER_WAIT)
                assert change(app)  # a live update reaches the connected client
                page.get_by_text(shown, exact=False).first.wait_for(timeout=1000 * BROWSER_WAIT)
                page.wait_for_timeout(500)
            finally:
                browser.close()
    finally:
        port = app.port
        app.stop()
    assert problems == []
    assert port_is_free(port)


def test_the_study_cloud_colours_each_sample_by_its_own_m1(planar_study):
    """Unreachable samples (m1 = 0) grey, m1 = 1 blue, m1 = 2 green, and from 8 up cyan, as the
    legend says; each colour read against samples.parquet's m1, not the viewer's palette."""
    import pandas as pd

    m1 = pd.read_parquet(planar_study / "samples.parquet")["m1"].to_numpy()
    assert {0, 1, 2} <= set(m1.tolist())
    with viewer.ViewerApp("planar2", (1.0, 0.5), None, study=planar_study, port=0) as app:
        colours = np.asarray(app.nodes["/study"].colors)
        legend = app.gui_study.content
    want = {0: (190, 190, 190), 1: (31, 119, 180), 2: (44, 160, 44)}
    for m, rgb in want.items():
        assert (colours[m1 == m] == rgb).all(), m
    assert "0 grey, 1 blue, 2 green" in legend and "8+ cyan" in legend
    many = viewer_scene.multiplicity_rgb(np.array([0, 8, 9, 40]))
    assert many.tolist() == [[190, 190, 190], [23, 190, 207], [23, 190, 207], [23, 190, 207]]


def test_the_selected_configuration_is_drawn_solid_with_its_own_grasp_point(capsys, puma_pair):
    """Selecting configuration i draws its two arms (not the first's) as the solid sticks, and P
    where its robot-1 angles put the grasp point (the oracle's FK), for every i."""
    app = puma_pair
    record = solve_json(capsys, "puma3", *PUMA_Q, *failure_args(PUMA_CASE))
    entries = record["configurations"]
    grasps = [
        oracles.grasp_point("puma3", np.radians(e["joints_deg"]), PUMA_CASE[2], PUMA_CASE[1])
        for e in entries
    ]
    assert len(entries) >= 2 and np.ptp(np.array(grasps), axis=0).max() > 0.05
    for i in reversed(range(len(entries))):
        app.select(i)
        assert app.selected_index() == i
        np.testing.assert_allclose(app.nodes["/points/P"].position, grasps[i], atol=1e-6)
        solid = np.asarray(app.nodes["/arms/links"].batched_positions, dtype=float)
        want = expected_midpoints(load_robot("puma3"), entries[i], PUMA_CASE)
        np.testing.assert_allclose(solid, want, atol=1e-5)
        np.testing.assert_allclose(app.nodes["/points/Q"].position, PUMA_Q, atol=1e-9)


def test_the_box_bounds_count_as_inside_and_a_hair_beyond_is_refused():
    """The viewer's box check: every corner of the box is inside, 1 µm beyond any face is refused
    with the box named."""
    box = np.array([[-0.9, 0.9], [-0.5, 0.7], [0.0, 1.2]])
    for corner in np.array(np.meshgrid(*box)).reshape(3, -1).T:
        viewer_scene.check_in_box(corner, box)
    for axis in range(3):
        for side, step in ((0, -1e-6), (1, 1e-6)):
            point = box.mean(axis=1)
            point[axis] = box[axis, side] + step
            with pytest.raises(InputError, match=r"outside the box \[-0.9, 0.9\]"):
                viewer_scene.check_in_box(point, box)


def test_the_configuration_labels_name_the_arm_outside_its_limits():
    """The selector says which robot is outside its limits (robot 1, robot 2, both) and which
    in-limit configuration collides."""
    q = np.zeros(3)
    label = viewer_scene.config_label
    conf = viewer_scene.Configuration
    assert label(0, conf(q, True)) == "1: in limits"
    assert label(1, conf(q, False)) == "2: outside limits"
    assert label(2, conf(q, False, q, True)) == "3: outside (robot 1)"
    assert label(3, conf(q, True, q, False)) == "4: outside (robot 2)"
    assert label(4, conf(q, False, q, False)) == "5: outside (both robots)"
    assert label(5, conf(q, True, q, True)) == "6: in limits"
    assert label(6, conf(q, True, q, True, collision_free=False)) == "7: in limits, collides"
