"""The obstacle study: every controller on the same scenarios, its metrics and plots."""
from __future__ import annotations

from dataclasses import asdict
from pathlib import Path as FilePath

import jax
import numpy as np

from transmpc_mjx.controller import Controller
from transmpc_mjx.evaluation.obstacles.metrics import obstacle_metrics, summarise
from transmpc_mjx.evaluation.obstacles.report import plot_scenario
from transmpc_mjx.evaluation.obstacles.scenarios import (DEFAULT_PLANT, N_STEPS, Scenario, make_scenarios,
                                                         obstacle_task)
from transmpc_mjx.evaluation.obstacles.simulation import on_host, run_controller, same_task, world_plant
from transmpc_mjx.evaluation.report import write_json
from transmpc_mjx.mpc import IpoptMPC
from transmpc_mjx.plants import Plant, resolve
from transmpc_mjx.references import extend_rows


def study_plant(controllers: dict, plant: Plant | str | None = None) -> Plant:
    """The plant whose task and analytic model a study judges with: ``plant``, else the
    (analytic model of the) learned controllers' task, else :data:`DEFAULT_PLANT`. Every
    controller that carries a plant (learned ones, IPOPT) must be of this task, so all are
    judged, and IPOPT plans, with the same cost."""
    names = {c.plant.name for c in controllers.values() if hasattr(c, "plant")}
    if isinstance(plant, str) or plant is None:
        name = plant or next((c.plant.name for c in controllers.values() if isinstance(c, Controller)),
                             next(iter(names), DEFAULT_PLANT))
        plant = resolve(name)
    obstacle_task(plant.task)
    if names - {plant.name}:
        raise ValueError(f"controllers of plant(s) {sorted(names - {plant.name})} cannot be compared on "
                         f"{plant.name!r}: the costs differ")
    return plant


def run_obstacle_study(controllers: dict, n_scenarios: int = 100, seed: int = 0, out_dir=None,
                       horizon: int = 20, n_steps: int = N_STEPS, scenarios: list[Scenario] | None = None,
                       n_plots: int = 2, plant: Plant | str | None = None, keep_trajectories: bool = False,
                       simulator: Plant | None = None) -> dict:
    """Every controller on the same obstacle scenarios.

    Args:
      controllers: name -> learned ``Controller`` (all scenarios in one vmapped scan) or any
        step-wise ``controller(x, reference) -> (N, n_u)`` (IPOPT runs lenient: failed solves are
        counted, not raised). Costs, metrics and IPOPT's model are the analytic plant of
        :func:`study_plant`.
      simulator: the plant that moves the robot, of the same task (default: that analytic plant;
        the task on its MJX model ``resolve("<task>:mjx")``, or on its contact twin
        ``resolve("<task>:contact")``, on which learned controllers too run step by step).
      n_scenarios, seed: the seeded scenarios of :func:`make_scenarios` (ignored if ``scenarios``).
      out_dir: where ``obstacles.json`` and the plots of the first ``n_plots`` scenarios go (None:
        nothing is written).
      horizon: N; a controller with a smaller N_max runs at its N_max (recorded as ``horizon``).
    Returns:
      ``{"scenarios": [...], "summary": {name: totals}, "runs": {name: [per-scenario metrics]},
      "figures": [...]}``, plus ``"trajectories": {name: [Trajectory]}`` if ``keep_trajectories``
      (not in the JSON).
    """
    plant = study_plant(controllers, plant)
    horizons = {name: min(horizon, getattr(c, "n_max", horizon)) for name, c in controllers.items()}
    n_rows = n_steps + max([horizon, *(getattr(c, "n_max", 0) for c in controllers.values())]) + 1
    scenarios = scenarios or make_scenarios(n_scenarios, seed, n_steps, n_rows, task=plant.task)
    k = max(1, max(len(sc.obstacles) for sc in scenarios))
    simulator = simulator or plant
    if not same_task(plant, simulator):
        raise ValueError(f"simulator {simulator.name!r} is not a twin of {plant.name!r}: the tasks differ")
    world = world_plant(simulator, k)
    step_fn = world.step if on_host(simulator) else jax.jit(world.step)
    # a scenario's path lies in the robot's world already (drawn with its task's geometry, or the
    # user's file): its rows are the reference, not placed again as a library path would be
    tables = np.stack([extend_rows(sc.path.rows, n_rows, sc.path.dt) for sc in scenarios])
    result = {"plant": plant.name, "simulated_on": simulator.dynamics_kind,
              "scenarios": [{"name": sc.name, "obstacles": sc.obstacles.tolist()} for sc in scenarios],
              "n_steps": n_steps, "seed": seed, "summary": {}, "runs": {}, "figures": []}
    trajectories = {}
    for name, controller in controllers.items():
        runs, extras = run_controller(simulator, world, step_fn, controller, scenarios, tables, horizons[name],
                                       n_steps, k)
        trajectories[name] = runs
        metrics = [{**obstacle_metrics(plant, sc, traj), **extra} for sc, traj, extra in zip(scenarios, runs, extras)]
        result["runs"][name] = metrics
        result["summary"][name] = {"horizon": horizons[name], **summarise(metrics)}
        if isinstance(controller, IpoptMPC):  # n_starts, warm start, tolerance: they decide its plans
            result["summary"][name]["ipopt_options"] = asdict(controller.options)
    if out_dir is not None:
        out_dir = FilePath(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        for i, sc in enumerate(scenarios[:n_plots]):
            file = out_dir / f"obstacles_{sc.name}.png"
            plot_scenario(plant, sc, {name: runs[i] for name, runs in trajectories.items()}, file)
            result["figures"].append(str(file))
        write_json(result, out_dir / "obstacles.json")
    if keep_trajectories:
        result["trajectories"] = trajectories
    return result


