"""Closed-loop study (docs/problem.md#metrics, the paper's Tables II/III): controllers x references x horizons.

Learned controllers run as one compiled scan on JAX plants; IPOPT, and every controller on a
host-side physics ``step_fn`` (contact twins), run step by step. IPOPT runs non-strict here, so a
failed solve does not abort the run but is counted in the metrics (``solver_failures``).

A path task runs on paths and is scored by the tracking metrics (dy, dist, J, C); a set-point
task has no paths: it runs on references drawn from its own training sampler, seeded
(:func:`reference_runs`), and is scored by the metrics that need no path (J, C, ``closed_loop.cost_metrics``).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from transmpc_mjx.closed_loop import (N_STEPS, Trajectory, cost_metrics, simulate_controller, simulate_policy,
                                      tracking_metrics)
from transmpc_mjx.controller import LEARNED, HorizonSet
from transmpc_mjx.mpc import IpoptMPC
from transmpc_mjx.plants.base import Plant
from transmpc_mjx.references import resolve_path


def lenient(mpc: IpoptMPC) -> IpoptMPC:
    """The same IPOPT controller (analytic or on MJX physics), recording failures instead of raising."""
    return mpc.with_options(strict=False)


def horizons_of(controller, horizons) -> list[int]:
    """The requested horizons a controller can serve (IPOPT: all up to its N_max)."""
    if isinstance(controller, LEARNED):
        return [n for n in horizons if controller.serves(n)]
    return [n for n in horizons if n <= controller.n_max]


def check_horizons(controllers: dict, horizons) -> None:
    """Refuse horizons beyond a controller's N_max, and requests that no controller serves at
    all; a horizon set leaves the horizons it has no member for blank.

    Raises ValueError naming the controller and what it serves.
    """
    for name, controller in controllers.items():
        beyond = sorted({int(n) for n in horizons if n > controller.n_max})
        if beyond:
            served = (f"N = {', '.join(map(str, controller.horizons))}" if isinstance(controller, HorizonSet)
                      else f"N = 1..{controller.n_max}")
            raise ValueError(f"controller {name!r} serves {served} (N_max = {controller.n_max}); "
                             f"cannot run horizon(s) {beyond}")
    if controllers and not any(horizons_of(c, horizons) for c in controllers.values()):
        raise ValueError(f"no controller serves any of the horizons {sorted(horizons)}")


def run_one(plant: Plant, controller, table: np.ndarray, horizon: int, n_steps: int,
            step_fn=None, label: str | None = None) -> tuple[Trajectory, dict]:
    """One closed-loop run and its extra statistics (solver failures and solve time for IPOPT).
    With a ``label``, a step-by-step run (IPOPT: seconds per step on a physics model) shows a
    progress bar of its steps."""
    if isinstance(controller, LEARNED) and step_fn is None:
        controller = controller.at(horizon)
        trajectory = simulate_policy(plant, controller.policy, controller.params, table, horizon, n_steps)
        return trajectory, {}
    if isinstance(controller, IpoptMPC):
        controller.reset()
    with tqdm(total=n_steps, desc=label, unit="step", leave=False, disable=label is None) as bar:
        trajectory = simulate_controller(plant, controller, table, horizon, n_steps, step_fn=step_fn,
                                         progress=bar.update)
    if isinstance(controller, IpoptMPC):
        return trajectory, {"solver_failures": controller.n_failures,
                            "median_solve_time": float(np.median(controller.solve_times))}
    return trajectory, {}


def reference_runs(plant: Plant, paths, n_rows: int, draws: int = 2, seed: int = 0) -> list[tuple]:
    """``(name, reference table r_0 .. r_{n_rows-1}, path curve or None)`` of each run a study drives.

    A path task: each of ``paths`` (``references.resolve_path``) as the task reads it, with the
    curve where the task places the path (``Task.place_path``). A set-point
    task: ``draws`` tables from its training sampler, ``draw-<i>`` from the i-th key of
    ``PRNGKey(seed)`` split ``draws`` ways (``paths`` must be empty: it has none).
    """
    if not plant.task.tracks_paths:
        if paths:
            raise ValueError(f"plant {plant.name!r} tracks set-points, not paths ({', '.join(map(str, paths))}): "
                             "its references are drawn from its task (--draws)")
        keys = jax.random.split(jax.random.PRNGKey(seed), draws)
        return [(f"draw-{i}", np.asarray(plant.sample_training_reference(key, n_rows), float), None)
                for i, key in enumerate(keys)]
    resolved = [resolve_path(spec, n_rows, plant.dt) for spec in paths]
    names = [p.name for p in resolved]
    if len(set(names)) != len(names):
        raise ValueError(f"paths must have distinct names, got {names}")
    return [(path.name, plant.reference_from_path(path, n_rows), plant.place_path(path).curve) for path in resolved]


def run_metrics(plant: Plant, trajectory: Trajectory, curve) -> dict:
    """The tracking metrics of a run on a path (``closed_loop.tracking_metrics``), else ``closed_loop.cost_metrics``."""
    return cost_metrics(plant, trajectory) if curve is None else tracking_metrics(plant, trajectory, curve)


def run_closed_loop(plant: Plant, controllers: dict, paths, horizons, n_steps: int = N_STEPS, step_fn=None,
                    progress: bool = True, draws: int = 2, seed: int = 0):
    """Every controller on every reference (:func:`reference_runs`) at every horizon it serves
    (:func:`check_horizons`).

    Returns ``(metrics, trajectories)``: ``metrics[controller][reference][N]`` is the dict of
    :func:`run_metrics` (plus ``solver_failures`` and ``median_solve_time`` for IPOPT);
    ``trajectories`` has the same keys.
    """
    check_horizons(controllers, horizons)
    controllers = {name: lenient(c) if isinstance(c, IpoptMPC) else c for name, c in controllers.items()}
    n_rows = n_steps + max([*horizons, *(c.n_max for c in controllers.values())]) + 1
    runs = reference_runs(plant, paths, n_rows, draws, seed)
    jobs = [(name, c, run, n) for name, c in controllers.items() for run in runs for n in horizons_of(c, horizons)]
    metrics = {name: {run[0]: {} for run in runs} for name in controllers}
    trajectories = {name: {run[0]: {} for run in runs} for name in controllers}
    for name, controller, (label, table, curve), horizon in tqdm(jobs, desc="closed loop", unit="run",
                                                                disable=not progress):
        trajectory, extra = run_one(plant, controller, table, horizon, n_steps, step_fn,
                                    label=f"{name} {label} N={horizon}" if progress else None)
        metrics[name][label][horizon] = {**run_metrics(plant, trajectory, curve), **extra}
        trajectories[name][label][horizon] = trajectory
    return metrics, trajectories
