"""The lane steps and the lane tracker against their scalar counterparts, bit for bit.

The scalar steps are checked against sympy and numpy in test_systems.py; here the lane versions
(LANES paths at once in a lane block) must give exactly what the scalar steps give per path, masked
lanes must be left alone, and the lane tracker must end every path exactly as the scalar tracker
does, failures included, whatever the chunking."""

from dataclasses import replace

import numpy as np
import pytest

from coopws.model.robot_files import load_robot, parse_robot
from coopws.numerics import lanes, tracking
from coopws.numerics.kernel_runtime import LANES, factorisation_size, lane_layout
from coopws.numerics.kernels import kernels_for
from coopws.numerics.pose_systems import pose_system
from coopws.numerics.solve import Solver
from coopws.numerics.systems import coupled_system, ik_system
from coopws.numerics.tracker import ReturnCode, TrackerOptions

from .support import arm_toml, random_arm

PUMA = load_robot("puma3")


def _general_arm(seed):
    rng = np.random.default_rng(seed)
    arm = random_arm(rng)
    arm["rows"][0] = (-60.0,) + arm["rows"][0][1:]  # the twist that once crashed the generator
    return parse_robot(arm_toml(arm, f"lanes-{seed}"), f"lanes-{seed}.toml")


SYSTEMS = {
    "planar": lambda: ik_system(load_robot("planar2")),
    "puma": lambda: ik_system(PUMA),
    "puma coupled tool": lambda: coupled_system(PUMA, "tool", PUMA, 180.0),
    "general 3R": lambda: ik_system(_general_arm(5)),
}
# the steps test also takes a pose system (12 unknowns, 6 pairs), the largest the lanes run
STEP_SYSTEMS = {**SYSTEMS, "ur5 pose": lambda: pose_system(load_robot("ur5-pose"))}


def _block(system, x, t, data, mask):
    """A lane block (``lane_layout``: each row's real parts, then its imaginary parts) holding these
    inputs."""
    n, ndata = system.n, data.shape[0]
    rows = lane_layout(n, ndata)
    B = np.zeros(2 * rows[7] * LANES)
    for row, values in ((rows[0], x), (rows[1], t[None]), (rows[2], data), (rows[6], mask[None])):
        values = np.asarray(values, complex)
        for k in range(values.shape[0]):
            B[2 * (row + k) * LANES : (2 * (row + k) + 1) * LANES] = values[k].real
            B[(2 * (row + k) + 1) * LANES : (2 * (row + k) + 2) * LANES] = values[k].imag
    return B, rows


def _rows(B, row, count):
    parts = B[2 * row * LANES : 2 * (row + count) * LANES].reshape(count, 2, LANES)
    return parts[:, 0] + 1j * parts[:, 1]


@pytest.mark.parametrize("name", STEP_SYSTEMS)
def test_lane_steps_equal_the_scalar_steps_per_lane(name):
    system = STEP_SYSTEMS[name]()
    bound = kernels_for(system).param
    hom = bound.steps
    n, ndata = system.n, 2 * len(system.params)
    rng = np.random.default_rng(7)
    x = rng.standard_normal((n, LANES)) + 1j * rng.standard_normal((n, LANES))
    data = rng.standard_normal((LANES, ndata)) + 1j * rng.standard_normal((LANES, ndata))
    data = bound.rows(data).T  # each lane's row, the system's coefficients appended
    t = rng.uniform(0, 1, LANES)
    mask = np.array([1, 1, 0, 1, 0, 1, 1, 1], float)[:LANES]
    B, rows = _block(system, x, t, data, mask)
    hom.lanes.velocity(B)
    velocity, velocity_out = _rows(B, rows[3], n).copy(), _rows(B, rows[5], 1)[0].real.copy()
    assert np.array_equal(_rows(B, rows[0], n), x)  # the velocity moves nothing
    hom.lanes.newton(B)
    newton_x, newton_out = _rows(B, rows[0], n).copy(), _rows(B, rows[5], 1)[0].real.copy()
    hom.lanes.chord(B)
    chord_x, chord_out = _rows(B, rows[0], n).copy(), _rows(B, rows[5], 1)[0].real.copy()
    for lane in range(LANES):
        xv, vel, F = (
            x[:, lane].copy(),
            np.empty(n, complex),
            np.empty(factorisation_size(n), complex),
        )
        row = data[:, lane].copy()
        assert hom.newton(xv, t[lane], row, vel, F, False) == velocity_out[lane]
        assert np.array_equal(vel, velocity[:, lane])
        size = hom.newton(xv, t[lane], row, vel, F, True)
        if not mask[lane]:
            assert np.array_equal(newton_x[:, lane], x[:, lane]) and np.array_equal(
                chord_x[:, lane], x[:, lane]
            )
            continue
        assert size == newton_out[lane] and np.array_equal(xv, newton_x[:, lane])
        assert hom.chord(xv, t[lane], row, F) == chord_out[lane] and np.array_equal(
            xv, chord_x[:, lane]
        )
    # the endpoint: H (in the velocity rows) and the condition number, at a point where lane 3 is
    # singular
    x[:, 3] = 0.0  # the Pythagorean rows vanish: Hx has a zero row
    B, rows = _block(system, x, np.ones(LANES), data, mask)
    hom.lanes.endpoint(B)
    for lane in range(LANES):
        H, F = np.empty(n, complex), np.empty(factorisation_size(n), complex)
        cond = hom.endpoint(x[:, lane].copy(), 1.0, data[:, lane].copy(), H, F)
        assert cond == _rows(B, rows[5], 1)[0, lane].real and np.array_equal(
            H, _rows(B, rows[3], n)[:, lane]
        )
    assert _rows(B, rows[5], 1)[0, 3].real == np.inf


def _scalar(homotopy):
    return replace(homotopy, steps=homotopy.steps._replace(lanes=None))


@pytest.mark.parametrize(
    "name, options, ending",
    [
        ("puma", TrackerOptions(), "AT_INFINITY"),  # the z axis: the growth test
        # the z axis without it, its paths stopped by max_norm before their steps shrink to min_step
        ("puma", TrackerOptions(growth_norm=1e12, max_norm=1e5), "DIVERGED"),
        ("general 3R", TrackerOptions(), "SUCCESS"),
        ("puma", TrackerOptions(max_steps=6), "MAX_STEPS"),  # many paths end mid-chunk
        ("general 3R", TrackerOptions(min_step=0.05, initial_step=0.08), "MIN_STEP"),
    ],
)
def test_lane_tracker_ends_every_path_as_the_scalar_tracker(name, options, ending):
    system = SYSTEMS[name]()
    solver = Solver(system, seed=0)
    rng = np.random.default_rng(3)
    half = 0.9 if name == "puma" else 1.0
    targets = rng.uniform(-half, half, (600, 3))
    targets[:20, :2] = 0.0  # the PUMA's z axis: its paths go to infinity
    p_star = np.broadcast_to(solver.start.p_star, (len(targets), solver.start.p_star.size))
    data = np.concatenate([p_star, targets], axis=1)
    starts = solver.start.solutions
    hom = solver.kernels.param
    x_scalar, info_scalar = tracking.track(_scalar(hom), starts, data, options)
    x_lanes, info_lanes = tracking.track(hom, starts, data, options)
    np.testing.assert_array_equal(info_lanes, info_scalar)
    np.testing.assert_array_equal(x_lanes, x_scalar)
    codes = ReturnCode.counts(info_lanes[..., 0].ravel())
    assert codes.get("SUCCESS", 0) > 0 and codes.get(ending, 0) > 0, codes
    # another chunking (all paths in one range, on this thread) changes nothing either
    x_one, info_one = (
        np.empty_like(x_lanes.reshape(-1, system.n)),
        np.empty_like(info_lanes.reshape(-1, 5)),
    )
    lanes.track_lanes_range(
        lanes.track_lanes,
        *hom.steps.lanes,
        starts,
        hom.rows(data),
        options.as_array(),
        x_one,
        info_one,
        0,
        x_one.shape[0],
    )
    np.testing.assert_array_equal(info_one, info_lanes.reshape(-1, 5))
    np.testing.assert_array_equal(x_one, x_lanes.reshape(-1, system.n))


def test_singular_starts_end_at_once_in_lanes_as_in_scalar():
    """A start where Hx is singular ends SINGULAR after 0 steps, and its lane goes on with the next
    path."""
    system = ik_system(PUMA)
    solver = Solver(system, seed=0)
    starts = np.vstack(
        [solver.start.solutions, np.zeros((1, system.n))]
    )  # x = 0: the Pythagorean rows vanish
    targets = np.random.default_rng(1).uniform(-0.9, 0.9, (40, 3))
    data = np.concatenate(
        [np.broadcast_to(solver.start.p_star, (40, solver.start.p_star.size)), targets], axis=1
    )
    hom = solver.kernels.param
    x_scalar, info_scalar = tracking.track(_scalar(hom), starts, data, solver.options)
    x_lanes, info_lanes = tracking.track(hom, starts, data, solver.options)
    assert (info_lanes[:, -1, 0] == ReturnCode.SINGULAR).all() and (info_lanes[:, -1, 1] == 0).all()
    np.testing.assert_array_equal(info_lanes, info_scalar)
    np.testing.assert_array_equal(x_lanes, x_scalar)


def test_lane_tracker_on_the_coupled_system_as_the_scalar_tracker():
    """The coupled PUMA system (12 unknowns, 6 pairs) at random post-failure points; robot 2
    facing robot 1 (ψ = 180°), the system the README's coupled command and test_solver solve too,
    so the suite solves its start system once."""
    system = coupled_system(PUMA, "3", PUMA, 180.0)
    solver = Solver(system, seed=0)
    rng = np.random.default_rng(5)
    targets = np.column_stack(
        [rng.uniform(-0.6, 0.6, (200, 3)), rng.uniform(0, 0.9, 200), rng.uniform(0, 1, 200)]
    )
    data = np.concatenate(
        [np.broadcast_to(solver.start.p_star, (200, solver.start.p_star.size)), targets], axis=1
    )
    hom = solver.kernels.param
    x_scalar, info_scalar = tracking.track(
        _scalar(hom), solver.start.solutions, data, solver.options
    )
    x_lanes, info_lanes = tracking.track(hom, solver.start.solutions, data, solver.options)
    np.testing.assert_array_equal(info_lanes, info_scalar)
    np.testing.assert_array_equal(x_lanes, x_scalar)
    assert (info_lanes[..., 0] == ReturnCode.SUCCESS).sum() > 1000


@pytest.mark.parametrize("name", ["puma", "general 3R"])
def test_lane_refinement_is_the_scalar_refinement(name):
    """Refinement at t = 1 (the start solve's last step), LANES points at a time with a partial last
    group: near-solutions, far points, a singular point and a non-finite one end as in the scalar
    refine."""
    system = SYSTEMS[name]()
    solver = Solver(system, seed=0)
    rng = np.random.default_rng(11)
    p = solver.start.p_star
    near = solver.start.solutions * (1 + 1e-3 * rng.standard_normal(solver.start.solutions.shape))
    far = rng.standard_normal((5, system.n)) + 1j * rng.standard_normal((5, system.n))
    x = np.vstack([near, far, np.zeros((1, system.n)), np.full((1, system.n), np.nan)])
    assert x.shape[0] % LANES
    hom = solver.kernels.param
    x_lanes, info_lanes = tracking.refine(hom, x, np.concatenate([p, p]), solver.options)
    x_scalar, info_scalar = tracking.refine(_scalar(hom), x, np.concatenate([p, p]), solver.options)
    np.testing.assert_array_equal(info_lanes, info_scalar)
    np.testing.assert_array_equal(x_lanes, x_scalar)
    codes = ReturnCode.counts(info_lanes[:, 0])
    assert codes.get("SUCCESS", 0) >= near.shape[0] // 2 and len(codes) > 1, codes
