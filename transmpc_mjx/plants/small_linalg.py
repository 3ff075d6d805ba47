"""Cholesky factorisations and triangular solves of tiny matrices, written out as elementwise code.

MJX's implicitfast integrator factorises M - h D and solves with it at every physics sub-step
(``jax.scipy.linalg.cho_factor`` / ``cho_solve``). XLA hands each of these to a vendor library:
LAPACK on the CPU; cuSOLVER and cuBLAS on a GPU, where each batched solve is several kernels (a
pointer array, the solve, copies and transposes for its layout), and forward mode adds more, one
per solve for the tangents. For the 3 x 3 mass matrix of a planar chassis those launches cost far
more than the arithmetic. :func:`inline_small_linalg` evaluates a function with the two
primitives, wherever they act on matrices of at most ``max_size`` rows, replaced by
unrolled substitution code, which XLA fuses with the code around it and which differentiates and
vectorises like any other elementwise code. Values agree with the library's to float rounding.
"""
from __future__ import annotations

import functools
from typing import Callable

import jax
import jax.extend.core as jcore
import jax.numpy as jnp
from jax.extend.core import primitives

MAX_SIZE = 8


def inline_small_linalg(fn: Callable, max_size: int = MAX_SIZE) -> Callable:
    """``fn`` with its Cholesky factorisations and triangular solves of matrices of at most
    ``max_size`` rows written out in elementwise operations.

    ``fn`` is traced to a jaxpr at each call and re-evaluated equation by equation, with nested
    ``jit`` calls inlined; every other primitive is bound as traced, so closed-over values and
    outer transformations (``vmap``, ``jvp``, ``grad``) see the same function. Linear algebra
    inside other higher-order primitives (``scan``, ``cond``, custom derivative rules) is left
    to the library.
    """

    @functools.wraps(fn)
    def wrapped(*args):
        closed, out_shape = jax.make_jaxpr(fn, return_shape=True)(*args)
        outs = _evaluate(closed.jaxpr, closed.consts, jax.tree.leaves(args), max_size)
        return jax.tree.unflatten(jax.tree.structure(out_shape), outs)

    return wrapped


def _evaluate(jaxpr, consts, args, max_size: int) -> list:
    env = {}

    def read(var):
        return var.val if isinstance(var, jcore.Literal) else env[var]

    env.update(zip(jaxpr.constvars, consts))
    env.update(zip(jaxpr.invars, args))
    for eqn in jaxpr.eqns:
        inputs = [read(var) for var in eqn.invars]
        if eqn.primitive is primitives.jit_p:
            inner = eqn.params["jaxpr"]
            outputs = _evaluate(inner.jaxpr, inner.consts, inputs, max_size)
        elif eqn.primitive in _SUBSTITUTES and _is_small_real(inputs[0], max_size):
            outputs = [_SUBSTITUTES[eqn.primitive](*inputs, **eqn.params)]
        else:
            with eqn.ctx.manager:
                outputs = eqn.primitive.bind(*inputs, **eqn.primitive.get_bind_params(eqn.params))
            if not eqn.primitive.multiple_results:
                outputs = [outputs]
        env.update(zip(eqn.outvars, outputs))
    return [read(var) for var in jaxpr.outvars]


def _is_small_real(matrix, max_size: int) -> bool:
    return matrix.shape[-1] <= max_size and jnp.issubdtype(matrix.dtype, jnp.floating)


def cholesky(a):
    """Lower Cholesky factor of the symmetric ``a`` (..., n, n), read from its lower triangle,
    zeros above the diagonal; NaN where ``a`` is not positive definite (as the library's)."""
    n = a.shape[-1]
    factor = {}
    for j in range(n):
        pivot = jnp.sqrt(a[..., j, j] - sum(factor[j, k] ** 2 for k in range(j)))
        factor[j, j] = pivot
        for i in range(j + 1, n):
            factor[i, j] = (a[..., i, j] - sum(factor[i, k] * factor[j, k] for k in range(j))) / pivot
    zero = jnp.zeros_like(a[..., 0, 0])
    return jnp.stack([jnp.stack([factor.get((i, j), zero) for j in range(n)], -1) for i in range(n)], -2)


def triangular_solve(a, b, *, left_side: bool, lower: bool, transpose_a: bool, conjugate_a: bool,
                     unit_diagonal: bool):
    """x with op(a) x = b (``left_side``) or x op(a) = b, op(a) = a or its transpose, a
    triangular (..., m, m): ``jax.lax.linalg.triangular_solve``'s contract for real matrices."""
    del conjugate_a  # real matrices only (``_is_small_real``)
    if not left_side:  # x op(a) = b  <=>  op(a)^T x^T = b^T
        solved = triangular_solve(a, jnp.swapaxes(b, -1, -2), left_side=True, lower=lower,
                                  transpose_a=not transpose_a, conjugate_a=False, unit_diagonal=unit_diagonal)
        return jnp.swapaxes(solved, -1, -2)
    m = a.shape[-1]
    entry = (lambda i, j: a[..., j, i, None]) if transpose_a else (lambda i, j: a[..., i, j, None])
    forward = lower != transpose_a  # op(a) lower triangular: substitute from the first row
    order = range(m) if forward else range(m - 1, -1, -1)
    rows = {}
    for i in order:
        row = b[..., i, :] - sum(entry(i, j) * rows[j] for j in rows)
        rows[i] = row if unit_diagonal else row / entry(i, i)
    return jnp.stack([rows[i] for i in range(m)], -2)


_SUBSTITUTES = {
    primitives.cholesky_p: cholesky,
    primitives.triangular_solve_p: triangular_solve,
}


def library_linalg_calls(fn: Callable, *args) -> int:
    """How many Cholesky factorisations and triangular solves ``fn(*args)`` leaves to the
    library, counted through nested jaxprs (each loop body once)."""

    def count(jaxpr) -> int:
        return sum(eqn.primitive in _SUBSTITUTES for eqn in jaxpr.eqns) + sum(
            count(inner) for eqn in jaxpr.eqns for inner in _inner_jaxprs(eqn))

    return count(jax.make_jaxpr(fn)(*args).jaxpr)


def _inner_jaxprs(eqn):
    for param in eqn.params.values():
        for item in param if isinstance(param, (tuple, list)) else (param,):
            inner = getattr(item, "jaxpr", item)
            if hasattr(inner, "eqns"):
                yield inner
