"""MJX's small linear algebra written out (``make_step(linalg="solves" | "all")``): the same numbers
as the library's, through every transformation training and planners apply, with no library call
left."""
from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
import numpy as np
import pytest

from transmpc_mjx.plants import mjx_robots
from transmpc_mjx.plants.small_linalg import (cholesky, dot_general, inline_small_linalg, library_linalg_calls,
                                              triangular_solve)


@pytest.mark.parametrize("n", [1, 3, 5])
def test_substitutes_match_the_library_for_every_flag(n):
    """Cholesky and all 16 flag combinations of the triangular solve, batched (float64, 1e-12),
    with junk in the triangle each must not read."""
    rng = np.random.default_rng(n)
    junk = lambda lower: np.triu(rng.normal(size=(4, n, n)), 1) if lower else np.tril(rng.normal(size=(4, n, n)), -1)
    with jax.enable_x64(True):
        x = rng.normal(size=(4, n, n))
        spd = x @ x.transpose(0, 2, 1) + n * np.eye(n)
        upper_junk = jnp.asarray(np.tril(spd) + junk(True))
        np.testing.assert_allclose(cholesky(upper_junk), jax.lax.linalg.cholesky(upper_junk, symmetrize_input=False),
                                   rtol=1e-12, atol=1e-12)
        lower_factor = np.tril(rng.normal(size=(4, n, n))) + 3 * np.eye(n)
        for left_side, lower, transpose_a, unit_diagonal in itertools.product([True, False], repeat=4):
            a = jnp.asarray((lower_factor if lower else lower_factor.transpose(0, 2, 1)) + junk(lower))
            b = jnp.asarray(rng.normal(size=(4, n, 2) if left_side else (4, 2, n)))
            flags = dict(left_side=left_side, lower=lower, transpose_a=transpose_a, conjugate_a=False,
                         unit_diagonal=unit_diagonal)
            np.testing.assert_allclose(triangular_solve(a, b, **flags),
                                       jax.lax.linalg.triangular_solve(a, b, **flags), rtol=1e-12, atol=1e-12,
                                       err_msg=str(flags))


@pytest.mark.parametrize("lhs_shape, rhs_shape, dimension_numbers", [
    ((3,), (3,), (((0,), (0,)), ((), ()))),  # a dot of 3-vectors
    ((2, 3, 3), (2, 3), (((2,), (1,)), ((0,), (0,)))),  # batched frames times vectors, as MJX's
    ((5, 6), (6, 5), (((1,), (0,)), ((), ()))),
    ((4, 2, 3), (3, 2, 4), (((1, 2), (1, 0)), ((0,), (2,)))),  # two contracted axes, batch not leading
    ((0, 5), (5,), (((1,), (0,)), ((), ()))),
    ((5, 0), (0,), (((1,), (0,)), ((), ()))),  # nothing contracted: zeros
])
def test_written_out_products_match_dot_general(lhs_shape, rhs_shape, dimension_numbers):
    rng = np.random.default_rng(0)
    with jax.enable_x64(True):
        lhs, rhs = jnp.asarray(rng.normal(size=lhs_shape)), jnp.asarray(rng.normal(size=rhs_shape))
        want = jax.lax.dot_general(lhs, rhs, dimension_numbers)
        got = dot_general(lhs, rhs, dimension_numbers=dimension_numbers)
        assert got.shape == want.shape and got.dtype == want.dtype
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_a_matrix_that_is_not_positive_definite_gives_no_solution():
    """An indefinite matrix: NaN from the failing pivot on, and a solve with it all NaN, as the
    library's; a singular one: no finite solution either."""
    indefinite = jnp.array([[1.0, 2.0], [2.0, 1.0]])
    factor = cholesky(indefinite)
    assert np.isfinite(factor[0]).all() and np.isnan(factor[1, 1])
    for a in (indefinite, jnp.array([[1.0, 1.0], [1.0, 1.0]])):
        factor = cholesky(a)
        flags = dict(left_side=True, lower=True, conjugate_a=False, unit_diagonal=False)
        solved = triangular_solve(factor, triangular_solve(factor, jnp.ones((2, 1)), transpose_a=False, **flags),
                                  transpose_a=True, **flags)
        assert not np.isfinite(solved).any()


@pytest.mark.parametrize("dtype", ["bfloat16", "float16"])
def test_written_out_products_accumulate_in_the_preferred_type(dtype):
    """Low-precision operands with a float32 result: summed in float32, as the library's."""
    rng = np.random.default_rng(1)
    lhs, rhs = (jnp.asarray(rng.normal(size=(3, 8)), dtype) for _ in range(2))
    dimension_numbers = (((1,), (1,)), ((), ()))
    want = jax.lax.dot_general(lhs, rhs, dimension_numbers, preferred_element_type=jnp.float32)
    got = dot_general(lhs, rhs, dimension_numbers=dimension_numbers, preferred_element_type=jnp.float32)
    assert got.dtype == jnp.float32
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)


def test_inline_function_is_the_same_under_grad_vmap_and_closure():
    """A solve inside a nested ``jit``, with a closed-over value that an outer ``grad`` traces:
    value and gradient as the library's, and nothing left to the library; large matrices are
    left to it."""
    def solve(shift, a, b):
        @jax.jit
        def inner(b):
            return jsl.cho_solve(jsl.cho_factor(a + shift * jnp.eye(a.shape[-1])), b)
        return jnp.sum(inner(b) ** 2)

    rng = np.random.default_rng(0)
    with jax.enable_x64(True):
        x = rng.normal(size=(6, 4, 4))
        a, b = jnp.asarray(x @ x.transpose(0, 2, 1) + np.eye(4)), jnp.asarray(rng.normal(size=(6, 4)))

        def loss(shift, written_out):
            wrap = inline_small_linalg if written_out else (lambda f: f)
            return jnp.sum(jax.vmap(lambda a, b: wrap(lambda b: solve(shift, a, b))(b))(a, b))

        for order in (jax.grad, lambda f: jax.jacfwd(f)):
            np.testing.assert_allclose(order(lambda s: loss(s, True))(0.3), order(lambda s: loss(s, False))(0.3),
                                       rtol=1e-12)
        assert library_linalg_calls(inline_small_linalg(lambda b: solve(0.3, a[0], b)), b[0]) == 0
        assert library_linalg_calls(lambda b: solve(0.3, a[0], b), b[0]) == 3  # a factorisation, two solves
        assert library_linalg_calls(inline_small_linalg(lambda b: solve(0.3, a[0], b), max_size=3), b[0]) == 3


INDEXING_CASES = {
    "take": lambda x: jnp.take(x, np.array([2, 0, 3, 3]), axis=0),
    "take, negative, 2-d indices": lambda x: jnp.take(x, np.array([[1, -1], [0, 2]]), axis=1),
    "advanced and slice": lambda x: x[np.array([1, 0]), 1:4, np.array([2, 0])],
    "broadcast indices": lambda x: x[np.array([1, 3])[:, None], np.array([0, 4, 2])],
    "vmapped take": lambda x: jax.vmap(lambda row: jnp.take(row, np.array([2, 0]), axis=0))(x),
    "segment sum": lambda x: jax.ops.segment_sum(x, np.array([0, 0, 1, 2]), 3),
    "at[].add, repeated": lambda x: x.at[np.array([1, 0, 1]), :, 2].add(x[:3, :, 0]),
    "at[].add, 2-d": lambda x: x.at[np.array([[1], [3]]), np.array([[0, 4]])].add(x[:2, :2]),
    "at[].add, scatter axis not leading": lambda x: x.at[:, np.array([1, 0, 1, 4])].add(x[:, :4] ** 2),
    "at[:].add, no index": lambda x: x.at[:].add(x ** 2),
}


@pytest.mark.parametrize("case", INDEXING_CASES)
def test_constant_indexing_is_written_out_as_static_slices(case):
    """Gathers and scatter-adds of constant indices (MJX's tree walks): the library's values and
    gradients (float64), and none left; traced or out-of-range indices stay with the library."""
    fn = INDEXING_CASES[case]
    written_out = inline_small_linalg(fn, indexing=True)
    with jax.enable_x64(True):
        x = jnp.asarray(np.random.default_rng(0).normal(size=(4, 5, 3)))
        np.testing.assert_array_equal(written_out(x), fn(x))
        grad = lambda f: jax.grad(lambda x: jnp.sum(jnp.sin(f(x))))(x)
        np.testing.assert_allclose(grad(written_out), grad(fn), rtol=1e-14, atol=1e-14)
        assert library_linalg_calls(fn, x, indexing=True) > 0
        assert library_linalg_calls(written_out, x, indexing=True) == 0


def test_indexing_left_to_the_library_where_it_is_not_constant_or_in_range():
    traced = lambda x: jnp.take(x, jnp.argmax(x[:, 0])[None], axis=0)
    out_of_range = lambda x: jnp.take(x, np.array([0, 7]), axis=0, mode="fill", fill_value=-1.0)
    x = jnp.asarray(np.random.default_rng(1).normal(size=(4, 3)))
    for fn in (traced, out_of_range):
        written_out = inline_small_linalg(fn, indexing=True)
        np.testing.assert_array_equal(written_out(x), fn(x))
        assert library_linalg_calls(written_out, x, indexing=True) == 1


def test_the_vehicle_step_is_the_same_with_its_linear_algebra_written_out():
    """One MJX vehicle control step (float64): the GPU's default (forward mode, solves, products
    and constant-index gathers and scatters written out) gives the library's next state and Jacobian to 1e-10 (the CPU's
    default, solves only, is checked against central differences in test_mjx_plant.py); what
    each mode leaves to the library, and the mode recorded with the model."""
    with jax.enable_x64(True):
        steps = {(gradient, linalg): mjx_robots.vehicle_model(gradient=gradient, linalg=linalg)
                 for gradient, linalg in [("remat", "library"), ("remat", "solves"), ("forward", "all")]}
        s0, u0 = steps["remat", "library"].embed(jnp.asarray([0.3, -0.2, 0.1, 4.0, 0.2, 0.1])), jnp.asarray([0.4, 0.05])
        calls = {key: (library_linalg_calls(m.step, s0, u0), library_linalg_calls(m.step, s0, u0, products=True))
                 for key, m in steps.items()}
        assert calls["remat", "library"][0] > 0 and calls["remat", "solves"][0] == 0
        assert calls["remat", "solves"][1] > 0 and calls["forward", "all"][1] == 0
        # forward mode's tangent rule (what a GPU differentiates) steps the same written-out code
        assert library_linalg_calls(jax.jacfwd(steps["forward", "all"].step, argnums=(0, 1)), s0, u0) == 0
        # and the tree walks' constant-index gathers and scatter-adds are static slices
        indexing = {key: library_linalg_calls(jax.jacfwd(steps[key].step, argnums=(0, 1)), s0, u0, indexing=True)
                    for key in [("remat", "solves"), ("forward", "all")]}
        assert indexing["forward", "all"] < indexing["remat", "solves"] / 10
        assert {key: m.info["linalg"] for key, m in steps.items()} == {key: key[1] for key in steps}
        with_jacobian = lambda step, jacobian: jax.jit(lambda s, u: (step(s, u), jacobian(step, argnums=(0, 1))(s, u)))
        want_next, want = with_jacobian(steps["remat", "library"].step, jax.jacrev)(s0, u0)
        got_next, got = with_jacobian(steps["forward", "all"].step, jax.jacfwd)(s0, u0)
        np.testing.assert_allclose(got_next, want_next, rtol=1e-10, atol=1e-10)
        for g, w in zip(got, want):
            np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-10 * np.abs(w).max())
    with pytest.raises(ValueError, match="linalg"):
        mjx_robots.vehicle_model(linalg="cusolver")
