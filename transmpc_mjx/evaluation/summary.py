"""The short closed-loop summary printed at the end of training."""
from __future__ import annotations

from transmpc_mjx.closed_loop import N_STEPS, simulate_policy, tracking_metrics
from transmpc_mjx.policies import Policy
from transmpc_mjx.references import BUILTIN_PATHS, builtin_path


def closed_loop_summary(policy: Policy, params, horizon: int | None = None) -> list[str]:
    """One line per benchmark path: mean lateral error and total cost at the largest horizon."""
    plant = policy.plant
    horizon = horizon or policy.fixed_horizon or policy.n_max
    if plant.extra.get("task") not in (None, "path_tracking"):
        return []
    lines = [f"closed loop, N = {horizon}, {N_STEPS} steps:"]
    for name in BUILTIN_PATHS:
        path = builtin_path(name, N_STEPS + policy.n_max + 1, plant.dt)
        table = plant.reference_from_path(path, N_STEPS + policy.n_max + 1)
        metrics = tracking_metrics(plant, simulate_policy(plant, policy, params, table, horizon), path.curve)
        lines.append(f"  {name:5s} mean |dy| = {metrics['dy']:.4f} m   dist = {metrics['dist']:.4f} m   "
                     f"J = {metrics['J']:.3f}   C = {metrics['C']:.4f}")
    return lines
