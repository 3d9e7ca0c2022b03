"""Collision checks after a failure (BENCHMARKS.md, "Collisions"): µs per (robot 1, robot 2)
configuration pair of the UR5 and a UR5 helper with a floor and a box, one Pinocchio model of both
arms checked batched in C++ (coopws's way; every pair, and through coal's broad phase) against
the cross pairs alone posed by Pinocchio and checked by ``coal.collide`` from Python (the
alternative), and the verdicts' agreement with python-fcl (tests/oracle_collisions.py) on 10^4
pairs; then the pose arms' socket pairs (a ur5-pose held by a ur10-pose): µs per pair checked and
their agreement with python-fcl.

Run: ``PYTHONPATH=. .venv/bin/python -m benchmarks.collisions``
"""

from __future__ import annotations

import math
import time

import numpy as np

from coopws import api
from coopws.counts.collisions import free_mask, verdicts
from coopws.model.collision import Environment, collision_model, pair_model
from tests.oracle_collisions import pair_agreement, pose_pair_agreement

N = 10_000


def combined_us(model, q) -> float:
    """µs per pair: every pair of the combined model, batched (warm: the model is built)."""
    verdicts(model, q[:100])
    start = time.perf_counter()
    verdicts(model, q)
    return (time.perf_counter() - start) / len(q) * 1e6


def batched_only_us(model, q) -> float:
    """µs per pair of the batched verdicts alone, without naming the first colliding pair (which
    checks each colliding configuration once more)."""
    import pinocchio as pin

    pool = pin.GeometryPool(model.model, model.geometry, 1)
    pin_q = np.asfortranarray(model.pin_q(q).T)
    start = time.perf_counter()
    pin.computeCollisionsInParallel(1, pool, pin_q, True)
    return (time.perf_counter() - start) / len(q) * 1e6


def broad_phase_us(model, q) -> float:
    """µs per pair of the verdicts alone through coal's broad phase (``free_mask``: coopws's way
    since the collision-free studies)."""
    free_mask(model, q[:100])
    start = time.perf_counter()
    free_mask(model, q)
    return (time.perf_counter() - start) / len(q) * 1e6


def coal_cross_us(ur5, q, delta: float, count: int = 1000) -> float:
    """µs per pair for the robot 1-robot 2 pairs alone, each arm's own model posed by Pinocchio and
    every cross pair checked by ``coal.collide`` from Python (the arms' own and environment pairs
    would come on top)."""
    import coal
    import pinocchio as pin

    arm = collision_model(ur5)
    placement = pin.SE3(np.diag([-1.0, -1.0, 1.0]), np.array([delta, 0.0, 0.0]))
    data, geometry_data = arm.model.createData(), pin.GeometryData(arm.geometry)
    data2, geometry_data2 = arm.model.createData(), pin.GeometryData(arm.geometry)
    objects = arm.geometry.geometryObjects
    request = coal.CollisionRequest()
    start = time.perf_counter()
    for row in q[:count]:
        pin.updateGeometryPlacements(
            arm.model, data, arm.geometry, geometry_data, arm.pin_q(row[None, :3])[0]
        )
        pin.updateGeometryPlacements(
            arm.model, data2, arm.geometry, geometry_data2, arm.pin_q(row[None, 3:])[0]
        )
        for i, first in enumerate(objects):
            for j, second in enumerate(objects):
                result = coal.CollisionResult()
                coal.collide(
                    first.geometry,
                    geometry_data.oMg[i],
                    second.geometry,
                    placement * geometry_data2.oMg[j],
                    request,
                    result,
                )
    return (time.perf_counter() - start) / count * 1e6


def socket_pairs(poses: int, seed: int = 11) -> tuple[object, np.ndarray]:
    """(the pair model, (R, 12) angles): every in-limit posture pair of ``poses`` random reachable
    poses of ur5-pose (tool frames of uniform angles) held on segment 3 at a = 0.5, φ = 0°, by a
    ur10-pose at δ = 0.8 m, ψ = 180°, on a floor at z = 0."""
    from coopws.model.poses import poses_from

    ur5, ur10 = api.load_robot("ur5-pose"), api.load_robot("ur10-pose")
    frames = ur5.fk_pose(np.random.default_rng(seed).uniform(-math.pi, math.pi, (poses, 6)))
    grasp = api.Grasp(0.8, 0.5, "3", robot2=ur10, roll_deg=0.0)
    res = api.solve_pose_failure(ur5, poses_from(frames[:, :3, 3], frames[:, :3, :3]), grasp)
    q = [np.hstack([p.q1, p.q2]) for t in range(poses) for p in res.posture_pairs(t) if p.w1 * p.w2]
    return pair_model(ur5, ur10, 0.8, 180.0, 3, Environment(0.0)), np.array(q)


def pose_main(poses: int = 400) -> None:
    """The socket pairs' figures: µs per pair checked (batched through the broad phase as a study
    checks them; with the first colliding pair named as ``coopws solve`` does), and python-fcl's
    agreement on them."""
    model, q = socket_pairs(poses)
    free = free_mask(model, q)
    links = len(model.geometry.collisionPairs)
    print(f"socket pairs (ur5-pose held by ur10-pose, floor z = 0): {len(q)}, "
          f"{free.mean():.1%} free, {links} pairs of links")  # fmt: skip
    print(f"socket pairs through coal's broad phase, µs per pair: {broad_phase_us(model, q):.1f}")
    print(f"socket pairs, first pairs named, µs per pair: {combined_us(model, q):.1f}")
    start = time.perf_counter()
    figures = pose_pair_agreement(40)
    gaps = figures["gaps"]
    print(
        f"python-fcl agreement on {figures['pairs']} socket pairs: {figures['share']:.4%} "
        f"({len(gaps)} disagreements, largest contact gap "
        f"{max(gaps) * 1e3 if gaps else 0:.3f} mm); free {figures['free']:.1%}, first collision "
        f"robot 1-robot 2 {figures['between']:.1%}; {time.perf_counter() - start:.0f} s"
    )


def main() -> None:
    ur5 = api.load_robot("ur5")
    box = api.Box((0.25, 0.0, 0.3), (0.1, 0.3, 0.2), 30.0)
    environment = Environment.make(-0.1, [box])
    q = np.random.default_rng(3).uniform(-math.pi, math.pi, (N, 6))
    start = time.perf_counter()
    model = pair_model(ur5, ur5, 0.5, 180.0, 3, environment)
    built = time.perf_counter() - start
    print(f"pair model built (both arms' hulls cached or not): {built * 1e3:.0f} ms")
    print(f"pairs checked: {model.geometry.collisionPairs.__len__()}")
    print(f"combined model, batched, first pairs named, µs per pair: {combined_us(model, q):.1f}")
    print(f"the same, verdicts alone, every pair, µs per pair: {batched_only_us(model, q):.1f}")
    print(f"the same through coal's broad phase, µs per pair: {broad_phase_us(model, q):.1f}")
    single = collision_model(ur5, environment)
    print(f"one arm with the same floor and box, µs per configuration: "
          f"{combined_us(single, q[:, :3]):.1f}")  # fmt: skip
    print(f"cross pairs alone via coal.collide from Python, µs per pair: "
          f"{coal_cross_us(ur5, q, 0.5):.1f}")  # fmt: skip
    start = time.perf_counter()
    figures = pair_agreement(N)
    gaps = figures["gaps"]
    print(
        f"python-fcl agreement on {N} pairs: {figures['share']:.4%} "
        f"({len(gaps)} disagreements, largest contact gap "
        f"{max(gaps) * 1e3 if gaps else 0:.3f} mm); free {figures['free']:.1%}, first collision "
        f"robot 1-robot 2 {figures['between']:.1%}, grasping {figures['held']:.1%}; "
        f"{time.perf_counter() - start:.0f} s"
    )
    pose_main()


if __name__ == "__main__":
    main()
