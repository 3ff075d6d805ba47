"""Obstacle scenarios: a reference path with static obstacles ``[ox, oy, r]``.

Seeded straight and curved paths at the task's reference speed with obstacles placed on them at
random, or a user path CSV with an obstacle CSV. The geometry (robot disc, safety margin, speed)
and the control period are the obstacle task's (``Task.obstacles``, ``Task.dt``); without a task,
the registered ``diffdrive`` task's (:data:`DEFAULT_PLANT`).
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, replace
from pathlib import Path as FilePath

import numpy as np

from transmpc_mjx.plants import Task, resolve
from transmpc_mjx.references import Path, extend_rows, load_csv_path

DEFAULT_PLANT = "diffdrive"  # the obstacle task a study without controllers or a plant runs
N_STEPS = 250         # 25 s, 10 m of path at 0.4 m/s: room to pass two obstacles and return
MAX_OFFSET = 0.25     # obstacles lie within this of the path (m)


@dataclass(frozen=True)
class Scenario:
    """A path and its static obstacles, rows ``[ox, oy, r]`` (K may be 0)."""

    name: str
    path: Path
    obstacles: np.ndarray


def obstacle_task(task: Task | None = None) -> Task:
    """``task``, or the default plant's; refuses a task without obstacle geometry."""
    task = task or resolve(DEFAULT_PLANT).task
    if task.obstacles is None:
        raise ValueError(f"plant {task.name!r} has no obstacle task (its task is {task.kind})")
    return task


def curvature_path(name: str, kappa, n_rows: int, speed: float, dt: float) -> Path:
    """A path from x-axis heading at the origin, driven at ``speed``, with curvature ``kappa(s)``."""
    s = np.arange(n_rows) * dt * speed
    trapezoid = lambda f: np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(s))])
    phi = trapezoid(kappa(s))
    x, y = trapezoid(np.cos(phi)), trapezoid(np.sin(phi))
    rows = np.stack([x, y, phi, np.full(n_rows, speed)], axis=1)
    return Path(name=name, dt=dt, rows=rows, curve=rows[:, :2].copy())


def _random_path(rng: np.random.Generator, name: str, n_rows: int, speed: float, dt: float) -> Path:
    """Straight, or a curve: a smooth bump of curvature 0.2-0.35 1/m (either side) between 1.5 and 7 m."""
    if name.startswith("straight"):
        return curvature_path(name, np.zeros_like, n_rows, speed, dt)
    peak = rng.uniform(0.2, 0.35) * rng.choice([-1.0, 1.0])
    bump = lambda s: peak * np.where((s > 1.5) & (s < 7.0), np.sin(np.pi * (s - 1.5) / 5.5) ** 2, 0.0)
    return curvature_path(name, bump, n_rows, speed, dt)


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
                   max_offset: float = MAX_OFFSET, task: Task | None = None) -> list[Scenario]:
    """``n`` seeded scenarios, straight and curved in turn, with obstacles placed on the path.

    ``max_offset``: the largest distance of an obstacle centre from the path (m); a small one makes
    a stress set of near-symmetric obstacles, where the two ways round cost almost the same. The
    draws do not depend on it, so sets of one seed differ only in their offsets.
    """
    task = obstacle_task(task)
    if not 0 <= max_offset <= 1.0:
        raise ValueError(f"max_offset must lie in [0, 1] m (got {max_offset})")
    rng = np.random.default_rng(seed)
    speed, dt = task.obstacles.reference_speed, task.dt
    reach = n_steps * dt * speed
    # short runs still get their obstacle 2-2.5 m ahead: the path must reach it
    n_rows = max(n_rows or n_steps + 41, int(np.ceil(max(reach - 3.0, 2.5) / (speed * dt))) + 2)
    scenarios = []
    for i in range(n):
        path = _random_path(rng, f"{'straight' if i % 2 == 0 else 'curve'}-{i:03d}", n_rows, speed, dt)
        obstacles = _place_obstacles(rng, path, reach, max_offset)
        scenarios.append(Scenario(path.name, path, check_obstacles(obstacles, path.rows[0], path.name, task)))
    return scenarios


def check_obstacles(obstacles, start, source: str, task: Task | None = None) -> np.ndarray:
    """Validate obstacles ``(K, 3)`` rows ``[ox, oy, r]`` against the robot's start ``[x, y, ..]``.

    Raises ValueError naming the obstacle: wrong shape, NaN or inf, negative radius, or a start
    inside the obstacle's safety circle (clearance l_c < 0 before the robot has moved).
    """
    geometry = obstacle_task(task).obstacles
    obstacles = np.asarray(obstacles, dtype=float)
    if obstacles.ndim != 2 or obstacles.shape[1] != 3:
        raise ValueError(f"{source}: obstacles must have shape (K, 3) with rows [x, y, r], got {obstacles.shape}")
    for i, (ox, oy, r) in enumerate(obstacles):
        if not np.all(np.isfinite([ox, oy, r])):
            raise ValueError(f"{source}: obstacle {i} has NaN or infinite values: {[ox, oy, r]}")
        if r < 0:
            raise ValueError(f"{source}: obstacle {i} has a negative radius r = {r}")
        l_c = np.hypot(ox - start[0], oy - start[1]) - (geometry.ego_radius + r + geometry.safety_margin)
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


def load_scenario(path_file: str | FilePath, obstacle_file: str | FilePath, n_rows: int = N_STEPS + 41,
                  task: Task | None = None) -> Scenario:
    """A user scenario: a path CSV (``t,x,y[,phi][,v]``, see ``references``) and an obstacle CSV."""
    task = obstacle_task(task)
    path = load_csv_path(path_file, task.dt)
    path = replace(path, rows=extend_rows(path.rows, max(n_rows, len(path)), task.dt))
    return Scenario(path.name, path, check_obstacles(load_obstacles(obstacle_file), path.rows[0], str(obstacle_file),
                                                     task))
