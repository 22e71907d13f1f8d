"""Arithmetic of the CPU replay that gives the same bits on every machine.

numpy's ``@`` hands float matrices to OpenBLAS, which picks its kernels by the processor it finds
(Haswell, SkylakeX, Zen, Sandybridge, ...): they sum in other orders, some with fused
multiply-adds, so the same product differs in its last bits from one machine to another; numpy's
own ``exp``, ``log``, ``power`` and ``tanh`` take code chosen by the processor's vector
extensions (AVX2 and FMA, AVX-512, Intel SVML). In the replay a last bit is enough to change
the figures: a policy output one bit off meets the same motor noise, the closed loop of a
muscle arm striking a phone amplifies it, and a few hundred steps later the run is another run.
The same commit, checkpoints and seed gave other success rates and Fitts fits on another
machine (docs/results.md item 10, session 36).

* :class:`FixedDense` and :func:`matmul` compute ``x @ w`` so that no order of summation can
  change it: the operands are rounded to integers times powers of two, small enough that the
  float64 product BLAS computes from them is exact; the 3 x 3 rotations of the touch sensor are
  summed out in index order.
* :func:`tanh`, :func:`exp`, :func:`log`, :func:`log1p` and :func:`power` go through the C
  library's scalar functions (``math``), one code on every x86-64 machine with FMA, element by
  element: the vectors are short (a layer of 256 units, one value per muscle); :func:`logaddexp`
  is built from them.

The replay then gives the same runs under other OpenBLAS kernels and without numpy's AVX2 / FMA
code (``tests/test_numerics.py``), at ~0.96 ms a control step against 0.76 with numpy's own
(docs/benchmarks.md). Not pinned: MuJoCo (one compiled library, no dispatch at run time) and
what JAX computes (the MJX backend, training), which keep their own arithmetic.
"""

from __future__ import annotations

import math
import sys

import numpy as np


class FixedDense:
    """``x @ w + b`` whose result is the same on every machine, at BLAS speed.

    ``w`` is rounded once to integers times a power of two (``w_int * t``, ``|w_int| <= 2^bits``)
    and each row of ``x`` at each call likewise (``x_int * s``, ``s`` from the row's largest
    value), with ``bits = (53 - ceil(log2 k)) // 2`` (22 for k = 256, 23 for k = 90): then every
    product ``x_int w_int`` and every partial sum of ``k`` of them is an integer below 2^53, exact
    in float64, so the product ``x_int @ w_int`` that BLAS computes is exact whatever its
    kernel's order of summation or use of fused multiply-adds, and the same everywhere. The
    scale ``s t`` is a power of two (exact), the bias is added in float64, and the result is
    rounded once to the precision of ``w`` (float32 for a policy). The rounding of ``x`` and
    ``w`` to ``bits`` bits of their largest entry moves a policy's output by ~1e-7 of its scale,
    as float32 arithmetic does; a row's result does not depend on the other rows.
    """

    def __init__(self, w, b=None):
        w = np.asarray(w)
        if w.ndim != 2:
            raise ValueError(f"FixedDense: weights of shape {w.shape}, not (k, n)")
        self.k, self.n = w.shape
        self.bits = (53 - math.ceil(math.log2(max(self.k, 2)))) // 2
        self.dtype = np.result_type(w.dtype, np.float32 if b is None else np.asarray(b).dtype,
                                    np.float32)
        w64 = w.astype(np.float64)
        self.t = _scale(np.abs(w64).max(initial=0.0), self.bits)
        self.w_int = np.rint(w64 / self.t)
        self.b = None if b is None else np.asarray(b, np.float64)

    def __call__(self, x):
        x = np.asarray(x)
        if x.shape[-1:] != (self.k,):
            raise ValueError(f"matmul: shapes {x.shape} and {(self.k, self.n)} do not chain")
        dtype = np.result_type(x.dtype, self.dtype)
        if x.ndim == 1:             # one observation (the CPU runner): the same, with scalars
            v = x.astype(np.float64)
            largest = float(np.abs(v).max(initial=0.0))
            if math.isfinite(largest):
                s = math.ldexp(1.0, math.frexp(largest if largest > 0 else 1.0)[1] - self.bits)
                y = np.rint(v * (1.0 / s)) @ self.w_int
                y *= s * float(self.t)
                if self.b is not None:
                    y += self.b
                return y.astype(dtype, copy=False)
        rows = x.reshape(-1, self.k).astype(np.float64)
        s = _scale(np.abs(rows).max(axis=1, initial=0.0), self.bits)[:, None]
        y = (np.rint(rows / s) @ self.w_int) * (s * self.t)
        if self.b is not None:
            y += self.b
        return y.reshape(*x.shape[:-1], self.n).astype(dtype, copy=False)


def _scale(largest, bits):
    """The power of two ``2^(e - bits)`` with ``largest < 2^e`` (1 where ``largest`` is 0; not
    finite where it is not): values divided by it round to integers of at most ``bits`` bits."""
    _, e = np.frexp(np.where(largest > 0, largest, 1.0))
    return np.ldexp(1.0, e - bits)


def matmul(x, w, b=None):
    """``x @ w (+ b)`` with ``x`` of shape (..., k) and ``w`` of shape (k, n), the same bits on
    every machine. Small ``k`` (a rotation) is summed out in index order, in the precision of
    the inputs, ``((x0 w0 + x1 w1) + x2 w2)``; larger ones go through :class:`FixedDense` (build
    one to reuse it: it rounds ``w`` once)."""
    x = np.asarray(x)
    w = np.asarray(w)
    if w.ndim != 2 or x.shape[-1:] != w.shape[:1]:
        raise ValueError(f"matmul: shapes {x.shape} and {w.shape} do not chain")
    k = w.shape[0]
    if k > 8:
        return FixedDense(w, b)(x)
    dtype = np.result_type(x.dtype, w.dtype, np.float32)
    x = x.astype(dtype, copy=False)
    w = w.astype(dtype, copy=False)
    out = x[..., 0, None] * w[0]
    for i in range(1, k):
        out = out + x[..., i, None] * w[i]
    if b is not None:
        out = out + np.asarray(b, dtype)
    return out


def functions(xp):
    """Where ``exp``, ``log``, ``log1p``, ``logaddexp``, ``tanh`` and ``power`` come from for the
    array namespace ``xp``: this module for numpy (the CPU replay: the same bits on every
    machine), ``xp`` itself for ``jax.numpy`` (the MJX environment)."""
    return sys.modules[__name__] if xp is np else xp


def _scalar(fn, x):
    """``fn`` (a ``math`` function of one float) element by element over ``x``, in float64,
    returned in the precision of ``x`` (float32 stays float32). Where ``fn`` raises (overflow,
    a domain error) numpy's answer is given instead: inf, nan."""
    x = np.asarray(x)
    dtype = x.dtype if x.dtype.kind == "f" else np.dtype(np.float64)
    values = x.ravel().tolist()                  # Python floats: float32 values exactly
    try:
        out = np.fromiter(map(fn, values), np.float64, count=len(values))
    except (OverflowError, ValueError):
        def one(v):
            try:
                return fn(v)
            except OverflowError:
                return math.inf
            except ValueError:
                return math.nan
        out = np.fromiter(map(one, values), np.float64, count=len(values))
    return out.reshape(x.shape).astype(dtype, copy=False)


def tanh(x):
    """Hyperbolic tangent element-wise, machine-independent."""
    return _scalar(math.tanh, x)


def exp(x):
    """``e ** x`` element-wise, the same bits on every machine (module docstring)."""
    return _scalar(math.exp, x)


def log(x):
    """Natural logarithm element-wise (``-inf`` at 0, ``nan`` below), machine-independent."""
    def safe_log(v):
        return -math.inf if v == 0.0 else math.log(v)
    return _scalar(safe_log, x)


def log1p(x):
    """``log(1 + x)`` element-wise, accurate for small ``x``, machine-independent."""
    def safe_log1p(v):
        return -math.inf if v == -1.0 else math.log1p(v)
    return _scalar(safe_log1p, x)


def logaddexp(x1, x2):
    """``log(e^x1 + e^x2)`` element-wise without overflow, as ``numpy.logaddexp`` (softplus is
    ``logaddexp(0, x)``), machine-independent."""
    with np.errstate(invalid="ignore"):        # inf - inf, set right below
        gap = np.abs(np.subtract(x1, x2))      # a Python float keeps an array's precision
    both_inf = np.equal(x1, x2) & ~np.isfinite(gap)
    gap = np.where(both_inf, np.zeros_like(gap), gap)
    return np.maximum(x1, x2) + log1p(exp(-gap))


def power(x, y: float):
    """``x ** y`` element-wise for a scalar exponent ``y``, machine-independent."""
    y = float(y)
    return _scalar(lambda v: math.pow(v, y), x)
