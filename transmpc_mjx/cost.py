"""The N-step MPC cost V(x_0, R, N) (docs/problem.md#cost-and-horizon), with padding to N_max for variable horizons."""
from __future__ import annotations

import jax
import jax.numpy as jnp

from transmpc_mjx.plants.base import Plant


def horizon_mask(horizon, n_max: int):
    """Boolean (n_max,) mask of the real steps of a horizon-``horizon`` problem."""
    return jnp.arange(n_max) < horizon


def rollout_cost(plant: Plant, s0, actions, reference, horizon, unroll: int = 1):
    """V and the predicted policy states for a padded action sequence.

    Args:
      plant: the model to roll through (analytic or MJX).
      s0: simulation state at time t.
      actions: (n_max, n_u) actions u_t .. u_{t+n_max-1}; rows >= horizon are ignored.
      reference: (n_max, n_ref) tokens r_{t+1} .. r_{t+n_max}.
      horizon: N in 1..n_max (traced).
      unroll: steps per iteration of the compiled loop (``lax.scan``'s unroll); n_max writes the
        rollout out straight, so XLA fuses across steps instead of launching each step's small
        kernels in turn (the same values; slower to compile, so not for MJX plants).
    Returns:
      (V, xs): the cost summed over the first N steps, and the (n_max, n_x) states x_1..x_{n_max}
      (rows >= N are the free response to zero input and carry no cost).
    """
    mask = horizon_mask(horizon, actions.shape[0])
    actions = jnp.where(mask[:, None], actions, 0.0)
    reference = jnp.where(mask[:, None], reference, 0.0)  # NaN padding must not reach the gradient

    def step(s, inputs):
        u, r, real = inputs
        s_next = plant.step(s, u)
        x_next = plant.observe(s_next)
        return s_next, (jnp.where(real, plant.jax_cost(x_next, r, u), 0.0), x_next)

    _, (costs, xs) = jax.lax.scan(step, s0, (actions, reference, mask), unroll=unroll)
    return costs.sum(), xs
