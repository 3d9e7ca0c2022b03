"""URDF meshes: the [visual] table, the viewer's solid arms on the solved kinematics, the
stick-figure fallback with one warning line, updates with meshes."""

import importlib.metadata
import urllib.request
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from coopws.counts.postfailure import Grasp
from coopws.errors import InputError
from coopws.model import meshes
from coopws.model.placement import to_world
from coopws.model.robot_files import load_robot, parse_robot
from coopws.model.robots import robot_from_dict, robot_to_dict
from coopws.viewer import app as viewer
from coopws.viewer import scene as viewer_scene

from .support import pose

pytest.importorskip("yourdfpy")
UR5_CASE = ((0.3, 0.2, 0.3), (0.8, 0.5, "3"))
UR5_TEXT = (
    Path(__file__).resolve().parent.parent / "coopws" / "data" / "robots" / "ur5.toml"
).read_text()
# ur5's chord ends that are URDF link origins: (segment index, end) -> link
UR5_CHORD_LINKS = {
    (0, 0): "shoulder_link",
    (0, 1): "upper_arm_link",
    (1, 0): "upper_arm_link",
    (2, 0): "forearm_link",
    (2, 1): "wrist_1_link",
    (3, 1): "wrist_2_link",
}


def has_meshes() -> bool:
    try:
        meshes.load_visual(load_robot("ur5"))
        return True
    except meshes.NoMeshes:
        return False


needs_meshes = pytest.mark.skipif(
    not has_meshes(), reason="needs coopws[arms] (example-robot-data, pycollada)"
)


def link_in_world(arm: meshes.MeshArm, link: str) -> np.ndarray:
    """A link frame's world pose composed from the scene nodes viser sends: the root, then each
    ancestor."""
    frames = {h.name: h for h in arm.urdf._joint_frames}
    name = next(n for n in frames if n.endswith("/" + link))
    total = pose(arm.root)
    parts = name.split("/")
    for k in range(2, len(parts) + 1):
        prefix = "/".join(parts[:k])
        if prefix in frames:
            total = total @ pose(frames[prefix])
    return total


def test_visual_table_is_drawing_only():
    ur5 = load_robot("ur5")
    assert ur5.visual.joints == ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint")
    np.testing.assert_allclose(
        np.asarray(ur5.visual.base)[:3, :3], np.diag([-1.0, -1.0, 1.0]), atol=1e-15
    )
    assert ur5.digest_fields() == replace(ur5, visual=None).digest_fields()
    for name in ("ur5", "ur5-urdf", "puma3"):
        robot = load_robot(name)
        assert robot_from_dict(robot_to_dict(robot)) == robot
    older = robot_to_dict(ur5)
    del older["visual"]  # a dataset written before visuals
    assert robot_from_dict(older) == replace(ur5, visual=None)


# The UR pose arms' URDF frames in DH frame 6: tool0 is DH frame 6 itself; wrist_3_link lies d6 back
# along z6, turned +90° about x
def wrist3_in_dh6(d6: float) -> np.ndarray:
    return np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, -d6], [0, 0, 0, 1]])


@pytest.mark.parametrize("name, d6", [("ur5-pose", 0.0823), ("ur10-pose", 0.0922)])
def test_ur_pose_arm_urdf_tool0_is_the_dh_tool_frame(name, d6):
    """The [visual] URDF (example-robot-data, read by yourdfpy, not by coopws) driven by the
    same six angles: its tool0 in the DH base (base_link turned 180° about z) is
    ``Robot.fk_pose``, so the zero positions of all six joints agree (to 11 digits: the URDF
    writes π/2 as 1.57079632679)."""
    import yourdfpy

    robot = load_robot(name)
    try:
        path = meshes.urdf_file(robot.visual, name)
    except InputError:
        pytest.skip("needs coopws[arms] (example-robot-data)")
    urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    base = np.asarray(robot.visual.base)
    for q in np.random.default_rng(6).uniform(-2 * np.pi, 2 * np.pi, (50, 6)):
        urdf.update_cfg(meshes.urdf_configuration(robot, urdf, q))
        dh = robot.fk_pose(q)
        np.testing.assert_allclose(base @ urdf.get_transform("tool0"), dh, atol=1e-9)
        np.testing.assert_allclose(
            base @ urdf.get_transform("wrist_3_link"), dh @ wrist3_in_dh6(d6), atol=1e-9
        )


@needs_meshes
def test_viewer_draws_a_pose_arm_with_meshes_at_the_target():
    from coopws.model.poses import poses_from, rotation_matrices
    from coopws.viewer.pose import PoseViewerApp

    ur5 = load_robot("ur5-pose")
    frame = ur5.fk_pose(np.array([0.3, -1.0, 1.2, -0.5, 0.8, 0.4]))
    target = poses_from(frame[:3, 3], frame[:3, :3])[0]
    with PoseViewerApp(ur5, target, port=0) as app:
        assert "/mesh1" in app.meshes and app.mesh_warning is None
        assert "/arms/links" not in app.nodes  # the selected arm is its meshes
        for index in (0, len(app.solution.configurations) - 1):
            app.select(index)
            tool0 = link_in_world(app.meshes["/mesh1"], "tool0")
            np.testing.assert_allclose(tool0[:3, 3], target[:3], atol=1e-6)
            np.testing.assert_allclose(tool0[:3, :3], rotation_matrices(target[None])[0], atol=1e-6)


@pytest.mark.parametrize(
    "change, field",
    [
        (
            ("base_rpy_deg = [0.0, 0.0, 180.0]", "base_rpy_deg = [0.0, 180.0]"),
            "visual, field base_rpy_deg",
        ),
        (
            (
                'joints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]\nbase',
                'joints = ["shoulder_pan_joint", "shoulder_pan_joint", "elbow_joint"]\nbase',
            ),
            "visual, field joints",
        ),
        (("base_rpy_deg", "base_rpy"), "visual, field base_rpy"),
        (('urdf_package = "example-robot-data"\n', ""), "visual, field urdf"),
    ],
)
def test_bad_visual_table_is_one_line(change, field):
    text = UR5_TEXT.replace(*change, 1)
    assert text != UR5_TEXT
    with pytest.raises(InputError) as err:
        parse_robot(text, "arm.toml")
    assert str(err.value).startswith(f"arm.toml: {field}") and "\n" not in str(err.value)


def test_visual_that_does_not_match_the_kinematics_is_refused_in_one_line():
    ur5 = load_robot("ur5")
    turned = replace(ur5, visual=replace(ur5.visual, base=tuple(map(tuple, np.eye(4)))))
    if not has_meshes():
        pytest.skip("needs coopws[arms]")
    with pytest.raises(meshes.NoMeshes, match="shoulder_lift_joint.*joint 2's axis"):
        meshes.load_visual(turned)


def test_visual_whose_joint_axes_are_parallel_but_off_the_arms_is_refused():
    """The axis check is of lines, not directions: the URDF's base lifted 5 cm turns no axis, but
    joint 2's horizontal axis no longer meets the arm's; the meshes and the collision model both
    refuse it."""
    from coopws.model.collision import collision_model

    ur5 = load_robot("ur5")
    base = np.array(ur5.visual.base, dtype=float)
    base[2, 3] += 0.05
    lifted = replace(ur5, visual=replace(ur5.visual, base=tuple(map(tuple, base))))
    if not has_meshes():
        pytest.skip("needs coopws[arms]")
    with pytest.raises(meshes.NoMeshes, match="shoulder_lift_joint.*joint 2's axis"):
        meshes.load_visual(lifted)
    pytest.importorskip("pinocchio")
    with pytest.raises(InputError, match="shoulder_lift_joint"):
        collision_model(lifted)


@needs_meshes
def test_viewer_draws_both_urs_with_meshes_on_the_solved_arms():
    point, case = UR5_CASE
    with viewer.ViewerApp("ur5", point, Grasp(*case), port=0) as app:
        assert set(app.meshes) == {"/mesh1", "/mesh2"} and app.mesh_warning is None
        ur5 = app.robot1
        configs = app.solution.configurations
        assert len(configs) > 0
        # the solid arms are meshes: no stick links for them; their four grasp segments each on top
        assert "/arms/links" not in app.nodes
        assert np.asarray(app.nodes["/arms/segments"].batched_positions).shape == (8, 3)
        # every configuration is still a stick-figure ghost
        per_pair = 2 * int(viewer_scene.link_mask(ur5).sum())
        assert np.asarray(app.nodes["/ghosts/links"].batched_positions).shape == (
            len(configs) * per_pair,
            3,
        )
        for index in (0, len(configs) - 1):
            app.select(index)
            c = configs[index]
            for arm, chords in (
                (app.meshes["/mesh1"], meshes.segment_chords(ur5, c.q1)),
                (
                    app.meshes["/mesh2"],
                    to_world(meshes.segment_chords(ur5, c.q2), case[0], 180.0),
                ),
            ):
                for (s, end), link in UR5_CHORD_LINKS.items():
                    np.testing.assert_allclose(
                        link_in_world(arm, link)[:3, 3], chords[s, end], atol=1e-6
                    )
            # the meshes' task points: robot 1's at Q, robot 2's at the grasp point P on robot 1's
            # forearm
            np.testing.assert_allclose(
                link_in_world(app.meshes["/mesh1"], "wrist_2_link")[:3, 3], point, atol=1e-6
            )
            np.testing.assert_allclose(
                link_in_world(app.meshes["/mesh2"], "wrist_2_link")[:3, 3], c.grasp, atol=1e-6
            )
        assert app.set_segment(None)  # before the failure: robot 2's meshes hidden
        assert not app.meshes["/mesh2"].root.visible and app.meshes["/mesh1"].root.visible
        # bad input keeps the last scene and the server
        assert (
            not app.set_point((5.0, 0.0, 0.0))
            and "point: outside the box" in app.gui_status.content
        )
        with urllib.request.urlopen(app.url, timeout=10) as page:
            assert page.status == 200


@needs_meshes
def test_urdf_arm_draws_with_its_own_meshes():
    with viewer.ViewerApp("ur5-urdf", (0.3, 0.2, 0.3), port=0) as app:
        assert set(app.meshes) == {"/mesh1", "/mesh2"} and app.mesh_warning is None
        assert not app.meshes["/mesh2"].root.visible and "/arms/links" not in app.nodes
        q = app.solution.configurations[app.selected_index()].q1
        np.testing.assert_allclose(
            link_in_world(app.meshes["/mesh1"], "wrist_2_link")[:3, 3], app.robot1.fk(q), atol=1e-6
        )


def test_without_the_extra_a_ur5_is_a_stick_figure_with_one_warning_line(monkeypatch, capsys):
    real = importlib.metadata.distribution

    def hidden(name):
        if name == "example-robot-data":
            raise importlib.metadata.PackageNotFoundError(name)
        return real(name)

    monkeypatch.setattr(importlib.metadata, "distribution", hidden)
    point, case = UR5_CASE
    capsys.readouterr()
    with viewer.ViewerApp("ur5", point, Grasp(*case), port=0) as app:
        err = capsys.readouterr().err
        assert (
            app.meshes == {}
            and err.count("\n") == 1
            and err.startswith("warning: stick figures only")
        )
        assert (
            "coopws[arms]" in err
            and "/arms/links" in app.nodes
            and "/arms/segments" not in app.nodes
        )


def test_meshes_that_do_not_resolve_leave_the_stick_figure(tmp_path, capsys):
    urdf = (Path(__file__).parent / "data" / "irb120_3_58.urdf").read_text()
    (tmp_path / "bare.urdf").write_text(urdf)  # no geometry at all
    (tmp_path / "lost.urdf").write_text(
        urdf.replace(
            '<link name="link_2"/>',
            '<link name="link_2"><visual><geometry>'
            '<mesh filename="package://nowhere/link_2.stl"/></geometry></visual></link>',
        )
    )
    toml = 'urdf = "{}"\njoints = ["joint_1", "joint_2", "joint_3"]\ntip = "link_5"\n'
    for name, needle in (
        ("bare", "has no visual geometry"),
        ("lost", "mesh package://nowhere/link_2.stl does not resolve"),
    ):
        (tmp_path / f"{name}.toml").write_text(toml.format(f"{name}.urdf"))
        capsys.readouterr()
        with viewer.ViewerApp(str(tmp_path / f"{name}.toml"), (0.3, 0.1, 0.4), port=0) as app:
            warnings = [
                line for line in capsys.readouterr().err.splitlines() if "first use" not in line
            ]  # a cold cache says so too
            assert app.meshes == {} and len(warnings) == 1 and needle in warnings[0]
            assert "/arms/links" in app.nodes


@needs_meshes
def test_the_meshed_pair_updates_as_the_point_moves():
    """What `make bench` times with meshes (benchmarks/viewer.py): both arms meshed, and each
    ±1 mm move re-solves and redraws."""
    with viewer.ViewerApp("ur5", (0.3, 0.2, 0.3), Grasp(0.8, 0.5, "3"), port=0) as app:
        assert set(app.meshes) == {"/mesh1", "/mesh2"}, app.mesh_warning
        for dx in (0.001, 0.0, 0.001):
            assert app.set_point([0.3 + dx, 0.2, 0.3]), app.gui_status.content


def picture_meshes(fig):
    import trimesh

    return [
        trimesh.Trimesh(np.c_[t.x, t.y, t.z], np.c_[t.i, t.j, t.k], process=False)
        for t in fig.data
        if t.type == "mesh3d"
    ]


def share_inside(parts, p0, p1) -> float:
    points = p0 + np.linspace(0.02, 0.98, 25)[:, None] * (p1 - p0)
    inside = np.zeros(len(points), dtype=bool)
    for part in parts:
        inside |= part.contains(points)
    return float(inside.mean())


@needs_meshes
@pytest.mark.parametrize("name", ["ur5", "ur10"])
def test_robot_picture_draws_the_declared_segments_on_the_physical_links(name):
    from coopws.report.robot_picture import picture_pose, robot_picture

    robot = load_robot(name)
    fig = robot_picture(robot)
    text = fig.to_json()
    assert (
        text == robot_picture(robot).to_json() and len(text) < 1.5e6
    )  # deterministic, a small page
    parts = picture_meshes(fig)
    assert len(parts) >= 7 and "meshes of its URDF" in fig.layout.title.text
    q = picture_pose(robot)
    assert all(j.min_deg <= v <= j.max_deg for j, v in zip(robot.joints, np.degrees(q)))
    lines = {t.name: t for t in fig.data if t.type == "scatter3d" and t.mode == "lines"}
    for seg, (p0, p1) in zip(robot.segments(), meshes.segment_chords(robot, q)):
        line = lines[f"segment {seg.label} (body {seg.body})"]
        np.testing.assert_allclose(np.c_[line.x, line.y, line.z], [p0, p1], atol=1e-4)
        # inside the collision meshes (the forearm's tube narrows at the elbow: 84 % for the UR10)
        assert share_inside(parts, p0, p1) >= 0.8, seg.label
    # the check has power: the DH upper arm, 0.136 m (UR5) off the physical one, is mostly outside
    stick = robot.polyline(q)
    assert share_inside(parts, stick[2], stick[3]) < 0.3


def test_robot_picture_without_meshes_is_the_stick_figure():
    from coopws.report.robot_picture import robot_picture

    for name in ("puma3", "planar2", "irb120"):
        fig = robot_picture(load_robot(name))
        assert not picture_meshes(fig) and "stick figure" in fig.layout.title.text
        assert sum(t.name.startswith("segment ") for t in fig.data if t.name) == len(
            load_robot(name).segments()
        )
    ur5 = load_robot("ur5")
    lost = replace(ur5, visual=replace(ur5.visual, package="no-such-distribution"))
    fig = robot_picture(lost)
    assert not picture_meshes(fig) and "urdf_package" in fig.layout.title.text


@needs_meshes
@pytest.mark.browser
def test_headless_chromium_shows_the_meshed_pair_and_follows_updates():
    from playwright.sync_api import sync_playwright

    from .support import CHROMIUM_ARGS, VIEWER_VIEWPORT, chromium_or_skip

    point, case = UR5_CASE
    problems = []
    with viewer.ViewerApp("ur5", point, Grasp(*case), port=0) as app, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium_or_skip(), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport=VIEWER_VIEWPORT)
            page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda exc: problems.append(str(exc)))
            page.goto(app.url)
            page.get_by_text("n_pairs", exact=False).first.wait_for(timeout=60_000)
            assert app.set_delta(0.85)  # the meshes move with the configuration a client sees
            # a re-solve with the meshes redrawn in software GL: slow on a loaded CI machine
            page.get_by_text("δ = 0.850", exact=False).first.wait_for(timeout=180_000)
        finally:
            browser.close()
    assert problems == []


@needs_meshes
def test_a_user_dh_file_names_its_urdf_by_path(tmp_path):
    ur5 = load_robot("ur5")
    urdf = meshes.urdf_file(ur5.visual, "ur5")
    (tmp_path / "arm.urdf").symlink_to(
        urdf
    )  # beside the TOML: a relative path; its meshes by package://
    text = UR5_TEXT.replace('urdf_package = "example-robot-data"\n', "").replace(
        ur5.visual.urdf, "arm.urdf"
    )
    (tmp_path / "arm.toml").write_text(text)
    arm = load_robot(str(tmp_path / "arm.toml"))
    assert arm.visual.package == "" and Path(arm.visual.urdf) == (tmp_path / "arm.urdf").resolve()
    assert arm.digest_fields() == ur5.digest_fields()
    model = meshes.load_visual(arm)
    assert model.urdf.scene.geometry


@needs_meshes
def test_held_joints_pose_the_meshes_at_their_hold_values():
    text = (
        Path(__file__).resolve().parent.parent / "coopws" / "data" / "robots" / "ur5-urdf.toml"
    ).read_text()
    text = text.replace(
        'tip = "wrist_2_link"',
        'tip = "wrist_3_link"\nhold = { wrist_1_joint = 30.0, wrist_2_joint = -50.0 }',
    )
    arm = parse_robot(text, "ur5-held.toml")
    assert dict(arm.held) == {"wrist_1_joint": 30.0, "wrist_2_joint": -50.0, "wrist_3_joint": 0.0}
    model = meshes.load_visual(arm)
    q = np.radians([20.0, -70.0, 40.0])
    model.urdf.update_cfg(model.configuration(q))
    np.testing.assert_allclose(
        model.urdf.get_transform("wrist_3_link")[:3, 3], arm.fk(q), atol=1e-9
    )
