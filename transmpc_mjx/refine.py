"""Gauss-Newton refinement: a few steps on the MPC problem itself, started from the policy's plan.

The learned plans cost within a fraction of a percent of the optimum V*, but V is nearly flat in
some directions of the action sequence (the first steering angle above all), so a plan can be
cheap and still differ from the optimum's first action by 1-2% of the input range. A control
loop that needs the optimum's first action can spend a little run time on it: each step here
linearises the rollout once (forward-mode Jacobian of the predicted states), forms the
generalised Gauss-Newton matrix of V (the stage cost's own Hessian, shifted to be positive
semi-definite, seen through that Jacobian), solves for a step on the inputs that are not held at
their bound, and keeps the best of a few step lengths, the zero step included, so no step ever
raises V. From a plan near the optimum the steps converge quickly (Newton-like); they plan on
the controller's own model, as IPOPT would, whatever plant runs the loop.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from transmpc_mjx.cost import horizon_mask, rollout_cost
from transmpc_mjx.plants.base import Plant

STEP_LENGTHS = (1.0, 0.5, 0.25, 0.0)  # tried along each step; 0 keeps the plan if none lowers V
QP_ITERATIONS = 6  # most active-set solves of each step's box-constrained subproblem
RIDGE = 1e-6  # relative to the largest diagonal entry: keeps the solve defined where an input has no weight


def gauss_newton(plant: Plant, x, actions, reference, horizon, steps: int):
    """``steps`` projected Gauss-Newton steps on V(x, U, R, N) from ``actions``.

    Args:
      plant: the model the plan is made on (the controller's own).
      x: policy state (n_x,); actions: (n_max, n_u) within the input box; reference: (n_max, n_ref)
        padded; horizon: N (traced). Rows >= N are returned unchanged.
    Returns:
      (n_max, n_u) actions within the box, with V no higher than the given plan's.
    """
    s0 = plant.embed(x)
    n_max, n_u = actions.shape
    low = jnp.broadcast_to(jnp.asarray(plant.u_low, actions.dtype), actions.shape).ravel()
    high = jnp.broadcast_to(jnp.asarray(plant.u_high, actions.dtype), actions.shape).ravel()
    real = jnp.repeat(horizon_mask(horizon, n_max), n_u)

    def rollout(u):
        return rollout_cost(plant, s0, u.reshape(n_max, n_u), reference, horizon)

    def cost(u):
        return rollout(u)[0]

    def stage_hessians(states, u):
        """Each step's stage-cost Hessian in (x_{k+1}, u_k), made positive semi-definite by the
        least diagonal shift Gershgorin's theorem vouches for (none for a convex diagonal cost
        like the vehicle's), zero on padding steps."""
        def hessian(z, r):
            return jax.hessian(lambda z: plant.jax_cost(z[:plant.n_x], r, z[plant.n_x:]))(z)
        hessians = jax.vmap(hessian)(jnp.concatenate([states, u.reshape(n_max, n_u)], axis=1), reference)
        diagonal = jnp.diagonal(hessians, axis1=1, axis2=2)
        off_diagonal = jnp.abs(hessians).sum(axis=2) - jnp.abs(diagonal)
        shift = jnp.maximum(off_diagonal - diagonal, 0.0)
        psd = hessians + shift[:, :, None] * jnp.eye(hessians.shape[1], dtype=hessians.dtype)
        return psd * horizon_mask(horizon, n_max)[:, None, None]

    def step(u, _):
        value, gradient = jax.value_and_grad(cost)(u)
        sensitivity, states = jax.jacfwd(lambda u: (rollout(u)[1],) * 2, has_aux=True)(u)  # dx_{k+1}/dU
        inputs = jnp.eye(u.size, dtype=u.dtype).reshape(n_max, n_u, u.size)      # u_k as a function of U
        lifted = jnp.concatenate([sensitivity, inputs], axis=1)                  # (x_{k+1}, u_k) over U
        hessian = jnp.einsum("kai,kab,kbj->ij", lifted, stage_hessians(states, u), lifted)
        direction = box_qp(hessian, gradient, low - u, high - u, real)
        candidates = jnp.stack([jnp.clip(u + a * direction, low, high) for a in STEP_LENGTHS])
        values = jax.vmap(cost)(candidates)
        values = jnp.where(jnp.isfinite(values), values, jnp.inf).at[-1].set(value)
        return candidates[jnp.argmin(values)], None

    refined, _ = jax.lax.scan(step, actions.ravel(), None, length=steps)
    return refined.reshape(n_max, n_u)


def box_qp(hessian, gradient, lower, upper, real, max_iterations: int = QP_ITERATIONS):
    """The step d minimising g d + d H d / 2 within lower <= d <= upper (lower <= 0 <= upper), by
    active sets: hold the entries at a bound that the model's gradient pushes outward (and the
    padding, ``~real``), solve for the others, clip to the box, and repeat until the held set stops
    changing (at most ``max_iterations`` solves; one where no new bound is reached). A clipped free
    Newton step alone can fail to lower V near a bound, and stalls there.
    """
    def held_at(d):
        model_gradient = gradient + hessian @ d
        return ((d <= lower) & (model_gradient > 0)) | ((d >= upper) & (model_gradient < 0)) | ~real

    def solve(state):
        d, held, _, iteration = state
        free = ~held
        reduced = jnp.where(free[:, None] & free[None, :], hessian, 0.0)
        reduced = reduced + jnp.diag(jnp.where(free, RIDGE * jnp.max(jnp.abs(jnp.diag(hessian))), 1.0))
        right = -(gradient + hessian @ jnp.where(held, d, 0.0))
        d = jnp.clip(jnp.where(free, jnp.linalg.solve(reduced, jnp.where(free, right, 0.0)), d), lower, upper)
        return d, held_at(d), held, iteration + 1

    def unsettled(state):
        _, held, previous, iteration = state
        return (iteration == 0) | (jnp.any(held != previous) & (iteration < max_iterations))

    zero = jnp.zeros_like(gradient)
    step, *_ = jax.lax.while_loop(unsettled, solve, (zero, held_at(zero), held_at(zero), 0))
    return step
