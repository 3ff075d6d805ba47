"""MJX twins of the built-in plants: the analytic plant's task on MuJoCo physics.

Each factory keeps the analytic plant's task (cost, features, references, resets) and replaces
its model by ``mjcf/<robot>.xml`` stepped through MJX with the force law documented in
:mod:`transmpc_mjx.plants.mjx_plant`. ``step_options`` (``gradient``, ``unroll``) choose how
:func:`~transmpc_mjx.plants.mjx_plant.make_step` is compiled and differentiated; they change
the speed, not the values.
"""
from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from transmpc_mjx.plants.base import Plant
from transmpc_mjx.plants.mjx_plant import MJCF_DIR, Ctrl, PlanarBody, load_model, make_step

SUBSTEPS = 10
V_MIN = 1.0  # m/s: floor on vx in the slip angle


def _weld_steering(spec) -> None:
    """Drop the visual steering hinges and their servos: the tyre law steers with delta itself,
    and three chassis joints compile to a smaller (faster to build) MJX program than five."""
    for name in ("steer_fl", "steer_fr"):
        spec.delete(spec.actuator(name))
        spec.delete(spec.joint(name))


def make_vehicle_mjx(n_substeps: int = SUBSTEPS, xml=MJCF_DIR / "vehicle.xml", **step_options) -> Plant:
    """The vehicle of docs/problem.md on MJX: s = [qpos, qvel] of ``vehicle.xml`` with the steering welded
    (s = [px, py, phi, vx_world, vy_world, w]), x = [px, py, phi, vx, vy, w] with body-frame
    speeds, input [ax, delta]."""
    from transmpc_mjx.plants.vehicle import make_vehicle

    task = make_vehicle()
    model = load_model(xml, timestep=task.dt / n_substeps, edit=_weld_steering)
    chassis = PlanarBody(model)
    ctrl = Ctrl(model, ("drive", "front_slip", "front_steer", "rear_slip"))
    mass = float(model.body_subtreemass[model.body("chassis").id])

    def tyre_law(s0, data, u):
        vx, _ = chassis.body_velocity(data)
        inverse_speed = 1.0 / jnp.maximum(vx, V_MIN)
        return ctrl(drive=mass * u[0], front_slip=inverse_speed, front_steer=-u[1], rear_slip=inverse_speed)

    return dataclasses.replace(
        task, name="vehicle", dynamics=None, dynamics_kind="mjx",
        step=make_step(model, tyre_law, n_substeps, **step_options),
        observe=lambda s: jnp.stack(chassis.pose_velocity(s)),
        embed=lambda x: chassis.state(*(x[i] for i in range(6))),
        extra={**task.extra, "xml": str(xml), "substeps": n_substeps})


def make_diffdrive_mjx(n_substeps: int = SUBSTEPS, xml=MJCF_DIR / "diffdrive.xml",
                       variant: str = "diffdrive", **step_options) -> Plant:
    """The robot of docs/problem.md on MJX: s = [qpos, qvel, ox, oy, r_obs] with the obstacle static in the
    world, x = [px, py, phi, v, w, ox-px, oy-py, r_obs] as in the analytic plant, input [dv, dw];
    ``variant`` picks the cost (``plants.diffdrive.VARIANTS``)."""
    from transmpc_mjx.plants.diffdrive import make_diffdrive

    task = make_diffdrive(variant)
    model = load_model(xml, timestep=task.dt / n_substeps)
    chassis = PlanarBody(model)
    ctrl = Ctrl(model, ("left", "right", "grip"))
    half_track = 0.5 * abs(model.site("contact_left").pos[1] - model.site("contact_right").pos[1])

    def wheel_law(s0, data, u):
        _, _, _, v, _, w = chassis.pose_velocity(s0)
        v_target, w_target = v + u[0], w + u[1]
        return ctrl(left=v_target - half_track * w_target, right=v_target + half_track * w_target, grip=0.0)

    def observe(s):
        px, py, phi, v, _, w = chassis.pose_velocity(s)
        ox, oy, r_obs = s[chassis.size], s[chassis.size + 1], s[chassis.size + 2]
        return jnp.stack([px, py, phi, v, w, ox - px, oy - py, r_obs])

    def embed(x):
        s = chassis.state(x[0], x[1], x[2], x[3], 0.0, x[4])
        return jnp.concatenate([s, jnp.stack([x[0] + x[5], x[1] + x[6], x[7]]).astype(s.dtype)])

    return dataclasses.replace(
        task, dynamics=None, dynamics_kind="mjx", step=make_step(model, wheel_law, n_substeps, **step_options),
        observe=observe, embed=embed, extra={**task.extra, "xml": str(xml), "substeps": n_substeps})
