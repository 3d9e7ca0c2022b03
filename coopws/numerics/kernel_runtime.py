"""What the generated kernels call at run time, and the signatures the tracker calls them by: the
branch-free ``select``, LU loops on a flat buffer for dense Jacobians, real-constant arithmetic on
complex values, fused multiply-adds (``fmul``, ``fma``). Compiled once (numba's disk cache);
coopws.numerics.codegen writes the code that uses them."""

from __future__ import annotations

import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

_C1 = types.complex128[::1]
# newton(x, t, data, velocity, F, update) and chord(x, t, data, F) return the relative size of the
# Newton update (-1 if Hx is singular; newton without ``update`` returns 0 or -1 and moves nothing);
# newton with ``update`` leaves the factorisation in F for chord (else F is scratch)
NEWTON_SIG = types.float64(_C1, types.float64, _C1, _C1, _C1, types.boolean)
CHORD_SIG = types.float64(_C1, types.float64, _C1, _C1)
# endpoint(x, t, data, H, F) -> the 1-norm condition number of Hx (inf if singular); writes H,
# F is scratch
ENDPOINT_SIG = types.float64(_C1, types.float64, _C1, _C1, _C1)
# the lane steps, f(B): LANES paths at once in the lane block B (see ``lane_layout``)
LANE_SIG = types.void(types.float64[::1])
NEWTON_TYPE = types.FunctionType(NEWTON_SIG)
LANE_TYPE = types.FunctionType(LANE_SIG)
CHORD_TYPE = types.FunctionType(CHORD_SIG)
ENDPOINT_TYPE = types.FunctionType(ENDPOINT_SIG)


@numba.njit(cache=True)
def factorisation_size(n):
    """Length of the buffer F that ``newton`` fills for ``chord`` (n unknowns)."""
    return 2 * n * n + 4 * n


_dense = dict(cache=True, nogil=True, error_model="numpy")
# paths per lane block: two 256-bit registers of doubles per row (the compiler's preferred
# width on AVX-512)
LANES = 8


@numba.njit(cache=True)
def lane_layout(n, ndata):
    """Row offsets in a lane block, a flat float64 array of complex rows, each LANES real parts then
    LANES imaginary parts (lane l of row r: 2 r LANES + l and (2 r + 1) LANES + l): the trial point
    (n rows, updated in place), t, the data row (ndata), the velocity (n), the factorisation
    (``factorisation_size(n)``), the step's result (as the scalar steps return it), the update mask
    (lanes with 0 are left as they are); then the number of rows. Split parts load without shuffles,
    and one base array with offsets known when the kernel is generated lets the compiler prove the
    lanes independent without run-time alias checks."""
    t = n
    data = t + 1
    vel = data + ndata
    f = vel + n
    out = f + factorisation_size(n)
    mask = out + 1
    return 0, t, data, vel, f, out, mask, mask + 1


@numba.njit(inline="always", **_dense)
def lane_get(B, row, lane):
    """Lane ``lane`` of complex row ``row`` of a lane block."""
    return complex(B[2 * row * LANES + lane], B[(2 * row + 1) * LANES + lane])


@numba.njit(inline="always", **_dense)
def lane_set(B, row, lane, z):
    """Store complex z in lane ``lane`` of row ``row`` of lane block B (real, then imaginary)."""
    B[2 * row * LANES + lane] = z.real
    B[(2 * row + 1) * LANES + lane] = z.imag


@intrinsic
def select(typingctx, flag, a, b):
    """``a if flag else b`` as one LLVM select: no branch (a numba conditional expression is a
    branch, and thousands of them made the unrolled factorisations slow to compile)."""

    def lower(context, builder, signature, args):
        return builder.select(args[0], args[1], args[2])

    value = typingctx.unify_types(a, b)
    return value(flag, value, value), lower


@numba.njit(**_dense)
def _reciprocal(z):
    """1/z with one real division (numba's complex division is Smith's algorithm: slow here)."""
    r = 1.0 / (z.real * z.real + z.imag * z.imag)
    return complex(z.real * r, -z.imag * r)


@numba.njit(**_dense)
def dense_factor(F, n):
    """In-place LU with partial pivoting of the n x n row-major matrix F[:n*n]: reciprocal pivots
    in F[n*n + k], pivot rows in F[n*n + n + k].real; False on a zero pivot."""
    for k in range(n):
        best, p = -1.0, k
        for i in range(k, n):
            v = abs(F[i * n + k].real) + abs(F[i * n + k].imag)
            if v > best:
                best, p = v, i
        F[n * n + n + k] = p
        if best == 0.0:
            return False
        if p != k:
            for j in range(n):
                F[k * n + j], F[p * n + j] = F[p * n + j], F[k * n + j]
        inv = _reciprocal(F[k * n + k])
        F[n * n + k] = inv
        for i in range(k + 1, n):
            m = F[i * n + k] * inv
            F[i * n + k] = m
            if m != 0:
                for j in range(k + 1, n):
                    F[i * n + j] -= m * F[k * n + j]
    return True


@numba.njit(**_dense)
def dense_solve(F, b, n):
    """b <- A^{-1} b with the factorisation from ``dense_factor``."""
    for k in range(n):
        p = int(F[n * n + n + k].real)
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(n):
        acc = b[i]
        for j in range(i):
            acc -= F[i * n + j] * b[j]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= F[i * n + j] * b[j]
        b[i] = acc * F[n * n + i]


@numba.njit(inline="always", **_dense)
def max_abs(m, z):
    """max(m, |Re z|, |Im z|), branch-free; NaN once any part is NaN."""
    a, b = abs(z.real), abs(z.imag)
    a = select(b > a, b, a)
    a = select(b != b, b, a)
    return select(a != a, a, select(a > m, a, m))


@numba.njit(**_dense)
def dense_update(F, x, n):
    """x <- x - A^{-1} b for b in F's scratch tail, A factored by ``dense_factor``; returns
    |dx| / (1 + |x|) as the unrolled steps do."""
    dx = F[n * n + 2 * n : n * n + 3 * n]
    dense_solve(F, dx, n)
    dx_norm, x_norm = 0.0, 0.0
    for i in range(n):
        x[i] -= dx[i]
        dx_norm = max_abs(dx_norm, dx[i])
        x_norm = max_abs(x_norm, x[i])
    return dx_norm / (1.0 + x_norm)


@numba.njit(**_dense)
def dense_inverse_norm(F, n):
    """|A^{-1}|_1 from the factorisation, one unit right-hand side at a time (F's scratch tail)."""
    e = F[n * n + 2 * n : n * n + 3 * n]
    norm = 0.0
    for j in range(n):
        for i in range(n):
            e[i] = 0.0
        e[j] = 1.0
        dense_solve(F, e, n)
        col = 0.0
        for i in range(n):
            col += abs(e[i])
        norm = max(norm, col)
    return norm


def _real_constant(name, op, both, doc):
    """An intrinsic applying the real constant c to the real part of z (``both``: and to the
    imaginary part) with ``op``: numba's float-complex arithmetic converts c to complex first (a
    complex product, an addition of 0)."""

    def template(typingctx, z, c):
        def lower(context, builder, signature, args):
            z, c = args
            apply = getattr(builder, op)
            if not isinstance(signature.args[0], types.Complex):
                return apply(z, c)
            parts = context.make_complex(builder, signature.args[0], value=z)
            out = context.make_complex(builder, signature.args[0])
            out.real = apply(parts.real, c)
            out.imag = apply(parts.imag, c) if both else parts.imag
            return out._getvalue()

        return z(z, types.float64), lower

    template.__name__ = template.__qualname__ = name
    template.__doc__ = doc
    return intrinsic(template)


scaled = _real_constant("scaled", "fmul", True, "z c for a real constant c: two multiplications.")
shifted = _real_constant("shifted", "fadd", False, "z + c for a real constant c: one addition.")


def _parts(context, builder, ty, value):
    """(real part, imaginary part or None) of a real or complex value, as doubles."""
    if isinstance(ty, types.Complex):
        z = context.make_complex(builder, ty, value=value)
        return z.real, z.imag
    return context.cast(builder, value, ty, types.float64), None


def _fused(builder, a, b, acc):
    """a b + acc rounded once (llvm.fma); a b alone where acc is None."""
    if acc is None:
        return builder.fmul(a, b)
    d = ir.DoubleType()
    fma_ = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
    return builder.call(fma_, [a, b, acc])


def _product_sum(context, builder, signature, args):
    """a b (+ c): each part's products fused one after the other into the sum, in this order:
    Re = fma(Re a, Re b, fma(-Im a, Im b, Re c)), Im = fma(Re a, Im b, fma(Im a, Re b, Im c)),
    the terms of real operands left out."""
    (ar, ai), (br, bi) = (_parts(context, builder, t, v) for t, v in zip(signature.args[:2], args))
    cr = ci = None
    if len(args) == 3:
        cr, ci = _parts(context, builder, signature.args[2], args[2])
    re, im = cr, ci
    if ai is not None and bi is not None:
        re = _fused(builder, builder.fneg(ai), bi, re)
    re = _fused(builder, ar, br, re)
    if ai is not None:
        im = _fused(builder, ai, br, im)
    if bi is not None:
        im = _fused(builder, ar, bi, im)
    if not isinstance(signature.return_type, types.Complex):
        return re
    out = context.make_complex(builder, signature.return_type)
    out.real = re
    out.imag = ir.Constant(ir.DoubleType(), 0.0) if im is None else im
    return out._getvalue()


def _fused_type(*operands):
    """complex128 or float64; None (no typing: a generator bug fails to compile) for an operand
    other than an integer, a float or a complex128, or for integers alone (index arithmetic)."""
    if not all(
        isinstance(t, (types.Integer, types.Float)) or t == types.complex128 for t in operands
    ):
        return None
    if all(isinstance(t, types.Integer) for t in operands):
        return None
    complex_ = any(isinstance(t, types.Complex) for t in operands)
    return types.complex128 if complex_ else types.float64


@intrinsic
def fmul(typingctx, a, b):
    """a b (real or complex), a complex part's two products in one fused multiply-add: the
    generated kernels' products (``fusion.fused``), the same operations in scalar and packed
    code, where the compiler's own contraction fuses them differently."""
    result = _fused_type(a, b)
    return (result(a, b), _product_sum) if result else None


@intrinsic
def fma(typingctx, a, b, c):
    """a b + c (real or complex), every product fused into the sum (``_product_sum``)."""
    result = _fused_type(a, b, c)
    return (result(a, b, c), _product_sum) if result else None
