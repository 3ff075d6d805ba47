"""Obstacle-avoidance study of the differential-drive robot (paper Sec. VI, Fig. 9).

A :class:`Scenario` is a reference path at 0.4 m/s with static obstacles ``[ox, oy, r]``: seeded
straight and curved paths with obstacles placed on them at random, or a user path CSV with an
obstacle CSV. The policy state holds one obstacle (``plants.diffdrive``), so the simulation runs a
*world* plant whose state holds the robot (on the analytic model, its MJX twin or its MuJoCo
contact twin) and every obstacle and whose observation is the policy state of the obstacle of
least clearance. Learned policies run all scenarios in one compiled, vmapped scan (step by step
on a contact twin, which steps on the host); step-wise controllers (IPOPT) run scenario by
scenario. ``run_obstacle_study`` is the entry point; it returns (and writes) the
metrics and draws Fig. 9-kind plots.
"""
from __future__ import annotations

import csv
import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path as FilePath

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from transmpc_mjx.closed_loop import Trajectory, distance_to_curve, simulate_policy_batch
from transmpc_mjx.controller import Controller
from transmpc_mjx.evaluation.closed_loop_study import lenient, run_one
from transmpc_mjx.mpc import IpoptMPC
from transmpc_mjx.plants import Plant, get_plant
from transmpc_mjx.plants.diffdrive import NO_OBSTACLE, R_EGO, R_SAFE, REFERENCE_SPEED, T, with_obstacle
from transmpc_mjx.references import Path, extend_rows, load_csv_path

N_STEPS = 250         # 25 s, 10 m of path at 0.4 m/s: room to pass two obstacles and return
AWAY_MARGIN = 1.0     # tracking is scored where the reference point clears every safety circle by this (m)
RETURN_TOLERANCE = 0.1  # returned to the path: final distance to it below this (m) ..
LAG_TOLERANCE = 0.5     # .. and caught up with the reference point (so every obstacle was passed)


@dataclass(frozen=True)
class Scenario:
    """A path and its static obstacles, rows ``[ox, oy, r]`` (K may be 0)."""

    name: str
    path: Path
    obstacles: np.ndarray


# --------------------------------------------------------------------------- scenarios
def curvature_path(name: str, kappa, n_rows: int, speed: float = REFERENCE_SPEED, dt: float = T) -> Path:
    """A path from x-axis heading at the origin, driven at ``speed``, with curvature ``kappa(s)``."""
    s = np.arange(n_rows) * dt * speed
    trapezoid = lambda f: np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(s))])
    phi = trapezoid(kappa(s))
    x, y = trapezoid(np.cos(phi)), trapezoid(np.sin(phi))
    rows = np.stack([x, y, phi, np.full(n_rows, speed)], axis=1)
    return Path(name=name, dt=dt, rows=rows, curve=rows[:, :2].copy())


def _random_path(rng: np.random.Generator, name: str, n_rows: int) -> Path:
    """Straight, or a curve: a smooth bump of curvature 0.2-0.35 1/m (either side) between 1.5 and 7 m."""
    if name.startswith("straight"):
        return curvature_path(name, np.zeros_like, n_rows)
    peak = rng.uniform(0.2, 0.35) * rng.choice([-1.0, 1.0])
    bump = lambda s: peak * np.where((s > 1.5) & (s < 7.0), np.sin(np.pi * (s - 1.5) / 5.5) ** 2, 0.0)
    return curvature_path(name, bump, n_rows)


MAX_OFFSET = 0.25     # obstacles lie within this of the path (m)


def _place_obstacles(rng: np.random.Generator, path: Path, reach: float, max_offset: float) -> np.ndarray:
    """One or two obstacles on the path: at arc length 2 m .. reach - 3 m (3 m apart; at least a
    0.5 m window for short runs), within ``max_offset`` of it, radius 0.15-0.4 m."""
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path.rows[:, :2], axis=0).T))])
    low, high = 2.0, max(reach - 3.0, 2.5)
    count = rng.integers(1, 3) if high - low >= 3.0 else 1
    while True:
        s = np.sort(rng.uniform(low, high, count))
        if count == 1 or np.all(np.diff(s) >= 3.0):
            break
    rows = path.rows[np.searchsorted(arc, s)]
    offset = rng.uniform(-max_offset, max_offset, count)
    normal = np.stack([-np.sin(rows[:, 2]), np.cos(rows[:, 2])], axis=1)
    return np.column_stack([rows[:, :2] + offset[:, None] * normal, rng.uniform(0.15, 0.4, count)])


def make_scenarios(n: int, seed: int = 0, n_steps: int = N_STEPS, n_rows: int | None = None,
                   max_offset: float = MAX_OFFSET) -> list[Scenario]:
    """``n`` seeded scenarios, straight and curved in turn, with obstacles placed on the path.

    ``max_offset``: the largest distance of an obstacle centre from the path (m); a small one makes
    a stress set of near-symmetric obstacles, where the two ways round cost almost the same. The
    draws do not depend on it, so sets of one seed differ only in their offsets.
    """
    if not 0 <= max_offset <= 1.0:
        raise ValueError(f"max_offset must lie in [0, 1] m (got {max_offset})")
    rng = np.random.default_rng(seed)
    reach = n_steps * T * REFERENCE_SPEED
    # short runs still get their obstacle 2-2.5 m ahead: the path must reach it
    n_rows = max(n_rows or n_steps + 41, int(np.ceil(max(reach - 3.0, 2.5) / (REFERENCE_SPEED * T))) + 2)
    scenarios = []
    for i in range(n):
        path = _random_path(rng, f"{'straight' if i % 2 == 0 else 'curve'}-{i:03d}", n_rows)
        obstacles = _place_obstacles(rng, path, reach, max_offset)
        scenarios.append(Scenario(path.name, path, check_obstacles(obstacles, path.rows[0], path.name)))
    return scenarios


def check_obstacles(obstacles, start, source: str) -> np.ndarray:
    """Validate obstacles ``(K, 3)`` rows ``[ox, oy, r]`` against the robot's start ``[x, y, ..]``.

    Raises ValueError naming the obstacle: wrong shape, NaN or inf, negative radius, or a start
    inside the obstacle's safety circle (clearance l_c < 0 before the robot has moved).
    """
    obstacles = np.asarray(obstacles, dtype=float)
    if obstacles.ndim != 2 or obstacles.shape[1] != 3:
        raise ValueError(f"{source}: obstacles must have shape (K, 3) with rows [x, y, r], got {obstacles.shape}")
    for i, (ox, oy, r) in enumerate(obstacles):
        if not np.all(np.isfinite([ox, oy, r])):
            raise ValueError(f"{source}: obstacle {i} has NaN or infinite values: {[ox, oy, r]}")
        if r < 0:
            raise ValueError(f"{source}: obstacle {i} has a negative radius r = {r}")
        l_c = np.hypot(ox - start[0], oy - start[1]) - (R_EGO + r + R_SAFE)
        if l_c < 0:
            raise ValueError(f"{source}: obstacle {i} at ({ox}, {oy}) with r = {r} overlaps the start "
                             f"({start[0]:.3f}, {start[1]:.3f}): clearance l_c = {l_c:.3f} m < 0")
    return obstacles


def load_obstacles(file: str | FilePath) -> np.ndarray:
    """Read an obstacle CSV with header exactly ``x,y,r`` (one obstacle per row, metres)."""
    file = FilePath(file)
    if not file.is_file():
        raise ValueError(f"obstacle file {file} does not exist")
    with file.open(newline="") as fh:
        reader = csv.reader(fh)
        header = [h.strip() for h in next(reader, [])]
        if header != ["x", "y", "r"]:
            raise ValueError(f"obstacle file {file}: header must be x,y,r, got {','.join(header) or 'nothing'}")
        rows = []
        for line_no, row in enumerate(reader, start=2):
            if len(row) != 3:
                raise ValueError(f"obstacle file {file}, line {line_no}: expected 3 values x,y,r, got {len(row)}")
            try:
                rows.append([float(v) for v in row])
            except ValueError:
                raise ValueError(f"obstacle file {file}, line {line_no}: not a number in {row}") from None
    return np.asarray(rows, dtype=float).reshape(-1, 3)


def load_scenario(path_file: str | FilePath, obstacle_file: str | FilePath, n_rows: int = N_STEPS + 41) -> Scenario:
    """A user scenario: a path CSV (``t,x,y[,phi][,v]``, see ``references``) and an obstacle CSV."""
    path = load_csv_path(path_file, T)
    path = replace(path, rows=extend_rows(path.rows, max(n_rows, len(path)), T))
    return Scenario(path.name, path, check_obstacles(load_obstacles(obstacle_file), path.rows[0], str(obstacle_file)))


# --------------------------------------------------------------------------- simulation
def on_host(plant: Plant) -> bool:
    """Whether ``plant`` steps outside JAX (a MuJoCo contact twin): numpy, no jit, no vmap."""
    return plant.dynamics_kind == "contact"


def same_task(plant: Plant, simulator: Plant) -> bool:
    """Whether ``simulator`` is ``plant`` or one of its twins: the MJX and contact twins carry
    their task's ``extra`` (task name and cost options) and its time step."""
    return simulator.dt == plant.dt and all(simulator.extra.get(k) == v for k, v in plant.extra.items())


def world_plant(plant: Plant, n_obstacles: int) -> Plant:
    """``plant`` in a world of ``n_obstacles``: simulation state [s, ox_1..K, oy_1..K, r_1..K] with
    ``s`` the plant's own simulation state (analytic, MJX or contact). It observes the policy state
    of the obstacle of least clearance and moves the robot by the plant's own step; the one obstacle
    inside ``s`` only feeds the plant's observation, which this replaces, so it never matters."""
    k, xp = n_obstacles, np if on_host(plant) else jnp

    def observe(world):
        robot = plant.observe(world[:-3 * k])
        ox, oy, r = world[-3 * k:-2 * k], world[-2 * k:-k], world[-k:]
        j = xp.argmin(xp.hypot(ox - robot[0], oy - robot[1]) - r)
        return with_obstacle(robot, (ox[j], oy[j]), r[j])

    def step(world, u):
        return xp.concatenate([plant.step(world[:-3 * k], u), world[-3 * k:]])

    return replace(plant, name=f"{plant.name}-world", step=step, observe=observe)


def world_state(plant: Plant, x0, obstacles: np.ndarray, n_obstacles: int) -> np.ndarray:
    """Simulation state of ``world_plant(plant, n_obstacles)`` whose robot starts at policy state
    ``x0`` (obstacles padded with stand-ins ``NO_OBSTACLE`` m away)."""
    pad = np.tile([x0[0], x0[1] + NO_OBSTACLE, 0.0], (n_obstacles - len(obstacles), 1))
    ox, oy, r = np.concatenate([obstacles.reshape(-1, 3), pad]).T
    return np.concatenate([np.asarray(plant.embed(np.asarray(x0, float)), float), ox, oy, r])


def scenario_plant(world: Plant, plant: Plant, scenario: Scenario, n_obstacles: int) -> Plant:
    """The world plant of ``plant`` that starts (``initial_state``/``embed``) among ``scenario``'s
    obstacles, for the step-by-step ``simulate_controller``."""
    embed = lambda x: world_state(plant, x, scenario.obstacles, n_obstacles)
    return replace(world, embed=embed,
                   initial_state=lambda r0: np.asarray(world.observe(embed(plant.initial_state(r0))), float))


def _run_controller(plant, world, step_fn, controller, scenarios, tables, horizon, n_steps, k):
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


# --------------------------------------------------------------------------- metrics
def clearances(points: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """l_c of each point (n, 2) to its nearest obstacle, (n,); +inf without obstacles."""
    if len(obstacles) == 0:
        return np.full(len(points), np.inf)
    d = np.hypot(points[:, None, 0] - obstacles[None, :, 0], points[:, None, 1] - obstacles[None, :, 1])
    return (d - (R_EGO + obstacles[None, :, 2] + R_SAFE)).min(axis=1)


def obstacle_metrics(plant: Plant, scenario: Scenario, trajectory: Trajectory) -> dict:
    """Safety and tracking of one run over x_1 .. x_n (the metrics of docs/problem.md#differential-drive-robot, and diagnostics)."""
    xs, us, refs = trajectory.states[1:], trajectory.actions, trajectory.reference[1:]
    l_c = clearances(xs[:, :2], scenario.obstacles)
    collision = l_c + R_SAFE < 0
    away = clearances(refs[:, :2], scenario.obstacles) > AWAY_MARGIN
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
        "max_abs_v": float(np.abs(xs[:, 3]).max()), "max_abs_w": float(np.abs(xs[:, 4]).max()),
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


# --------------------------------------------------------------------------- plots
def plot_scenario(plant: Plant, scenario: Scenario, trajectories: dict[str, Trajectory], file) -> None:
    """Fig. 9 kind: (a) path, obstacles with contact and safety circles, driven trajectories with
    the robot's footprint every 2 s; (b-c) v and w, and their increments against the bounds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from transmpc_mjx.evaluation.plots import save_figure

    fig = plt.figure(figsize=(10, 9), constrained_layout=True)
    grid = fig.add_gridspec(3, 2, height_ratios=[2.2, 1, 1])
    ax = fig.add_subplot(grid[0, :])
    ax.plot(*scenario.path.curve.T, "k--", lw=1, label="reference path")
    for i, (ox, oy, r) in enumerate(scenario.obstacles):
        ax.add_patch(Circle((ox, oy), r, color="0.35"))
        ax.add_patch(Circle((ox, oy), r + R_EGO, fill=False, color="r", lw=1, label="contact" if i == 0 else None))
        ax.add_patch(Circle((ox, oy), r + R_EGO + R_SAFE, fill=False, color="r", ls=":", lw=1,
                            label="safety circle" if i == 0 else None))
    every = int(round(2.0 / plant.dt))
    for (name, traj), color in zip(trajectories.items(), plt.rcParams["axes.prop_cycle"].by_key()["color"]):
        ax.plot(*traj.states[:, :2].T, color=color, lw=1.5, label=name)
        for p in traj.states[::every, :2]:
            ax.add_patch(Circle(p, R_EGO, fill=False, color=color, lw=0.5, alpha=0.5))
    ax.set(aspect="equal", xlabel="x [m]", ylabel="y [m]", title=f"{scenario.name}: trajectory")
    ax.legend(loc="best", fontsize=8)
    bounds = np.asarray(plant.u_high)
    panels = [(1, 0, 3, "v [m/s]"), (1, 1, 4, "w [rad/s]")]
    for row, col, index, label in panels:
        a = fig.add_subplot(grid[row, col])
        for name, traj in trajectories.items():
            a.plot(np.arange(len(traj.states)) * plant.dt, traj.states[:, index], label=name)
        a.set(ylabel=label, xlabel="t [s]")
    for col, label in enumerate(["dv per step [m/s]", "dw per step [rad/s]"]):
        a = fig.add_subplot(grid[2, col])
        for name, traj in trajectories.items():
            a.plot(np.arange(len(traj.actions)) * plant.dt, traj.actions[:, col], label=name)
        a.axhline(bounds[col], color="r", ls="--", lw=1)
        a.axhline(-bounds[col], color="r", ls="--", lw=1)
        a.set(ylabel=label, xlabel="t [s]")
    save_figure(fig, file, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- the study
def study_plant(controllers: dict, plant: Plant | str | None = None) -> Plant:
    """The analytic plant a study simulates: ``plant``, else the (analytic model of the) learned
    controllers' variant, else ``diffdrive``. Every controller that carries a plant (learned ones,
    IPOPT) must be of this variant, so all are judged, and IPOPT plans, with the same cost."""
    names = {c.plant.name for c in controllers.values() if hasattr(c, "plant")}
    if isinstance(plant, str) or plant is None:
        name = plant or next((c.plant.name for c in controllers.values() if isinstance(c, Controller)),
                             next(iter(names), "diffdrive"))
        plant = get_plant(name)
    if plant.extra.get("task") != "obstacle_avoidance":
        raise ValueError(f"plant {plant.name!r} has no obstacle task (use diffdrive or diffdrive-smooth)")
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
        its MJX twin ``get_plant(name, "mjx")``, or a contact twin of ``plants.contact``, on which
        learned controllers too run step by step).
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
    scenarios = scenarios or make_scenarios(n_scenarios, seed, n_steps, n_rows)
    k = max(1, max(len(sc.obstacles) for sc in scenarios))
    simulator = simulator or plant
    if not same_task(plant, simulator):
        raise ValueError(f"simulator {simulator.name!r} is not a twin of {plant.name!r}: the tasks differ")
    world = world_plant(simulator, k)
    step_fn = world.step if on_host(simulator) else jax.jit(world.step)
    tables = np.stack([plant.reference_from_path(sc.path, n_rows) for sc in scenarios])
    result = {"plant": plant.name, "simulated_on": simulator.dynamics_kind,
              "scenarios": [{"name": sc.name, "obstacles": sc.obstacles.tolist()} for sc in scenarios],
              "n_steps": n_steps, "seed": seed, "summary": {}, "runs": {}, "figures": []}
    trajectories = {}
    for name, controller in controllers.items():
        runs, extras = _run_controller(simulator, world, step_fn, controller, scenarios, tables, horizons[name],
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
        (out_dir / "obstacles.json").write_text(json.dumps(result, indent=1))
    if keep_trajectories:
        result["trajectories"] = trajectories
    return result


# --------------------------------------------------------------------------- report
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
