"""The task side of a spec plant: stage cost, policy features, references and resets.

Cost (docs/spec-format.md): quadratic terms on the ``[state]`` joints' positions (against the
set-point for its joints, else 0) and velocities, on the action, on the change of the carried
command; for a path, the tracked frame's errors against the reference row [rx, ry, rphi, rv]
in the reference's frame (longitudinal, lateral), the wrapped heading error, the speed error
(the frame's velocity along rphi minus rv), its lateral speed and yaw rate; and with an
obstacle, w (min(l_c, 0))^2 of the clearance l_c = |o - p| - (r_robot + r_obs + margin), or its
smooth variant 0.5 (l_c - sqrt(l_c^2 + 4 beta^2)) for ``smoothing`` beta > 0.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx import references
from transmpc_mjx.plants.base import Obstacles, beside_obstacle
from transmpc_mjx.plants.spec.model import SpecModel

FAR = 100.0          # m: the stand-in obstacle of a state without one (its cost: zero, or w beta^4 / 10^4 smoothed)
DISTANCE_EPS = 1e-6  # m^2: sqrt(d^2 + eps) keeps the clearance's gradient finite at zero distance
START_CLEARANCE = 0.3  # m: a training obstacle closer than this to the start is replaced by none


def wrap(angle):
    """An angle difference in (-pi, pi]."""
    return jnp.arctan2(jnp.sin(angle), jnp.cos(angle))


class SpecTask:
    """Cost, features and samplers of a spec, over the policy state of its :class:`SpecModel`."""

    def __init__(self, model: SpecModel):
        self.model, spec = model, model.spec
        self.spec = spec
        n = len(spec.joints)
        self.at = 6 if model.path else 0                     # first joint entry of x
        self.command_at = self.at + 2 * n
        self.obstacle_at = self.command_at + model.n_command
        target = np.zeros((n, len(spec.setpoint_joints)))     # joint i's set-point from reference entry j
        for j, name in enumerate(spec.setpoint_joints):
            target[spec.joints.index(name), j] = 1.0
        self.target = target
        self._observe = jax.jit(model.observe)  # host calls: compiled once, not dispatched op by op
        if model.path and model.base_kind == "fixed":   # the path is moved to the frame's start
            self.origin = np.asarray(self.initial_state(None)[:2])
        else:
            self.origin = np.zeros(2)

    # ----------------------------------------------------------------------------- cost
    def stage_cost(self, x_next, r, u, ops=None):
        """l(x_{i+1}, r_{t+i+1}, u_i) in JAX (``ops`` unused: a spec plant has no CasADi model)."""
        del ops
        spec, n = self.spec, len(self.spec.joints)
        q, qd = x_next[self.at: self.at + n], x_next[self.at + n: self.command_at]
        goal = jnp.asarray(self.target) @ r if spec.kind == "setpoint" else 0.0
        cost = jnp.sum(spec.position_weights * (q - goal) ** 2) + jnp.sum(spec.velocity_weights * qd**2)
        cost += jnp.sum(spec.input_weights * u**2)
        if np.any(spec.increment_weights):
            change = x_next[self.command_at + self.model.n_u: self.obstacle_at]
            cost += jnp.sum(spec.increment_weights * change**2)
        if spec.kind == "path":
            cost += self._tracking_cost(x_next, r) + self._obstacle_cost(x_next)
        return cost

    def _tracking_cost(self, x, r):
        w = self.spec.track_weights
        px, py, phi, vx, vy, omega = (x[i] for i in range(6))
        c, s = jnp.cos(r[2]), jnp.sin(r[2])
        dx, dy = px - r[0], py - r[1]
        along = jnp.cos(phi - r[2]) * vx - jnp.sin(phi - r[2]) * vy   # the frame's velocity along rphi
        return (w["longitudinal"] * (c * dx + s * dy) ** 2 + w["lateral"] * (-s * dx + c * dy) ** 2
                + w["heading"] * wrap(phi - r[2]) ** 2 + w["speed"] * (along - r[3]) ** 2
                + w["lateral_speed"] * vy**2 + w["yaw_rate"] * omega**2)

    def clearance(self, x):
        """l_c of policy state ``x``: the obstacle's distance minus the robot's, its own and the
        margin's radii."""
        o = self.spec.obstacle
        rel = x[self.obstacle_at: self.obstacle_at + 3]
        return jnp.sqrt(rel[0] ** 2 + rel[1] ** 2 + DISTANCE_EPS) - (o.robot_radius + rel[2] + o.margin)

    def obstacle_geometry(self) -> Obstacles | None:
        """What the obstacle study reads of an ``[obstacle]`` term (None without one): the robot's
        disc and margin, and scenario paths at the middle of the training family's speeds, placed."""
        o = self.spec.obstacle
        if o is None:
            return None
        speed = self.spec.path_scale * float(np.mean(self.spec.family.speed_range))
        return Obstacles(ego_radius=o.robot_radius, safety_margin=o.margin, reference_speed=speed, far=FAR,
                         with_obstacle=self.with_obstacle, speed_state="vx", turn_rate_state="w")

    @staticmethod
    def with_obstacle(robot, centre, radius):
        """Policy state ``robot`` with its obstacle replaced by the one at ``centre`` (numpy or JAX)."""
        return beside_obstacle(robot[:-3], centre, radius)

    def _obstacle_cost(self, x):
        o = self.spec.obstacle
        if o is None:
            return 0.0
        l_c = self.clearance(x)
        intrusion = jnp.minimum(l_c, 0.0) if o.smoothing == 0 else 0.5 * (l_c - jnp.sqrt(l_c**2 + 4 * o.smoothing**2))
        return o.weight * intrusion**2

    # ----------------------------------------------------------------------------- features
    def features(self, x, reference):
        """What the policy sees: joints and commands scaled; for a path, the frame's velocities
        and every reference row ahead/left of the frame, its heading and speed errors and its
        speed, scaled by ``distance_scale`` and ``speed_scale``; with an obstacle, where it is."""
        spec, n = self.spec, len(self.spec.joints)
        joints = x[self.at: self.command_at] / jnp.asarray(spec.scale)
        extra = [joints]
        if self.model.n_command:  # the held command, or the last action relative to the input box
            size = spec.command_scale if spec.action_map == "increment" else 0.5 * (spec.u_high - spec.u_low)
            extra.append(x[self.command_at: self.command_at + self.model.n_u] / jnp.asarray(size))
        if spec.kind == "setpoint":
            tracked = np.asarray([spec.joints.index(j) for j in spec.setpoint_joints])
            tracked_scale = jnp.asarray(spec.scale[tracked])
            error = (reference - x[self.at + tracked]) / tracked_scale
            return jnp.concatenate(extra), jnp.concatenate([error, reference / tracked_scale], axis=1)
        distance, speed = spec.distance_scale, spec.speed_scale
        px, py, phi, vx, vy, omega = (x[i] for i in range(6))
        c, s = jnp.cos(phi), jnp.sin(phi)
        dx, dy = reference[:, 0] - px, reference[:, 1] - py
        state = [jnp.stack([vx / speed - 1.0, vy / speed, omega / 0.5])] + extra
        tokens = [(c * dx + s * dy) / distance, (-s * dx + c * dy) / (0.2 * distance), wrap(reference[:, 2] - phi) / 0.5,
                  (reference[:, 3] - vx) / (0.4 * speed), reference[:, 3] / speed - 1.0]
        if spec.obstacle:
            rel = x[self.obstacle_at: self.obstacle_at + 3]
            ahead, left = c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]
            reach = jnp.maximum(jnp.sqrt(ahead**2 + left**2), 3.0 * distance)
            clip = lambda l_c: jnp.clip(l_c, -distance, 3.0 * distance) / (2.0 * distance)
            state.append(jnp.stack([ahead / reach, left / reach, clip(self.clearance(x)), rel[2] / (0.5 * distance)]))
            o = spec.obstacle
            gap = jnp.sqrt((rel[0] - dx) ** 2 + (rel[1] - dy) ** 2) - (o.robot_radius + rel[2] + o.margin)
            tokens.append(clip(gap))
        return jnp.concatenate(state), jnp.stack(tokens, axis=1)

    # ----------------------------------------------------------------------------- references
    def place(self, rows):
        """Library path rows [x, y, phi, v] scaled by ``scale`` (positions and speeds alike, so the
        timing and headings stay exact) and moved to ``origin`` (a fixed-base frame's start)."""
        xp = jnp if isinstance(rows, jax.Array) else np
        scale = self.spec.path_scale
        return rows * xp.asarray([scale, scale, 1.0, scale]) + xp.asarray([*self.origin, 0.0, 0.0])

    def place_path(self, path: references.Path) -> references.Path:
        """``path`` as this robot tracks it: its rows and its curve (the distance metric's) placed."""
        curve = self.place(np.c_[path.curve, np.zeros((len(path.curve), 2))])[:, :2]
        return references.Path(name=path.name, dt=path.dt, rows=self.place(np.asarray(path.rows, float)), curve=curve)

    def reference_from_path(self, path: references.Path, n_rows: int) -> np.ndarray:
        placed = self.place_path(path)
        return references.extend_rows(placed.rows, n_rows, placed.dt)

    def sample_training_reference(self, key, length):
        spec = self.spec
        if spec.kind == "setpoint":
            target = jax.random.uniform(key, (len(spec.setpoint_joints),), minval=spec.target_low, maxval=spec.target_high)
            return jnp.broadcast_to(target, (length, len(spec.setpoint_joints)))
        return self.place(references.sample_training_path(key, length, spec.control_dt, spec.family)[0])

    # ----------------------------------------------------------------------------- resets
    def sample_initial_state(self, key, table):
        """Training resets: joints and commands uniform in their ``[reset]`` boxes; a mobile base
        near the first reference row (``pose`` half-widths along, across and in heading; forward
        speed in ``speed``); an obstacle near the path."""
        spec = self.spec
        k_joints, k_command, k_pose, k_speed, k_obstacle = jax.random.split(key, 5)
        joints = jax.random.uniform(k_joints, spec.reset_low.shape, minval=spec.reset_low, maxval=spec.reset_high)
        command = self._command(jax.random.uniform(k_command, spec.command_low.shape, minval=spec.command_low,
                                                   maxval=spec.command_high))
        pose = None
        if spec.kind == "path":
            r0 = table[0]
            d = jnp.asarray(spec.reset_pose) * jax.random.uniform(k_pose, (3,), minval=-1.0, maxval=1.0)
            c, s = jnp.cos(r0[2]), jnp.sin(r0[2])
            speed = jax.random.uniform(k_speed, (), minval=spec.reset_speed[0], maxval=spec.reset_speed[1])
            zero = jnp.zeros_like(speed)
            pose = jnp.stack([r0[0] + c * d[0] - s * d[1], r0[1] + s * d[0] + c * d[1], r0[2] + d[2], speed, zero, zero])
        s0 = self.model.assemble(joints, pose, command, jnp.zeros(3))
        if spec.obstacle:
            start = self.model.pose(s0)[:2]
            s0 = self.model.assemble(joints, pose, command, self._sample_obstacle(k_obstacle, table, start))
        return self.model.observe(s0)

    def _command(self, held):
        """The carried command of a reset: ``held``, and for a last action a zero change."""
        return held if self.spec.action_map == "increment" else jnp.concatenate([held, jnp.zeros_like(held)])

    def _sample_obstacle(self, key, table, start):
        """[ox, oy, r]: with ``probability`` a disc of radius U[radius] beside a random row from
        ``first_row`` on, offset across the path by U[-max_offset, max_offset]; else (or when it
        would leave the start less than START_CLEARANCE of clearance) none."""
        o = self.spec.obstacle
        k_on, k_row, k_offset, k_radius = jax.random.split(key, 4)
        radius = jax.random.uniform(k_radius, (), minval=o.radius[0], maxval=o.radius[1])
        row = table[jax.random.randint(k_row, (), min(o.first_row, table.shape[0] - 1), table.shape[0])]
        offset = o.max_offset * jax.random.uniform(k_offset, (), minval=-1.0, maxval=1.0)
        centre = row[:2] + offset * jnp.stack([-jnp.sin(row[2]), jnp.cos(row[2])])
        clear = jnp.linalg.norm(centre - start) - (o.robot_radius + radius + o.margin) > START_CLEARANCE
        present = jax.random.bernoulli(k_on, o.probability) & clear
        return jnp.concatenate([jnp.where(present, centre, start + jnp.array([0.0, FAR])), radius[None]])

    def initial_state(self, r0) -> np.ndarray:
        """The closed-loop start: joints and commands at the centres of their ``[reset]`` boxes, a
        mobile base at rest on ``r0``, no obstacle."""
        spec = self.spec
        joints = jnp.asarray(0.5 * (spec.reset_low + spec.reset_high))
        command = self._command(jnp.asarray(0.5 * (spec.command_low + spec.command_high)))
        pose = None if r0 is None or spec.kind != "path" else jnp.asarray([r0[0], r0[1], r0[2], 0.0, 0.0, 0.0])
        s0 = self.model.assemble(joints, pose, command, jnp.zeros(3))
        if spec.obstacle:
            s0 = self.model.assemble(joints, pose, command, jnp.asarray([0.0, FAR, 0.0]).at[:2].add(self._observe(s0)[:2]))
        return np.asarray(self._observe(s0), float)
