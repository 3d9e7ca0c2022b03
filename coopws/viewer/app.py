# size: the viewer server: GUI, handlers and redraw share one app's state
"""`coopws view`: every configuration at one point Q in a live 3D scene (viser, 127.0.0.1).

``ViewerApp`` wires the pure half (``coopws.viewer.scene``: configurations at a point, arrays to
draw, the side panel's text, a dataset's samples) to a viser server: GUI inputs re-solve and redraw,
bad input shows as a GUI message and the server keeps serving.

The selected configuration's arms are drawn with their URDF meshes where they resolve (``meshes``),
their grasp segments on top; every configuration is also a stick-figure ghost.
"""

from __future__ import annotations

import socket
import sys
import threading
from dataclasses import replace

import numpy as np

from ..counts.postfailure import Grasp
from ..errors import InputError, finite
from ..model.robot_files import load_robot
from .collisions import segment_rgb
from .scene import (
    ALL_SAMPLES,
    BASE_RGB,
    BOX_RGB,
    M_PALETTE,
    M_PALETTE_NAMES,
    NO_SEGMENT,
    P_RGB,
    Q_RGB,
    base_pose,
    check_in_box,
    config_label,
    lift3,
    load_samples,
    multiplicity_rgb,
    panel_markdown,
    scene_arrays,
    slice_mask,
    slice_options,
    solve_at,
)
from .shapes import box_edges, cylinder_instances, unit_cylinder, unit_sphere

# ---- constants ---------------------------------------------------------------------------
HOST = "127.0.0.1"
DEFAULT_PORT = 8080


# ---- the port ----------------------------------------------------------------------------
def check_port(host: str, port: int) -> None:
    """InputError when the port is out of range or already taken (viser would silently move on)."""
    if not 0 <= port <= 65535:
        raise InputError("--port", port, "must lie in 0..65535")
    if port == 0:
        return
    probe = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    # the same option asyncio's server sets, so a port in TIME_WAIT is not called busy
    probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        probe.bind((host, port))
    except OSError:
        raise InputError("--port", port, f"is busy on {host}") from None
    finally:
        probe.close()


# ---- the viser wiring --------------------------------------------------------------------
class ViewerApp:
    """A viser server showing the configurations at a point, re-solved on every GUI change.

    ``set_point``, ``set_delta``, ``set_a``, ``set_segment`` change the GUI handles as a user would
    (and return False, with the message in the GUI, when the input is bad). Handles: ``gui_point``
    (list), ``gui_delta``, ``gui_a``, ``gui_segment``, ``gui_config``, ``gui_ghosts``,
    ``gui_slice``, ``gui_status``, ``gui_panel``; scene nodes in ``nodes``; the arms drawn with
    meshes in ``meshes`` ("/mesh1", "/mesh2"), and why others are not in ``mesh_warning``.
    """

    # size: the app's state and its server, set up in one place
    def __init__(
        self,
        robot1,
        point,
        grasp: Grasp | None = None,
        robot2=None,
        yaw2_deg: float = 180.0,
        study=None,
        port: int = DEFAULT_PORT,
        host: str = HOST,
        seed: int = 0,
        box=None,
        environment=None,
    ):
        # everything is checked and solved once before the port is taken: bad input never serves
        self.robot1 = load_robot(robot1)
        self.robot2 = load_robot(robot2) if robot2 is not None else self.robot1
        self.yaw2_deg = finite(yaw2_deg, "--yaw2")
        self.seed = seed
        self.environment = environment  # collisions checked in it (None: not checked)
        self.box = self.robot1.box() if box is None else np.asarray(box, dtype=float)
        self.study = None
        self.solution = self._start(point, grasp, study)
        check_port(host, int(port))

        import viser

        self._lock = threading.RLock()
        self._local = threading.local()  # .quiet: this thread is the app changing GUI values itself
        self._error: str | None = None  # the last bad input, shown until an update succeeds
        self._stopped = threading.Event()
        self.nodes: dict = {}
        self._study_drawn: str | None = None  # the slice the study cloud shows
        self.arrays = scene_arrays(self.robot1, self.solution, self.robot2)
        self.server = viser.ViserServer(
            host=host, port=int(port), label="coopws view", verbose=False
        )
        if port and self.server.get_port() != int(port):  # lost a race for the port after the check
            self.server.stop()
            raise InputError("--port", port, f"is busy on {host}")
        self.port = self.server.get_port()
        self.url = f"http://{host}:{self.port}"
        self._size = max(self.robot1.reach(), self.robot2.reach())  # scales markers and link radii
        self._cyl = unit_cylinder()
        self._sphere = unit_sphere()
        try:
            from ..model.meshes import mesh_arms

            # solid arms: URDF meshes where they resolve (robot 2's drawn only after the failure)
            self.meshes, self.mesh_warning = mesh_arms(
                self.server, {"/mesh1": self.robot1, "/mesh2": self.robot2}
            )
            if self.mesh_warning:
                print(self.mesh_warning, file=sys.stderr)
            self._build_gui()
            self._draw_static()
            self._redraw()
        except BaseException:
            self.server.stop()  # never leave a half-built server holding the port
            raise

    def _start(self, point, grasp, study):
        """The first solution, every input checked (a subclass viewing other targets overrides
        this, ``_build_gui`` and ``_solve_gui``)."""
        from ..api import check_points

        if self.robot1.task == "pose":
            raise InputError(
                "robot", self.robot1.name, "is a pose arm: view a pose (viewer.pose.PoseViewerApp)"
            )
        pt = check_points(self.robot1, [point])[0]
        check_in_box(pt, self.box)
        if grasp is not None:
            grasp.on(self.robot1)  # the segment exists
            grasp = replace(grasp, yaw2_deg=self.yaw2_deg, robot2=None)
        self.study = load_samples(study, self.robot1) if study is not None else None
        return solve_at(self.robot1, pt, grasp, self.robot2, self.seed, self.environment)

    # ---- GUI ---------------------------------------------------------------------------
    def _add_status(self) -> None:
        self.gui_status = self.server.gui.add_markdown("")
        if self.mesh_warning:
            self.server.gui.add_markdown(f"_{self.mesh_warning}_")

    def _add_configurations(self) -> None:
        """The configuration selector and the ghosts' checkbox, redrawing without re-solving."""
        with self.server.gui.add_folder("Configurations"):
            options = self._config_options()
            first_inside = next(
                (i for i, c in enumerate(self.solution.configurations) if c.within_limits), 0
            )
            self.gui_config = self.server.gui.add_dropdown(
                "show", options, initial_value=options[first_inside]
            )
            self.gui_ghosts = self.server.gui.add_checkbox("all as ghosts", True)
        self.gui_config.on_update(lambda _event: self._on_view())
        self.gui_ghosts.on_update(lambda _event: self._on_view())

    def _add_failure_controls(self):
        """The failure folder (segment, δ, a), returned so a subclass can add to it; the controls
        re-solve on change."""
        gui, r1, r2 = self.server.gui, self.robot1, self.robot2
        grasp = self.solution.grasp
        if grasp is None:
            delta, a, segment = round(0.5 * (r1.reach() + r2.reach()), 2), 0.5, NO_SEGMENT
        else:
            delta, a, segment = grasp.delta, grasp.a, grasp.on(r1).label
        reach = r1.reach() + r2.reach()
        with gui.add_folder("Failure and grasp") as folder:
            self.gui_segment = gui.add_dropdown(
                "segment",
                [NO_SEGMENT] + [s.label for s in r1.segments()],
                initial_value=segment,
                hint="robot 1's failed joint / grasped segment (none: before the failure)",
            )
            self.gui_delta = gui.add_slider(
                "δ",
                min=min(0.0, delta),
                max=max(round(reach, 2), delta),
                step=0.01,
                initial_value=delta,
                hint="base separation: robot 2 at (δ, 0, 0)",
            )
            self.gui_a = gui.add_slider(
                "a",
                min=0.0,
                max=1.0,
                step=0.01,
                initial_value=a,
                hint="grasp position along the segment",
            )
        for handle in (self.gui_segment, self.gui_delta, self.gui_a):
            handle.on_update(lambda _event: self._on_input())
        return folder

    def _build_gui(self) -> None:
        gui = self.server.gui
        self._add_status()
        with gui.add_folder("Point Q"):
            self.gui_point = [
                gui.add_number(axis, float(v), step=0.001)
                for axis, v in zip("xyz", self.solution.point)
            ]
        self._add_failure_controls()
        self._add_configurations()
        self.gui_slice = None
        if self.study is not None:
            with gui.add_folder("Study"):
                self.gui_slice = gui.add_dropdown(
                    "slice", slice_options(self.robot1.dim), initial_value=ALL_SAMPLES
                )
                self.gui_study = gui.add_markdown("")
        self.gui_panel = gui.add_markdown("")

        for handle in self.gui_point:
            handle.on_update(lambda _event: self._on_input())
        if self.gui_slice is not None:
            self.gui_slice.on_update(lambda _event: self._on_view())

    def _config_options(self) -> list[str]:
        configs = self.solution.configurations
        return [config_label(i, c) for i, c in enumerate(configs)] or ["(no real configuration)"]

    def _quiet(self) -> bool:
        return getattr(self._local, "quiet", False)

    def _on_input(self) -> None:
        if not self._quiet():
            self.update()

    def _on_view(self) -> None:
        if not self._quiet():
            with self._lock:
                self._redraw()

    def _show_error(self, exc: InputError) -> bool:
        self._error = str(exc)
        self._show_status()
        return False

    def _show_status(self) -> None:
        sol = self.solution
        if self._error is not None:
            self.gui_status.content = f"**error** — {self._error} (showing the last valid input)"
        else:
            self.gui_status.content = (
                f"{len(sol.configurations)} configurations · solved in {1e3 * sol.seconds:.1f} ms"
            )

    def _gui_position(self) -> np.ndarray:
        """The GUI's point, or InputError naming the bad field."""
        from ..api import check_points

        point = check_points(self.robot1, [[h.value for h in self.gui_point]])[0]
        check_in_box(point, self.box)
        return point

    def _gui_grasp(self, **extra) -> Grasp | None:
        """The GUI's grasp (None before the failure; ``extra``: more of ``Grasp.make``'s fields),
        or InputError naming the bad field."""
        if self.gui_segment.value == NO_SEGMENT:
            return None
        grasp = Grasp.make(
            self.gui_delta.value, self.gui_a.value, self.gui_segment.value, self.yaw2_deg, **extra
        )
        grasp.on(self.robot1)
        return grasp

    def _solve_gui(self):
        """The solution at the GUI's point and grasp, or InputError naming the bad field."""
        point = self._gui_position()
        grasp = self._gui_grasp()
        return solve_at(self.robot1, point, grasp, self.robot2, self.seed, self.environment)

    def update(self) -> bool:
        """Re-solve at the GUI's inputs and redraw; False (message in the GUI) if bad."""
        with self._lock:
            try:
                self.solution = self._solve_gui()
            except InputError as exc:
                return self._show_error(exc)
            self._error = None
            self.arrays = scene_arrays(self.robot1, self.solution, self.robot2)
            self._redraw()
            return True

    def _set_quietly(self, handle, value) -> None:
        """Set a GUI value without re-solving (its callbacks run synchronously, in this thread)."""
        self._local.quiet = True
        try:
            handle.value = value
        finally:
            self._local.quiet = False

    # ---- the setters tests and scripts use -----------------------------------------------
    def set_point(self, point) -> bool:
        """Move the target to ``point`` (dim metres) and re-solve; False when refused."""
        values = [float(v) for v in np.ravel(point)]
        if len(values) != self.robot1.dim:
            return self._show_error(
                InputError(
                    "point", values, f"{self.robot1.name} needs {self.robot1.dim} coordinates"
                )
            )
        with self._lock:
            for handle, v in zip(self.gui_point, values):
                self._set_quietly(handle, v)
            return self.update()

    def set_delta(self, delta: float) -> bool:
        """Set δ (metres), widening the slider if needed, and re-solve; False when refused."""
        delta = float(delta)
        with self._lock:
            self.gui_delta.min = min(self.gui_delta.min, delta)  # a slider clamps: widen it instead
            self.gui_delta.max = max(self.gui_delta.max, delta)
            self._set_quietly(self.gui_delta, delta)
            return self.update()

    def set_a(self, a: float) -> bool:
        """Set the grasp position a in [0, 1] and re-solve; False when refused."""
        a = float(a)
        with self._lock:
            if not 0.0 <= a <= 1.0:
                return self._show_error(InputError("--a", a, "must lie in [0, 1]"))
            self._set_quietly(self.gui_a, a)
            return self.update()

    def set_segment(self, label) -> bool:
        """A segment label, or None / NO_SEGMENT for the configurations before the failure."""
        with self._lock:
            label = NO_SEGMENT if label is None else str(label)
            if label not in self.gui_segment.options:
                try:
                    self.robot1.segment(label)
                except InputError as exc:
                    return self._show_error(exc)
            self._set_quietly(self.gui_segment, label)
            return self.update()

    def select(self, index: int) -> None:
        """Show configuration ``index`` (0-based) as the solid arm."""
        with self._lock:
            self._set_quietly(self.gui_config, self.gui_config.options[index])
            self._redraw()

    # ---- drawing -----------------------------------------------------------------------
    def selected_index(self) -> int:
        """The index of the configuration chosen in the GUI (0 when there is none)."""
        options = self.gui_config.options
        value = self.gui_config.value
        return options.index(value) if value in options and self.solution.configurations else 0

    def _drop(self, name: str) -> None:
        old = self.nodes.pop(name, None)
        if old is not None:
            old.remove()

    def _batched(self, name: str, mesh, wxyz, positions, scales, colors, opacity=None) -> None:
        """Batched mesh instances; an existing node of the same count only gets new instance arrays,
        which the client applies without building new geometry or materials (that costs seconds in
        software WebGL)."""
        old = self.nodes.get(name)
        if old is not None and old.batched_positions.shape[0] == len(positions):
            old.batched_wxyzs, old.batched_positions = wxyz, positions
            old.batched_scales, old.batched_colors = scales, colors
            return
        self.nodes[name] = self.server.scene.add_batched_meshes_simple(
            name,
            mesh[0],
            mesh[1],
            wxyz,
            positions,
            batched_scales=scales,
            batched_colors=colors,
            opacity=opacity,
            lod="off",
            cast_shadow=False,
            receive_shadow=False,
        )

    def _placed(self, name: str, position, make, wxyz=None) -> None:
        """A node made once by ``make(position)`` and moved afterwards."""
        old = self.nodes.get(name)
        if old is None:
            self.nodes[name] = make(tuple(float(v) for v in position))
            old = self.nodes[name]
        old.position = tuple(float(v) for v in position)
        if wxyz is not None:
            old.wxyz = tuple(float(v) for v in wxyz)

    def _links(
        self, name: str, segs: np.ndarray, rgb: np.ndarray, radius: float, opacity=None
    ) -> None:
        pos, wxyz, scales = cylinder_instances(segs[:, 0], segs[:, 1], radius)
        self._batched(name, self._cyl, wxyz, pos, scales, rgb, opacity)

    def _spheres(self, name: str, centres: np.ndarray, rgb: np.ndarray, radius: float) -> None:
        wxyz = np.tile((1.0, 0.0, 0.0, 0.0), (len(centres), 1))
        self._batched(name, self._sphere, wxyz, centres, np.full(len(centres), radius), rgb)

    def _draw_static(self) -> None:
        scene = self.server.scene
        # no image-based lighting: building its environment map stalls a software-WebGL client for
        # seconds, and the default lights show the arms well enough
        scene.configure_environment_map(None)
        size = self._size
        scene.add_line_segments("/box", box_edges(self.box), BOX_RGB, thickness=0.002 * size)
        self.nodes["/base1"] = scene.add_box(
            "/base1",
            BASE_RGB[0],
            (0.12 * size, 0.12 * size, 0.03 * size),
            position=(0.0, 0.0, -0.015 * size),
        )
        scene.add_label("/labels/robot1", "robot 1", position=(0.0, -0.1 * size, -0.03 * size))
        # look at the middle of the two bases from the front, close enough to see the joints
        centre = np.array(
            [0.5 * self.solution.grasp.delta if self.solution.grasp else 0.0, 0.0, 0.0]
        )
        self.server.initial_camera.look_at = tuple(centre)
        self.server.initial_camera.position = tuple(centre + size * np.array([0.8, -1.5, 0.9]))

    # size: one atomic scene update: arms, grasp, samples, in drawing order
    def _redraw(self) -> None:
        """Redraw the scene and panel from self.solution (held under self._lock)."""
        sol, arr, size = self.solution, self.arrays, self._size
        scene = self.server.scene
        with self.server.atomic():
            options = self._config_options()
            if tuple(options) != tuple(self.gui_config.options):
                keep = self.selected_index()
                self._local.quiet = True
                try:
                    self.gui_config.options = options
                    self.gui_config.value = options[min(keep, len(options) - 1)]
                finally:
                    self._local.quiet = False
            self._sync_controls()
            i = self.selected_index()
            n = arr.count
            meshed = self._draw_meshes(i)
            sticks, marks = ~np.isin(arr.link_arm, meshed), ~np.isin(arr.joint_arm, meshed)
            if n and sticks.any():
                self._links(
                    "/arms/links", arr.links[i][sticks], arr.link_rgb[i][sticks], 0.018 * size
                )
                self._spheres(
                    "/arms/joints", arr.joints[i][marks], arr.joint_rgb[i][marks], 0.032 * size
                )
            else:
                self._drop("/arms/links")
                self._drop("/arms/joints")
            if n and self.gui_ghosts.value:
                self._links(
                    "/ghosts/links",
                    arr.links.reshape(-1, 2, 3),
                    arr.link_rgb.reshape(-1, 3),
                    0.006 * size,
                    opacity=0.35,
                )
            else:
                self._drop("/ghosts/links")
            self._draw_target()
            if sol.grasp is not None and n:
                self._marker("P", arr.grasp[i], 0.024, P_RGB)
            else:
                self._drop("/points/P")
                self._drop("/labels/P")
            if sol.grasp is not None:
                pos, yaw = base_pose(sol.grasp.delta, self.yaw2_deg)
                dims = (0.12 * size, 0.12 * size, 0.03 * size)
                self._placed(
                    "/base2",
                    pos - (0, 0, 0.015 * size),
                    lambda p: scene.add_box("/base2", BASE_RGB[1], dims, position=p),
                    wxyz=(np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)),
                )
                self._placed(
                    "/labels/robot2",
                    pos - (0, 0.1 * size, 0.03 * size),
                    lambda p: scene.add_label("/labels/robot2", "robot 2", position=p),
                )
            else:
                self._drop("/base2")
                self._drop("/labels/robot2")
            self._draw_study()
            self.gui_panel.content = self._panel_text(i)
            self._show_status()

    def _sync_controls(self) -> None:
        """GUI controls that follow the solution: δ and a mean nothing before the failure."""
        self.gui_delta.disabled = self.gui_a.disabled = self.solution.grasp is None

    def _panel_text(self, selected: int) -> str:
        return panel_markdown(self.robot1, self.solution, self.robot2, selected)

    def _draw_target(self) -> None:
        """The point Q and its label."""
        self._marker("Q", lift3(self.solution.point), 0.03, Q_RGB)

    def _marker(self, key: str, position: np.ndarray, radius: float, rgb) -> None:
        """A sphere ("/points/<key>", radius a fraction of the arm's size) labelled ``key``."""
        scene, size = self.server.scene, self._size
        self._placed(
            f"/points/{key}",
            position,
            lambda p: scene.add_icosphere(f"/points/{key}", radius * size, rgb, position=p),
        )
        self._placed(
            f"/labels/{key}",
            position + 0.04 * size,
            lambda p: scene.add_label(f"/labels/{key}", key, position=p),
        )

    def _draw_meshes(self, i: int) -> list[int]:
        """Configuration i's arms that have meshes, as meshes with their grasp segments on top in
        the sticks' colours (limits, collisions); returns which arms are drawn so (0: robot 1, 1:
        robot 2)."""
        from ..model.meshes import robot2_placement, show_solid

        sol = self.solution
        c = sol.configurations[i] if sol.configurations else None
        poses = (
            None if c is None else (c.q1, np.eye(4)),
            None
            if c is None or sol.grasp is None
            else (c.q2, robot2_placement(sol.grasp.delta, self.yaw2_deg)),
        )
        chords = show_solid((self.meshes.get("/mesh1"), self.meshes.get("/mesh2")), poses)
        if chords:
            rgb = [segment_rgb(c, w, (self.robot1, self.robot2)[w]) for w in chords]
            self._links(
                "/arms/segments",
                np.concatenate(list(chords.values())),
                np.concatenate(rgb).astype(np.uint8),
                0.012 * self._size,
            )
        else:
            self._drop("/arms/segments")
        return list(chords)

    def _draw_study(self) -> None:
        # the cloud can be large: send it only when the slice changes, not on every re-solve
        if self.study is None or self.gui_slice.value == self._study_drawn:
            return
        self._study_drawn = self.gui_slice.value
        mask = slice_mask(self.study.points, self.gui_slice.value, self.study.box)
        pts = self.study.points[mask]
        width = float(np.max(self.box[:, 1] - self.box[:, 0]))
        # planar samples sit just under the z = 0 plane so the arms drawn in it stay visible
        below = (0.0, 0.0, -0.01 * width) if self.robot1.dim == 2 else (0.0, 0.0, 0.0)
        if len(pts):
            self.nodes["/study"] = self.server.scene.add_point_cloud(
                "/study",
                pts.astype(np.float32),
                multiplicity_rgb(self.study.m1[mask]),
                point_size=width / 200,
                point_shape="circle",
                precision="float32",
                position=below,
            )
        else:
            self._drop("/study")
        legend = ", ".join(
            f"{k}{'+' if k == len(M_PALETTE) - 1 else ''} {name}"
            for k, name in enumerate(M_PALETTE_NAMES)
        )
        self.gui_study.content = (
            f"{self.study.path.name}: {len(self.study.points)} samples, "
            f"{int(mask.sum())} shown; colour by m1: {legend}"
        )

    # ---- lifetime ----------------------------------------------------------------------
    def serve_forever(self) -> None:
        """Serve until Ctrl-C (KeyboardInterrupt) or stop(), then stop cleanly."""
        try:
            while not self._stopped.wait(0.5):
                pass
        except KeyboardInterrupt:
            pass
        finally:
            self.stop()

    def stop(self) -> None:
        """Stop the viser server (once)."""
        if not self._stopped.is_set():
            self._stopped.set()
            self.server.stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
