"""Open-loop accuracy (docs/problem.md#metrics): a learned controller's action sequences against IPOPT's optima.

The test states are the task's (``Task.accuracy_set``: for the vehicle, the set of
docs/problem.md#metrics); a task without one gets states drawn from its own reset distribution,
each with a reference drawn from its own training sampler (:func:`drawn_set`, seeded). IPOPT
plans on the plant's own model (``mpc.ipopt_for``: CasADi on analytic dynamics, else MJX physics
through JAX).

IPOPT optima are expensive (several tight solves per state and horizon) and depend only on the
problem, so for analytic plants they are cached on disk under a key that hashes everything
defining the problem: the plant's symbolic dynamics and cost (which carry every model constant),
the input box, the horizon, the state set and the solver options. Optima on physics models are
not cached: no such key covers an MJCF file and its force law.
"""
from __future__ import annotations

import hashlib
import inspect
from functools import lru_cache
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.mpc import IpoptOptions, horizon_cost, ipopt_for, symbolic_model
from transmpc_mjx.plants.base import Plant, Task

DEFAULT_CACHE = Path(".cache/ipopt")


def drawn_set(task: Task, n: int, seed: int, n_max: int):
    """``n`` states drawn from the task's reset distribution with their references: episode i
    draws its reference table r_0 .. r_{n_max} from ``task.sample_training_reference`` with the
    i-th key of ``PRNGKey(seed)``'s first split and its state from ``task.sample_initial_state``
    (given that table) with the i-th key of the second; its references are r_1 .. r_{n_max}."""
    states, tables = _drawer(task, n, n_max)(jax.random.PRNGKey(seed))
    return np.asarray(states, np.float64), np.asarray(tables[:, 1:], np.float64)


@lru_cache(maxsize=None)
def _drawer(task: Task, n: int, n_max: int):
    """:func:`drawn_set`'s draw from a key, compiled once per task and size."""
    def draw(key):
        reference_keys, state_keys = (jax.random.split(k, n) for k in jax.random.split(key))
        tables = jax.vmap(lambda k: task.sample_training_reference(k, n_max + 1))(reference_keys)
        return jax.vmap(task.sample_initial_state)(state_keys, tables), tables
    return jax.jit(draw)


def accuracy_set(plant: Plant, n_states: int = 200, seed: int = 0, n_max: int = 20):
    """The open-loop test states (n, n_x) and their reference rows r_1 .. r_{n_max}, (n, n_max, n_ref):
    the task's own set drawn from ``default_rng(seed)``, else :func:`drawn_set`."""
    if plant.task.accuracy_set is not None:
        return plant.task.accuracy_set(np.random.default_rng(seed), n_states, n_max)
    return drawn_set(plant.task, n_states, seed, n_max)


def problem_key(plant: Plant, states, references, horizon: int, options: IpoptOptions) -> str:
    """A hash of every input that determines the IPOPT optima of one horizon (analytic plants)."""
    f, l = symbolic_model(plant)
    digest = hashlib.sha256()
    for part in (plant.name, f.serialize(), l.serialize(), inspect.getsource(plant.dynamics),
                 inspect.getsource(plant.stage_cost), repr((plant.u_low, plant.u_high, horizon)), repr(options)):
        digest.update(part.encode())
    digest.update(np.ascontiguousarray(states, np.float64).tobytes())
    digest.update(np.ascontiguousarray(references[:, :horizon], np.float64).tobytes())
    return digest.hexdigest()[:20]


def ipopt_optima(plant: Plant, states, references, horizon: int, options: IpoptOptions,
                 cache_dir: Path | None = DEFAULT_CACHE, progress: bool = True) -> dict:
    """IPOPT's optimal sequences for every state at horizon N, read from or written to the cache.

    Returns arrays ``U`` (n, N, n_u), ``V`` (n,), ``success`` (n,), ``iterations`` (n,),
    ``solve_time`` (n,), the ``tolerance`` IPOPT used and ``cached`` (whether they came from disk;
    never for physics plants).
    """
    path = None
    if cache_dir is not None and plant.dynamics is not None:
        path = Path(cache_dir) / f"{plant.name}-N{horizon}-{problem_key(plant, states, references, horizon, options)}.npz"
        if path.is_file():
            with np.load(path) as data:
                return {**{k: data[k] for k in data.files}, "cached": True}
    mpc = ipopt_for(plant, horizon, options)
    solved = [mpc.solve(x, r[:horizon]) for x, r in
              tqdm(list(zip(states, references)), desc=f"IPOPT optima N={horizon}", leave=False, disable=not progress)]
    result = {"U": np.stack([u for u, _ in solved]),
              "V": np.array([s["objective"] for _, s in solved]),
              "success": np.array([s["success"] for _, s in solved]),
              "iterations": np.array([s["iterations"] for _, s in solved]),
              "solve_time": np.array([s["solve_time"] for _, s in solved]), "tolerance": np.float64(mpc.tolerance)}
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.stem + ".tmp.npz")
        np.savez(tmp, **result)
        tmp.replace(path)
    return {**result, "cached": False}


@lru_cache(maxsize=None)
def batched_apply(policy):
    """``policy.apply`` vmapped over states and references and compiled once per policy."""
    return jax.jit(jax.vmap(policy.apply, in_axes=(None, 0, 0, None)))


def batch_actions(controller, states, references, horizon: int) -> np.ndarray:
    """A learned controller's sequences for a batch of states in one vmapped call, (n, N, n_u)."""
    controller = controller.at(horizon)
    policy = controller.policy
    apply = batched_apply(policy)
    refs = references[:, :policy.n_max]
    if refs.shape[1] < policy.n_max:
        refs = np.concatenate([refs, np.repeat(refs[:, -1:], policy.n_max - refs.shape[1], axis=1)], axis=1)
    actions = apply(controller.params, jnp.asarray(states, jnp.float32), jnp.asarray(refs, jnp.float32), horizon)
    return np.asarray(actions, float)[:, :horizon]


def _spread(values, axis=None) -> dict:
    """mean, median and 95th percentile over ``axis``."""
    return {"mean": np.mean(values, axis=axis).tolist(), "median": np.median(values, axis=axis).tolist(),
            "p95": np.percentile(values, 95, axis=axis).tolist()}


def sequence_costs(plant: Plant, states, actions, references, horizon: int) -> np.ndarray:
    """V(x_0, U, N) of each action sequence (n, N, n_u) from its state: CasADi on an analytic model
    (float64, IPOPT's own evaluation), else JAX through the plant's step (``cost.rollout_cost``)."""
    if plant.dynamics is not None:
        V = horizon_cost(plant, horizon).map(len(states))
        columns = lambda a: a[:, :horizon].transpose(1, 0, 2).reshape(horizon, -1)  # casadi's map: side by side
        return np.asarray(V(np.asarray(states).T, columns(actions), columns(references))).ravel()
    return np.asarray(_rollout_costs(plant, horizon)(jnp.asarray(states), jnp.asarray(actions[:, :horizon]),
                                                     jnp.asarray(references[:, :horizon])), float)


@lru_cache(maxsize=None)
def _rollout_costs(plant: Plant, horizon: int):
    return jax.jit(jax.vmap(lambda x, U, R: rollout_cost(plant, plant.embed(x), U, R, horizon)[0]))


def compare(plant: Plant, actions, optima: dict, states, references, horizon: int) -> dict:
    """Relative errors |U - U*| / (u_max - u_min) and cost gaps of one controller at one horizon.

    Statistics are over the states IPOPT solved successfully; per input they are given for the
    first action, the whole sequence, and step by step.
    """
    ok = optima["success"]
    if not ok.any():
        raise ValueError(f"IPOPT solved none of the {len(ok)} accuracy problems at N = {horizon}")
    span = np.asarray(plant.u_high) - np.asarray(plant.u_low)
    err = np.abs(actions[ok] - optima["U"][ok]) / span
    cost = lambda U: sequence_costs(plant, states[ok], U[ok], references[ok], horizon)
    v_star = cost(optima["U"])  # the same single-shooting evaluation for both sequences
    gap = (cost(actions) - v_star) / v_star
    per_input = lambda e: {name: _spread(e[..., j]) for j, name in enumerate(plant.input_names)}
    return {
        "first_action": per_input(err[:, 0]),
        "sequence": per_input(err),
        "per_step": {name: _spread(err[..., j], axis=0) for j, name in enumerate(plant.input_names)},
        "cost_gap": {**_spread(gap), "max": float(gap.max())},
        "n_states": int(ok.sum()),
        "ipopt_failures": int((~ok).sum()),
    }


def run_accuracy(plant: Plant, controllers: dict, horizons, n_states: int = 200, seed: int = 0,
                 options: IpoptOptions | None = None, cache_dir: Path | None = DEFAULT_CACHE,
                 progress: bool = True) -> dict:
    """The accuracy study: ``{"controllers": {name: {N: compare(...)}}, "ipopt": {N: ...}, ...}``.

    Each controller is evaluated at the horizons it serves (N <= its N_max, or its fixed N).
    """
    options = options or IpoptOptions.tight()
    horizons = sorted(horizons)
    states, references = accuracy_set(plant, n_states, seed, max(horizons))
    result = {"plant": plant.name, "n_states": n_states, "seed": seed, "options": repr(options), "tolerance": options.tol,
              "ipopt": {}, "controllers": {name: {} for name in controllers}}
    for horizon in tqdm(horizons, desc="accuracy", unit="N", disable=not progress):
        optima = ipopt_optima(plant, states, references, horizon, options, cache_dir, progress)
        result["ipopt"][horizon] = {"failures": int((~optima["success"]).sum()),
                                    "median_iterations": float(np.median(optima["iterations"])),
                                    "median_solve_time": float(np.median(optima["solve_time"])),
                                    "tolerance": float(optima.get("tolerance", options.tol)),
                                    "cached": bool(optima["cached"])}
        for name, controller in controllers.items():
            if controller.serves(horizon):
                actions = batch_actions(controller, states, references, horizon)
                result["controllers"][name][horizon] = compare(plant, actions, optima, states, references, horizon)
    return result

