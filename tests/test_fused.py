"""The generated kernels' fused multiply-adds (``kernel_runtime.fmul``, ``fma``) against exact
rational arithmetic, and the generator's rewriting of products into them (``fusion.fused``)."""

from fractions import Fraction

import numba
import numpy as np
import pytest

from coopws.numerics.fusion import fused
from coopws.numerics.kernel_runtime import fma, fmul


@numba.njit
def _fma(a, b, c):
    return fma(a, b, c)


@numba.njit
def _fmul(a, b):
    return fmul(a, b)


def _round(*terms):
    """The sum of the exact products ``terms`` (pairs), rounded once to a double."""
    return float(sum(Fraction(x) * Fraction(y) for x, y in terms))


def _round_sum(a, b, c):
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def test_a_real_fma_rounds_once():
    a, b = 1.0 + 2.0**-30, 1.0 - 2.0**-30
    assert a * b - 1.0 == 0.0  # rounded twice, the 2^-60 is lost
    assert _fma(a, b, -1.0) == -(2.0**-60)
    rng = np.random.default_rng(4)
    for a, b, c in rng.standard_normal((200, 3)) * 10.0 ** rng.integers(-8, 8, (200, 3)):
        assert _fma(a, b, c) == _round_sum(a, b, c)
        assert _fmul(a, b) == _round((a, b))


def _complex(rng, k):
    return rng.standard_normal(k) + 1j * rng.standard_normal(k)


def test_complex_products_fuse_each_part_in_the_documented_order():
    """Re(ab + c) = fma(Re a, Re b, fma(-Im a, Im b, Re c)) and Im(ab + c) = fma(Re a, Im b,
    fma(Im a, Re b, Im c)); without c the inner fma is a product; real operands drop their terms."""
    rng = np.random.default_rng(5)
    for a, b, c in zip(_complex(rng, 200), _complex(rng, 200), _complex(rng, 200)):
        re = _round_sum(a.real, b.real, _round_sum(-a.imag, b.imag, c.real))
        im = _round_sum(a.real, b.imag, _round_sum(a.imag, b.real, c.imag))
        assert _fma(a, b, c) == complex(re, im)
        re = _round_sum(a.real, b.real, _round((-a.imag, b.imag)))
        im = _round_sum(a.real, b.imag, _round((a.imag, b.real)))
        assert _fmul(a, b) == complex(re, im)
        assert _fma(a, b, c) == pytest.approx(a * b + c, rel=1e-15, abs=1e-15)
        k, k2 = float(a.real), float(b.imag)
        assert _fmul(k, b) == complex(_round((k, b.real)), _round((k, b.imag)))
        assert _fmul(a, k) == complex(_round((a.real, k)), _round((a.imag, k)))
        assert _fma(k, b, c) == complex(
            _round_sum(k, b.real, c.real), _round_sum(k, b.imag, c.imag)
        )
        assert _fma(a, k, c) == complex(
            _round_sum(a.real, k, c.real), _round_sum(a.imag, k, c.imag)
        )
        assert _fma(k, k2, c) == complex(_round_sum(k, k2, c.real), c.imag)
        assert isinstance(_fma(k, k2, c), complex) and isinstance(_fma(k, k2, 1.0), float)
        assert _fma(a, b, k) == complex(
            _round_sum(a.real, b.real, _round_sum(-a.imag, b.imag, k)),
            _round_sum(a.real, b.imag, _round((a.imag, b.real))),
        )


@pytest.mark.parametrize(
    "line, expected",
    [
        ("    y = a*b + c", "    y = fma(a, b, c)"),
        ("    y = c - a*b", "    y = fma(-a, b, c)"),
        ("    y = a*b - c", "    y = fma(a, b, -c)"),
        ("    y = -c1*w44 - c1*w45", "    y = fma(-c1, w45, fmul(-c1, w44))"),
        ("    y = scaled(w, k_1) + v", "    y = fma(k_1, w, v)"),
        ("    y = a*b*c", "    y = fmul(fmul(a, b), c)"),
        ("        B[2 * 8 + l] = x*y", "        B[2 * 8 + l] = fmul(x, y)"),  # an offset is an int
        (
            "    return anorm * inv_norm if ok else np.inf",
            "    return fmul(anorm, inv_norm) if ok else np.inf",
        ),
        ("    for j in range(6):", "    for j in range(6):"),
        ("    y = select(f, a + b, c)", "    y = select(f, a + b, c)"),
    ],
)
def test_the_generator_writes_products_and_their_sums_as_fused_operations(line, expected):
    assert fused([line]) == [expected]


def test_what_is_no_float_arithmetic_is_refused():
    """Integers alone are index arithmetic, an array is no number: a generator bug that fused them
    fails to compile rather than compute a float index or an array's first element."""
    for args in ((2, 3), (np.ones(3), 2.0)):
        with pytest.raises(numba.TypingError):
            numba.njit(lambda a, b: fmul(a, b))(*args)
    assert _fmul(2, 0.5) == 1.0


@pytest.mark.parametrize("line", ["    x = a*b; y = c*d", "    acc += a*b", "    f(a*b)"])
def test_a_line_with_a_product_it_cannot_fuse_is_refused(line):
    """Left to the compiler, such a product would make the scalar and lane steps differ."""
    with pytest.raises(ValueError, match="one assignment or return"):
        fused([line])
