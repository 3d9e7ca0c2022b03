"""A homotopy of a system's structure as sympy expressions (H, its Jacobian Hx and dH/dt), and
how the generated code reads them: ``Memory`` (one path's arrays, or a lane of a lane block), the
printer of real coefficients and the CSE that turns them into straight-line source lines
(``coopws.numerics.codegen`` assembles the functions).

- ``param_parts``: H = F(x, p(t)), p(t) = (1 - t) p* + t p1, data = [p*, p1, k];
  Ht = dF/dp · (p1 - p*).
- ``total_degree_parts``: projective total-degree homotopy on X = (x, x0):
  H_i = (1 - t) γ (x_i^{d_i} - x0^{d_i}) + t F_i^h(X; p*), plus the affine patch r·X = 1;
  data = [γ, r_0..r_n, p*, k].

k is the system's coefficient vector (``coopws.numerics.structure``), read as real values.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from .kernel_runtime import LANES, lane_layout
from .structure import Structure


class Printer(PythonCodePrinter):
    """Python source for numba: integer powers as products, rationals as float literals, real
    values (numbers, and the symbols named in ``real``: the coefficients and what is computed from
    them alone) applied to the real and imaginary parts (``scaled``, ``shifted``): numba's
    float-complex arithmetic would make them complex first."""

    def __init__(self, real: frozenset = frozenset()):
        super().__init__()
        self.real = real

    def _is_real(self, expr) -> bool:
        if expr.has(sp.I):  # a structure's complex constants
            return False
        return expr.is_Number or all(str(s) in self.real for s in expr.free_symbols)

    def _print_complex_constant(self, expr):
        return repr(complex(expr))

    def _print_Mul(self, expr):
        if expr.is_number:  # a structure's complex constant: one literal, not arithmetic
            return self._print_complex_constant(expr)
        factors = expr.as_ordered_factors()
        real = [f for f in factors if self._is_real(f)]
        rest = [f for f in factors if not self._is_real(f)]
        if real and rest:
            scale = sp.Mul(*real)
            if scale not in (1, -1):
                return f"scaled({self._print(sp.Mul(*rest))}, {self._print(scale)})"
        return super()._print_Mul(expr)

    def _print_Add(self, expr):
        if expr.is_number:
            return self._print_complex_constant(expr)
        terms = expr.as_ordered_terms()
        real = [term for term in terms if self._is_real(term)]
        rest = [term for term in terms if not self._is_real(term)]
        if real and rest:
            return f"shifted({self._print(sp.Add(*rest))}, {self._print(sp.Add(*real))})"
        return super()._print_Add(expr)

    def _print_Pow(self, expr):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 1 < int(exp) <= 8:
            b = self._print(base)
            return "(" + "*".join([b] * int(exp)) + ")"
        return super()._print_Pow(expr)

    def _print_Rational(self, expr):
        return repr(float(expr))

    def _print_Integer(self, expr):
        return repr(float(expr))

    def _print_Float(self, expr):
        return repr(float(expr))


def body_lines(names, exprs, real: frozenset = frozenset()):
    """CSE over all outputs at once: source lines assigning local ``names``; the names of outputs
    that are identically zero are returned apart (no line is written for them)."""
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("w"))
    for sym, val in replacements:  # a subexpression of real values alone is real
        if not val.has(sp.I) and all(str(s) in real for s in val.free_symbols):
            real = real | {str(sym)}
    printer = Printer(real)
    lines = [f"    {sym} = {printer.doprint(val)}" for sym, val in replacements]
    zeros = set()
    for name, value in zip(names, reduced):
        if value == 0:
            zeros.add(name)
        else:
            lines.append(f"    {name} = {printer.doprint(value)}")
    return lines, zeros


class Memory:
    """Where a generated function reads and writes: one path's arrays (``xv``, ``data``, ``vel``,
    ``F``, ``H``; the result returned), or, with ``lanes``, lane ``l`` of the lane block ``B``
    (``kernel_runtime.lane_layout``: each row's real parts, then its imaginary parts; the result
    stored in its row, the update applied only to lanes whose mask is set)."""

    def __init__(self, n: int = 0, ndata: int = 0, lanes: bool = False):
        self.lanes = lanes
        if lanes:
            self.rows = dict(
                zip(("xv", "t", "data", "vel", "F", "out", "mask"), lane_layout(n, ndata))
            )

    def _part(self, array: str, k: int, imag: bool) -> str:
        return f"B[{(2 * (self.rows[array] + k) + imag) * LANES} + l]"

    def load(self, array: str, k: int) -> str:
        """The expression reading complex entry ``k`` of ``array``."""
        if not self.lanes:
            return f"{array}[{k}]"
        return f"complex({self._part(array, k, False)}, {self._part(array, k, True)})"

    def load_real(self, array: str, k: int) -> str:
        """The expression reading the real part of entry ``k`` of ``array``."""
        return self._part(array, k, False) if self.lanes else f"{array}[{k}].real"

    def store(self, array: str, k: int, expr: str) -> list[str]:
        """Lines writing the complex ``expr`` to entry ``k`` of ``array``."""
        if not self.lanes:
            return [f"    {array}[{k}] = {expr}"]
        value = f"st_{array}_{k}"
        return [
            f"    {value} = {expr}",
            f"    {self._part(array, k, False)} = {value}.real",
            f"    {self._part(array, k, True)} = {value}.imag",
        ]

    def store_real(self, array: str, k: int, expr: str) -> list[str]:
        """Lines writing the real ``expr`` to entry ``k`` of ``array``."""
        return (
            [f"    {self._part(array, k, False)} = {expr}"]
            if self.lanes
            else [f"    {array}[{k}] = {expr}"]
        )

    def spare(self, k: int) -> str:
        """Lane l's real slot ``k`` (0 or 1) that no step reads (the imaginary parts of the result
        and the mask rows): a value one loop over the lanes leaves to the next."""
        return self._part(("out", "mask")[k], 0, True)

    def result(self, expr: str) -> list[str]:
        """Lines handing back the step's result: returned, or stored in the lane's result row."""
        return self.store_real("out", 0, expr) if self.lanes else [f"    return {expr}"]

    def store_x(self, i: int, new: str, old: str) -> list[str]:
        """Lines writing unknown ``i``: ``new`` where the step is accepted (and, in lanes, the lane
        is active), ``old`` otherwise."""
        return self.store("xv", i, f"select({'ok & act' if self.lanes else 'ok'}, {new}, {old})")

    def function(self, name: str, args: str, body: list) -> list:
        """The function's source: scalar, or the body once per lane in a loop the compiler
        vectorises."""
        if not self.lanes:
            return [f"def {name}({args}):"] + body
        head = [
            f"    t = {self.load_real('t', 0)}",
            f"    act = {self.load_real('mask', 0)} != 0.0",
        ]
        return [f"def {name}(B):", f"    for l in range({LANES}):"] + indented(head + body)


SCALAR = Memory()


class Parts(NamedTuple):
    """A homotopy as sympy expressions: H (n), Hx (n x n), Ht (n); the unknowns' names, the lines
    reading the inputs from a ``Memory``, the length of the data row, and the names of the real
    inputs (the coefficients, the last ``len(real)`` entries of the data row)."""

    unknowns: list
    prelude: Callable
    H: list
    Hx: list
    Ht: list
    ndata: int
    real: frozenset


def coefficient_lines(mem, structure: Structure, first: int) -> list[str]:
    """The coefficients' locals, read as real values from data rows first, first + 1, ..."""
    return [
        f"    {k} = {mem.load_real('data', first + j)}"
        for j, k in enumerate(structure.coefficients)
    ]


def param_parts(structure: Structure) -> Parts:
    """The parameter homotopy H(x, t) = F(x; (1 - t) p* + t p1) of ``structure`` (see the module
    docstring), in Horner form in the unknowns."""
    system = structure.system
    npar = len(system.params)
    dps = sp.symbols(" ".join(f"dp_{p}" for p in system.params), seq=True)

    def prelude(mem):
        lines = [f"    {u} = {mem.load('xv', i)}" for i, u in enumerate(system.unknowns)]
        for k, p in enumerate(system.params):
            start, end = f"data_{k}", f"data_{npar + k}"
            lines += [
                f"    {start} = {mem.load('data', k)}",
                f"    {end} = {mem.load('data', npar + k)}",
            ]
            lines += [
                f"    {p} = (1.0 - t) * {start} + t * {end}",
                f"    {dps[k]} = {end} - {start}",
            ]
        return lines + coefficient_lines(mem, structure, 2 * npar)

    assert len(system.equations) == system.n
    # Horner form in the unknowns, and its derivatives: a quarter fewer operations after CSE (PUMA),
    # two fifths for a general arm's dense polynomials
    H = (
        list(system.equations)
        if structure.product_form
        else [sp.horner(f, *system.unknowns) for f in system.equations]
    )
    Hx = [[sp.diff(f, u) for u in system.unknowns] for f in H]
    Ht = [sum(sp.diff(f, p) * dp for p, dp in zip(system.params, dps)) for f in system.equations]
    if not structure.product_form:
        Ht = [sp.expand(f) for f in Ht]
    real = frozenset(map(str, structure.coefficients))
    ndata = 2 * npar + len(real)
    return Parts([str(u) for u in system.unknowns], prelude, H, Hx, Ht, ndata, real)


def total_degree_parts(structure: Structure) -> Parts:
    """The projective total-degree homotopy of ``structure`` with the gamma trick and the affine
    patch r·X = 1 (see the module docstring)."""
    system = structure.system
    n = system.n
    npar = len(system.params)
    x0 = sp.Symbol("hom_x0")
    gamma, t = sp.symbols("gamma t")
    r = sp.symbols(" ".join(f"r_{j}" for j in range(n + 1)), seq=True)
    unknowns = list(system.unknowns) + [x0]

    def prelude(mem):
        lines = [f"    {u} = {mem.load('xv', i)}" for i, u in enumerate(unknowns)] + [
            f"    gamma = {mem.load('data', 0)}"
        ]
        lines += [f"    {r[j]} = {mem.load('data', 1 + j)}" for j in range(n + 1)]
        lines += [f"    {p} = {mem.load('data', n + 2 + k)}" for k, p in enumerate(system.params)]
        return lines + coefficient_lines(mem, structure, n + 2 + npar)

    H, Ht = [], []
    for i, (f, d) in enumerate(zip(system.equations, system.degrees)):
        fh = sp.Poly(f, *system.unknowns).homogenize(x0).as_expr()
        g = system.unknowns[i] ** d - x0**d
        H.append((1 - t) * gamma * g + t * fh)
        Ht.append(fh - gamma * g)
    H.append(sum(rj * u for rj, u in zip(r, unknowns)) - 1)
    Ht.append(sp.Integer(0))
    Hx = [[sp.diff(h, u) for u in unknowns] for h in H]
    real = frozenset(map(str, structure.coefficients))
    ndata = n + 2 + npar + len(real)
    return Parts([str(u) for u in unknowns], prelude, H, Hx, Ht, ndata, real)


def evaluation(parts: Parts, with_jacobian: bool = True):
    """Lines computing H_i (and J_i_j = dH_i/dx_j, T_i = dH_i/dt) as locals from the inputs' locals
    (``parts.prelude``); the set of zero names."""
    n = len(parts.H)
    names = [f"H_{i}" for i in range(n)]
    exprs = list(parts.H)
    if with_jacobian:
        for i in range(n):
            names += [f"J_{i}_{j}" for j in range(n)] + [f"T_{i}"]
            exprs += list(parts.Hx[i]) + [parts.Ht[i]]
    return body_lines(names, exprs, parts.real)


def indented(lines):
    """``lines`` one level deeper."""
    return ["    " + line for line in lines]
