"""Gauss-Newton refinement: never raises V, keeps the box and the padding, converges to IPOPT's optimum;
its box-constrained model step against a reference QP solver; the exporters refuse it."""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import minimize

from transmpc_mjx import load_controller, refine
from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.evaluation.accuracy import accuracy_set
from transmpc_mjx.export import export_policy
from transmpc_mjx.mpc import IpoptOptions, ipopt_for
from transmpc_mjx.plants import get_plant
from transmpc_mjx.refine import box_qp, gauss_newton

N_MAX = 12


@pytest.fixture(scope="module")
def vehicle():
    return get_plant("vehicle")


def batch_refine(plant, steps):
    return jax.jit(jax.vmap(lambda x, u, r, h: gauss_newton(plant, x, u, r, h, steps), in_axes=(0, 0, 0, None)))


def costs(plant, states, actions, references, horizon):
    return np.asarray(jax.vmap(lambda x, u, r: rollout_cost(plant, plant.embed(x), u, r, horizon)[0])(
        states, actions, references))


@pytest.mark.parametrize("name", ["vehicle", "diffdrive-smooth"])  # the robot's obstacle cost has negative curvature
def test_refinement_from_random_plans_reaches_the_optimum_keeps_the_box_and_ignores_padding(name):
    plant = get_plant(name)
    states, references = accuracy_set(plant, n_states=6, seed=2, n_max=N_MAX)
    low, high = np.asarray(plant.u_low), np.asarray(plant.u_high)
    rng = np.random.default_rng(0)
    start = jnp.asarray(rng.uniform(low, high, (6, N_MAX, plant.n_u)), jnp.float32)  # far from optimal
    refine = batch_refine(plant, 3)
    for horizon in (1, 5, N_MAX):
        mpc = ipopt_for(plant, horizon, IpoptOptions.tight(n_starts=2))
        v_star = np.array([mpc.solve(x, r[:horizon])[1]["objective"] for x, r in zip(states, references)])
        x, r = jnp.asarray(states, jnp.float32), jnp.asarray(references, jnp.float32)
        refined = np.asarray(refine(x, start, r, horizon))
        before, after = costs(plant, x, start, r, horizon), costs(plant, x, refined, r, horizon)
        assert np.all(after <= before), (horizon, before, after)  # no step raises V
        np.testing.assert_allclose(after, v_star, rtol=1e-3)  # three steps from anywhere in the box: IPOPT's V*
        assert np.all(refined >= low - 1e-7) and np.all(refined <= high + 1e-7)
        np.testing.assert_array_equal(refined[:, horizon:], np.asarray(start)[:, horizon:])  # padding untouched
        # other padding content (NaN actions and reference rows after N) changes nothing before N
        mask = (jnp.arange(N_MAX) < horizon)[None, :, None]
        other = refine(x, jnp.where(mask, start, jnp.nan), jnp.where(mask, r, jnp.nan), horizon)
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


def test_controller_with_refinement(tiny_run, tmp_path):
    """The tiny model's poor plans, refined in the controller call, cost what IPOPT's optimum costs."""
    run_dir, _ = tiny_run
    plain, refined = load_controller(run_dir), load_controller(run_dir, refine_steps=2)
    assert refined.name == plain.name + "+gn2"
    plant = plain.plant
    states, references = accuracy_set(plant, n_states=3, seed=0, n_max=plain.n_max)
    for horizon in (3, plain.n_max):
        mpc = ipopt_for(plant, horizon, IpoptOptions.tight(n_starts=1))
        for state, reference in zip(states, references[:, :horizon]):
            value = lambda u: float(rollout_cost(plant, plant.embed(jnp.asarray(state, jnp.float32)),
                                                 jnp.asarray(u, jnp.float32), jnp.asarray(reference), horizon)[0])
            v_star = mpc.solve(state, reference)[1]["objective"]
            assert value(plain(state, reference)) > v_star * 1.01  # the tiny network alone is well off
            assert value(refined(state, reference)) == pytest.approx(v_star, rel=1e-3)
    for bad in (-1, True, 1.5):
        with pytest.raises(ValueError, match="refine_steps must be a whole number"):
            load_controller(run_dir, refine_steps=bad)
    with pytest.raises(ValueError, match="runs in JAX"):
        load_controller(run_dir, backend="onnxruntime", refine_steps=1)
    with pytest.raises(ValueError, match="StableHLO export takes the network alone"):
        export_policy(refined, tmp_path / "policy.jax")


def random_box_qp(rng, n):
    """A badly scaled positive semi-definite model with a box around zero: some entries start at
    their lower or upper bound, one is fixed (lower == upper == 0), one has no curvature."""
    basis = np.linalg.qr(rng.standard_normal((n, n)))[0]
    hessian = basis @ np.diag(10.0 ** rng.uniform(-2, 2, n)) @ basis.T
    flat = rng.integers(n)
    hessian[flat, :] = hessian[:, flat] = 0.0
    lower, upper = -rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    lower[rng.random(n) < 0.2] = 0.0
    upper[rng.random(n) < 0.2] = 0.0
    fixed = rng.integers(n)
    lower[fixed] = upper[fixed] = 0.0
    return hessian, 3 * rng.standard_normal(n), lower, upper


def test_box_qp_matches_a_reference_solver_and_never_raises_the_model():
    rng = np.random.default_rng(0)
    worse = 0
    with jax.enable_x64(True):
        solve = jax.jit(box_qp)
        for _ in range(300):
            hessian, gradient, lower, upper = random_box_qp(rng, 8)
            real = rng.random(8) > 0.1  # padding entries stay at zero
            d = np.asarray(solve(*(jnp.asarray(a, jnp.float64) for a in (hessian, gradient, lower, upper)),
                                 jnp.asarray(real)))
            ridged = hessian + refine.RIDGE * np.abs(np.diag(hessian)).max() * np.eye(8)  # the model box_qp solves
            model = lambda d: gradient @ d + 0.5 * d @ ridged @ d
            bounds = [(lo, hi) if keep else (0.0, 0.0) for lo, hi, keep in zip(lower, upper, real)]
            best = minimize(model, np.zeros(8), jac=lambda d: gradient + ridged @ d, method="L-BFGS-B",
                            bounds=bounds, options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 10000})
            assert np.all(d >= lower) and np.all(d <= upper) and np.all(d[~real] == 0)
            assert model(d) <= 0.0  # never above the zero step
            worse += model(d) > best.fun + 1e-6 * (1 + abs(best.fun))
    assert worse == 0


def test_a_non_finite_entry_of_the_model_step_is_dropped(vehicle, monkeypatch):
    """A NaN in one entry of the step (a singular solve) must not spread: that entry stays, the others move."""
    states, references = accuracy_set(vehicle, n_states=1, seed=0, n_max=N_MAX)
    plan = jnp.zeros((N_MAX, 2), jnp.float32)
    solve = refine.box_qp
    monkeypatch.setattr(refine, "box_qp", lambda *args: solve(*args).at[3].set(jnp.nan))
    refined = np.asarray(gauss_newton(vehicle, jnp.asarray(states[0], jnp.float32), plan,
                                      jnp.asarray(references[0], jnp.float32), N_MAX, 1)).ravel()
    assert np.all(np.isfinite(refined)) and refined[3] == 0.0
    assert np.any(refined != 0.0)  # the finite entries of the step were taken
