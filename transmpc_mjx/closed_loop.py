"""Closed-loop simulation on a reference path and the tracking metrics (docs/problem.md#metrics)."""
from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.plants import Plant
from transmpc_mjx.policies import Policy

N_STEPS = 170


@dataclass
class Trajectory:
    states: np.ndarray      # (n_steps + 1, n_x): x_0 .. x_n
    actions: np.ndarray     # (n_steps, n_u): u_0 .. u_{n-1}
    reference: np.ndarray   # (n_steps + 1, n_ref): r_0 .. r_n


@partial(jax.jit, static_argnames=("plant", "policy", "n_steps"))
def policy_rollout(plant: Plant, policy: Policy, params, s0, table, horizon, n_steps: int):
    """Closed loop in JAX from simulation state ``s0``: observed states x_1..x_n and actions
    u_0..u_{n-1} (one ``lax.scan``; ``horizon`` may be traced)."""
    def step(s, k):
        window = jax.lax.dynamic_slice_in_dim(table, k + 1, policy.n_max, axis=0)
        u = policy.apply(params, plant.observe(s), window, horizon)[0]
        s_next = plant.step(s, u)
        return s_next, (plant.observe(s_next), u)

    _, (xs, us) = jax.lax.scan(step, s0, jnp.arange(n_steps))
    return xs, us


def simulate_policy(plant: Plant, policy: Policy, params, table: np.ndarray, horizon: int,
                    n_steps: int = N_STEPS) -> Trajectory:
    """Run a learned policy in closed loop (one compiled scan) from the start of ``table``.

    ``table`` holds r_0 .. r_{n_steps + n_max} (see ``plant.reference_from_path``).
    """
    _check_table(table, n_steps, policy.n_max)
    x0 = plant.initial_state(table[0])
    xs, us = policy_rollout(plant, policy, params, plant.embed(jnp.asarray(x0, jnp.float32)),
                             jnp.asarray(table, jnp.float32), horizon, n_steps)
    return Trajectory(np.concatenate([x0[None], np.asarray(xs, float)]), np.asarray(us, float),
                      np.asarray(table[: n_steps + 1], float))


@partial(jax.jit, static_argnames=("plant", "policy", "n_steps"))
def _batch_rollout(plant: Plant, policy: Policy, params, s0s, tables, horizon, n_steps: int):
    return jax.vmap(lambda s0, table: policy_rollout(plant, policy, params, s0, table, horizon, n_steps))(s0s, tables)


def simulate_policy_batch(plant: Plant, policy: Policy, params, s0s: np.ndarray, tables: np.ndarray, horizon: int,
                          n_steps: int = N_STEPS) -> list[Trajectory]:
    """:func:`simulate_policy` for many runs at once (one compiled scan, vmapped over runs), each from
    its own simulation state ``s0s[i]`` on its own reference table ``tables[i]``."""
    _check_table(tables[0], n_steps, policy.n_max)
    s0s, tables = jnp.asarray(s0s, jnp.float32), jnp.asarray(tables, jnp.float32)
    xs, us = _batch_rollout(plant, policy, params, s0s, tables, horizon, n_steps)
    x0s = jax.vmap(plant.observe)(s0s)
    return [Trajectory(np.concatenate([np.asarray(x0, float)[None], np.asarray(x, float)]), np.asarray(u, float),
                       np.asarray(table[: n_steps + 1], float)) for x0, x, u, table in zip(x0s, xs, us, tables)]


def simulate_controller(plant: Plant, controller, table: np.ndarray, horizon: int, n_steps: int = N_STEPS,
                        step_fn=None, progress=None) -> Trajectory:
    """Run any controller ``controller(x, reference[N]) -> (N, n_u)`` in closed loop, step by step.

    For controllers that cannot be compiled (IPOPT) or run outside JAX (contact physics:
    ``step_fn(s, u) -> s`` on the host).
    """
    _check_table(table, n_steps, horizon)
    step_fn = step_fn or jax.jit(plant.step)
    s = plant.embed(np.asarray(plant.initial_state(table[0]), float))
    xs, us = [np.asarray(plant.observe(s), float)], []
    for k in range(n_steps):
        u = np.asarray(controller(xs[-1], table[k + 1: k + 1 + horizon]), float)[0]
        s = step_fn(s, u)
        xs.append(np.asarray(plant.observe(s), float))
        us.append(u)
        if progress is not None:
            progress()
    return Trajectory(np.stack(xs), np.stack(us), np.asarray(table[: n_steps + 1], float))


def closed_loop_cost(plant: Plant, xs, us, table):
    """J = sum_k l(x_{k+1}, r_{k+1}, u_k) in JAX, for ``xs`` = x_1..x_n and ``table`` = r_0.."""
    return jnp.sum(jax.vmap(plant.jax_cost)(xs, table[1: xs.shape[0] + 1], us))


def _check_table(table, n_steps, n_max):
    if len(table) < n_steps + n_max + 1:
        raise ValueError(f"reference table has {len(table)} rows; {n_steps} steps at horizon {n_max} need "
                         f"{n_steps + n_max + 1}")


def distance_to_curve(points: np.ndarray, curve: np.ndarray) -> np.ndarray:
    """Distance of each point (k, 2) to the polyline ``curve`` (m, 2)."""
    a, b = curve[:-1], curve[1:]
    ab = b - a
    t = np.clip(np.einsum("kmd,md->km", points[:, None] - a[None], ab) / np.maximum((ab**2).sum(1), 1e-12), 0, 1)
    nearest = a[None] + t[..., None] * ab[None]
    return np.sqrt(((points[:, None] - nearest) ** 2).sum(-1)).min(axis=1)


def cost_metrics(plant: Plant, trajectory: Trajectory) -> dict:
    """The closed-loop metrics that need no path, over x_1..x_n against r_1..r_n: J (the summed
    stage cost), C (its effort part), the share of steps with an input at its bound, finiteness."""
    xs, us, refs = trajectory.states[1:], trajectory.actions, trajectory.reference[1:]
    stage = np.asarray(jax.vmap(plant.jax_cost)(jnp.asarray(xs), jnp.asarray(refs), jnp.asarray(us)), float)
    low, high = np.asarray(plant.u_low), np.asarray(plant.u_high)
    at_bounds = np.isclose(us, low, atol=1e-3 * (high - low)) | np.isclose(us, high, atol=1e-3 * (high - low))
    return {"J": float(stage.sum()), "C": float((np.asarray(plant.input_weights) * us**2).sum()),
            "time_at_bounds": float(at_bounds.any(axis=1).mean()), "finite": bool(np.all(np.isfinite(xs)))}


def tracking_metrics(plant: Plant, trajectory: Trajectory, curve: np.ndarray) -> dict:
    """The closed-loop metrics over x_1..x_n against r_1..r_n: dy, dist, and :func:`cost_metrics`."""
    xs, refs = trajectory.states[1:], trajectory.reference[1:]
    lateral = np.abs(xs[:, 1] - refs[:, 1])
    dist = distance_to_curve(xs[:, :2], curve)
    cost = cost_metrics(plant, trajectory)
    return {"dy": float(lateral.mean()), "dist": float(dist.mean()), "J": cost["J"], "C": cost["C"],
            "max_dy": float(lateral.max()), "max_dist": float(dist.max()),
            "time_at_bounds": cost["time_at_bounds"], "finite": cost["finite"]}
