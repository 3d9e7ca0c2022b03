"""Kernels keyed by structure: the arm's geometry is data, so every arm whose system has the same
supports runs one compiled program, and a new arm of a known structure compiles nothing."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import sympy as sp

from coopws.model.robot_files import load_robot, parse_robot
from coopws.numerics.kernels import kernel_path
from coopws.numerics.structure import split
from coopws.numerics.systems import PolynomialSystem, coupled_system, ik_system

from .support import arm_toml, planar_toml, random_arm


def _arm(seed):
    return parse_robot(
        arm_toml(random_arm(np.random.default_rng(seed)), f"g{seed}"), f"g{seed}.toml"
    )


def test_general_arms_share_one_structure_and_keep_their_own_coefficients():
    systems = [ik_system(_arm(seed)) for seed in (1, 2, 3)]
    splits = [split(s) for s in systems]
    assert len({s.structure.digest for s in splits}) == 1
    assert len({kernel_path(s) for s in systems}) == 1
    assert all(s.values.size == splits[0].values.size > 0 for s in splits)
    assert not np.allclose(splits[0].values, splits[1].values)


def test_the_structure_times_its_coefficients_is_the_system():
    """The split loses nothing: substituting the coefficients gives back every equation."""
    puma = load_robot("puma3")
    for system in (ik_system(_arm(4)), ik_system(puma), coupled_system(puma, "3", puma, 37.0)):
        parts = split(system)
        values = dict(zip(parts.structure.coefficients, parts.values))
        for ours, theirs in zip(parts.structure.system.equations, system.equations):
            assert (ours.subs(values) - theirs).expand().free_symbols <= set(system.unknowns)
            difference = (ours.subs(values) - theirs).expand()
            assert all(abs(float(c)) < 1e-15 for c in difference.as_coefficients_dict().values())


def test_special_geometry_is_its_own_structure():
    """The PUMA's right-angle twists drop terms (another support); a general arm has them."""
    digests = {split(ik_system(load_robot(name))).structure.digest for name in ("puma3", "ur5")}
    assert split(ik_system(_arm(1))).structure.digest not in digests
    assert (
        split(ik_system(load_robot("ur5"))).structure.digest
        == split(ik_system(load_robot("ur10"))).structure.digest
    )  # the same kinematic pattern, other lengths: one program


_SOLVE = textwrap.dedent("""
    import json, sys
    import numpy as np
    from coopws import api
    from coopws.model.robot_files import parse_robot
    robot = parse_robot(sys.argv[1], "arm.toml")
    q = np.radians([float(v) for v in sys.argv[2:]])
    point = robot.fk(q)
    ik = api.solve_points(robot, [point])
    found = ik.counts.q[0][ik.counts.weight[0] > 0]
    gap = np.abs(np.angle(np.exp(1j * (found - q)))).max(axis=1).min()
    failed = int(ik.result.failed[0])
    print(json.dumps({"m": int(ik.counts.m[0]), "gap": float(gap), "failed": failed}))
""")


def _cache_files(root):
    return sorted(str(p.relative_to(root)) for p in (root / "kernels").rglob("*") if p.is_file())


def test_a_new_arm_of_a_cached_structure_compiles_nothing(tmp_path):
    """Two random general 3R arms, one process each, on one fresh cache: the second adds no kernel
    module and no entry to numba's cache, and finds the configuration that made its target."""
    env = {**os.environ, "COOPWS_CACHE": str(tmp_path)}
    runs = []
    for seed, q in ((11, (20.0, -30.0, 40.0)), (12, (-50.0, 25.0, 10.0))):
        arm = random_arm(np.random.default_rng(seed))
        q = [float(np.clip(v, lo + 1, hi - 1)) for v, (*_, lo, hi) in zip(q, arm["rows"])]
        text = arm_toml(arm, f"arm{seed}")
        done = subprocess.run(
            [sys.executable, "-c", _SOLVE, text, *map(str, q)],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        runs.append((json.loads(done.stdout.splitlines()[-1]), _cache_files(tmp_path), done.stderr))
    (first, files_first, _), (second, files_second, stderr_second) = runs
    assert files_first and files_second == files_first
    assert "first use" in stderr_second and "compil" not in stderr_second
    for answer in (first, second):
        assert answer["m"] >= 1 and answer["failed"] == 0 and answer["gap"] < 1e-7


def test_planar_arms_share_a_structure_apart_from_unit_lengths():
    rng = np.random.default_rng(5)
    arms = [
        {"links": [(float(rng.uniform(0.3, 1.5)), 0.0, -150.0, 150.0) for _ in range(2)]}
        for _ in range(2)
    ]
    systems = [
        ik_system(parse_robot(planar_toml(arm, f"p{k}"), f"p{k}.toml"))
        for k, arm in enumerate(arms)
    ]
    assert split(systems[0]).structure.digest == split(systems[1]).structure.digest
    # the paper's arm has unit links: ±1 stays literal, so it is a program of its own
    assert (
        split(ik_system(load_robot("planar2"))).structure.digest
        != split(systems[0]).structure.digest
    )


def _hand_system(*rows):
    """A hand-written two-pair system: ``rows`` are the first two equations' (c1, s1, c2, s2)
    coefficients, minus the target (x, y); then the Pythagorean equations."""
    c1, s1, c2, s2, x, y = sp.symbols("c1 s1 c2 s2 x y")
    unknowns = (c1, s1, c2, s2)
    task = [sum(k * u for k, u in zip(row, unknowns)) - t for row, t in zip(rows, (x, y))]
    pythagorean = [c1**2 + s1**2 - 1, c2**2 + s2**2 - 1]
    return PolynomialSystem("hand", tuple(task + pythagorean), unknowns, (x, y))


def test_units_stay_literal_and_equal_magnitudes_share_a_symbol_with_their_signs():
    """±1 is structure, not data; one symbol per magnitude, each term's sign relative to the
    magnitude's first term in the structure: the same pattern with other magnitudes is the same
    structure with other values; another relative sign, unit, or sharing is another structure."""
    rows = ((2.0, -1.0, 3.0, 0.5), (-2.0, 1.0, 3.0, 2.0))
    base = split(_hand_system(*rows))
    assert base.values.tolist() == [2.0, 3.0, 0.5]  # the first signed value of each magnitude
    same = split(_hand_system((-7.0, -1.0, 4.0, 0.25), (7.0, 1.0, 4.0, -7.0)))
    assert same.structure.digest == base.structure.digest
    assert same.values.tolist() == [-7.0, 4.0, 0.25]
    others = [
        ((2.0, -1.0, 3.0, 0.5), (2.0, 1.0, 3.0, 2.0)),  # c1's signs agree now
        ((2.0, 1.0, 3.0, 0.5), (-2.0, 1.0, 3.0, 2.0)),  # a unit's sign
        ((2.0, -1.5, 3.0, 0.5), (-2.0, 1.0, 3.0, 2.0)),  # a unit became data
        ((2.0, -1.0, 3.0, 0.5), (-2.0, 1.0, 3.0, 3.0)),  # s2 shares c2's magnitude, not c1's
    ]
    for other in others:
        assert split(_hand_system(*other)).structure.digest != base.structure.digest, other
    for parts, source in ((base, rows), (same, ((-7.0, -1.0, 4.0, 0.25), (7.0, 1.0, 4.0, -7.0)))):
        values = dict(zip(parts.structure.coefficients, parts.values))
        for ours, theirs in zip(parts.structure.system.equations, _hand_system(*source).equations):
            assert sp.expand(ours.subs(values) - theirs) == 0
