from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from coopws.model.robot_files import load_robot
from coopws.numerics.kernel_runtime import factorisation_size
from coopws.numerics.kernels import kernels_for
from coopws.numerics.systems import coupled_system, ik_system

# the paper's own Paramotopy input (Paramotopy manual, manual/inputs/roboinput.para), vendored
REFERENCE = Path(__file__).resolve().parent / "data" / "paramotopy_roboinput.para"


def _reference_equations():
    lines = REFERENCE.read_text().splitlines()
    n_eq = int(lines[0].split()[0])
    names = "s1 c1 s2 c2 s3 c3 s4 c4 s5 c5 s6 c6 a delta x y z"
    local = {n: sp.Symbol(n) for n in names.split()}
    return [
        sp.expand(sp.sympify(line.replace("^", "**"), locals=local)) for line in lines[1 : 1 + n_eq]
    ]


def _max_coefficient_gap(p, q, gens):
    diff = sp.Poly(sp.expand(p - q), *gens)
    return max((abs(float(c)) for c in diff.coeffs()), default=0.0)


def test_coupled_puma_segment3_is_the_papers_paramotopy_system():
    puma = load_robot("puma3")
    ours = coupled_system(puma, "3", puma, 0.0)
    reference = _reference_equations()
    assert len(ours.equations) == len(reference) == 12
    gens = ours.unknowns + ours.params
    unmatched = list(range(len(reference)))
    for eq in ours.equations:
        match = [
            i
            for i in unmatched
            if min(
                _max_coefficient_gap(eq, reference[i], gens),
                _max_coefficient_gap(eq, -reference[i], gens),
            )
            <= 1e-12
        ]
        assert match, f"no reference equation matches {eq}"
        unmatched.remove(match[0])
    assert not unmatched


def test_total_degrees():
    planar, puma = load_robot("planar2"), load_robot("puma3")
    assert ik_system(planar).total_degree == 16
    assert ik_system(puma).total_degree == 144
    assert coupled_system(planar, "2", planar, 180.0).total_degree == 256
    assert coupled_system(puma, "3", puma, 180.0).total_degree == 20736


def test_planar_coupled_system_is_the_papers_equation_4():
    planar = load_robot("planar2")
    system = coupled_system(planar, "2", planar, 0.0)
    c1, s1, c2, s2, c3, s3, c4, s4, x, y, delta, a = sp.symbols(
        "c1 s1 c2 s2 c3 s3 c4 s4 x y delta a"
    )
    paper = [
        a * c1 * c2 - a * s1 * s2 + c1 - (c3 * c4 - s3 * s4 + c3 + delta),
        a * s1 * c2 + a * c1 * s2 + s1 - (s3 * c4 + c3 * s4 + s3),
        c1 * c2 - s1 * s2 + c1 - x,
        s1 * c2 + c1 * s2 + s1 - y,
    ]
    for ours, theirs in zip(system.equations[:4], paper):
        assert sp.expand(ours - theirs) == 0


def _check_steps(homotopy, x, t, data, H, Jx, Ht):
    """A homotopy's generated steps (its structure's, with the system's coefficients appended to the
    data row) against H, Hx, Ht evaluated by sympy from the system itself, and numpy's solves."""
    data, homotopy = homotopy.rows(data)[0], homotopy.steps
    n = x.size
    vel, out = np.empty(n, complex), np.empty(n, complex)
    fact = np.empty(2 * n * n + 4 * n, complex)
    dx = np.linalg.solve(Jx, H)
    moved = x.copy()
    size = homotopy.newton(moved, t, data, vel, fact, True)
    np.testing.assert_allclose(moved, x - dx, rtol=1e-10, atol=1e-12)
    assert size == pytest.approx(
        np.abs(dx.view(float)).max() / (1 + np.abs(moved.view(float)).max()), rel=1e-12
    )
    np.testing.assert_allclose(vel, -np.linalg.solve(Jx, Ht), rtol=1e-10, atol=1e-12)
    again = x.copy()
    assert homotopy.chord(again, t, data, fact) == pytest.approx(
        size, rel=1e-10
    )  # the same point and factorisation
    np.testing.assert_allclose(again, moved, rtol=1e-12, atol=1e-14)
    cond = homotopy.endpoint(x, t, data, out, fact)
    np.testing.assert_allclose(out, H, rtol=1e-12, atol=1e-12)
    assert cond == pytest.approx(np.linalg.cond(Jx, 1), rel=1e-8)


def test_the_endpoint_is_cond_1_wherever_the_largest_column_of_the_inverse_is():
    """cond_1(Hx) = |Hx|_1 |Hx^-1|_1, the second the largest column sum of Hx^-1: checked at points
    where each column in turn is the largest (a unit solve skipped passes where its column is not;
    the lanes' endpoint is the scalar one's, tests/test_lanes.py)."""
    system = ik_system(load_robot("puma3"))
    homotopy = kernels_for(system).param
    names = list(system.unknowns) + list(system.params)
    jacobian = sp.lambdify(names, sp.Matrix(system.equations).jacobian(system.unknowns))
    rng = np.random.default_rng(8)
    n, npar = system.n, len(system.params)
    H, F = np.empty(n, complex), np.empty(factorisation_size(n), complex)
    largest = set()
    for _ in range(40):
        x = rng.standard_normal(n) + 1j * rng.standard_normal(n)
        p0 = rng.standard_normal(npar) + 1j * rng.standard_normal(npar)
        p1, t = rng.standard_normal(npar), rng.uniform()
        Jx = np.array(jacobian(*x, *((1 - t) * p0 + t * p1)), dtype=complex)
        data = homotopy.rows(np.concatenate([p0, p1]))[0]
        cond = homotopy.steps.endpoint(x, t, data, H, F)
        assert cond == pytest.approx(np.linalg.cond(Jx, 1), rel=1e-8)
        largest.add(int(np.abs(np.linalg.inv(Jx)).sum(axis=0).argmax()))
    assert largest == set(range(n))


def test_generated_kernels_match_sympy():
    """The parameter homotopy (unrolled pair elimination) and the total-degree one (dense LU)."""
    puma = load_robot("puma3")
    system = coupled_system(puma, "tool", puma, 180.0)
    kernels = kernels_for(system)
    rng = np.random.default_rng(3)
    n, npar = system.n, len(system.params)
    x = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    p0 = rng.standard_normal(npar) + 1j * rng.standard_normal(npar)
    p1 = rng.standard_normal(npar)
    t = 0.37
    F = sp.Matrix(system.equations)
    values = dict(
        zip(list(system.unknowns) + list(system.params), list(x) + list((1 - t) * p0 + t * p1))
    )
    H = np.array(F.subs(values), dtype=complex).ravel()
    Jx = np.array(F.jacobian(system.unknowns).subs(values), dtype=complex)
    Ht = np.array(F.jacobian(system.params).subs(values), dtype=complex) @ (p1 - p0)
    _check_steps(kernels.param, x, t, np.concatenate([p0, p1]).astype(complex), H, Jx, Ht)

    # the projective total-degree homotopy written out from the system's own equations
    x0, tt, gamma = sp.symbols("hom_x0 t gamma")
    r = sp.symbols(f"r_0:{n + 1}")
    homogeneous = list(system.unknowns) + [x0]
    H_exprs, Ht_exprs = [], []
    for i, (f, d) in enumerate(zip(system.equations, system.degrees)):
        fh = sp.Poly(f, *system.unknowns).homogenize(x0).as_expr()
        g = system.unknowns[i] ** d - x0**d
        H_exprs.append((1 - tt) * gamma * g + tt * fh)
        Ht_exprs.append(fh - gamma * g)
    H_exprs.append(sum(rj * u for rj, u in zip(r, homogeneous)) - 1)
    Ht_exprs.append(sp.Integer(0))
    X = rng.standard_normal(n + 1) + 1j * rng.standard_normal(n + 1)
    data = np.concatenate(
        [[np.exp(0.3j)], rng.standard_normal(n + 1) + 1j * rng.standard_normal(n + 1), p0]
    )
    symbols = (gamma, *r) + tuple(system.params)
    values = dict(zip(homogeneous + [tt] + list(symbols), list(X) + [t] + list(data)))

    def evaluate(exprs):
        return np.array([complex(sp.sympify(e).subs(values)) for e in exprs])

    Jx = np.array([evaluate([sp.diff(h, u) for u in homogeneous]) for h in H_exprs])
    _check_steps(kernels.total_degree, X, t, data, evaluate(H_exprs), Jx, evaluate(Ht_exprs))
