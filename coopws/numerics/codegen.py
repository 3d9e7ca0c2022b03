"""Straight-line numba kernels generated from a PolynomialSystem (sympy CSE), cached on disk.

Each system gets one generated module with two homotopies, each as three functions of fixed
signatures (so that one compiled tracker serves every system through first-class function
pointers, and numba's disk cache keeps working):

- ``param``: the parameter homotopy, ``homotopies.param_parts``;
- ``total_degree``: the projective total-degree homotopy, ``homotopies.total_degree_parts``.

The three functions (``Homotopy``) are the tracker's fused steps, each one straight-line function
with every value in a local variable: ``newton`` (the velocity dx/dt = -Hx^{-1} Ht, and with
``update`` the Newton step x <- x - Hx^{-1} H applied, the factorisation kept for) ``chord`` (the
step with that factorisation and a fresh H), and ``endpoint`` (H and the 1-norm condition number
of Hx). The LU is unrolled: partial pivoting is a chain of compare-and-swaps of locals (branch-free
selects), and a Jacobian whose last P rows are the Pythagorean identities c_j^2 + s_j^2 = 1 on
the unknown pairs (2j, 2j+1) first eliminates the larger-pivot unknown of each pair (a P x P
Schur complement is left to the LU). Dense Jacobians (the total-degree homotopy) and large Schur
complements get LU loops instead (``dense_factor``): unrolled, their code grows as m^3.

Where the factorisation is unrolled, the parameter homotopy also gets lane steps (``LaneSteps``:
``velocity``, ``newton`` with the update, ``chord``, ``endpoint``): the same straight-line body once
per lane in a loop over the LANES lanes of a lane block (``kernel_runtime.lane_layout``), which the
compiler vectorises across paths; ``newton`` and ``endpoint`` go on from what one lane
factorisation (``{prefix}_lanes_factor``) leaves in the block, so that code is compiled once. The
lanes and the scalar steps do the same IEEE operations per path, so a path's result does not depend
on whether it ran in a lane: their products and the sums they feed are explicit fused multiply-adds
(``fusion.fused``), as the compiler's own contraction would not be (it fuses packed and scalar code
differently).

The module is the same for every system of a structure (``coopws.numerics.structure``);
``coopws.numerics.kernels`` writes, loads and compiles it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

from ..sourcedigest import source_digest
from .fusion import fused
from .homotopies import (
    SCALAR,
    Memory,
    Parts,
    evaluation,
    indented,
    param_parts,
    total_degree_parts,
)
from .kernel_runtime import factorisation_size
from .structure import split
from .unrolled_lu import UnrolledLU

if TYPE_CHECKING:
    from .systems import PolynomialSystem

# the generator and what it imports (the kernels call kernel_runtime); a structure's own content is
# in its digest
KERNEL_MODULES = ("numerics.codegen",)


def _store(mem, names):
    """Lines storing the factorisation's values (``factor_names``) in F: flags as 1.0 or 0.0."""
    lines = []
    for k, (v, flag) in enumerate(names):
        lines += mem.store_real("F", k, f"select({v}, 1.0, 0.0)") if flag else mem.store("F", k, v)
    return lines


def _load(mem, names):
    return [
        f"    {v} = {mem.load_real('F', k)} != 0.0" if flag else f"    {v} = {mem.load('F', k)}"
        for k, (v, flag) in enumerate(names)
    ]


def _store_values(mem, target, names, zeros, first=0):
    return [
        line
        for k, v in enumerate(names)
        for line in mem.store(target, first + k, "0j" if v in zeros else v)
    ]


class _Unrolled(NamedTuple):
    """The pieces of the unrolled steps, as lines free of memory accesses (see
    ``unrolled_lu.UnrolledLU``)."""

    full: list  # H, J, T from the inputs' locals
    residual: list  # H alone
    factor: list  # the factorisation
    velocity_solve: list  # the velocity's solve with it
    velocity: list  # the velocity's names
    update: list  # the Newton step's solve with the stored factorisation
    step: list  # the Newton step's names
    stored: list  # (name, is a flag) of what the factorisation keeps for chord
    zeros: set


def _unrolled(parts: Parts, pairs: int, full: list, zeros: set) -> _Unrolled:
    n = len(parts.H)
    la = UnrolledLU(n, pairs, zeros)
    la.factor()
    factor, la.lines = la.lines, []
    negated = []
    for i in range(n):
        if f"T_{i}" in zeros:
            negated.append(f"T_{i}")
        else:
            la._emit(f"g_{i} = -T_{i}")
            negated.append(f"g_{i}")
    vel = la.solve(negated, "a")
    velocity_solve, la.lines = la.lines, []
    upd = la.solve([f"H_{i}" for i in range(n)], "b")
    residual, _ = evaluation(parts, with_jacobian=False)
    return _Unrolled(
        full,
        residual,
        factor,
        velocity_solve,
        vel,
        la.lines,
        [la._value(v) for v in upd],
        la.factor_names(),
        la.zeros,
    )


def _steps_source(parts: Parts, prefix: str, u: _Unrolled, mem: Memory) -> list[tuple[str, list]]:
    """newton (as ``velocity`` and ``newton`` in lanes, where the update flag is the function) and
    chord with the unrolled factorisation, reading and writing through ``mem``."""
    read = parts.prelude(mem)
    step = _update_lines(mem, parts.unknowns, u.step)
    velocity = (
        read + u.full + u.factor + u.velocity_solve + _store_values(mem, "vel", u.velocity, u.zeros)
    )
    chord = (
        read
        + u.residual
        + _load(mem, u.stored)
        + u.update
        + ["    ok = True"]
        + step
        + mem.result("size")
    )
    if mem.lanes:
        return _lane_steps_source(parts, prefix, u, mem, read, velocity, chord, step)
    newton = velocity + ["    if not update:", "        return select(ok, 0.0, -1.0)"]
    newton += u.update + _store(mem, u.stored) + step + mem.result("select(ok, size, -1.0)")
    return [
        ("NEWTON_SIG", mem.function(f"{prefix}_newton", "xv, t, data, vel, F, update", newton)),
        ("CHORD_SIG", mem.function(f"{prefix}_chord", "xv, t, data, F", chord)),
    ]


class _Kept(NamedTuple):
    """Where the lane factorisation (``{prefix}_lanes_factor``) leaves its values in F: the
    factorisation's (``stored``), then H, T and the Jacobian's non-zero entries."""

    names: list  # (name, is a flag), in F's order

    @classmethod
    def of(cls, parts: Parts, u: _Unrolled) -> _Kept:
        n = len(parts.H)
        values = [f"H_{i}" for i in range(n)] + [f"T_{i}" for i in range(n)]
        values += [f"J_{i}_{j}" for i in range(n) for j in range(n)]
        kept = cls(list(u.stored) + [(v, False) for v in values if v not in u.zeros])
        assert len(kept.names) <= factorisation_size(n), "F cannot hold the lane factorisation"
        return kept


def _lane_steps_source(parts, prefix, u, mem, read, velocity, chord, step):
    """The lane steps. ``velocity`` (three per RK4 step) keeps nothing; ``newton`` and ``endpoint``
    call ``{prefix}_lanes_factor``, which leaves the Jacobian's factorisation, H, T and the
    Jacobian in F (``_Kept``), and go on from what it left: so the Jacobian and its factorisation
    are generated (and compiled: numba's typing grows faster than the code) twice, not four times
    (half a pose structure's first use), with the same operations and so the same results."""
    kept = _Kept.of(parts, u)
    factor = (
        read + u.full + u.factor + _store(mem, kept.names) + mem.result("select(ok, 0.0, -1.0)")
    )
    newton = (
        _read_unknowns(parts, mem)
        + _load_kept(mem, kept)
        + u.velocity_solve
        + _store_values(mem, "vel", u.velocity, u.zeros)
        + u.update
        + step
        + mem.result("select(ok, size, -1.0)")
    )
    return [
        ("LANE_SIG", mem.function(f"{prefix}_lanes_factor", "", factor)),
        (
            "LANE_SIG",
            mem.function(
                f"{prefix}_lanes_velocity", "", velocity + mem.result("select(ok, 0.0, -1.0)")
            ),
        ),
        (
            "LANE_SIG",
            _after(f"{prefix}_lanes_factor", mem.function(f"{prefix}_lanes_newton", "", newton)),
        ),
        ("LANE_SIG", mem.function(f"{prefix}_lanes_chord", "", chord)),
    ]


def _after(first, function):
    """``function``'s lines with a call of the lane step ``first`` before its lane loop."""
    return function[:1] + [f"    {first}(B)"] + function[1:]


def _read_unknowns(parts, mem):
    return [f"    {x} = {mem.load('xv', i)}" for i, x in enumerate(parts.unknowns)]


def _load_kept(mem, kept):
    """Lines reading what the lane factorisation left in F, and whether it succeeded."""
    return [f"    ok = {mem.load_real('out', 0)} == 0.0"] + _load(mem, kept.names)


def _unrolled_endpoint(
    parts: Parts, prefix: str, pairs: int, u: _Unrolled, mem: Memory
) -> tuple[str, list]:
    """endpoint: H, and cond_1(Hx) from n unit solves with a fresh unrolled factorisation (in
    lanes, the one ``{prefix}_lanes_factor`` leaves in F). In lanes H goes to the velocity rows and
    the condition number to the result row, and the unit solves loop over the columns around the
    lanes' loop (``_lane_endpoint``); both do the same operations on the same values. Written
    out, the solves' code grows as n^3 and its compilation with it (43 s of a pose system's first
    use, a third of a 3R's endpoint compile), for a step that runs once per path."""
    n = len(parts.H)
    la = UnrolledLU(n, pairs, u.zeros)
    la.factor()
    if mem.lanes:
        assert la.factor_names() == u.stored  # the names the lane factorisation kept
        endpoint = _read_unknowns(parts, mem) + _load_kept(mem, _Kept.of(parts, u))
    else:
        endpoint = parts.prelude(mem) + u.full
    endpoint += _store_values(
        mem, "vel" if mem.lanes else "H", [f"H_{i}" for i in range(n)], u.zeros
    )
    # a lane's inv_norm waits in a spare slot (``_lane_endpoint``)
    endpoint += _anorm(n, u.zeros) + ([] if mem.lanes else la.lines + ["    inv_norm = 0.0"])
    la.lines = []
    column = la.solve([f"e_{i}" for i in range(n)], "e")
    unit = [f"    e_{i} = select(j == {i}, 1.0 + 0j, 0j)" for i in range(n)]
    if mem.lanes:
        return "LANE_SIG", _lane_endpoint(prefix, mem, parts, u, endpoint, unit, la, column)
    endpoint += [f"    for j in range({n}):"] + indented(
        unit + la.lines + [_column_norm(la, column)]
    )
    endpoint += ["    return anorm * inv_norm if ok else np.inf"]
    return "ENDPOINT_SIG", [f"def {prefix}_endpoint(xv, t, data, H, F):"] + endpoint


def _lane_endpoint(prefix, mem, parts, u, first, unit, la, column):
    """The lane endpoint with the unit solves in a loop over the columns around the lanes' loop, so
    that the lanes still vectorise; each lane's anorm and inv_norm wait in spare slots
    (``Memory.spare``), and each lane does the scalar step's operations in its order."""
    anorm, inv_norm = mem.spare(0), mem.spare(1)
    keep = [f"    {anorm} = anorm", f"    {inv_norm} = 0.0"]
    solves = _load(mem, u.stored) + unit + la.lines + [_column_norm(la, column, inv_norm)]
    finish = [f"    ok = {mem.load_real('out', 0)} == 0.0"]
    finish += mem.result(f"select(ok, {anorm} * {inv_norm}, np.inf)")
    lines = mem.function(f"{prefix}_lanes_endpoint", "", first + keep)
    lines += [f"    for j in range({len(parts.H)}):"] + indented(mem.function("", "", solves)[1:])
    return _after(f"{prefix}_lanes_factor", lines + mem.function("", "", finish)[1:])


def _column_norm(la, column, inv_norm="inv_norm"):
    """The line raising inv_norm to the 1-norm of a solved unit column."""
    terms = " + ".join(_modulus(v) for v in column if not la._zero(v))
    return f"    {inv_norm} = max({inv_norm}, {terms})"


def _update_lines(mem, unknowns, dx):
    """x <- x - dx unless not ok; size = |dx| / (1 + |x|) in the max-abs-part norm (NaN kept)."""
    lines = ["    dx_norm = 0.0", "    x_norm = 0.0"]
    for i, (u, d) in enumerate(zip(unknowns, dx)):
        lines += [
            f"    new_{i} = {u} - {d}",
            *mem.store_x(i, f"new_{i}", u),
            f"    dx_norm = max_abs(dx_norm, {d})",
            f"    x_norm = max_abs(x_norm, new_{i})",
        ]
    return lines + ["    size = dx_norm / (1.0 + x_norm)"]


def _modulus(z):
    """|z| without hypot's scaling (a condition-number estimate has no use for the last ulp; hypot
    was most of the endpoint's time)."""
    return f"math.sqrt({z}.real * {z}.real + {z}.imag * {z}.imag)"


def _anorm(n, zeros):
    lines = ["    anorm = 0.0"]
    for j in range(n):
        col = [_modulus(f"J_{i}_{j}") for i in range(n) if f"J_{i}_{j}" not in zeros]
        lines.append(f"    anorm = max(anorm, {' + '.join(col) or '0.0'})")
    return lines


def _dense_source(parts: Parts, prefix: str, full: list, zeros: set) -> list[tuple[str, list]]:
    """The three functions with the Jacobian copied into F for ``dense_factor`` (loops)."""
    n = len(parts.H)
    read = parts.prelude(SCALAR)
    jacobian = _store_values(SCALAR, "F", [f"J_{i}_{j}" for i in range(n) for j in range(n)], zeros)
    tail = [
        f"    F[{n * n + 2 * n + i}] = {'0j' if f'H_{i}' in zeros else f'H_{i}'}" for i in range(n)
    ]
    newton = [f"def {prefix}_newton(xv, t, data, vel, F, update):"] + read + full + jacobian
    newton += [f"    vel[{i}] = {'0j' if f'T_{i}' in zeros else f'-T_{i}'}" for i in range(n)]
    newton += [
        f"    ok = dense_factor(F, {n})",
        f"    dense_solve(F, vel, {n})",
        "    if not update:",
        "        return select(ok, 0.0, -1.0)",
        "    if not ok:",
        "        return -1.0",
    ]
    newton += tail + [f"    return dense_update(F, xv, {n})"]
    residual, _ = evaluation(parts, with_jacobian=False)
    chord = [f"def {prefix}_chord(xv, t, data, F):"] + read + residual
    chord += tail + [f"    return dense_update(F, xv, {n})"]
    endpoint = [f"def {prefix}_endpoint(xv, t, data, H, F):"] + read + full
    endpoint += _store_values(SCALAR, "H", [f"H_{i}" for i in range(n)], zeros)
    endpoint += _anorm(n, zeros) + jacobian
    endpoint += [
        f"    if not dense_factor(F, {n}):",
        "        return np.inf",
        f"    return anorm * dense_inverse_norm(F, {n})",
    ]
    return [("NEWTON_SIG", newton), ("CHORD_SIG", chord), ("ENDPOINT_SIG", endpoint)]


# the unrolled factorisation's code grows as m^3 (m = n - pairs); beyond this, loops compile faster
UNROLL_MAX = 7


def _homotopy_source(parts: Parts, prefix: str, pairs: int) -> list[str]:
    """The functions of one homotopy (see the module docstring), named ``{prefix}_...``; the lane
    steps only with the unrolled factorisation (loops over a dense LU do not vectorise across
    lanes)."""
    full, zeros = evaluation(parts)
    if pairs and len(parts.H) - pairs <= UNROLL_MAX:
        u = _unrolled(parts, pairs, full, zeros)
        lanes = Memory(len(parts.H), parts.ndata, lanes=True)
        newton, (_, chord) = _steps_source(parts, prefix, u, SCALAR)
        _, endpoint = _unrolled_endpoint(parts, prefix, pairs, u, SCALAR)
        # the lanes replace the scalar steps: those are compiled at their first use, if any (a
        # comparison with the lanes)
        functions = [(None, newton[1]), (None, chord), (None, endpoint)]
        # the factorisation, then the longest compile: a helper sharing the compile from the
        # other end (``kernels._compile``) takes the shorter ones
        factor, *steps = _steps_source(parts, prefix, u, lanes)
        functions += [factor, _unrolled_endpoint(parts, prefix, pairs, u, lanes), *steps]
    else:
        functions = _dense_source(parts, prefix, full, zeros)
    out = []
    for _, lines in functions:
        out += ["", "", "@numba.njit(cache=True, nogil=True, error_model='numpy')"] + fused(lines)
    signatures = [
        f"    {lines[0][4 : lines[0].index('(')]!r}: {sig}," for sig, lines in functions if sig
    ]
    return out, signatures


def kernel_source(system: PolynomialSystem) -> str:
    """The generated module of ``system``'s structure (``structure.split``): the same text for every
    system with the same supports."""
    structure = split(system).structure
    header = [
        f"# Generated by coopws.numerics.codegen {source_digest(KERNEL_MODULES)} for the structure"
        f" {structure.digest}. Do not edit.",
        "import math",
        "import numba",
        "import numpy as np",
        "from coopws.numerics.kernel_runtime import CHORD_SIG, ENDPOINT_SIG, LANE_SIG, NEWTON_SIG,"
        " dense_factor, dense_inverse_norm, dense_solve, dense_update, fma, fmul, max_abs, scaled,"
        " select, shifted",
    ]
    pairs = structure.system.pairs
    param, param_signatures = _homotopy_source(param_parts(structure), "param", pairs)
    total_degree, total_degree_signatures = [], []
    if not structure.product_form:  # chain products: a start from a witness (monodromy) only
        total_degree, total_degree_signatures = _homotopy_source(
            total_degree_parts(structure), "total_degree", 0
        )
    # compiled for these signatures by the loader (``_compile``), the rest at their first use
    signatures = ["", "", "SIGNATURES = {"] + param_signatures + total_degree_signatures + ["}"]
    return "\n".join(header + param + total_degree + signatures) + "\n"
