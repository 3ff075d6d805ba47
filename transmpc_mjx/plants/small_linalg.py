"""Small linear algebra written out as elementwise code, for MJX's steps of small robots.

MJX's implicitfast integrator factorises M - h D and solves with it at every physics sub-step
(``jax.scipy.linalg.cho_factor`` / ``cho_solve``), and its vector math contracts 3-vectors and
3 x 3 frames with ``dot_general``. XLA hands the solves to a vendor library: LAPACK on the CPU;
cuSOLVER and cuBLAS on a GPU, where each batched solve is several kernels (a pointer array, the
solve, copies and transposes for its layout), and forward mode adds one per solve for the
tangents. A GPU dot is a kernel of its own too, with transposes to bring vmapped operands into
its layout, and it splits the elementwise code around it into more kernels. For a planar
chassis these launches cost far more than the arithmetic. :func:`inline_small_linalg` evaluates
a function with those primitives, where they act on small matrices, replaced by unrolled
elementwise code, which XLA fuses with the code around it and which differentiates and
vectorises like any other. Values agree with the library's to float rounding; the products are
computed in full float32, where a GPU dot at default precision may round its inputs to
TensorFloat-32.

With ``indexing``, gathers and scatter-adds whose indices are known when the function is traced
(MJX walks its kinematic tree with ``take`` and segment sums over constant index tables) become
static slices and a stack (gathers) or the operand plus each update padded to its place
(scatter-adds), where they have at most ``MAX_WINDOWS`` windows, all inside the operand, and no
batching dimensions; others stay gathers and scatters. A vectorised gather or scatter is a
kernel of its own, in a layout that needs transposes around it, and XLA cannot see which
elements it selects, so it evaluates the expressions it reads from once per output element;
static slices are plain array code that XLA simplifies and fuses.
"""
from __future__ import annotations

import functools
import math
import operator
from typing import Callable

import jax
import jax.extend.core as jcore
import jax.numpy as jnp
import numpy as np
from jax.extend import source_info_util
from jax.extend.core import primitives

MAX_SIZE = 8
MAX_WINDOWS = 32  # gathers and scatter-adds of at most this many windows are written out
MAX_FOLDED = 4096  # integer arithmetic on constants with larger outputs is not evaluated at trace time


def inline_small_linalg(fn: Callable, max_size: int = MAX_SIZE, products: bool = True,
                        indexing: bool = False) -> Callable:
    """``fn`` with its Cholesky factorisations and triangular solves of matrices of at most
    ``max_size`` rows, and (``products``) its ``dot_general`` contractions over at most
    ``max_size`` elements, written out in elementwise operations; with ``indexing``, its gathers
    and scatter-adds of constant indices written out as static slices and padded sums (small
    integer arithmetic on constants is evaluated at trace time to find them).

    ``fn`` is traced to a jaxpr at each call and re-evaluated equation by equation, with nested
    ``jit`` calls inlined; every other primitive is bound as traced, so closed-over values and
    outer transformations (``vmap``, ``jvp``, ``grad``) see the same function. Linear algebra
    inside other higher-order primitives (``scan``, ``cond``, custom derivative rules) is left
    to the library.
    """

    substitutes = {**_SOLVES, **(_PRODUCTS if products else {}), **(_INDEXING if indexing else {})}

    @functools.wraps(fn)
    def wrapped(*args):
        closed, out_shape = jax.make_jaxpr(fn, return_shape=True)(*args)
        outs = _evaluate(closed.jaxpr, closed.consts, jax.tree.leaves(args), max_size, substitutes, indexing)
        return jax.tree.unflatten(jax.tree.structure(out_shape), outs)

    return wrapped


def _evaluate(jaxpr, consts, args, max_size: int, substitutes: dict, fold: bool) -> list:
    env = {}

    def read(var):
        return var.val if isinstance(var, jcore.Literal) else env[var]

    env.update(zip(jaxpr.constvars, consts))
    env.update(zip(jaxpr.invars, args))
    for eqn in jaxpr.eqns:
        inputs = [read(var) for var in eqn.invars]
        name_stack = source_info_util.current_name_stack() + eqn.source_info.name_stack
        with source_info_util.user_context(eqn.source_info.traceback, name_stack=name_stack), eqn.ctx.manager:
            # the original source lines stay on each equation (errors, profiles)
            if eqn.primitive is primitives.jit_p:
                inner = eqn.params["jaxpr"]
                outputs = _evaluate(inner.jaxpr, inner.consts, inputs, max_size, substitutes, fold)
            elif fold and _foldable(eqn, inputs):
                with jax.ensure_compile_time_eval():
                    outputs = _bind(eqn, inputs)
            elif eqn.primitive in substitutes and substitutes[eqn.primitive][1](*inputs, **eqn.params) <= max_size:
                outputs = [substitutes[eqn.primitive][0](*inputs, **eqn.params)]
            else:
                outputs = _bind(eqn, inputs)
        env.update(zip(eqn.outvars, outputs))
    return [read(var) for var in jaxpr.outvars]


def _bind(eqn, inputs) -> list:
    """``eqn``'s primitive applied to ``inputs`` as traced (its outputs as a list)."""
    outputs = eqn.primitive.bind(*inputs, **eqn.primitive.get_bind_params(eqn.params))
    return outputs if eqn.primitive.multiple_results else [outputs]


def _foldable(eqn, inputs) -> bool:
    """Whether ``eqn`` is small integer or boolean arithmetic on values known at trace time (such
    as ``take``'s wrapping of negative indices), which is evaluated now so that the gathers and
    scatters it feeds see constant indices. Outputs of more than ``MAX_FOLDED`` elements, effects,
    callbacks and the platform switch stay in the program."""
    return (not eqn.effects and next(jcore.jaxprs_in_params(eqn.params), None) is None
            and eqn.primitive.name not in _NOT_FOLDED
            and not any(isinstance(x, jax.core.Tracer) for x in inputs)
            and all((jnp.issubdtype(v.aval.dtype, jnp.integer) or v.aval.dtype == bool)
                    and math.prod(v.aval.shape) <= MAX_FOLDED for v in eqn.outvars))


_NOT_FOLDED = {"pure_callback", "io_callback", "platform_index"}


def _size(*operands, **_) -> float:
    """The order of a factorisation or solve (its square matrix's size); infinite for non-real
    operands, which are left to the library."""
    real = all(jnp.issubdtype(x.dtype, jnp.floating) for x in operands)
    return operands[0].shape[-1] if real else math.inf


def _contraction_size(lhs, rhs, *, dimension_numbers, **_) -> float:
    """Elements summed per output element of a ``dot_general``; infinite for non-real operands."""
    real = all(jnp.issubdtype(x.dtype, jnp.floating) for x in (lhs, rhs))
    return math.prod(lhs.shape[d] for d in dimension_numbers[0][0]) if real else math.inf


def cholesky(a):
    """Lower Cholesky factor of the symmetric ``a`` (..., n, n), read from its lower triangle,
    zeros above the diagonal. Where ``a`` is not positive definite, the entries from the first
    failing pivot on are NaN (the library's whole factor is NaN) or, for a zero pivot of a
    singular ``a``, that pivot is 0; a solve with either factor gives NaN or inf, as with the
    library's."""
    n = a.shape[-1]
    factor = {}
    for j in range(n):
        pivot = jnp.sqrt(_minus(a[..., j, j], (factor[j, k] ** 2 for k in range(j))))
        factor[j, j] = pivot
        for i in range(j + 1, n):
            factor[i, j] = _minus(a[..., i, j], (factor[i, k] * factor[j, k] for k in range(j))) / pivot
    zero = jnp.zeros_like(a[..., 0, 0])
    return jnp.stack([jnp.stack([factor.get((i, j), zero) for j in range(n)], -1) for i in range(n)], -2)


def _minus(x, terms):
    """x minus each of ``terms`` in turn (no operation when there are none)."""
    return functools.reduce(operator.sub, terms, x)


def triangular_solve(a, b, *, left_side: bool, lower: bool, transpose_a: bool, conjugate_a: bool,
                     unit_diagonal: bool):
    """x with op(a) x = b (``left_side``) or x op(a) = b, op(a) = a or its transpose, a
    triangular (..., m, m): ``jax.lax.linalg.triangular_solve``'s contract for real matrices."""
    del conjugate_a  # real matrices only (``_size``)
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
        row = _minus(b[..., i, :], (entry(i, j) * rows[j] for j in rows))
        rows[i] = row if unit_diagonal else row / entry(i, i)
    return jnp.stack([rows[i] for i in range(m)], -2)


def dot_general(lhs, rhs, *, dimension_numbers, preferred_element_type=None, **_):
    """``jax.lax.dot_general`` as products and a sum unrolled over the contracted elements
    (output: batch, lhs free, rhs free dimensions, as the primitive's), in
    ``preferred_element_type`` where given; ``precision`` does not apply: the products are
    always computed in full precision of that type (a GPU dot at default precision may round
    float32 inputs to TensorFloat-32)."""
    (lhs_contract, rhs_contract), (lhs_batch, rhs_batch) = dimension_numbers
    lhs_free = [d for d in range(lhs.ndim) if d not in lhs_contract and d not in lhs_batch]
    rhs_free = [d for d in range(rhs.ndim) if d not in rhs_contract and d not in rhs_batch]
    n_batch, n_lhs, n_rhs = len(lhs_batch), len(lhs_free), len(rhs_free)
    count = math.prod(lhs.shape[d] for d in lhs_contract)
    lhs = jnp.transpose(lhs, (*lhs_batch, *lhs_free, *lhs_contract))
    rhs = jnp.transpose(rhs, (*rhs_batch, *rhs_free, *rhs_contract))
    lhs = lhs.reshape(lhs.shape[:n_batch + n_lhs] + (1,) * n_rhs + (count,))
    rhs = rhs.reshape(rhs.shape[:n_batch] + (1,) * n_lhs + rhs.shape[n_batch:n_batch + n_rhs] + (count,))
    dtype = preferred_element_type or jnp.result_type(lhs, rhs)
    if count == 0:
        return jnp.zeros(jnp.broadcast_shapes(lhs.shape[:-1], rhs.shape[:-1]), dtype)
    return _sum_products(lhs.astype(dtype), rhs.astype(dtype), count)


def _sum_products(lhs, rhs, count: int):
    """sum_k lhs[..., k] * rhs[..., k], unrolled (elementwise code, no reduction kernel)."""
    return functools.reduce(operator.add, (lhs[..., k] * rhs[..., k] for k in range(count)))


def _window_starts(operand_shape, indices, index_to_operand_dims, window_shape) -> np.ndarray | None:
    """Each window's start in operand coordinates, (windows, operand rank), for indices known at
    trace time (the index vector in their last axis) of at most ``MAX_WINDOWS`` windows that all
    lie inside the operand; None otherwise (left to the library)."""
    if isinstance(indices, jax.core.Tracer) or not jnp.issubdtype(indices.dtype, jnp.integer):
        return None
    indices = np.asarray(indices)
    indices = indices.reshape(math.prod(indices.shape[:-1]), indices.shape[-1])
    if not 0 < len(indices) <= MAX_WINDOWS:
        return None
    starts = np.zeros((len(indices), len(operand_shape)), dtype=np.int64)
    starts[:, list(index_to_operand_dims)] = indices
    inside = (starts >= 0) & (starts + np.asarray(window_shape) <= np.asarray(operand_shape))
    return starts if inside.all() else None


def _static_gather(operand, indices, *, dimension_numbers, slice_sizes, **_) -> float:
    """0 where :func:`gather` applies (constant in-bound indices, no batching dimensions), else
    infinite: the size the substitution table compares with its limit."""
    static = not dimension_numbers.operand_batching_dims and _window_starts(
        operand.shape, indices, dimension_numbers.start_index_map, slice_sizes) is not None
    return 0 if static else math.inf


def gather(operand, indices, *, dimension_numbers, slice_sizes, **_):
    """``jax.lax.gather`` with indices known at trace time: one static slice per window, stacked
    and laid out as the primitive's output (batch dimensions around ``offset_dims``)."""
    dims = dimension_numbers
    starts = _window_starts(operand.shape, indices, dims.start_index_map, slice_sizes)
    windows = [jnp.squeeze(jax.lax.slice(operand, tuple(start), tuple(start + np.asarray(slice_sizes))),
                           dims.collapsed_slice_dims) for start in starts]
    batch_shape = tuple(np.shape(indices)[:-1])
    stacked = jnp.stack(windows).reshape(batch_shape + windows[0].shape)
    batch_axes = iter(range(len(batch_shape)))
    offset_axes = iter(range(len(batch_shape), stacked.ndim))
    order = [next(offset_axes) if axis in dims.offset_dims else next(batch_axes) for axis in range(stacked.ndim)]
    return jnp.transpose(stacked, order)


def _static_scatter(operand, indices, updates, *, dimension_numbers, **_) -> float:
    """0 where :func:`scatter_add` applies (constant in-bound indices, no batching dimensions), else
    infinite."""
    if dimension_numbers.operand_batching_dims:
        return math.inf
    shape = _scatter_window_shape(updates, dimension_numbers)
    static = _window_starts(operand.shape, indices, dimension_numbers.scatter_dims_to_operand_dims, shape)
    return 0 if static is not None else math.inf


def _scatter_window_shape(updates, dims) -> list[int]:
    """An update window's shape in operand rank (its inserted dimensions of size 1)."""
    shape = [updates.shape[d] for d in dims.update_window_dims]
    for axis in sorted(dims.inserted_window_dims):
        shape.insert(axis, 1)
    return shape


def scatter_add(operand, indices, updates, *, dimension_numbers, **_):
    """``jax.lax.scatter_add`` with indices known at trace time: the operand plus each update
    window padded with zeros to the operand's shape at its start."""
    dims = dimension_numbers
    shape = _scatter_window_shape(updates, dims)
    starts = _window_starts(operand.shape, indices, dims.scatter_dims_to_operand_dims, shape)
    scatter_axes = [d for d in range(updates.ndim) if d not in dims.update_window_dims]
    windows = jnp.moveaxis(updates, scatter_axes, range(len(scatter_axes))).reshape((len(starts), *shape))
    zero = jnp.zeros((), operand.dtype)
    padded = (jax.lax.pad(window.astype(operand.dtype), zero,
                          [(int(s), n - int(s) - w, 0) for s, n, w in zip(start, operand.shape, shape)])
              for start, window in zip(starts, windows))
    return functools.reduce(operator.add, padded, operand)


_SOLVES = {
    primitives.cholesky_p: (cholesky, _size),
    primitives.triangular_solve_p: (triangular_solve, _size),
}
_PRODUCTS = {primitives.dot_general_p: (dot_general, _contraction_size)}
_INDEXING = {primitives.gather_p: (gather, _static_gather), primitives.scatter_add_p: (scatter_add, _static_scatter)}


def library_linalg_calls(fn: Callable, *args, products: bool = False, indexing: bool = False) -> int:
    """How many Cholesky factorisations and triangular solves (and, with ``products``,
    ``dot_general`` contractions; with ``indexing``, gathers and scatter-adds) ``fn(*args)``
    leaves to the library, counted through nested jaxprs (each loop body once)."""
    counted = {**_SOLVES, **(_PRODUCTS if products else {}), **(_INDEXING if indexing else {})}

    def count(jaxpr) -> int:
        return sum(eqn.primitive in counted for eqn in jaxpr.eqns) + sum(map(count, jcore.subjaxprs(jaxpr)))

    return count(jax.make_jaxpr(fn)(*args).jaxpr)
