"""Obstacle study output for people: Fig. 9-kind plots of scenarios and the Markdown table."""
from __future__ import annotations

from pathlib import Path as FilePath

import numpy as np

from transmpc_mjx.closed_loop import Trajectory
from transmpc_mjx.evaluation.obstacles.metrics import AWAY_MARGIN, LAG_TOLERANCE, RETURN_TOLERANCE
from transmpc_mjx.evaluation.obstacles.scenarios import Scenario
from transmpc_mjx.plants import Plant


def plot_scenario(plant: Plant, scenario: Scenario, trajectories: dict[str, Trajectory], file) -> None:
    """Fig. 9 kind: (a) path, obstacles with contact and safety circles, driven trajectories with
    the robot's footprint every 2 s; (b-c) the task's speed and turn rate (``Obstacles``, by name),
    and the first two inputs against their box."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from transmpc_mjx.evaluation.plots import save_figure

    geometry = plant.task.obstacles
    ego, margin = geometry.ego_radius, geometry.safety_margin
    fig = plt.figure(figsize=(10, 9), constrained_layout=True)
    grid = fig.add_gridspec(3, 2, height_ratios=[2.2, 1, 1])
    ax = fig.add_subplot(grid[0, :])
    ax.plot(*scenario.path.curve.T, "k--", lw=1, label="reference path")
    for i, (ox, oy, r) in enumerate(scenario.obstacles):
        ax.add_patch(Circle((ox, oy), r, color="0.35"))
        ax.add_patch(Circle((ox, oy), r + ego, fill=False, color="r", lw=1, label="contact" if i == 0 else None))
        ax.add_patch(Circle((ox, oy), r + ego + margin, fill=False, color="r", ls=":", lw=1,
                            label="safety circle" if i == 0 else None))
    every = int(round(2.0 / plant.dt))
    for (name, traj), color in zip(trajectories.items(), plt.rcParams["axes.prop_cycle"].by_key()["color"]):
        ax.plot(*traj.states[:, :2].T, color=color, lw=1.5, label=name)
        for p in traj.states[::every, :2]:
            ax.add_patch(Circle(p, ego, fill=False, color=color, lw=0.5, alpha=0.5))
    ax.set(aspect="equal", xlabel="x [m]", ylabel="y [m]", title=f"{scenario.name}: trajectory")
    ax.legend(loc="best", fontsize=8)
    low, high = np.asarray(plant.u_low), np.asarray(plant.u_high)
    for col, state in enumerate((geometry.speed_state, geometry.turn_rate_state)):
        a, index = fig.add_subplot(grid[1, col]), plant.state_names.index(state)
        for name, traj in trajectories.items():
            a.plot(np.arange(len(traj.states)) * plant.dt, traj.states[:, index], label=name)
        a.set(ylabel=state, xlabel="t [s]")
    for col, label in enumerate(plant.input_names[:2]):  # the first two inputs, with their box
        a = fig.add_subplot(grid[2, col])
        for name, traj in trajectories.items():
            a.plot(np.arange(len(traj.actions)) * plant.dt, traj.actions[:, col], label=name)
        a.axhline(high[col], color="r", ls="--", lw=1)
        a.axhline(low[col], color="r", ls="--", lw=1)
        a.set(ylabel=f"input {label}", xlabel="t [s]")
    save_figure(fig, file, dpi=110)
    plt.close(fig)


COLUMNS = [("N", "horizon", "d"), ("collision runs", "collision_runs", "d"), ("collision steps", "collision_steps", "d"),
           ("min l_c [m]", "min_clearance", ".3f"), ("mean min l_c [m]", "mean_min_clearance", ".3f"),
           ("dist away [m]", "dist_away", ".4f"), ("max dist away [m]", "max_dist_away", ".3f"),
           ("pos. error away [m]", "position_error_away", ".4f"), ("effort", "effort", ".4f"),
           ("inputs in bounds", "all_inputs_in_bounds", ""), ("returned", "returned_runs", "d"),
           ("solver failures", "solver_failures", "d")]


def obstacle_markdown(result: dict, command: str | None = None) -> str:
    """The study as Markdown: one row per controller (the robot's metrics) and the figures."""
    lines = [f"## Obstacle avoidance ({result['plant']} simulated on its {result['simulated_on']} model, "
             f"{len(result['scenarios'])} scenarios, {result['n_steps']} steps, seed {result['seed']})", ""]
    if command:
        lines += [f"`{command}`", ""]
    lines += ["Collision: l_c + r_safe < 0 (the robot's disc touches the obstacle). \"dist away\": distance to "
              f"the path where the reference point clears every safety circle by {AWAY_MARGIN} m. Returned: "
              f"final distance < {RETURN_TOLERANCE} m and lag < {LAG_TOLERANCE} m.", "",
              "| controller | " + " | ".join(c[0] for c in COLUMNS) + " |",
              "| --- |" + " --- |" * len(COLUMNS)]
    for name, summary in result["summary"].items():
        runs = result["runs"][name]
        values = {**summary, "solver_failures": sum(r.get("solver_failures", 0) for r in runs)
                  if any("solver_failures" in r for r in runs) else None}
        cells = ["n/a" if values[key] is None else (f"{values[key]}/{summary['runs']}" if key in (
            "collision_runs", "returned_runs") else format(values[key], spec)) for _, key, spec in COLUMNS]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [""] + [f"![{FilePath(f).stem}]({FilePath(f).name})" for f in result["figures"]]
    return "\n".join(lines)
