"""Reference paths: the benchmark paths, the validation paths, user CSV paths, and the training family.

A :class:`Path` is a time-parameterised reference sampled at the control period: rows
``[x, y, phi, v]`` at ``t = k T``. Users write such tables in two ways, and both appear here:

- *graph paths* ``x = v t, y = f(x)`` (the benchmark paths ``sine`` and ``dlc``): on a curve the
  rows are ``v sqrt(1 + f'^2) T`` apart, so the reference point runs ahead of its own speed
  column ``v``;
- *arc-length paths*, integrated from a speed and a curvature profile: rows exactly ``v T``
  apart, or, when a planner's speed profile is not the path's, a speed column that disagrees
  with the spacing in either direction.

The benchmark paths (:data:`BUILTIN_PATHS`) are evaluation data only. The validation paths
(:data:`VALIDATION_PATHS`) are other geometries of both parametrisations on which training logs
its closed-loop cost and by which runs are chosen. Training draws from :class:`ReferenceFamily`
(:func:`sample_training_path`).
"""
from __future__ import annotations

import csv
import dataclasses
from dataclasses import dataclass
from pathlib import Path as FilePath

import jax
import jax.numpy as jnp
import numpy as np

BUILTIN_PATHS = ("sine", "dlc")
VALIDATION_PATHS = ("arc", "s-curve", "lane-change", "speed-ramp", "plan-mismatch")


@dataclass(frozen=True)
class Path:
    """A reference sampled every ``dt`` seconds; ``rows[k] = [x, y, phi, v]`` at ``t = k dt``.

    ``curve`` is a dense polyline of the geometric path, used for the distance-to-path metric.
    """

    name: str
    dt: float
    rows: np.ndarray
    curve: np.ndarray

    def __len__(self) -> int:
        return len(self.rows)


def _sine_y(x):
    return 1.5 * np.sin(2 * np.pi * x / 50.0), 1.5 * 2 * np.pi / 50.0 * np.cos(2 * np.pi * x / 50.0)


def _dlc_y(x):
    x = np.asarray(x, dtype=float)
    y = np.zeros_like(x)
    dy = np.zeros_like(x)
    up = (x >= 25) & (x < 45)
    y[up] = 1.75 * (1 - np.cos(np.pi * (x[up] - 25) / 20))
    dy[up] = 1.75 * np.pi / 20 * np.sin(np.pi * (x[up] - 25) / 20)
    hold = (x >= 45) & (x < 70)
    y[hold] = 3.5
    down = (x >= 70) & (x < 90)
    y[down] = 1.75 * (1 + np.cos(np.pi * (x[down] - 70) / 20))
    dy[down] = -1.75 * np.pi / 20 * np.sin(np.pi * (x[down] - 70) / 20)
    return y, dy


_LATERAL_PROFILES = {"sine": _sine_y, "dlc": _dlc_y}


def builtin_rows(name: str, t, speed: float = 5.0) -> np.ndarray:
    """Rows ``[x, y, phi, v]`` of the benchmark path ``name`` at times ``t`` (1-D, any instants)."""
    if name not in _LATERAL_PROFILES:
        raise ValueError(f"unknown path {name!r}; built-in paths are {BUILTIN_PATHS} or a CSV file")
    x = speed * np.asarray(t, dtype=float)
    y, dy = _LATERAL_PROFILES[name](x)
    return np.stack([x, y, np.arctan(dy), np.full_like(x, speed)], axis=1)


def builtin_path(name: str, n_rows: int, dt: float = 0.1, speed: float = 5.0) -> Path:
    """The named path ``name`` with ``n_rows`` samples from t = 0: a benchmark path (``sine``,
    ``dlc``, at ``speed``) or a validation path (:data:`VALIDATION_PATHS`, at its own speeds)."""
    if name in _VALIDATION_BUILDERS:
        return _VALIDATION_BUILDERS[name](n_rows, dt)
    rows = builtin_rows(name, np.arange(n_rows) * dt, speed)
    profile, x = _LATERAL_PROFILES[name], rows[:, 0]
    dense_x = np.linspace(x[0] - 1.0, x[-1] + 1.0, 20 * n_rows)
    curve = np.stack([dense_x, profile(dense_x)[0]], axis=1)
    return Path(name=name, dt=dt, rows=rows, curve=curve)


def load_csv_path(file: str | FilePath, dt: float = 0.1) -> Path:
    """Read a user path CSV with header ``t,x,y[,phi][,v]`` and resample it every ``dt``.

    Without ``phi`` the heading is the unwrapped tangent; without ``v`` the speed comes from the
    spacing. Rejects missing columns, non-monotone time, NaN and fewer than two rows.
    """
    file = FilePath(file)
    if not file.is_file():
        raise ValueError(f"path file {file} does not exist")
    with file.open(newline="") as fh:
        reader = csv.DictReader(fh)
        header = [h.strip() for h in (reader.fieldnames or [])]
        reader.fieldnames = header
        missing = [c for c in ("t", "x", "y") if c not in header]
        if missing:
            raise ValueError(f"path file {file}: missing column(s) {missing}; header must be t,x,y[,phi][,v]")
        columns = {c: [] for c in ("t", "x", "y", "phi", "v") if c in header}
        for line_no, row in enumerate(reader, start=2):
            for c in columns:
                value = (row.get(c) or "").strip()
                try:
                    columns[c].append(float(value))
                except ValueError:
                    raise ValueError(f"path file {file}, line {line_no}: column {c!r} is not a number: {value!r}") from None
    data = {c: np.asarray(v, dtype=float) for c, v in columns.items()}
    n = len(data["t"])
    if n < 2:
        raise ValueError(f"path file {file}: needs at least two rows, found {n}")
    for c, v in data.items():
        if not np.all(np.isfinite(v)):
            bad = int(np.argmax(~np.isfinite(v))) + 2
            raise ValueError(f"path file {file}, line {bad}: column {c!r} is NaN or infinite")
    if np.any(np.diff(data["t"]) <= 0):
        bad = int(np.argmax(np.diff(data["t"]) <= 0)) + 3
        raise ValueError(f"path file {file}, line {bad}: time t must increase strictly")
    t_new = np.arange(data["t"][0], data["t"][-1] + 1e-9, dt)
    x = np.interp(t_new, data["t"], data["x"])
    y = np.interp(t_new, data["t"], data["y"])
    order = 2 if n > 2 else 1
    dx = np.gradient(data["x"], data["t"], edge_order=order)
    dy = np.gradient(data["y"], data["t"], edge_order=order)
    phi = np.unwrap(data["phi"]) if "phi" in data else np.unwrap(np.arctan2(dy, dx))
    v = data["v"] if "v" in data else np.hypot(dx, dy)
    phi, v = np.interp(t_new, data["t"], phi), np.interp(t_new, data["t"], v)
    rows = np.stack([x, y, phi, v], axis=1)
    if len(rows) < 2:
        raise ValueError(f"path file {file}: spans less than one control period ({dt} s)")
    curve = np.stack([data["x"], data["y"]], axis=1)
    return Path(name=file.stem, dt=dt, rows=rows, curve=curve)


def extend_rows(rows: np.ndarray, n_rows: int, dt: float) -> np.ndarray:
    """Extend a reference table to ``n_rows`` by driving straight on at its last heading and speed,
    so a controller near the end of a path still sees a full horizon."""
    rows = np.asarray(rows, dtype=float)
    if len(rows) >= n_rows:
        return rows[:n_rows]
    extra = np.arange(1, n_rows - len(rows) + 1) * dt
    x, y, phi, v = rows[-1]
    tail = np.stack([x + v * extra * np.cos(phi), y + v * extra * np.sin(phi),
                     np.full_like(extra, phi), np.full_like(extra, v)], axis=1)
    return np.concatenate([rows, tail], axis=0)


def resolve_path(spec: str, n_rows: int, dt: float = 0.1) -> Path:
    """A named path or a CSV file, as a :class:`Path` of at least ``n_rows`` rows."""
    if spec in BUILTIN_PATHS + VALIDATION_PATHS:
        return builtin_path(spec, n_rows, dt)
    if spec.endswith(".csv") or FilePath(spec).exists():
        path = load_csv_path(spec, dt)
        return Path(name=path.name, dt=dt, rows=extend_rows(path.rows, max(n_rows, len(path)), dt), curve=path.curve)
    raise ValueError(f"unknown path {spec!r}: use one of {BUILTIN_PATHS + VALIDATION_PATHS} or a CSV file "
                     "with header t,x,y[,phi][,v]")


# --------------------------------------------------------------------------- validation paths
def _smooth_step_np(z):
    z = np.clip(z, 0.0, 1.0)
    return z * z * (3 - 2 * z)


def _cumulative_trapezoid(values, step):
    return np.concatenate([[0.0], np.cumsum(0.5 * (values[1:] + values[:-1]) * step)])


def arc_length_path(name: str, n_rows: int, dt: float, speed, curvature, speed_column=None,
                    substeps: int = 20) -> Path:
    """A path driven at ``speed(t)`` along ``curvature(s)`` (arc length s), sampled every ``dt``.

    Rows are ``speed * dt`` apart; their speed column is ``speed_column(t)`` (default ``speed``),
    so a planner's speed profile that is not the path's can be written. Integrated on a grid
    ``substeps`` times finer than ``dt``, which is also the curve of the distance metric.
    """
    t = np.arange((n_rows - 1) * substeps + 1) * (dt / substeps)
    v = speed(t)
    s = _cumulative_trapezoid(v, dt / substeps)
    phi = _cumulative_trapezoid(curvature(s) * v, dt / substeps)
    x = _cumulative_trapezoid(v * np.cos(phi), dt / substeps)
    y = _cumulative_trapezoid(v * np.sin(phi), dt / substeps)
    coarse = slice(None, None, substeps)
    v_column = (speed_column or speed)(t[coarse])
    rows = np.stack([x[coarse], y[coarse], phi[coarse], v_column], axis=1)
    return Path(name=name, dt=dt, rows=rows, curve=np.stack([x, y], axis=1))


def graph_path(name: str, n_rows: int, dt: float, speed: float, lateral) -> Path:
    """A graph path ``x = speed t, y = lateral(x)`` (``lateral`` returns y and dy/dx), like the
    benchmark paths: on curves the rows run ahead of the speed column."""
    x = speed * np.arange(n_rows) * dt
    y, dy = lateral(x)
    dense_x = np.linspace(x[0] - 1.0, x[-1] + 1.0, 20 * n_rows)
    return Path(name=name, dt=dt, rows=np.stack([x, y, np.arctan(dy), np.full_like(x, speed)], axis=1),
                curve=np.stack([dense_x, lateral(dense_x)[0]], axis=1))


def _lane_change(x, start=20.0, span=25.0, height=3.5):
    z = np.clip((x - start) / span, 0.0, 1.0)
    inside = (x >= start) & (x < start + span)
    return 0.5 * height * (1 - np.cos(np.pi * z)), np.where(inside, 0.5 * height * np.pi / span * np.sin(np.pi * z), 0.0)


# Geometries and speeds unlike the benchmark paths, both parametrisations, rows agreeing with
# the speed column, running ahead of it, and a planner's speed that is first below, then above it.
_VALIDATION_BUILDERS = {
    "arc": lambda n, dt: arc_length_path(
        "arc", n, dt, speed=lambda t: np.full_like(t, 5.0),
        curvature=lambda s: _smooth_step_np((s - 15.0) / 10.0) / 25.0),
    "s-curve": lambda n, dt: graph_path(
        "s-curve", n, dt, 6.0,
        lambda x: (2.0 * np.sin(2 * np.pi * x / 40.0), 2.0 * 2 * np.pi / 40.0 * np.cos(2 * np.pi * x / 40.0))),
    "lane-change": lambda n, dt: graph_path("lane-change", n, dt, 7.0, _lane_change),
    "speed-ramp": lambda n, dt: arc_length_path(
        "speed-ramp", n, dt, speed=lambda t: 4.0 + 3.0 * _smooth_step_np((t - 4.0) / 6.0),
        curvature=lambda s: 0.04 * np.sin(2 * np.pi * s / 60.0)),
    "plan-mismatch": lambda n, dt: arc_length_path(
        "plan-mismatch", n, dt, speed=lambda t: np.full_like(t, 5.5),
        curvature=lambda s: 0.03 * np.sin(2 * np.pi * s / 50.0),
        speed_column=lambda t: 5.0 + _smooth_step_np((t - 8.0) / 3.0)),
}


# --------------------------------------------------------------------------- training family
def _smoothstep(z):
    z = jnp.clip(z, 0.0, 1.0)
    return z * z * (3 - 2 * z)


def _random_speed(keys, length: int, dt: float, speed_range):
    """A speed profile that ramps once (half the time) between two draws in ``speed_range``."""
    u = lambda k, lo, hi: jax.random.uniform(k, (), minval=lo, maxval=hi)
    t = jnp.arange(length) * dt
    v0 = u(keys[0], *speed_range)
    v1 = jnp.where(jax.random.bernoulli(keys[1], 0.5), u(keys[2], *speed_range), v0)
    return v0 + (v1 - v0) * _smoothstep((t - u(keys[3], 0.0, length * dt)) / u(keys[4], 2.0, 6.0))


def sample_curvature_path(key, length: int, dt: float, speed_range=(3.0, 8.0), max_curvature=0.12):
    """A random reference of ``length`` rows ``[x, y, phi, v]`` from a curvature profile.

    The curvature along the arc length is a random mixture of a sine (amplitude 0-2.5 m laterally,
    wavelength 25-120 m), two smooth lane changes (+-4.5 m over 12-40 m), and a constant arc
    (|kappa| <= 0.08 1/m); the speed ramps once between two values in ``speed_range``. Every
    component is switched on at random, so straight roads, pure sines, double lane changes and
    arcs all appear. Integrated with the trapezoid rule, so heading and position agree.
    """
    keys = jax.random.split(key, 12)
    u = lambda k, lo, hi, shape=(): jax.random.uniform(k, shape, minval=lo, maxval=hi)
    on = jax.random.bernoulli(keys[0], 0.6, (4,)).astype(jnp.float32)

    v = _random_speed(keys[1:6], length, dt, speed_range)
    ds = v * dt
    s = jnp.concatenate([jnp.zeros(1), jnp.cumsum(0.5 * (ds[1:] + ds[:-1]))])

    wavelength = u(keys[6], 25.0, 120.0)
    k_sine = u(keys[7], 0.0, 2.5) * (2 * jnp.pi / wavelength) ** 2
    kappa = on[0] * k_sine * jnp.sin(2 * jnp.pi * s / wavelength + u(keys[8], 0, 2 * jnp.pi))
    lane = jax.random.uniform(keys[9], (2, 3))
    for i in range(2):
        height = (lane[i, 0] * 9.0 - 4.5)
        span = 12.0 + 28.0 * lane[i, 1]
        start = lane[i, 2] * jnp.maximum(s[-1] - span, 1.0)
        z = (s - start) / span
        inside = (z >= 0) & (z < 1)
        kappa += on[1 + i] * jnp.where(inside, 0.5 * height * (jnp.pi / span) ** 2 * jnp.cos(jnp.pi * z), 0.0)
    arc = jax.random.uniform(keys[10], (3,))
    arc_start, arc_len = arc[0] * s[-1], 10.0 + 60.0 * arc[1]
    in_arc = (s >= arc_start) & (s < arc_start + arc_len)
    kappa += on[3] * jnp.where(in_arc, (arc[2] * 0.16 - 0.08), 0.0)
    kappa = jnp.clip(kappa, -max_curvature, max_curvature)

    dphi = 0.5 * (kappa[1:] + kappa[:-1]) * (s[1:] - s[:-1])
    phi = jnp.concatenate([jnp.zeros(1), jnp.cumsum(dphi)])
    cx, cy = jnp.cos(phi) * v, jnp.sin(phi) * v
    x = jnp.concatenate([jnp.zeros(1), jnp.cumsum(0.5 * (cx[1:] + cx[:-1]) * dt)])
    y = jnp.concatenate([jnp.zeros(1), jnp.cumsum(0.5 * (cy[1:] + cy[:-1]) * dt)])
    return jnp.stack([x, y, phi, v], axis=1)


def sample_graph_path(key, length: int, dt: float, speed_range=(3.0, 8.0), max_curvature=0.12):
    """A random graph path ``x = integral of v dt, y = f(x)``, parameterised like the benchmark paths.

    ``f`` mixes a sine (amplitude 0-2.5 m, wavelength 25-120 m) and two lane changes (+-4.5 m
    over 12-40 m), each switched on at random and each scaled down to curvature ``max_curvature``;
    the speed column ``v`` ramps once between two values in ``speed_range``. The rows run ahead
    of ``v`` by the factor ``sqrt(1 + f'^2)``.
    """
    keys = jax.random.split(key, 10)
    u = lambda k, lo, hi, shape=(): jax.random.uniform(k, shape, minval=lo, maxval=hi)
    on = jax.random.bernoulli(keys[0], 0.7, (3,)).astype(jnp.float32)
    v = _random_speed(keys[1:6], length, dt, speed_range)
    x = jnp.concatenate([jnp.zeros(1), jnp.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])

    wavenumber = 2 * jnp.pi / u(keys[6], 25.0, 120.0)
    amplitude = jnp.minimum(u(keys[7], 0.0, 2.5), max_curvature / wavenumber**2)
    phase = 2 * jnp.pi * jax.random.uniform(keys[8])
    y = on[0] * amplitude * jnp.sin(wavenumber * x + phase)
    dy = on[0] * amplitude * wavenumber * jnp.cos(wavenumber * x + phase)
    lane = jax.random.uniform(keys[9], (2, 3))
    for i in range(2):
        span = 12.0 + 28.0 * lane[i, 1]
        height = jnp.clip(lane[i, 0] * 9.0 - 4.5, -2 * max_curvature * (span / jnp.pi) ** 2,
                          2 * max_curvature * (span / jnp.pi) ** 2)
        z = (x - lane[i, 2] * jnp.maximum(x[-1] - span, 1.0)) / span
        inside = (z >= 0) & (z < 1)
        y += on[1 + i] * 0.5 * height * (1 - jnp.cos(jnp.pi * jnp.clip(z, 0.0, 1.0)))
        dy += on[1 + i] * jnp.where(inside, 0.5 * height * jnp.pi / span * jnp.sin(jnp.pi * z), 0.0)
    return jnp.stack([x, y - y[0], jnp.arctan(dy), v], axis=1)


@dataclass(frozen=True)
class ReferenceFamily:
    """The training references: which parametrisations are drawn, how often, and how far apart.

    Every episode's reference table is one of three kinds, drawn with the given weights
    (normalised to probabilities):

    - ``arc_length``: :func:`sample_curvature_path`, rows exactly ``v T`` apart;
    - ``graph``: :func:`sample_graph_path`, rows ahead of ``v`` on curves, as in the benchmark paths;
    - ``speed_mismatch``: an arc-length geometry whose speed column is the spacing speed times
      ``1 + e``, ``e ~ U[-mismatch, mismatch]`` per episode: a planner's speed profile above or
      below the path's.

    ``speed_range`` (m/s) bounds every kind's speed profile (the speed-mismatch column lies
    within ``1 +- mismatch`` of it, and graph rows advance up to ``sqrt(1 + f'^2)`` faster);
    ``max_curvature`` (1/m) bounds each curvature component (their sums may exceed it on graph paths).
    """

    arc_length: float = 1.0
    graph: float = 1.0
    speed_mismatch: float = 1.0
    mismatch: float = 0.2
    speed_range: tuple[float, float] = (3.0, 8.0)
    max_curvature: float = 0.12

    def __post_init__(self):
        weights = (self.arc_length, self.graph, self.speed_mismatch)
        if min(weights) < 0 or sum(weights) <= 0:
            raise ValueError(f"reference family weights must be >= 0 with a positive sum, got {weights}")
        if not 0 <= self.mismatch < 1:
            raise ValueError(f"reference family mismatch must be in [0, 1), got {self.mismatch}")
        if not 0 < self.speed_range[0] <= self.speed_range[1]:
            raise ValueError(f"reference family speed_range must be 0 < low <= high, got {self.speed_range}")

    @property
    def probabilities(self) -> tuple[float, float, float]:
        weights = (self.arc_length, self.graph, self.speed_mismatch)
        return tuple(w / sum(weights) for w in weights)


KINDS = ("arc_length", "graph", "speed_mismatch")


def make_family(overrides: dict) -> ReferenceFamily:
    """A :class:`ReferenceFamily` with ``overrides`` (JSON values: lists become tuples); unknown
    keys are refused by name."""
    known = [f.name for f in dataclasses.fields(ReferenceFamily)]
    unknown = sorted(set(overrides) - set(known))
    if unknown:
        raise ValueError(f"unknown reference family key(s) {unknown}; known: {known}")
    return ReferenceFamily(**{k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()})


def sample_training_path(key, length: int, dt: float, family: ReferenceFamily = ReferenceFamily()):
    """A training reference of ``length`` rows from ``family``; returns ``(rows, kind)`` with
    ``kind`` the index of the drawn kind in :data:`KINDS`."""
    k_kind, k_arc, k_graph, k_mismatch = jax.random.split(key, 4)
    kind = jax.random.choice(k_kind, 3, p=jnp.asarray(family.probabilities))
    arc = sample_curvature_path(k_arc, length, dt, family.speed_range, family.max_curvature)
    graph = sample_graph_path(k_graph, length, dt, family.speed_range, family.max_curvature)
    planner = arc.at[:, 3].multiply(1.0 + jax.random.uniform(k_mismatch, minval=-family.mismatch,
                                                               maxval=family.mismatch))
    rows = jnp.where(kind == 0, arc, jnp.where(kind == 1, graph, planner))
    return rows, kind
