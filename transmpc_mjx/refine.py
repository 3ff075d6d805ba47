"""Gauss-Newton refinement: a few steps on the MPC problem itself, started from the policy's plan.

A learned plan costs little more than the optimum V*, but V is nearly flat in some directions of
the action sequence (the first steering angle above all), so a cheap plan can still differ from
the optimum's first action by 1-2% of the input range. A control loop that needs the optimum's
first action can spend a little run time on it: each step here linearises the rollout once
(forward-mode Jacobian of the predicted states), forms the generalised Gauss-Newton model of V
(the stage cost's own gradient and Hessian, the Hessian shifted to be positive semi-definite,
seen through that Jacobian), minimises the model within the input box by a primal active-set
method, and keeps the best of a few step lengths, the zero step included, so no step ever raises
V. From a plan near the optimum the steps converge quickly (Newton-like); they plan on the
controller's own model, as IPOPT would, whatever plant runs the loop.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from transmpc_mjx.cost import horizon_mask, rollout_cost
from transmpc_mjx.plants.base import Plant

STEP_LENGTHS = (1.0, 0.5, 0.25, 0.1)  # tried along each step, besides keeping the plan
RIDGE = 1e-6  # relative to the largest diagonal entry: keeps the solve defined where an input has no weight


def gauss_newton(plant: Plant, x, actions, reference, horizon, steps: int):
    """``steps`` projected Gauss-Newton steps on V(x, U, R, N) from ``actions``.

    Args:
      plant: the model the plan is made on (the controller's own).
      x: policy state (n_x,); actions: (n_max, n_u) within the input box; reference: (n_max, n_ref)
        padded; horizon: N (traced). Rows >= N are returned as given.
    Returns:
      (n_max, n_u) actions, rows < N within the box, with V no higher than the given plan's.
    """
    s0 = plant.embed(x)
    n_max, n_u = actions.shape
    low = jnp.broadcast_to(jnp.asarray(plant.u_low, actions.dtype), actions.shape).ravel()
    high = jnp.broadcast_to(jnp.asarray(plant.u_high, actions.dtype), actions.shape).ravel()
    steps_real = horizon_mask(horizon, n_max)
    real = jnp.repeat(steps_real, n_u)
    reference = jnp.where(steps_real[:, None], reference, 0.0)  # padding rows may hold anything

    def cost(u):
        return rollout_cost(plant, s0, u.reshape(n_max, n_u), reference, horizon)[0]

    def stage_cost(z, r):
        return plant.jax_cost(z[:plant.n_x], r, z[plant.n_x:])

    def rollout(u):  # predicted states, differentiated, and (states, V) as they are
        value, states = rollout_cost(plant, s0, u.reshape(n_max, n_u), reference, horizon)
        return states, (states, value)

    def step(u, _):
        sensitivity, (states, value) = jax.jacfwd(rollout, has_aux=True)(u)    # dx_{k+1}/dU
        inputs = jnp.eye(u.size, dtype=u.dtype).reshape(n_max, n_u, u.size)      # du_k/dU
        lifted = jnp.concatenate([sensitivity, inputs], axis=1)                  # d(x_{k+1}, u_k)/dU
        z = jnp.concatenate([states, jnp.where(steps_real[:, None], u.reshape(n_max, n_u), 0.0)], axis=1)
        stage_gradients = jnp.where(steps_real[:, None], jax.vmap(jax.grad(stage_cost))(z, reference), 0.0)
        gradient = jnp.einsum("kai,ka->i", lifted, stage_gradients)
        hessian = jnp.einsum("kai,kab,kbj->ij", lifted, psd_stage_hessians(stage_cost, z, reference, steps_real),
                             lifted)
        direction = box_qp(hessian, gradient, low - u, high - u, real)
        direction = jnp.where(jnp.isfinite(direction), direction, 0.0)
        candidates = jnp.stack([u] + [jnp.where(real, jnp.clip(u + a * direction, low, high), u) for a in STEP_LENGTHS])
        values = jnp.concatenate([value[None], jax.vmap(cost)(candidates[1:])])
        return candidates[jnp.argmin(jnp.where(jnp.isfinite(values), values, jnp.inf))], None  # ties keep u

    refined, _ = jax.lax.scan(step, actions.ravel(), None, length=steps)
    return refined.reshape(n_max, n_u)


def psd_stage_hessians(stage_cost, z, reference, steps_real):
    """Each step's stage-cost Hessian in z = (x_{k+1}, u_k), made positive semi-definite by the
    least diagonal shift Gershgorin's theorem vouches for (none for a convex diagonal cost like
    the vehicle's; an obstacle penalty's negative curvature is removed), zero on padding steps."""
    hessians = jax.vmap(jax.hessian(stage_cost))(z, reference)
    diagonal = jnp.diagonal(hessians, axis1=1, axis2=2)
    off_diagonal = jnp.abs(hessians).sum(axis=2) - jnp.abs(diagonal)
    shifted = hessians + jnp.maximum(off_diagonal - diagonal, 0.0)[:, :, None] * jnp.eye(z.shape[1], dtype=z.dtype)
    return jnp.where(steps_real[:, None, None], shifted, 0.0)


def box_qp(hessian, gradient, lower, upper, real, max_iterations: int | None = None):
    """The step d minimising q(d) = g d + d (H + ridge) d / 2 within lower <= d <= upper (lower <= 0 <=
    upper, H positive semi-definite), by the primal active-set method: with the entries of the
    working set held (at their bound; the padding, ``~real``, and entries with lower == upper at
    zero), move towards the minimiser of q over the others as far as the box allows; a bound that
    stops the move joins the set; at the minimiser, the held entry whose multiplier says q falls by
    moving it off its bound leaves the set, and the method stops when none does. Every iterate is
    feasible and q never rises; ``max_iterations`` (default twice the size) caps the solves.
    """
    size = gradient.size
    hessian = hessian + RIDGE * jnp.max(jnp.abs(jnp.diag(hessian))) * jnp.eye(size, dtype=hessian.dtype)
    movable = real & (lower < upper)
    lower, upper = jnp.where(movable, lower, 0.0), jnp.where(movable, upper, 0.0)  # NaN padding stays out

    def held_at(d):  # at a bound that q's gradient pushes against
        pushed = gradient + hessian @ d
        return ((d <= lower) & (pushed > 0)) | ((d >= upper) & (pushed < 0)) | ~movable

    def iterate(state):
        d, held, _, iteration = state
        free = ~held
        reduced = jnp.where(free[:, None] & free[None, :], hessian, 0.0) + jnp.diag(jnp.where(free, 0.0, 1.0))
        right = -(gradient + hessian @ jnp.where(held, d, 0.0))
        move = jnp.where(free, jnp.linalg.solve(reduced, jnp.where(free, right, 0.0)) - d, 0.0)
        room = jnp.where(move > 0, upper - d, lower - d)
        ratio = jnp.where(free & (move != 0), room / jnp.where(move != 0, move, 1.0), jnp.inf)
        length = jnp.minimum(1.0, jnp.min(ratio))
        blocked = free & (ratio <= length) & (length < 1.0)
        d = jnp.clip(jnp.where(blocked, jnp.where(move > 0, upper, lower), d + length * move), lower, upper)
        slope = gradient + hessian @ d  # at the minimiser: q falls moving a held entry off its bound if
        gain = jnp.where(d <= lower, -slope, jnp.where(d >= upper, slope, 0.0))  # its slope points inwards
        gain = jnp.where(held & movable, gain, 0.0)
        release = (length >= 1.0) & (jnp.max(gain) > 0)
        leaving = release & (jnp.arange(size) == jnp.argmax(gain))
        done = (length >= 1.0) & ~release
        return d, (held | blocked) & ~leaving, done, iteration + 1

    def running(state):
        _, _, done, iteration = state
        return ~done & (iteration < (2 * size if max_iterations is None else max_iterations))

    zero = jnp.zeros_like(gradient)
    step, *_ = jax.lax.while_loop(running, iterate, (zero, held_at(zero), jnp.array(False), 0))
    return step
