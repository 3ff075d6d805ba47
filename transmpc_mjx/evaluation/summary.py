"""The short closed-loop summary printed at the end of training: tracking on the benchmark paths,
obstacle scenarios for an obstacle task, or the cost on drawn references for a set-point task."""
from __future__ import annotations

from transmpc_mjx.closed_loop import N_STEPS, cost_metrics, simulate_policy, tracking_metrics
from transmpc_mjx.policies import Policy
from transmpc_mjx.references import BUILTIN_PATHS, builtin_path


def closed_loop_summary(policy: Policy, params, horizon: int | None = None) -> list[str]:
    """One line per benchmark path (per drawn reference, per obstacle study) at the largest horizon."""
    plant = policy.plant
    horizon = horizon or policy.fixed_horizon or policy.n_max
    if plant.task.obstacles is not None:
        return obstacle_summary(policy, params, horizon)
    if not plant.task.tracks_paths:
        return setpoint_summary(policy, params, horizon)
    lines = [f"closed loop, N = {horizon}, {N_STEPS} steps:"]
    for name in BUILTIN_PATHS:
        path = builtin_path(name, N_STEPS + policy.n_max + 1, plant.dt)
        table = plant.reference_from_path(path, N_STEPS + policy.n_max + 1)
        metrics = tracking_metrics(plant, simulate_policy(plant, policy, params, table, horizon),
                                   plant.place_path(path).curve)
        lines.append(f"  {name:5s} mean |dy| = {metrics['dy']:.4f} m   dist = {metrics['dist']:.4f} m   "
                     f"J = {metrics['J']:.3f}   C = {metrics['C']:.4f}")
    return lines


def obstacle_summary(policy: Policy, params, horizon: int, n_scenarios: int = 10, seed: int = 0) -> list[str]:
    """Seeded obstacle scenarios (straight and curved paths, 25 s) on the analytic model: collisions,
    clearance, tracking away from obstacles, returns to the path and input bounds."""
    from transmpc_mjx.controller import Controller
    from transmpc_mjx.evaluation.obstacles import N_STEPS as OBSTACLE_STEPS, run_obstacle_study

    result = run_obstacle_study({"policy": Controller(policy, params)}, n_scenarios, seed, horizon=horizon)
    s = result["summary"]["policy"]
    fmt = lambda v, spec: "n/a" if v is None else format(v, spec)
    return [f"obstacle scenarios ({result['plant']}, analytic model), N = {s['horizon']}, {OBSTACLE_STEPS} steps, "
            f"seed {seed}:",
            f"  collision runs {s['collision_runs']}/{s['runs']} ({s['collision_steps']} steps)   "
            f"min clearance {fmt(s['min_clearance'], '.3f')} m (mean {fmt(s['mean_min_clearance'], '.3f')} m)",
            f"  distance to path away from obstacles {fmt(s['dist_away'], '.4f')} m (max {s['max_dist_away']:.3f} m)   "
            f"returned {s['returned_runs']}/{s['runs']}   inputs in bounds {s['all_inputs_in_bounds']}   "
            f"effort {fmt(s['effort'], '.4f')}"]


def setpoint_summary(policy: Policy, params, horizon: int, draws: int = 3, seed: int = 0) -> list[str]:
    """Closed loops on references drawn from a set-point task (``closed_loop_study.reference_runs``):
    cost J and effort C of each."""
    from transmpc_mjx.evaluation.closed_loop_study import reference_runs

    plant = policy.plant
    lines = [f"closed loop, N = {horizon}, {N_STEPS} steps, {draws} drawn references (seed {seed}):"]
    for label, table, _ in reference_runs(plant, [], N_STEPS + policy.n_max + 1, draws, seed):
        metrics = cost_metrics(plant, simulate_policy(plant, policy, params, table, horizon))
        lines.append(f"  {label}  J = {metrics['J']:.4g}   C = {metrics['C']:.4g}   finite {metrics['finite']}")
    return lines
