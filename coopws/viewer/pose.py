"""`coopws view` of a pose arm (task = "pose"): every configuration reaching one target frame,
or after a failure every (robot 1, robot 2) posture pair holding it.

The pure half (``solve_pose_at``, ``pose_panel_markdown``; after a failure ``viewer.posefailure``)
turns a pose row (x, y, z, qw, qx, qy, qz) into the configurations of ``api.solve_poses`` with their
position and orientation residuals, or the pairs of ``api.solve_pose_failure``; ``PoseViewerApp``
is ``ViewerApp`` with a target frame instead of a point: the GUI edits the position, the
orientation (roll, pitch, yaw in degrees about the fixed axes, or a quaternion) and the failure
(segment, δ, a, and the socket's roll φ) and re-solves. After a failure the selected pair's socket
frame and robot 2's tool frame are drawn as axes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ..counts.postfailure import Grasp
from ..errors import InputError, finite
from ..model.poses import check_poses, poses_from, quaternion_from_rpy, rotation_matrices
from ..model.robots import Robot
from .app import DEFAULT_PORT, HOST, ViewerApp
from .posefailure import PoseFailureSolution, failure_lines, pair_table, solve_pose_failure_at
from .scene import (
    Configuration,
    _angles,
    _limits,
    check_in_box,
    checks,
    table_row,
    verdict_of,
)

RPY = "roll, pitch, yaw (deg)"
QUATERNION = "quaternion"


@dataclass
class PoseConfiguration(Configuration):
    """A configuration at a target pose and how far its tool frame lies from it."""

    position_error: float = 0.0  # metres
    orientation_error: float = 0.0  # radians


@dataclass
class PoseViewSolution:
    """Everything the viewer shows at one target pose: its configurations and counts."""

    pose: np.ndarray  # (7,) x, y, z, qw, qx, qy, qz
    configurations: list[PoseConfiguration]
    m: int  # in-limit configurations
    postures: int  # real solutions (postures) of the pose
    n_real: int
    failed: int  # failed paths
    seconds: float = 0.0
    grasp: None = None  # before the failure (after it: PoseFailureSolution)

    @property
    def point(self) -> np.ndarray:
        """The target position (3,)."""
        return self.pose[:3]


def solve_pose_at(robot: Robot, pose, seed: int = 0, environment=None) -> PoseViewSolution:
    """The configurations at one pose row: `coopws solve`'s "configurations" for it (with their
    collision verdicts in ``environment``, an ``Environment``; None: not checked)."""
    from .. import api
    from ..counts.multiplicity import configurations

    start = time.perf_counter()
    sol = api.solve_poses(robot, [pose], seed=seed, **checks(environment))
    c = sol.counts
    configs = [
        PoseConfiguration(
            q,
            inside,
            **verdict_of(sol.free, s),
            position_error=float(sol.position_error[0, s]),
            orientation_error=float(sol.orientation_error[0, s]),
        )
        for s, q, inside in configurations(c, 0, robot)
    ]
    return PoseViewSolution(
        sol.poses[0],
        configs,
        int(c.m[0]),
        int(c.postures[0]),
        int(c.n_real[0]),
        int(c.failed[0]),
        time.perf_counter() - start,
    )


def rpy_of(pose: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw in degrees (URDF's fixed axes) of a checked pose row."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rotation_matrices(pose[None])[0]).as_euler("xyz", degrees=True)


def pose_panel_markdown(
    robot: Robot,
    solution: PoseViewSolution | PoseFailureSolution,
    selected: int = 0,
    robot2: Robot | None = None,
) -> str:
    """The counts and every configuration's joint angles against the limits and residuals; after a
    failure m_f, n_pairs and every posture pair (robot 2: ``robot2``, default robot 1's model)."""
    p, q, rpy = solution.pose[:3], solution.pose[3:], rpy_of(solution.pose)
    robot2 = robot2 or robot
    lines = [
        f"**target** p = ({', '.join(f'{v:.3f}' for v in p)}) m, "
        f"q = ({', '.join(f'{v:.4f}' for v in q)}) "
        f"(roll, pitch, yaw = {', '.join(f'{v:.1f}' for v in rpy)}°)",
        "",
        f"m = **{solution.m}** in limits, postures = **{solution.postures}** "
        f"({solution.n_real} real solutions, {solution.failed} failed paths)",
        "",
    ]
    if solution.grasp is None:
        lines += ["_before the failure: choose a segment to fail its joint_", ""]
    else:
        lines += failure_lines(robot2, solution) + [""]
    lines.append(f"limits (deg): {_limits(robot)}")
    if solution.grasp is not None:
        lines += ["", f"robot 2: {_limits(robot2)}"]
    if solution.grasp is not None:
        return "\n".join(lines + [""] + pair_table(robot, robot2, solution, selected))
    if not solution.configurations:
        return "\n".join(lines + ["", "_no real configuration at this pose_"])
    lines += [
        "",
        "| # | joints (deg) | position residual (m) | orientation residual (rad) | |",
        "|---|---|---|---|---|",
    ]
    limits = np.degrees(robot.limits_rad).tolist()
    for i, c in enumerate(solution.configurations):
        cells = (_angles(c.q1, limits), f"{c.position_error:.1e}", f"{c.orientation_error:.1e}")
        lines.append(table_row(i, selected, c, *cells))
    return "\n".join(lines + ["", "✗: joint outside its limits"])


class PoseViewerApp(ViewerApp):
    """``ViewerApp`` for a pose arm at a target pose row (x, y, z, qw, qx, qy, qz).

    ``grasp`` (its roll φ included; robot 2 ``robot2``, a pose arm, at Tx(δ)·Rz(ψ), ψ =
    ``yaw2_deg``): start after the failure. ``set_pose`` (a row), ``set_rpy`` (degrees) and
    ``set_roll`` (degrees) change the GUI handles as a user would, as ``set_point``, ``set_delta``,
    ``set_a`` and ``set_segment`` do. Handles: ``gui_point``, ``gui_orientation`` (RPY or
    QUATERNION: which of ``gui_rpy``, ``gui_quat`` is read; the other follows the solution),
    ``gui_roll`` and those of ``ViewerApp``; the target frame is the node "/target", the selected
    pair's socket frame "/socket" and robot 2's tool frame "/tool2".
    """

    def __init__(
        self,
        robot1,
        pose,
        grasp: Grasp | None = None,
        robot2=None,
        yaw2_deg: float = 180.0,
        port: int = DEFAULT_PORT,
        host: str = HOST,
        seed: int = 0,
        environment=None,
    ):
        super().__init__(
            robot1,
            pose,
            grasp,
            robot2,
            yaw2_deg,
            port=port,
            host=host,
            seed=seed,
            environment=environment,
        )

    def _start(self, pose, grasp, study):
        from ..api import pose_arm

        pose_arm(self.robot1)
        try:
            pose_arm(self.robot2)
        except InputError as exc:
            raise InputError("robot2", exc.value, exc.problem) from None
        pose = check_poses([pose])[0]
        check_in_box(pose[:3], self.box)
        if grasp is None:
            return solve_pose_at(self.robot1, pose, self.seed, self.environment)
        grasp = replace(grasp, yaw2_deg=self.yaw2_deg, robot2=self.robot2)
        grasp.check(self.robot1)
        return solve_pose_failure_at(self.robot1, pose, grasp, self.seed, self.environment)

    def _build_gui(self) -> None:
        gui, pose = self.server.gui, self.solution.pose
        self._add_status()
        with gui.add_folder("Target pose"):
            self.gui_point = [gui.add_number(a, float(v), step=0.001) for a, v in zip("xyz", pose)]
            self.gui_orientation = gui.add_dropdown(
                "orientation", [RPY, QUATERNION], initial_value=RPY
            )
            self.gui_rpy = [
                gui.add_number(a, float(v), step=0.1, hint="degrees, URDF fixed axes")
                for a, v in zip(("roll", "pitch", "yaw"), rpy_of(pose))
            ]
            # six digits: a unit quaternion typed to them is within check_poses' 1e-6
            self.gui_quat = [
                gui.add_number(a, float(v), step=1e-6)
                for a, v in zip(("qw", "qx", "qy", "qz"), pose[3:])
            ]
        roll = 0.0 if self.solution.grasp is None else self.solution.grasp.roll
        with self._add_failure_controls():
            self.gui_roll = gui.add_slider(
                "roll φ",
                min=min(-180.0, roll),
                max=max(180.0, roll),
                step=1.0,
                initial_value=roll,
                hint="the socket's roll about the segment, degrees",
            )
        self._add_configurations()
        self.gui_panel = gui.add_markdown("")
        for handle in (*self.gui_point, *self.gui_rpy, *self.gui_quat, self.gui_roll):
            handle.on_update(lambda _event: self._on_input())
        self.gui_orientation.on_update(lambda _event: self._on_view())

    def _solve_gui(self) -> PoseViewSolution | PoseFailureSolution:
        position = self._gui_position()
        if self.gui_orientation.value == QUATERNION:
            quat = [h.value for h in self.gui_quat]
        else:
            rpy = [finite(h.value, name) for name, h in zip(("roll", "pitch", "yaw"), self.gui_rpy)]
            quat = quaternion_from_rpy(*rpy).tolist()
        pose = check_poses([list(position) + list(quat)])[0]
        grasp = self._gui_grasp(robot2=self.robot2, roll_deg=self.gui_roll.value)
        if grasp is None:
            return solve_pose_at(self.robot1, pose, self.seed, self.environment)
        return solve_pose_failure_at(self.robot1, pose, grasp, self.seed, self.environment)

    def _sync_controls(self) -> None:
        """The failure's controls mean nothing before it; the orientation not being edited shows
        the solved pose's."""
        super()._sync_controls()
        self.gui_roll.disabled = self.solution.grasp is None
        by_quat = self.gui_orientation.value == QUATERNION
        shown = self.gui_rpy if by_quat else self.gui_quat
        values = rpy_of(self.solution.pose) if by_quat else self.solution.pose[3:]
        for handle, v in zip(shown, values):
            self._set_quietly(handle, float(v))
        for handle in self.gui_rpy:
            handle.disabled = by_quat
        for handle in self.gui_quat:
            handle.disabled = not by_quat

    def _panel_text(self, selected: int) -> str:
        return pose_panel_markdown(self.robot1, self.solution, selected, self.robot2)

    def _draw_target(self) -> None:
        """The target point and its frame; after a failure the selected pair's socket frame and
        robot 2's tool frame (shorter axes: the mate turns its y and z against the socket's)."""
        super()._draw_target()
        sol = self.solution
        self._axes("/target", sol.pose, 0.15)
        if sol.grasp is None or not sol.configurations:
            self._drop("/socket")
            self._drop("/tool2")
            return
        pair = sol.configurations[self.selected_index()]
        for name, frame, length in (("/socket", pair.socket, 0.1), ("/tool2", pair.tool2, 0.06)):
            self._axes(name, poses_from(frame[None, :3, 3], frame[None, :3, :3], name)[0], length)

    def _axes(self, name: str, pose: np.ndarray, length: float) -> None:
        """An axes triad at a pose row (7,), its length a fraction of the arm's size."""
        size = self._size
        self._placed(
            name,
            pose[:3],
            lambda p: self.server.scene.add_frame(
                name, axes_length=length * size, axes_radius=0.04 * length * size, position=p
            ),
            wxyz=pose[3:],
        )

    # ---- the setters tests and scripts use -----------------------------------------------
    def set_pose(self, pose) -> bool:
        """Move the target to a pose row (x, y, z, qw, qx, qy, qz), the orientation read as the
        quaternion, and re-solve; False when refused."""
        values = [float(v) for v in np.ravel(pose)]
        if len(values) != 7:
            return self._show_error(InputError("pose", values, "a pose has 7 numbers"))
        with self._lock:
            self._set_quietly(self.gui_orientation, QUATERNION)
            for handle, v in zip((*self.gui_point, *self.gui_quat), values):
                self._set_quietly(handle, v)
            return self.update()

    def set_rpy(self, roll: float, pitch: float, yaw: float) -> bool:
        """Turn the target to roll, pitch, yaw (degrees, fixed axes) and re-solve; False when
        refused."""
        with self._lock:
            self._set_quietly(self.gui_orientation, RPY)
            for handle, v in zip(self.gui_rpy, (roll, pitch, yaw)):
                self._set_quietly(handle, float(v))
            return self.update()

    def set_roll(self, roll: float) -> bool:
        """Set the socket's roll φ (degrees), widening the slider if needed, and re-solve; False
        when refused."""
        try:
            roll = finite(roll, "roll")
        except InputError as exc:
            return self._show_error(exc)
        with self._lock:
            self.gui_roll.min = min(self.gui_roll.min, roll)  # a slider clamps: widen it instead
            self.gui_roll.max = max(self.gui_roll.max, roll)
            self._set_quietly(self.gui_roll, roll)
            return self.update()
