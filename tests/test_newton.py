"""The Newton-step objective: exact on quadratics, zero on padding, convergent on the vehicle."""
import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.plants import get_plant
from transmpc_mjx.training.newton import preconditioned_step


def test_step_reaches_the_minimum_of_a_quadratic_and_leaves_padding_alone():
    rng = np.random.default_rng(0)
    half_range = jnp.array([3.0, 0.5])
    a = rng.standard_normal((6, 6))
    curvature = jnp.asarray(a @ a.T + 0.5 * np.eye(6))  # three real rows of two inputs
    optimum = jnp.asarray(rng.standard_normal((3, 2)))

    def value(actions):  # rows 3..4 are padding: no cost, no gradient
        e = (actions[:3] - optimum).reshape(-1)
        return 0.5 * e @ curvature @ e

    actions = jnp.asarray(rng.standard_normal((5, 2)))
    v, step = preconditioned_step(value, actions, half_range)
    np.testing.assert_allclose(v, value(actions), rtol=1e-6)
    np.testing.assert_allclose(actions[:3] + step[:3], optimum, atol=1e-4)
    np.testing.assert_array_equal(step[3:], 0.0)


def test_three_newton_steps_solve_a_vehicle_problem():
    plant = get_plant("vehicle", "analytic")
    horizon = 10
    state = jnp.array([0.0, 0.3, 0.05, 5.0, 0.1, 0.0])
    reference = jnp.stack([0.5 * jnp.arange(1, horizon + 1), jnp.zeros(horizon), jnp.zeros(horizon),
                           jnp.full(horizon, 5.0)], axis=1)
    value = lambda a: rollout_cost(plant, state, a, reference, horizon)[0]  # noqa: E731
    half_range = 0.5 * (jnp.asarray(plant.u_high) - jnp.asarray(plant.u_low))
    actions = jnp.zeros((horizon, 2))
    start_gradient = float(jnp.linalg.norm(jax.grad(value)(actions)))
    for _ in range(3):
        _, step = preconditioned_step(value, actions, half_range)
        actions = actions + step
    assert float(jnp.linalg.norm(jax.grad(value)(actions))) < 1e-3 * start_gradient
