"""The differential-drive robot (docs/problem.md#differential-drive-robot; paper Sec. VI): path tracking with one static obstacle.

Policy state ``x = [px, py, phi, v, w, ox-px, oy-py, r_obs]``: the robot, the obstacle centre
relative to it, and the obstacle radius. The obstacle is static in the world and part of the
state: ``dynamics`` moves its relative position by the robot's own displacement, so an N-step
rollout tells the policy (and IPOPT) where the obstacle will be relative to the robot over the
horizon, with no change to the training loop. A task without an obstacle places it
``NO_OBSTACLE`` m away, where the penalty is exactly zero.

The radius is the 8th, static component (the paper's state has 7): obstacle sizes vary in training and
evaluation, and the cost and the policy must know the size at hand. The dynamics carry it
unchanged; with a single obstacle size it is a constant and the paper's 7-dimensional state remains.

The task is symmetric under reflection (``MIRROR``); a policy built with ``mirror=True`` uses it
to commit to one side of an obstacle on the path instead of hedging between the two.

``dynamics`` and ``stage_cost`` are written once over :mod:`transmpc_mjx.ops` (JAX for training,
CasADi for IPOPT). The model (:func:`make_model`) and the task (:func:`make_task`) are apart:
the task reads x and u = [dv, dw] at T = 0.1 s and never calls the dynamics, so it runs on the MJX
and contact robots (``plants.mjx_robots``, ``plants.contact``) as on the kinematic model.

Two registered tasks (``VARIANTS``) on the same model, with different costs:

* ``diffdrive``: the intrusion-only hinge ``w_c min(l_c, 0)^2``. Known limit: at 0.4 m/s an
  N = 20 horizon looks 0.8 m ahead, less than the 0.7-1 m pass distance, and the hinge has no
  gradient outside the safety circle, so even IPOPT stops in front of an obstacle on the path (on
  20 seeded scenarios at N = 20: 3 collision runs, 1 return to the path).
* ``diffdrive-smooth``: the smooth variant: ``min(l_c, 0)`` becomes
  ``0.5 (l_c - sqrt(l_c^2 + 4 beta^2))`` with beta = 0.3 m, which matches the hinge deep inside and
  decays as ``-beta^2 / l_c`` outside, so the obstacle is felt before the safety circle; the
  heading weight drops from 0.5 to 0.05 so that turning away from the path to pass is cheap. On
  the same 20 scenarios IPOPT had 0 collision runs and 13 returns. The obstacle controller is
  trained on this variant.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx import references
from transmpc_mjx.plants.base import Mirror, Model, Obstacles, Plant, Task, beside_obstacle, compose
from transmpc_mjx.plants.vehicle import reference_from_path

F = 10.0                    # control frequency (Hz)
T = 1.0 / F
U_HIGH = (0.8 / F, 0.4 / F)  # |dv| <= 0.8/f m/s, |dw| <= 0.4/f rad/s per step
U_LOW = (-U_HIGH[0], -U_HIGH[1])
R_EGO, R_SAFE = 0.4765, 0.1  # half the rotation diameter; safety margin (m)
REFERENCE_SPEED = 0.4        # m/s (paper Sec. VI)
NO_OBSTACLE = 100.0          # distance (m) of the stand-in obstacle of an obstacle-free task
# The controllers' input domain (docs/problem.md#input-domain): positions and obstacle offsets
# within 100 km, unwrapped headings within 10^4 rad, speeds within 10 m/s and 10 rad/s, obstacle
# radii within 100 m.
STATE_LIMITS = (1e5, 1e5, 1e4, 10.0, 10.0, 1e5, 1e5, 100.0)
REFERENCE_LIMITS = (1e5, 1e5, 1e4, 10.0)
STATE_NAMES = ("px", "py", "phi", "v", "w", "ox_rel", "oy_rel", "r_obs")
INPUT_NAMES = ("dv", "dw")

# Tracking weights on [px, py, phi, v] against [rx, ry, rphi, rv]. Position is isotropic (the
# robot drives in any direction, unlike the car's x-aligned benchmark roads); heading and speed at
# half and full weight keep the robot pointed along the path without fighting the position term.
STATE_WEIGHTS = (1.0, 1.0, 0.5, 1.0)
# A light spin damping: a 1 m-radius turn at 0.4 m/s (w = 0.4) costs as much as 6 cm of position.
W_WEIGHT = 0.02
# Increments at their bound cost as much as 8 cm (dv) and 4 cm (dw) of position error: smooth
# commands that still reach the bounds when the obstacle demands it.
U_WEIGHTS = (1.0, 1.0)
# Collision weight: passing an obstacle centred on the path needs a lateral offset
# D = r_ego + r_obs + r_safe; balancing w_c (D - y)^2 against the position term y^2 leaves an
# intrusion D / (1 + w_c), about 1 cm for w_c = 100, a tenth of r_safe.
COLLISION_WEIGHT = 100.0
DISTANCE_EPS = 1e-6          # sqrt(d^2 + eps): finite gradient at zero distance (m^2)
# The hinge ("diffdrive") and its smooth variant ("diffdrive-smooth", see the module
# docstring): the collision smoothing beta (m; 0 is the hinge) and the heading weight.
VARIANTS = {"diffdrive": {"smoothing": 0.0, "heading_weight": STATE_WEIGHTS[2]},
            "diffdrive-smooth": {"smoothing": 0.3, "heading_weight": 0.05}}


def dynamics(x, u, ops):
    """x' = f(x, u): the kinematic model; the obstacle moves by minus the robot's displacement."""
    px, py, phi, v, w, ox, oy, r_obs = (x[i] for i in range(8))
    dx, dy = v * ops.cos(phi) / F, v * ops.sin(phi) / F
    return ops.stack([px + dx, py + dy, phi + w / F, v + u[0], w + u[1], ox - dx, oy - dy, r_obs])


def clearance(x, ops):
    """Collision proximity l_c = ||o - p|| - (r_ego + r_obs + r_safe), with a smoothed norm."""
    return ops.sqrt(x[5] ** 2 + x[6] ** 2 + DISTANCE_EPS) - (R_EGO + x[7] + R_SAFE)


def collision_cost(x, ops, smoothing: float = 0.0):
    """w_c min(l_c, 0)^2: zero when clear, quadratic in the intrusion into the safety circle; with
    ``smoothing`` beta > 0 the smooth variant 0.5 (l_c - sqrt(l_c^2 + 4 beta^2)) replaces min(l_c, 0)."""
    l_c = clearance(x, ops)
    intrusion = ops.fmin(l_c, 0.0) if smoothing == 0 else 0.5 * (l_c - ops.sqrt(l_c**2 + 4 * smoothing**2))
    return COLLISION_WEIGHT * intrusion**2


def make_stage_cost(smoothing: float = 0.0, heading_weight: float = STATE_WEIGHTS[2]):
    """l(x_{i+1}, r_{t+i+1}, u_i) = l_track + collision term, for one variant."""
    weights = (STATE_WEIGHTS[0], STATE_WEIGHTS[1], heading_weight, STATE_WEIGHTS[3])

    def stage_cost(x_next, r, u, ops):
        tracking = sum(wt * (x_next[i] - r[i]) ** 2 for i, wt in enumerate(weights))
        return (tracking + W_WEIGHT * x_next[4] ** 2 + U_WEIGHTS[0] * u[0] ** 2 + U_WEIGHTS[1] * u[1] ** 2
                + collision_cost(x_next, ops, smoothing))
    return stage_cost


stage_cost = make_stage_cost()  # the hinge


def _saturate(dx, dy, scale):
    """A displacement scaled by 1/max(|d|, scale): |result| = |d|/scale up to ``scale``, then 1."""
    return jnp.stack([dx, dy]) / jnp.maximum(jnp.sqrt(dx**2 + dy**2), scale)


def features(x, reference):
    """Policy inputs in the robot's frame, scaled to order one.

    State token: speed, yaw rate, the obstacle's position ahead/left (saturating at 3 m), its
    clearance and radius. Per reference token: the reference point ahead/left, heading and speed
    errors, the reference speed, and the clearance of the reference point from the obstacle (so
    the policy sees which tokens the obstacle blocks).
    """
    px, py, phi, v, w, ox, oy, r_obs = (x[i] for i in range(8))
    c, s = jnp.cos(phi), jnp.sin(phi)
    to_frame = lambda dx, dy: (c * dx + s * dy, -s * dx + c * dy)
    obstacle = _saturate(*to_frame(ox, oy), 3.0)
    state_features = jnp.concatenate([jnp.stack([v / REFERENCE_SPEED - 1.0, w / 0.4]), obstacle,
                                      jnp.stack([jnp.clip(clearance(x, jnp), -1.0, 3.0) / 2.0, r_obs / 0.5])])
    dx, dy = reference[:, 0] - px, reference[:, 1] - py
    ahead, left = to_frame(dx, dy)
    reference_clearance = jnp.sqrt((ox - dx) ** 2 + (oy - dy) ** 2) - (R_EGO + r_obs + R_SAFE)
    reference_features = jnp.stack([ahead / 1.0, left / 0.5, (reference[:, 2] - phi) / 0.5,
                                    (reference[:, 3] - v) / REFERENCE_SPEED, reference[:, 3] / REFERENCE_SPEED - 1.0,
                                    jnp.clip(reference_clearance, -1.0, 3.0) / 2.0], axis=1)
    return state_features, reference_features


def path_side(x, reference, horizon):
    """The obstacle centre's signed distance from the path (m, left of it positive), measured at
    the reference row nearest to it among the first ``horizon``.

    This, not the obstacle's side of the robot, decides which way round is shorter, and it stays
    put while the robot turns: a side measured in the robot's frame flips with every heading
    correction near the symmetric case (docs/results.md, the mirrored policy).
    """
    centre = x[:2] + x[5:7]
    gap = centre - reference[:, :2]
    distance = jnp.where(jnp.arange(reference.shape[0]) < horizon, jnp.sum(gap**2, axis=1), jnp.inf)
    i = jnp.argmin(distance)
    return -gap[i, 0] * jnp.sin(reference[i, 2]) + gap[i, 1] * jnp.cos(reference[i, 2])


# Reflecting the world negates everything "left" and every turn; the kinematics and the cost are
# unchanged. A mirrored policy always sees the obstacle on the left of the path (or on it).
MIRROR = Mirror(side=path_side,
                state_signs=(1.0, -1.0, 1.0, -1.0, 1.0, 1.0),              # v, w, ahead, left, l_c, r
                reference_signs=(1.0, -1.0, -1.0, 1.0, 1.0, 1.0),          # ahead, left, heading, speeds, l_c
                action_signs=(1.0, -1.0))                                 # dv, dw


def initial_state(r0) -> np.ndarray:
    """Start exactly on the reference with no obstacle: [rx, ry, rphi, rv, 0, 0, NO_OBSTACLE, 0]."""
    return np.array([r0[0], r0[1], r0[2], r0[3], 0.0, 0.0, NO_OBSTACLE, 0.0])


def with_obstacle(robot, centre, radius):
    """The policy state of robot ``[px, py, phi, v, w]`` beside an obstacle (works in numpy and JAX)."""
    return beside_obstacle(robot[:5], centre, radius)


def sample_obstacle(key, table, start):
    """Training obstacle for an episode: none (20 %), on the path (45 %) or beside it (35 %).

    The centre lies at a random row of the reference ahead, offset along the path normal by up to
    0.2 m (on) or by 0.5-1.3 times the pass distance r_ego + r_obs + r_safe (beside: its safety
    circle just reaches the path or just misses it); radius U[0.1, 0.5] m. An obstacle closer
    than 0.3 m of clearance to the start is replaced by none.
    """
    k_kind, k_row, k_side, k_off, k_r = jax.random.split(key, 5)
    radius = jax.random.uniform(k_r, (), minval=0.1, maxval=0.5)
    kind = jax.random.choice(k_kind, 3, p=jnp.array([0.2, 0.45, 0.35]))
    row = table[jax.random.randint(k_row, (), 15, table.shape[0])]
    pass_distance = R_EGO + radius + R_SAFE
    unit = jax.random.uniform(k_off, (), minval=-1.0, maxval=1.0)
    side = jnp.where(jax.random.bernoulli(k_side), 1.0, -1.0)
    offset = jnp.where(kind == 1, 0.2 * unit, side * pass_distance * (0.9 + 0.4 * unit))
    centre = row[:2] + offset * jnp.stack([-jnp.sin(row[2]), jnp.cos(row[2])])
    clear = jnp.linalg.norm(centre - start[:2]) - pass_distance > 0.3
    far = start[:2] + jnp.array([0.0, NO_OBSTACLE])
    return jnp.where((kind > 0) & clear, centre, far), radius


# Half-widths of the training resets around the first reference row: px, py (m), heading (rad),
# speed (m/s), yaw rate (rad/s). Half the resets start near the path; the other half far from it,
# slow or fast and turned away, as a robot is after a long detour around an obstacle: near starts
# alone left that recovery untrained (docs/results.md, the diffdrive section).
START_SPREAD_NEAR = (0.3, 0.3, 0.3, 0.3, 0.2)
START_SPREAD_FAR = (1.0, 1.0, 1.0, 0.4, 0.5)


def sample_start(key, table, spread):
    """The robot perturbed around the first reference row by U[-1, 1] * ``spread`` (px, py, phi, v,
    w), with an obstacle along the path."""
    k_robot, k_obstacle = jax.random.split(key)
    r0 = table[0]
    k = jnp.asarray(spread) * jax.random.uniform(k_robot, (5,), minval=-1.0, maxval=1.0)
    robot = jnp.stack([r0[0] + k[0], r0[1] + k[1], r0[2] + k[2], r0[3] + k[3], k[4]])
    return with_obstacle(robot, *sample_obstacle(k_obstacle, table, robot))


def sample_initial_state(key, table):
    """Training resets: half with ``START_SPREAD_NEAR``, half with ``START_SPREAD_FAR``."""
    k_far, k_start = jax.random.split(key)
    far = jax.random.bernoulli(k_far)
    return sample_start(k_start, table, jnp.where(far, jnp.array(START_SPREAD_FAR), jnp.array(START_SPREAD_NEAR)))


def check_state(x):
    """True while the state is finite (the kinematic model holds at any speed)."""
    return jnp.all(jnp.isfinite(x))


# The car's curvature family, shrunk tenfold: speeds 0.3-0.5 m/s, arcs up to 0.8 1/m, sines of
# 2.5-12 m wavelength, lane changes of +-0.45 m over 1.2-4 m. Scaling positions and speeds
# together keeps the time parameterisation (and the headings) exact.
PATH_SCALE = 0.1


def sample_training_reference(key, length):
    rows = references.sample_curvature_path(key, length, T, speed_range=(3.0, 5.0), max_curvature=0.12)
    return rows * jnp.array([PATH_SCALE, PATH_SCALE, 1.0, PATH_SCALE])


# What the obstacle study reads of the task: the robot's disc and margin, the scenario speed.
OBSTACLES = Obstacles(ego_radius=R_EGO, safety_margin=R_SAFE, reference_speed=REFERENCE_SPEED, far=NO_OBSTACLE,
                      with_obstacle=with_obstacle)


def make_model() -> Model:
    """The kinematic robot: :func:`dynamics` at T = 0.1 s, increments in the box U_LOW..U_HIGH."""
    return Model(name="diffdrive", kind="analytic", dt=T, state_names=STATE_NAMES, input_names=INPUT_NAMES,
                 u_low=U_LOW, u_high=U_HIGH, dynamics=dynamics, state_limits=STATE_LIMITS)


def make_task(variant: str = "diffdrive") -> Task:
    """The path-tracking task with an obstacle of ``variant`` ("diffdrive": the hinge, "diffdrive-smooth")."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown diffdrive variant {variant!r}; choose from {sorted(VARIANTS)}")
    options = VARIANTS[variant]
    return Task(
        name=variant, kind="obstacle_avoidance", dt=T, state_names=STATE_NAMES, input_names=INPUT_NAMES,
        reference_names=("rx", "ry", "rphi", "rv"), input_weights=U_WEIGHTS,
        stage_cost=make_stage_cost(**options), features=features, reference_from_path=reference_from_path,
        sample_training_reference=sample_training_reference, sample_initial_state=sample_initial_state,
        initial_state=initial_state, check_state=check_state, mirror=MIRROR, reference_limits=REFERENCE_LIMITS,
        obstacles=OBSTACLES, options=dict(options))


def make_diffdrive(variant: str = "diffdrive") -> Plant:
    """The analytic plant of ``variant`` (:func:`make_task`)."""
    return compose(make_model(), make_task(variant))
