"""The vehicle (docs/problem.md#vehicle): Ge et al.'s discrete dynamic bicycle (the analytic
model, :func:`make_model`) and its path-tracking task (:func:`make_task`).

``dynamics`` and ``stage_cost`` are the single source of the model and the cost: JAX evaluates
them for training, CasADi for IPOPT. The policy sees the reference in the vehicle's own frame
(position and heading errors, speeds), so a controller trained near the origin works anywhere on
a map. The task reads x = [px, py, phi, vx, vy, w] and u = [ax, delta] at T = 0.1 s, which the
MJX and contact vehicles (``plants.mjx_robots``, ``plants.contact``) provide as well.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx import references
from transmpc_mjx.plants.base import Model, Plant, Task, compose

T = 0.1
MASS, IZ, LF, LR = 1412.0, 1536.7, 1.06, 1.85
KF, KR = -128915.5, -85943.6
U_LOW, U_HIGH = (-3.0, -0.52), (3.0, 0.52)
STATE_WEIGHTS = (0.2, 0.3, 0.2, 0.3)  # px, py, phi, vx against the reference
VY_WEIGHT, W_WEIGHT, U_WEIGHTS = 0.1, 0.1, (0.05, 0.05)
# The controllers' input domain (docs/problem.md#input-domain): positions within 100 km and
# unwrapped headings within 10^4 rad (float32 resolves 8 mm and 1 mrad there; the policy reads
# differences), speeds within 100 m/s and yaw rates within 100 rad/s.
STATE_LIMITS, REFERENCE_LIMITS = (1e5, 1e5, 1e4, 100.0, 100.0, 100.0), (1e5, 1e5, 1e4, 100.0)
STATE_NAMES, INPUT_NAMES = ("px", "py", "phi", "vx", "vy", "w"), ("ax", "delta")


def dynamics(x, u, ops):
    """x' = f(x, u): the discrete bicycle model with linear tyres."""
    px, py, phi, vx, vy, w = (x[i] for i in range(6))
    ax, delta = u[0], u[1]
    c, s = ops.cos(phi), ops.sin(phi)
    vy_next = (MASS * vx * vy + T * (LF * KF - LR * KR) * w - T * KF * delta * vx - T * MASS * vx**2 * w) / (
        MASS * vx - T * (KF + KR))
    w_next = (IZ * vx * w + T * (LF * KF - LR * KR) * vy - T * LF * KF * delta * vx) / (
        IZ * vx - T * (LF**2 * KF + LR**2 * KR))
    return ops.stack([px + T * (vx * c - vy * s), py + T * (vy * c + vx * s), phi + T * w,
                      vx + T * ax, vy_next, w_next])


COST_TERMS = ("px", "py", "phi", "vx", "vy", "w", "ax", "delta")


def stage_cost_terms(x_next, r, u) -> tuple:
    """The weighted terms of l(x_{i+1}, r_{t+i+1}, u_i), in :data:`COST_TERMS` order: the tracking
    errors of px, py, phi and vx, the damping of vy and w, and the two inputs."""
    tracking = tuple(wt * (x_next[i] - r[i]) ** 2 for i, wt in enumerate(STATE_WEIGHTS))
    return (*tracking, VY_WEIGHT * x_next[4] ** 2, W_WEIGHT * x_next[5] ** 2,
            U_WEIGHTS[0] * u[0] ** 2, U_WEIGHTS[1] * u[1] ** 2)


def stage_cost(x_next, r, u, ops):
    """l(x_{i+1}, r_{t+i+1}, u_i), the sum of :func:`stage_cost_terms` (``ops`` unused: the cost is
    polynomial)."""
    del ops
    return sum(stage_cost_terms(x_next, r, u))


STATE_FEATURE_SCALE, STATE_FEATURE_OFFSET = np.array([5.0, 0.5, 0.5]), np.array([1.0, 0.0, 0.0])
REFERENCE_FEATURE_SCALE = np.array([10.0, 2.0, 0.5, 2.0, 5.0])
REFERENCE_FEATURE_OFFSET = np.array([0.0, 0.0, 0.0, 0.0, 1.0])


# cos(phi + ROTATION_PHASE) = [[cos phi, -sin phi], [sin phi, cos phi]]: world offsets to ahead/left
ROTATION_PHASE = np.array([[0.0, np.pi / 2], [-np.pi / 2, 0.0]])


def features(x, reference):
    """Policy inputs in the vehicle frame: state [vx, vy, w]; per token the reference position
    ahead/left of the car, the heading error, the speed error and the reference speed, each
    scaled to order one. The rotation is one cosine of a (2, 2) phase table and one matmul (in
    float32 precision, not TF32), so the exported ONNX graph spends few nodes on it; the scalings
    fold into the embedding's weights there. Rounding phi +- pi/2 costs at most half an ulp of
    phi in the sine terms (3e-6 at |phi| = 100 rad): below the heading's own float32 resolution.
    """
    rotation = jnp.cos(x[2] + jnp.asarray(ROTATION_PHASE, x.dtype))
    ahead_left = jnp.dot(reference[:, :2] - x[:2], rotation, precision=jax.lax.Precision.HIGHEST)
    errors = reference[:, 2:4] - x[2:4]  # heading and speed errors
    tokens = jnp.concatenate([ahead_left, errors, reference[:, 3:4]], axis=1)
    return (x[3:6] / STATE_FEATURE_SCALE - STATE_FEATURE_OFFSET,
            tokens / REFERENCE_FEATURE_SCALE - REFERENCE_FEATURE_OFFSET)


def initial_state(r0) -> np.ndarray:
    """Start exactly on the reference (the closed-loop metrics'): [rx, ry, rphi, rv, 0, 0]."""
    return np.array([r0[0], r0[1], r0[2], r0[3], 0.0, 0.0])


RESET_SPREAD = (1.5, 1.5, 0.4, 2.0, 0.4, 0.4)  # half-widths of the uniform reset perturbation per state


def sample_initial_state(key, table, spread: float = 1.0):
    """Training resets: a start around the first reference row, perturbed uniformly within
    ``spread`` times :data:`RESET_SPREAD` (never vx < 0.5)."""
    r0 = table[0]
    k = spread * jnp.asarray(RESET_SPREAD) * jax.random.uniform(key, (6,), minval=-1.0, maxval=1.0)
    return jnp.stack([r0[0] + k[0], r0[1] + k[1], r0[2] + k[2], jnp.maximum(r0[3] + k[3], 0.5), k[4], k[5]])


def check_state(x):
    """True while the state is finite and inside the model's validity (vx >= 0)."""
    return jnp.all(jnp.isfinite(x)) & (x[3] >= 0.0)


def reference_from_path(path: references.Path, n_rows: int) -> np.ndarray:
    """The reference table ``[rx, ry, rphi, rv]`` of a path, ``n_rows`` long."""
    return references.extend_rows(path.rows, n_rows, path.dt)


def accuracy_set(rng: np.random.Generator, n: int, n_max: int):
    """The open-loop accuracy states of docs/problem.md#metrics: vectors of ``n`` drawn from
    ``rng`` in the order t0, dpx, dpy, dphi, vx, vy, w around the ``sine`` path, and the
    reference rows r(t0 + (i+1) T), (n, n_max, 4)."""
    t0 = rng.uniform(0.0, 20.0, n)
    dpx, dpy = rng.uniform(-1.0, 1.0, n), rng.uniform(-1.0, 1.0, n)
    dphi, vx = rng.uniform(-0.3, 0.3, n), rng.uniform(3.0, 7.0, n)
    vy, w = rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n)
    r0 = references.builtin_rows("sine", t0)
    states = np.stack([r0[:, 0] + dpx, r0[:, 1] + dpy, r0[:, 2] + dphi, vx, vy, w], axis=1)
    times = t0[:, None] + T * np.arange(1, n_max + 1)[None]
    return states, references.builtin_rows("sine", times.ravel()).reshape(n, n_max, -1)


# Chosen on the validation paths (docs/results.md): resets within half of RESET_SPREAD train the
# closed loop better than the full spread (val_ratio 0.982 against 1.017, two seeds each).
DEFAULT_RESET_SPREAD = 0.5


def make_model() -> Model:
    """The analytic vehicle: :func:`dynamics` at T = 0.1 s, inputs in the box U_LOW..U_HIGH."""
    return Model(name="vehicle", kind="analytic", dt=T, state_names=STATE_NAMES, input_names=INPUT_NAMES,
                 u_low=U_LOW, u_high=U_HIGH, dynamics=dynamics, state_limits=STATE_LIMITS)


def make_task(reference_family: dict | None = None, reset_spread: float = DEFAULT_RESET_SPREAD) -> Task:
    """The vehicle's path-tracking task.

    Args:
      reference_family: overrides of :class:`transmpc_mjx.references.ReferenceFamily`, the
        training references (e.g. ``{"graph": 0.5}``).
      reset_spread: scale of the training reset perturbation (:data:`RESET_SPREAD`).
    """
    family = references.make_family(reference_family or {})
    if not reset_spread > 0:
        raise ValueError(f"reset_spread must be positive, got {reset_spread}")
    return Task(
        name="vehicle", kind="path_tracking", dt=T, state_names=STATE_NAMES, input_names=INPUT_NAMES,
        reference_names=("rx", "ry", "rphi", "rv"), input_weights=U_WEIGHTS,
        stage_cost=stage_cost, features=features, reference_from_path=reference_from_path,
        sample_training_reference=lambda key, length: references.sample_training_path(key, length, T, family)[0],
        sample_initial_state=lambda key, table: sample_initial_state(key, table, reset_spread),
        initial_state=initial_state, check_state=check_state,
        validation_paths=references.VALIDATION_PATHS, reference_limits=REFERENCE_LIMITS, accuracy_set=accuracy_set)


def make_vehicle(reference_family: dict | None = None, reset_spread: float = DEFAULT_RESET_SPREAD) -> Plant:
    """The analytic vehicle and its tracking task (options: :func:`make_task`)."""
    return compose(make_model(), make_task(reference_family, reset_spread))
