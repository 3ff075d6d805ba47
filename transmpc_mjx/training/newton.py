"""A Newton-preconditioned surrogate of the MPC cost, for ``TrainConfig.objective = "newton_step"``.

The paper's objective, the batch mean of V, moves each state's actions along the gradient of its
V; where V is flat in a direction (the first action's steering, docs/results.md) that gradient is
small and the learned actions stay off the optimum there. This surrogate instead moves each
state's actions along its own Newton step, so every direction of the action sequence approaches
the optimum at the same rate, whatever V's curvature. The step is taken in box-scaled units (each
input divided by half its range, the scale the policy's tanh output works in), with the Hessian's
eigenvalues floored at ``floor`` times the largest (V need not be convex far from the optimum).
Its fixed points are those of the mean cost: a zero gradient of V.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp


def preconditioned_step(value_fn, actions, half_range, floor: float = 1e-3):
    """V(actions) and the Newton step (in action units) of ``value_fn`` at ``actions``.

    ``actions`` is (n_max, n_u), ``half_range`` (n_u,); rows the horizon leaves out have zero
    gradient and curvature, so their step is zero.
    """
    shape = actions.shape
    scale = jnp.broadcast_to(jnp.asarray(half_range, actions.dtype), shape).reshape(-1)
    scaled_value = lambda y: value_fn((y * scale).reshape(shape))  # noqa: E731
    y = actions.reshape(-1) / scale
    value, gradient = jax.value_and_grad(scaled_value)(y)
    hessian = jax.hessian(scaled_value)(y)
    eigenvalues, vectors = jnp.linalg.eigh(0.5 * (hessian + hessian.T))
    eigenvalues = jnp.maximum(eigenvalues, floor * jnp.max(jnp.abs(eigenvalues)) + 1e-12)
    step = -vectors @ ((vectors.T @ gradient) / eigenvalues)
    return value, (step * scale).reshape(shape)
