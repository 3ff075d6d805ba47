"""IPOPT reference MPC: same problem as the JAX plant, optimal, warm start harmless, failures loud."""
from __future__ import annotations

import functools

import casadi as ca
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.evaluation.accuracy import accuracy_set
from transmpc_mjx.mpc import IpoptFailure, IpoptMPC, IpoptOptions, horizon_cost
from transmpc_mjx.plants import get_plant
from transmpc_mjx.references import builtin_path

N = 8


@pytest.fixture(scope="module")
def plant():
    return get_plant("vehicle")


@pytest.fixture(scope="module")
def problems(plant):
    return accuracy_set(plant, n_states=5, seed=3, n_max=N)


REFERENCE_SPEED = {"vehicle": 5.0, "diffdrive": 0.4}  # docs/problem.md#paths and #differential-drive-robot


@functools.cache
def reset_problems(name: str, n: int = 5):
    """States from the plant's own training reset distribution along windows of the sine path,
    with their N reference rows (any plant)."""
    plant = get_plant(name)
    rows = 10 * n + N + 25
    table = plant.reference_from_path(builtin_path("sine", rows, plant.dt, REFERENCE_SPEED[name]), rows)
    windows = np.stack([table[10 * i: 10 * i + N + 25] for i in range(n)])
    keys = jax.random.split(jax.random.PRNGKey(0), n)
    states = jax.jit(jax.vmap(plant.sample_initial_state))(keys, jnp.asarray(windows, jnp.float32))
    return plant, np.asarray(states, float), windows[:, 1:N + 1]


ANALYTIC_PLANTS = ["vehicle", "diffdrive"]


@pytest.mark.parametrize("name", ANALYTIC_PLANTS)
def test_jax_and_casadi_evaluate_the_same_cost(name):
    plant, states, references = reset_problems(name)
    rng = np.random.default_rng(0)
    low, high = np.asarray(plant.u_low), np.asarray(plant.u_high)
    U = rng.uniform(low, high, (len(states), N, plant.n_u))  # rows >= horizon are padding for JAX
    with jax.enable_x64(True):
        batch = jax.jit(jax.vmap(lambda x0, u, r, h: rollout_cost(plant, x0, u, r, h)[0], in_axes=(0, 0, 0, None)))
        for horizon in (1, 3, N):
            v_jax = np.asarray(batch(jnp.asarray(states), jnp.asarray(U), jnp.asarray(references), horizon))
            assert v_jax.dtype == np.float64
            V = horizon_cost(plant, horizon)
            v_casadi = np.array([float(V(x0, u[:horizon], r[:horizon])) for x0, u, r in zip(states, U, references)])
            assert np.all(v_casadi > 0)
            np.testing.assert_allclose(v_jax, v_casadi, rtol=1e-10, atol=0)


@pytest.mark.parametrize("name", ANALYTIC_PLANTS)
def test_ipopt_solution_is_first_order_optimal(name):
    """The projected reduced gradient of V at IPOPT's optimum vanishes (box bounds active or not)."""
    plant, states, references = reset_problems(name)
    mpc = IpoptMPC(plant, N, IpoptOptions.tight(n_starts=1))
    V = horizon_cost(plant, N)
    U = ca.SX.sym("U", N, plant.n_u)
    x0, R = ca.SX.sym("x0", plant.n_x), ca.SX.sym("R", N, plant.n_ref)
    grad = ca.Function("g", [x0, U, R], [ca.reshape(ca.gradient(V(x0, U, R), U), N, plant.n_u)])
    low, high = np.asarray(plant.u_low), np.asarray(plant.u_high)
    rng = np.random.default_rng(1)
    at_bound = 0
    for x, r in zip(states, references):
        u = mpc(x, r[:N])
        assert mpc.last_stats["success"], mpc.last_stats
        assert np.all(u >= low) and np.all(u <= high)
        g = np.asarray(grad(x, u, r[:N]))
        projected = np.clip(u - g, low, high) - u
        assert np.abs(projected).max() < 1e-6
        at_bound += int(np.any(np.isclose(u, low) | np.isclose(u, high)))
        # feasible perturbations never lower the cost: a minimum, not a saddle
        v_star = float(V(x, u, r[:N]))
        for _ in range(3):
            du = np.clip(u + 1e-3 * rng.standard_normal(u.shape), low, high)
            assert float(V(x, du, r[:N])) >= v_star - 1e-12
    assert at_bound > 0, "the sample should include optima with active input bounds"


def test_warm_start_reaches_the_cold_solution(plant):
    """Along a closed loop, the warm-started solver returns what a cold solve returns."""
    table = plant.reference_from_path(builtin_path("dlc", 80), 80)
    warm = IpoptMPC(plant, N, IpoptOptions(tol=1e-10))
    cold = IpoptMPC(plant, N, IpoptOptions(tol=1e-10, warm_start=False))
    x = plant.initial_state(table[40]) + np.array([0.0, 0.3, 0.05, 0.5, 0.0, 0.0])
    step = jax.jit(plant.step)
    warm_iterations, cold_iterations = [], []
    for k in range(40, 50):
        u_warm = warm(x, table[k + 1: k + 1 + N])
        u_cold = cold(x, table[k + 1: k + 1 + N])
        np.testing.assert_allclose(u_warm, u_cold, atol=1e-6)
        warm_iterations.append(warm.last_stats["iterations"])
        cold_iterations.append(cold.last_stats["iterations"])
        x = np.asarray(step(x, u_warm[0]), float)
    assert sum(warm_iterations[1:]) < sum(cold_iterations[1:])


def test_failures_raise_or_are_counted(plant, problems):
    states, references = problems
    strict = IpoptMPC(plant, N, IpoptOptions(max_iter=1))
    with pytest.raises(IpoptFailure, match="Maximum_Iterations_Exceeded"):
        strict(states[0], references[0][:N])
    assert strict.n_failures == 1 and not strict.last_stats["success"]
    lenient = IpoptMPC(plant, N, IpoptOptions(max_iter=1, strict=False))
    assert lenient(states[0], references[0][:N]).shape == (N, plant.n_u)
    assert (len(lenient.solve_times), lenient.n_failures) == (1, 1)


def test_inputs_are_validated(plant, problems):
    states, references = problems
    mpc = IpoptMPC(plant, N)
    with pytest.raises(ValueError, match="out of range"):
        mpc(states[0], np.zeros((N + 1, plant.n_ref)))
    with pytest.raises(ValueError, match="state must have shape"):
        mpc(states[0][:3], references[0][:N])
    with pytest.raises(ValueError, match="NaN"):
        mpc(np.full(plant.n_x, np.nan), references[0][:N])


def test_plant_without_model_is_rejected(plant):
    import dataclasses

    physics_only = dataclasses.replace(plant, dynamics=None, step=plant.step)
    with pytest.raises(ValueError, match="no analytic dynamics"):
        IpoptMPC(physics_only, N)
