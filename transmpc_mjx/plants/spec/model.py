"""The model side of a spec plant: the MJCF file, its simulation state, the action map and the step.

Simulation state ``s = [qpos, qvel, command, obstacle]``: MuJoCo's generalized coordinates, then
(when the spec carries one) the held command of map ``increment``, or the last action and its
change for a cost on input increments, then the static obstacle ``[ox, oy, r]`` of an obstacle
task (world frame).

Policy state ``x``: for a path, first the tracked frame's planar pose and velocity
``[px, py, phi, vx, vy, w]`` (``vx`` along the frame's heading, ``vy`` to its left), then the
positions and velocities of the ``[state]`` joints, then the carried command, then the obstacle
relative to the frame ``[ox - px, oy - py, r]``; for a set-point, the joints and the command.
The pose of a frame on a mobile base (a free joint, or slide x / slide y / hinge z) is a planar
rigid motion of the base, so ``embed`` can place the base from it; a fixed-base frame's pose is
forward kinematics of the joints (MJX), read only.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from transmpc_mjx.plants.mjx_import import mjx
from transmpc_mjx.plants.mjx_plant import Ctrl, joint_addresses, load_model, make_step
from transmpc_mjx.plants.spec.schema import PlantSpec

JOINT = mujoco.mjtJoint
POSE_NAMES = ("px", "py", "phi", "vx", "vy", "w")


def _world_heading(xmat) -> float:
    return float(np.arctan2(xmat[3], xmat[0]))  # the frame's x axis in the world plane (xmat row-major)


class SpecModel:
    """The MJCF model of a spec and the maps between its simulation and policy states."""

    def __init__(self, spec: PlantSpec):
        self.spec = spec
        try:
            self.model = model = load_model(spec.xml, timestep=spec.control_dt / spec.substeps, options=spec.solver)
        except ValueError as error:
            raise ValueError(f"plant spec {spec.file}: {error}") from None
        self.nq, self.nv = model.nq, model.nv
        qpos, dofs = self._lookup("[state] joints", joint_addresses, spec.joints)
        self.joint_qpos, self.joint_qvel = qpos.astype(int), self.nq + dofs.astype(int)
        self.ctrl = self._lookup("[actuators] names", Ctrl, spec.actuators)
        self.n_u = len(spec.actuators)
        self.n_command = (self.n_u if spec.action_map == "increment" else 2 * self.n_u) if spec.carries_command else 0
        self.command_at = self.nq + self.nv
        self.obstacle_at = self.command_at + self.n_command
        self.size = self.obstacle_at + (3 if spec.obstacle else 0)
        self.qpos0 = np.asarray(model.qpos0)
        self.path = spec.kind == "path"
        if self.path:
            self._frame(spec)
            self._base(spec)

    def _lookup(self, where, find, names):
        try:
            return find(self.model, names)
        except ValueError as error:
            raise self.spec.fail(where, str(error)) from None

    def _frame(self, spec: PlantSpec) -> None:
        kind, name = spec.frame
        count = self.model.nsite if kind == "site" else self.model.nbody
        try:
            self.frame_id = (self.model.site if kind == "site" else self.model.body)(name).id
        except KeyError:
            known = [(self.model.site if kind == "site" else self.model.body)(i).name for i in range(count)]
            raise spec.fail(f"[reference] {kind}", f"unknown {kind} {name!r}; the model has {known}") from None
        self.frame_body = int(self.model.site_bodyid[self.frame_id]) if kind == "site" else self.frame_id

    def _base(self, spec: PlantSpec) -> None:
        """Check the base joints and record the frame's pose with the base at zero (a0: the
        rotation anchor, f0: the frame's position, phi0: its heading, all in the world plane)."""
        self.base_kind = {0: "fixed", 1: "free", 3: "planar"}[len(spec.base)]
        if self.base_kind == "fixed":  # the frame's velocity is d pose / d qpos . qvel: no ball or free joints
            other = [self.model.joint(j).name for j in range(self.model.njnt) if int(self.model.jnt_type[j]) not in
                     (int(JOINT.mjJNT_SLIDE), int(JOINT.mjJNT_HINGE))]
            if other:
                raise spec.fail("[reference] base", f"a fixed-base frame needs slide and hinge joints only; the model "
                                                    f"has {other} (make a free joint the base)")
            self.mx = mjx.put_model(self.model)
            self.data0 = mjx.make_data(self.mx)
            return
        fail = lambda message: spec.fail("[reference] base", message)
        model, ids = self.model, []
        for name in spec.base:
            try:
                ids.append(model.joint(name).id)
            except KeyError:
                known = [model.joint(i).name for i in range(model.njnt)]
                raise fail(f"unknown joint {name!r}; the model has {known}") from None
        types = [int(model.jnt_type[j]) for j in ids]
        data = mujoco.MjData(model)
        data.qpos[:] = self.qpos0
        if self.base_kind == "free":
            if types != [int(JOINT.mjJNT_FREE)]:
                raise fail(f"joint {spec.base[0]!r} is not a free joint")
            adr = int(model.jnt_qposadr[ids[0]])
            if np.any(np.abs(self.qpos0[adr + 4: adr + 6]) > 1e-9):
                raise fail(f"free joint {spec.base[0]!r} must start upright (a rotation about z only)")
            self.base_qpos, self.base_dof, self.base_z = adr, int(model.jnt_dofadr[ids[0]]), float(self.qpos0[adr + 2])
            data.qpos[adr: adr + 2], data.qpos[adr + 3: adr + 7] = 0.0, (1.0, 0.0, 0.0, 0.0)
        else:
            expected = [int(JOINT.mjJNT_SLIDE), int(JOINT.mjJNT_SLIDE), int(JOINT.mjJNT_HINGE)]
            if types != expected or ids != sorted(ids):
                raise fail(f"joints {list(spec.base)} must be a slide, a slide and a hinge, in this order in the MJCF")
            self.base_qpos = np.asarray([model.jnt_qposadr[j] for j in ids])
            self.base_dofs = np.asarray([model.jnt_dofadr[j] for j in ids])
            data.qpos[self.base_qpos] = 0.0
        mujoco.mj_kinematics(model, data)
        if self.base_kind == "planar":
            for j, axis in zip(ids, np.eye(3)):
                if not np.allclose(data.xaxis[j], axis, atol=1e-9):
                    raise fail(f"joint {model.joint(j).name!r} must move along world {'xyz'[int(np.argmax(axis))]} "
                               f"(its axis is {np.round(data.xaxis[j], 6).tolist()})")
        bodies = {int(model.jnt_bodyid[j]) for j in ids}
        if bodies != {self.frame_body}:
            raise spec.fail(f"[reference] {spec.frame[0]}", f"{spec.frame[1]!r} must lie on the base body "
                                                            f"{model.body(bodies.pop()).name!r}")
        self.a0 = np.asarray(data.xanchor[ids[-1]][:2])
        xpos, xmat = ((data.site_xpos, data.site_xmat) if spec.frame[0] == "site" else (data.xpos, data.xmat))
        self.f0, self.phi0 = np.asarray(xpos[self.frame_id][:2]), _world_heading(xmat[self.frame_id])

    # ----------------------------------------------------------------------------- state maps
    @property
    def state_names(self) -> tuple[str, ...]:
        spec = self.spec
        names = (POSE_NAMES if self.path else ()) + spec.joints + tuple(f"{j}_vel" for j in spec.joints)
        if spec.action_map == "increment" and spec.carries_command:
            names += tuple(f"{a}_command" for a in spec.actuators)
        elif spec.carries_command:
            names += tuple(f"{a}_last" for a in spec.actuators) + tuple(f"{a}_change" for a in spec.actuators)
        return names + (("ox_rel", "oy_rel", "r_obs") if spec.obstacle else ())

    def pose(self, s):
        """``[px, py, phi, vx, vy, w]`` of the tracked frame in simulation state ``s``."""
        if self.base_kind == "fixed":
            return self._fk_pose(s)
        if self.base_kind == "free":
            a, d = self.base_qpos, self.base_dof
            qw, qx, qy, qz = (s[a + 3 + i] for i in range(4))
            base_x, base_y, theta = s[a], s[a + 1], jnp.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy**2 + qz**2))
            rate_x, rate_y, omega = s[self.nq + d], s[self.nq + d + 1], s[self.nq + d + 5]
        else:
            base_x, base_y, theta = (s[i] for i in self.base_qpos)
            rate_x, rate_y, omega = (s[self.nq + i] for i in self.base_dofs)
        c, sn = jnp.cos(theta), jnp.sin(theta)
        lever = self.f0 - self.a0
        rx, ry = c * lever[0] - sn * lever[1], sn * lever[0] + c * lever[1]
        phi = self.phi0 + theta
        return _planar(base_x + self.a0[0] + rx, base_y + self.a0[1] + ry, phi,
                       rate_x - omega * ry, rate_y + omega * rx, omega)

    def _fk_pose(self, s):
        """Forward kinematics of a fixed-base frame, its velocity the derivative along qvel."""
        site = self.spec.frame[0] == "site"

        def planar(qpos):
            data = mjx.kinematics(self.mx, self.data0.replace(qpos=qpos))
            position = (data.site_xpos if site else data.xpos)[self.frame_id]
            rotation = (data.site_xmat if site else data.xmat)[self.frame_id]
            return jnp.stack([position[0], position[1], jnp.arctan2(rotation[1, 0], rotation[0, 0])])

        pose, rate = jax.jvp(planar, (s[:self.nq],), (s[self.nq:self.nq + self.nv],))
        return _planar(pose[0], pose[1], pose[2], rate[0], rate[1], rate[2])

    def place_base(self, s, pose):
        """``s`` with the base moved so that the frame has planar ``pose`` [px, py, phi, vx, vy, w]."""
        px, py, phi, vx, vy, omega = (pose[i] for i in range(6))
        theta = phi - self.phi0
        c, sn = jnp.cos(theta), jnp.sin(theta)
        lever = self.f0 - self.a0
        rx, ry = c * lever[0] - sn * lever[1], sn * lever[0] + c * lever[1]
        cp, sp = jnp.cos(phi), jnp.sin(phi)
        rate_x, rate_y = cp * vx - sp * vy + omega * ry, sp * vx + cp * vy - omega * rx
        base_x, base_y = px - self.a0[0] - rx, py - self.a0[1] - ry
        if self.base_kind == "free":
            a, d = self.base_qpos, self.nq + self.base_dof
            zero = jnp.zeros_like(theta)
            s = s.at[a: a + 7].set(jnp.stack([base_x, base_y, zero + self.base_z, jnp.cos(theta / 2), zero, zero,
                                              jnp.sin(theta / 2)]))
            return s.at[d: d + 6].set(jnp.stack([rate_x, rate_y, zero, zero, zero, omega]))
        s = s.at[self.base_qpos].set(jnp.stack([base_x, base_y, theta]))
        return s.at[self.nq + self.base_dofs].set(jnp.stack([rate_x, rate_y, omega]))

    def assemble(self, joints, pose=None, command=None, obstacle=None):
        """A simulation state: ``joints`` (their positions then velocities), the base placed at
        ``pose`` (mobile bases), the carried ``command`` and the world ``obstacle`` [ox, oy, r];
        every other coordinate at rest at the model's reference configuration (``command`` and
        ``obstacle`` are ignored where the spec has none)."""
        dtype = jnp.result_type(joints, float)
        n = len(self.spec.joints)
        s = jnp.zeros(self.size, dtype).at[: self.nq].set(jnp.asarray(self.qpos0, dtype))
        s = s.at[self.joint_qpos].set(joints[:n].astype(dtype)).at[self.joint_qvel].set(joints[n:].astype(dtype))
        if pose is not None and self.path and self.base_kind != "fixed":
            s = self.place_base(s, jnp.asarray(pose, dtype))
        if self.n_command:
            s = s.at[self.command_at: self.obstacle_at].set(jnp.asarray(command, dtype))
        if self.spec.obstacle:
            s = s.at[self.obstacle_at:].set(jnp.asarray(obstacle, dtype))
        return s

    def observe(self, s):
        parts = [self.pose(s)] if self.path else []
        parts += [s[self.joint_qpos], s[self.joint_qvel], s[self.command_at: self.obstacle_at]]
        if self.spec.obstacle:
            parts.append(jnp.stack([s[self.obstacle_at] - parts[0][0], s[self.obstacle_at + 1] - parts[0][1],
                                    s[self.obstacle_at + 2]]))
        return jnp.concatenate(parts)

    def embed(self, x):
        at = 6 if self.path else 0
        n = 2 * len(self.spec.joints)
        command = x[at + n: at + n + self.n_command]
        obstacle = None
        if self.spec.obstacle:
            rel = x[at + n + self.n_command:]
            obstacle = jnp.stack([x[0] + rel[0], x[1] + rel[1], rel[2]])
        return self.assemble(x[at: at + n], x[:6] if self.path else None, command, obstacle)

    # ----------------------------------------------------------------------------- the step
    def command(self, s, u):
        """The command the actuators receive this step: the held one plus ``u`` (map
        ``increment``) or ``u`` itself."""
        if self.spec.action_map == "increment":
            return s[self.command_at: self.command_at + self.n_u] + u
        return u

    def make_step(self, **step_options):
        scale, offset = jnp.asarray(self.spec.ctrl_scale), jnp.asarray(self.spec.ctrl_offset)
        law = lambda s0, data, u: self.ctrl.vector(scale * self.command(s0, u) + offset)
        physics = make_step(self.model, law, self.spec.substeps, **step_options)
        if not self.n_command:
            return physics

        def step(s, u):
            s_next, command = physics(s, u), self.command(s, u)
            if self.spec.action_map != "increment":  # the last action and its change
                command = jnp.concatenate([u, u - s[self.command_at: self.command_at + self.n_u]])
            return s_next.at[self.command_at: self.obstacle_at].set(command)

        return step


def _planar(px, py, phi, vx_world, vy_world, omega):
    c, sn = jnp.cos(phi), jnp.sin(phi)
    return jnp.stack([px, py, phi, c * vx_world + sn * vy_world, -sn * vx_world + c * vy_world, omega])
