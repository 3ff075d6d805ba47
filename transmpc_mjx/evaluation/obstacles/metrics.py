"""Safety and tracking of obstacle runs (docs/problem.md#differential-drive-robot): per run and
totals over scenarios. The robot's disc and safety margin are the task's (``Task.obstacles``);
the metrics read the policy state's position ``[px, py, ..]`` and, by name, its speed and turn rate."""
from __future__ import annotations

import numpy as np

from transmpc_mjx.closed_loop import Trajectory, distance_to_curve
from transmpc_mjx.evaluation.obstacles.scenarios import Scenario
from transmpc_mjx.plants import Obstacles, Plant

AWAY_MARGIN = 1.0     # tracking is scored where the reference point clears every safety circle by this (m)
RETURN_TOLERANCE = 0.1  # returned to the path: final distance to it below this (m) ..
LAG_TOLERANCE = 0.5     # .. and caught up with the reference point (so every obstacle was passed)


def clearances(points: np.ndarray, obstacles: np.ndarray, geometry: Obstacles) -> np.ndarray:
    """l_c of each point (n, 2) to its nearest obstacle, (n,); +inf without obstacles."""
    if len(obstacles) == 0:
        return np.full(len(points), np.inf)
    d = np.hypot(points[:, None, 0] - obstacles[None, :, 0], points[:, None, 1] - obstacles[None, :, 1])
    return (d - (geometry.ego_radius + obstacles[None, :, 2] + geometry.safety_margin)).min(axis=1)


def obstacle_metrics(plant: Plant, scenario: Scenario, trajectory: Trajectory) -> dict:
    """Safety and tracking of one run over x_1 .. x_n (the metrics of docs/problem.md#differential-drive-robot, and diagnostics)."""
    geometry = plant.task.obstacles
    xs, us, refs = trajectory.states[1:], trajectory.actions, trajectory.reference[1:]
    l_c = clearances(xs[:, :2], scenario.obstacles, geometry)
    collision = l_c + geometry.safety_margin < 0
    away = clearances(refs[:, :2], scenario.obstacles, geometry) > AWAY_MARGIN
    dist = distance_to_curve(xs[:, :2], scenario.path.curve)
    lag = np.hypot(*(xs[-1, :2] - refs[-1, :2]))
    low, high = np.asarray(plant.u_low), np.asarray(plant.u_high)
    tolerance = 1e-6 * (high - low)
    return {
        "min_clearance": float(l_c.min()) if len(scenario.obstacles) else None, "collided": bool(collision.any()), "collision_steps": int(collision.sum()),
        "dist_away": float(dist[away].mean()) if away.any() else None,
        "max_dist_away": float(dist[away].max()) if away.any() else None,
        "position_error_away": float(np.hypot(*(xs[away, :2] - refs[away, :2]).T).mean()) if away.any() else None,
        "effort": float((np.asarray(plant.input_weights) * us**2).sum()),
        "inputs_in_bounds": bool(np.all((us >= low - tolerance) & (us <= high + tolerance))),
        "max_abs_v": float(np.abs(xs[:, plant.state_names.index(geometry.speed_state)]).max()),
        "max_abs_w": float(np.abs(xs[:, plant.state_names.index(geometry.turn_rate_state)]).max()),
        "final_dist": float(dist[-1]), "final_lag": float(lag),
        "returned": bool(dist[-1] < RETURN_TOLERANCE and lag < LAG_TOLERANCE),
        "finite": bool(np.all(np.isfinite(trajectory.states))),
    }


def summarise(runs: list[dict]) -> dict:
    """Totals over scenarios: collision runs and steps, worst clearance, means of the rest."""
    mean = lambda key: float(np.mean([r[key] for r in runs if r[key] is not None])) if any(
        r[key] is not None for r in runs) else None
    clear = [r["min_clearance"] for r in runs if r["min_clearance"] is not None]
    return {
        "runs": len(runs), "collision_runs": sum(r["collided"] for r in runs),
        "collision_steps": sum(r["collision_steps"] for r in runs),
        "min_clearance": min(clear) if clear else None, "mean_min_clearance": mean("min_clearance"),
        "dist_away": mean("dist_away"), "max_dist_away": max((r["max_dist_away"] or 0.0) for r in runs),
        "position_error_away": mean("position_error_away"), "effort": mean("effort"),
        "all_inputs_in_bounds": all(r["inputs_in_bounds"] for r in runs),
        "returned_runs": sum(r["returned"] for r in runs), "finite_runs": sum(r["finite"] for r in runs),
    }
