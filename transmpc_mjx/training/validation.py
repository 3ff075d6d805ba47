"""Closed-loop validation during training: the policy's cost J on fixed validation paths.

The held-out V of the training loop measures the open-loop objective; users care about the
closed loop. Every chunk, the training loop therefore drives the current policy in closed loop
(the benchmark protocol: start on the reference, 170 steps, first action applied) on the plant's
validation paths (``Plant.validation_paths``: geometries and parametrisations that are not the
benchmark paths) at a few horizons, and logs J and its ratio to IPOPT's J on the same runs. The
IPOPT values are computed once (``scripts/validation_reference.py``) and shipped in
``transmpc_mjx/data/validation_ipopt.json``. Runs and checkpoints are chosen by these ratios,
never by the benchmark paths: ``val_score``, the worst ratio at N >= 10 (short horizons are left
out because there a 0.5% action error moves J by several percent either way), decides which
policy a run keeps as ``best/``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.closed_loop import N_STEPS, closed_loop_cost, policy_rollout
from transmpc_mjx.plants import Plant
from transmpc_mjx.policies import Policy
from transmpc_mjx.references import resolve_path

HORIZONS = (5, 10, 15, 20)
SCORE_MIN_HORIZON = 10  # val_score: the worst ratio over the runs at N >= this (all runs if none is)
IPOPT_FILE = Path(__file__).resolve().parent.parent / "data" / "validation_ipopt.json"


@dataclass(frozen=True, eq=False)
class ValidationSet:
    """Closed-loop runs ``labels[i] = "<path>/N<n>"``: start states, reference tables, horizons,
    and IPOPT's J on each (NaN where none is recorded)."""

    labels: tuple[str, ...]
    starts: np.ndarray
    tables: np.ndarray
    horizons: np.ndarray
    ipopt_cost: np.ndarray
    n_steps: int = N_STEPS


def validation_horizons(policy: Policy) -> tuple[int, ...]:
    """The horizons validated: the policy's fixed N, else those of :data:`HORIZONS` it serves
    (or N_max alone when it serves none of them)."""
    if policy.fixed_horizon is not None:
        return (policy.fixed_horizon,)
    return tuple(n for n in HORIZONS if n <= policy.n_max) or (policy.n_max,)


def ipopt_reference(plant_name: str) -> dict:
    """IPOPT's closed-loop J per validation path and horizon (``{path: {N: J}}``), or {}."""
    if not IPOPT_FILE.is_file():
        return {}
    return json.loads(IPOPT_FILE.read_text()).get(plant_name, {}).get("J", {})


def make_validation_set(plant: Plant, policy: Policy, n_steps: int = N_STEPS) -> ValidationSet | None:
    """The validation runs of ``plant`` for ``policy``; None if the plant has no validation paths."""
    if not plant.validation_paths:
        return None
    horizons = validation_horizons(policy)
    n_rows = n_steps + policy.n_max + 1
    reference = ipopt_reference(plant.name)
    labels, starts, tables, runs, ipopt = [], [], [], [], []
    for name in plant.validation_paths:
        table = plant.reference_from_path(resolve_path(name, n_rows, plant.dt), n_rows)
        start = np.asarray(plant.embed(jnp.asarray(plant.initial_state(table[0]), jnp.float32)))
        for n in horizons:
            labels.append(f"{name}/N{n}")
            starts.append(start)
            tables.append(table)
            runs.append(n)
            ipopt.append(reference.get(name, {}).get(str(n), np.nan))
    return ValidationSet(labels=tuple(labels), starts=np.stack(starts).astype(np.float32),
                         tables=np.stack(tables).astype(np.float32), horizons=np.asarray(runs, np.int32),
                         ipopt_cost=np.asarray(ipopt, np.float64), n_steps=n_steps)


def closed_loop_costs(plant: Plant, policy: Policy, params, validation: ValidationSet) -> jax.Array:
    """J of every validation run (one vmapped, compiled closed loop)."""
    def cost(start, table, horizon):
        xs, us = policy_rollout(plant, policy, params, start, table, horizon, validation.n_steps)
        return closed_loop_cost(plant, xs, us, table)
    return jax.vmap(cost)(jnp.asarray(validation.starts), jnp.asarray(validation.tables),
                          jnp.asarray(validation.horizons))


def scored_runs(validation: ValidationSet) -> np.ndarray:
    """Which runs ``val_score`` takes the worst of: those at N >= :data:`SCORE_MIN_HORIZON`, or
    every run when none is that long."""
    long = validation.horizons >= SCORE_MIN_HORIZON
    return long if long.any() else np.ones_like(long)


def score_description(validation: ValidationSet | None) -> str:
    """What ``val_score`` is for this validation set, in words (recorded with a chosen policy)."""
    if validation is None:
        return "no validation runs"
    horizons = sorted({int(n) for n in validation.horizons[scored_runs(validation)]})
    return f"worst closed-loop J / IPOPT's J over the validation runs at N = {', '.join(map(str, horizons))}"


def validation_metrics(costs, validation: ValidationSet) -> dict:
    """Log entries: ``val_J/<path>/N<n>`` per run and, where IPOPT's J is known for every run,
    ``val_ratio`` (mean of J / J_IPOPT), ``val_ratio_max`` (the worst run), ``val_score`` (the
    worst run at N >= :data:`SCORE_MIN_HORIZON`, the selection score) and ``val_score_mean`` (the
    mean over those runs: a steadier comparison of two runs than their worst run alone)."""
    metrics = {f"val_J/{label}": costs[i] for i, label in enumerate(validation.labels)}
    if np.all(np.isfinite(validation.ipopt_cost)):
        ratios = costs / jnp.asarray(validation.ipopt_cost, costs.dtype)
        scored = ratios[scored_runs(validation)]
        metrics.update(val_ratio=jnp.mean(ratios), val_ratio_max=jnp.max(ratios), val_score=jnp.max(scored),
                       val_score_mean=jnp.mean(scored))
    return metrics
