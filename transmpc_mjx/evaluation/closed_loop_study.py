"""Closed-loop study (docs/problem.md#metrics, the paper's Tables II/III): controllers x paths x horizons.

Learned controllers run as one compiled scan on JAX plants; IPOPT, and every controller on a
host-side physics ``step_fn`` (contact twins), run step by step. IPOPT runs non-strict here, so a
failed solve does not abort the run but is counted in the metrics (``solver_failures``).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from tqdm import tqdm

from transmpc_mjx.closed_loop import N_STEPS, Trajectory, simulate_controller, simulate_policy, tracking_metrics
from transmpc_mjx.controller import LEARNED, HorizonSet
from transmpc_mjx.mpc import IpoptMPC
from transmpc_mjx.plants.base import Plant
from transmpc_mjx.references import resolve_path


def lenient(mpc: IpoptMPC) -> IpoptMPC:
    """The same IPOPT controller, recording failures instead of raising."""
    return IpoptMPC(mpc.plant, mpc.n_max, replace(mpc.options, strict=False), name=mpc.name)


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
            step_fn=None) -> tuple[Trajectory, dict]:
    """One closed-loop run and its extra statistics (solver failures and solve time for IPOPT)."""
    if isinstance(controller, LEARNED) and step_fn is None:
        controller = controller.at(horizon)
        trajectory = simulate_policy(plant, controller.policy, controller.params, table, horizon, n_steps)
        return trajectory, {}
    if isinstance(controller, IpoptMPC):
        controller.reset()
    trajectory = simulate_controller(plant, controller, table, horizon, n_steps, step_fn=step_fn)
    if isinstance(controller, IpoptMPC):
        return trajectory, {"solver_failures": controller.n_failures,
                            "median_solve_time": float(np.median(controller.solve_times))}
    return trajectory, {}


def run_closed_loop(plant: Plant, controllers: dict, paths, horizons, n_steps: int = N_STEPS, step_fn=None,
                    progress: bool = True):
    """Every controller on every path at every horizon it serves (:func:`check_horizons`).

    Returns ``(metrics, trajectories)``: ``metrics[controller][path][N]`` is the dict of
    :func:`transmpc_mjx.closed_loop.tracking_metrics` (plus ``solver_failures`` and
    ``median_solve_time`` for IPOPT); ``trajectories`` has the same keys.
    """
    check_horizons(controllers, horizons)
    controllers = {name: lenient(c) if isinstance(c, IpoptMPC) else c for name, c in controllers.items()}
    n_rows = n_steps + max([*horizons, *(c.n_max for c in controllers.values())]) + 1
    resolved = [resolve_path(spec, n_rows, plant.dt) for spec in paths]
    names = [p.name for p in resolved]
    if len(set(names)) != len(names):
        raise ValueError(f"paths must have distinct names, got {names}")
    jobs = [(name, c, p, n) for name, c in controllers.items() for p in resolved for n in horizons_of(c, horizons)]
    metrics = {name: {p.name: {} for p in resolved} for name in controllers}
    trajectories = {name: {p.name: {} for p in resolved} for name in controllers}
    for name, controller, path, horizon in tqdm(jobs, desc="closed loop", unit="run", disable=not progress):
        table = plant.reference_from_path(path, n_rows)
        trajectory, extra = run_one(plant, controller, table, horizon, n_steps, step_fn)
        metrics[name][path.name][horizon] = {**tracking_metrics(plant, trajectory, path.curve), **extra}
        trajectories[name][path.name][horizon] = trajectory
    return metrics, trajectories
