"""Gauss-Newton refinement: never raises V, keeps the box and the padding, converges to IPOPT's optimum."""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from transmpc_mjx import load_controller
from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.evaluation.accuracy import accuracy_set
from transmpc_mjx.mpc import IpoptOptions, ipopt_for
from transmpc_mjx.plants import get_plant
from transmpc_mjx.refine import gauss_newton

N_MAX = 12


@pytest.fixture(scope="module")
def vehicle():
    return get_plant("vehicle")


def batch_refine(plant, steps):
    return jax.jit(jax.vmap(lambda x, u, r, h: gauss_newton(plant, x, u, r, h, steps), in_axes=(0, 0, 0, None)),
                   static_argnums=())


def costs(plant, states, actions, references, horizon):
    return np.asarray(jax.vmap(lambda x, u, r: rollout_cost(plant, plant.embed(x), u, r, horizon)[0])(
        states, actions, references))


def test_refinement_from_random_plans_reaches_the_optimum_keeps_the_box_and_ignores_padding(vehicle):
    states, references = accuracy_set(vehicle, n_states=6, seed=2, n_max=N_MAX)
    low, high = np.asarray(vehicle.u_low), np.asarray(vehicle.u_high)
    start = jnp.asarray(np.random.default_rng(0).uniform(low, high, (6, N_MAX, 2)), jnp.float32)  # far from optimal
    refine = batch_refine(vehicle, 3)
    for horizon in (1, 5, N_MAX):
        mpc = ipopt_for(vehicle, horizon, IpoptOptions.tight(n_starts=1))
        v_star = np.array([mpc.solve(x, r[:horizon])[1]["objective"] for x, r in zip(states, references)])
        x, r = jnp.asarray(states, jnp.float32), jnp.asarray(references, jnp.float32)
        refined = np.asarray(refine(x, start, r, horizon))
        before, after = costs(vehicle, x, start, r, horizon), costs(vehicle, x, refined, r, horizon)
        assert np.all(after <= before), (horizon, before, after)  # no step raises V
        np.testing.assert_allclose(after, v_star, rtol=1e-3)  # three steps from anywhere in the box: IPOPT's V*
        assert np.all(refined >= low - 1e-7) and np.all(refined <= high + 1e-7)
        np.testing.assert_array_equal(refined[:, horizon:], np.asarray(start)[:, horizon:])  # padding untouched
        # other padding content (actions and reference rows after N) changes nothing before N
        noise = jnp.asarray(np.random.default_rng(1).uniform(low, high, (6, N_MAX, 2)), jnp.float32)
        mask = (jnp.arange(N_MAX) < horizon)[None, :, None]
        other = refine(x, jnp.where(mask, start, noise), jnp.where(mask, r, 1e3), horizon)
        np.testing.assert_allclose(np.asarray(other)[:, :horizon], refined[:, :horizon], atol=1e-6)


def test_refinement_converges_to_ipopts_optimum_with_and_without_active_bounds(vehicle):
    """Started 5% of the range away from IPOPT's optimum, four steps in float64 land on it."""
    horizon = 8
    states, references = accuracy_set(vehicle, n_states=4, seed=3, n_max=horizon)
    states[0, 4] += 1.5  # a hard sideways slide: the steering optimum saturates
    mpc = ipopt_for(vehicle, horizon, IpoptOptions.tight(n_starts=2))
    optima = np.stack([mpc.solve(x, r)[0] for x, r in zip(states, references)])
    low, high = np.asarray(vehicle.u_low), np.asarray(vehicle.u_high)
    assert np.any(np.isclose(optima, low) | np.isclose(optima, high)), "no active bound: the test lost its case"
    start = np.clip(optima + 0.05 * (high - low) * np.random.default_rng(0).standard_normal(optima.shape), low, high)
    with jax.enable_x64(True):
        refined = np.asarray(batch_refine(vehicle, 4)(jnp.asarray(states), jnp.asarray(start), jnp.asarray(references),
                                                      horizon))
        v_refined, v_star = (costs(vehicle, jnp.asarray(states), jnp.asarray(u), jnp.asarray(references), horizon)
                             for u in (refined, optima))
    np.testing.assert_allclose(v_refined, v_star, rtol=1e-8)
    np.testing.assert_allclose(refined / (high - low), optima / (high - low), atol=1e-5)


def test_controller_with_refinement(tiny_run):
    run_dir, _ = tiny_run
    plain, refined = load_controller(run_dir), load_controller(run_dir, refine_steps=1)
    assert refined.name == plain.name + "+gn1"
    plant = plain.plant
    state, reference = accuracy_set(plant, n_states=1, seed=0, n_max=plain.n_max)
    for horizon in (3, plain.n_max):
        u_plain, u_refined = plain(state[0], reference[0, :horizon]), refined(state[0], reference[0, :horizon])
        value = lambda u: float(rollout_cost(plant, plant.embed(jnp.asarray(state[0], jnp.float32)),
                                             jnp.asarray(u, jnp.float32), jnp.asarray(reference[0, :horizon]),
                                             horizon)[0])
        assert value(u_refined) < value(u_plain)  # a tiny model's plans are far from optimal
    with pytest.raises(ValueError, match="refine_steps must be a whole number"):
        load_controller(run_dir, refine_steps=-1)
    with pytest.raises(ValueError, match="runs in JAX"):
        load_controller(run_dir, backend="onnxruntime", refine_steps=1)
