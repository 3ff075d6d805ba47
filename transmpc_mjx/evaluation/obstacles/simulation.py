"""Closed loops among obstacles: the robot's plant inside a world that holds every obstacle.

The policy state of an obstacle task holds one obstacle, so the simulation runs a *world* plant
whose state holds the robot (on any model of the task: analytic, MJX or contact) and every
obstacle, and whose observation is the policy state of the obstacle of least clearance
(``Task.obstacles.with_obstacle``). Learned policies run all scenarios in one compiled, vmapped
scan (step by step on a contact twin, which steps on the host); step-wise controllers (IPOPT)
run scenario by scenario.
"""
from __future__ import annotations

from dataclasses import replace

import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from transmpc_mjx.closed_loop import simulate_policy_batch
from transmpc_mjx.controller import Controller
from transmpc_mjx.evaluation.closed_loop_study import lenient, run_one
from transmpc_mjx.evaluation.obstacles.scenarios import Scenario
from transmpc_mjx.mpc import IpoptMPC
from transmpc_mjx.plants import Plant


def on_host(plant: Plant) -> bool:
    """Whether ``plant`` steps outside JAX (a MuJoCo contact twin): numpy, no jit, no vmap."""
    return plant.dynamics_kind == "contact"


def same_task(plant: Plant, simulator: Plant) -> bool:
    """Whether ``simulator`` runs ``plant``'s task (on any model): same task, cost options and
    control period."""
    return (simulator.task.name == plant.task.name and simulator.task.options == plant.task.options
            and simulator.dt == plant.dt)


def world_plant(plant: Plant, n_obstacles: int) -> Plant:
    """``plant`` in a world of ``n_obstacles``: simulation state [s, ox_1..K, oy_1..K, r_1..K] with
    ``s`` the plant's own simulation state (analytic, MJX or contact). It observes the policy state
    of the obstacle of least clearance and moves the robot by the plant's own step; the one obstacle
    inside ``s`` only feeds the plant's observation, which this replaces, so it never matters."""
    k, xp = n_obstacles, np if on_host(plant) else jnp
    with_obstacle = plant.task.obstacles.with_obstacle

    def observe(world):
        robot = plant.observe(world[:-3 * k])
        ox, oy, r = world[-3 * k:-2 * k], world[-2 * k:-k], world[-k:]
        j = xp.argmin(xp.hypot(ox - robot[0], oy - robot[1]) - r)
        return with_obstacle(robot, (ox[j], oy[j]), r[j])

    def step(world, u):
        return xp.concatenate([plant.step(world[:-3 * k], u), world[-3 * k:]])

    model = replace(plant.model, name=f"{plant.model.name}-world", step=step, observe=observe)
    return replace(plant, name=f"{plant.name}-world", step=step, observe=observe, model=model)


def world_state(plant: Plant, x0, obstacles: np.ndarray, n_obstacles: int) -> np.ndarray:
    """Simulation state of ``world_plant(plant, n_obstacles)`` whose robot starts at policy state
    ``x0`` (obstacles padded with stand-ins ``Obstacles.far`` m away)."""
    pad = np.tile([x0[0], x0[1] + plant.task.obstacles.far, 0.0], (n_obstacles - len(obstacles), 1))
    ox, oy, r = np.concatenate([obstacles.reshape(-1, 3), pad]).T
    return np.concatenate([np.asarray(plant.embed(np.asarray(x0, float)), float), ox, oy, r])


def scenario_plant(world: Plant, plant: Plant, scenario: Scenario, n_obstacles: int) -> Plant:
    """The world plant of ``plant`` that starts (``initial_state``/``embed``) among ``scenario``'s
    obstacles, for the step-by-step ``simulate_controller``."""
    embed = lambda x: world_state(plant, x, scenario.obstacles, n_obstacles)
    return replace(world, embed=embed,
                   initial_state=lambda r0: np.asarray(world.observe(embed(plant.initial_state(r0))), float))


def run_controller(plant, world, step_fn, controller, scenarios, tables, horizon, n_steps, k):
    """Trajectories (and extra statistics) of one controller on every scenario, ``plant`` moving the robot."""
    if isinstance(controller, Controller) and not on_host(plant):
        s0s = np.stack([world_state(plant, plant.initial_state(t[0]), sc.obstacles, k) for sc, t in zip(scenarios, tables)])
        runs = simulate_policy_batch(world, controller.policy, controller.params, s0s, tables, horizon, n_steps)
        return runs, [{} for _ in runs]
    controller = lenient(controller) if isinstance(controller, IpoptMPC) else controller
    results = [run_one(scenario_plant(world, plant, sc, k), controller, t, horizon, n_steps, step_fn)
               for sc, t in tqdm(list(zip(scenarios, tables)), desc=getattr(controller, "name", "controller"),
                                 unit="scenario", disable=len(scenarios) < 5)]
    return [r[0] for r in results], [r[1] for r in results]
