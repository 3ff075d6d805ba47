"""MJX models of the built-in robots: ``mjcf/<robot>.xml`` stepped through MuJoCo MJX.

Each model steps its MJCF file with the force law documented in
:mod:`transmpc_mjx.plants.mjx_plant` and observes the same policy state as the analytic model, so
the analytic model's tasks run on it unchanged (``plants.compose``). ``step_options``
(``gradient``, ``unroll``, ``linalg``) choose how :func:`~transmpc_mjx.plants.mjx_plant.make_step` is
compiled and differentiated; they change the speed, not the values.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from transmpc_mjx.plants import diffdrive, vehicle
from transmpc_mjx.plants.base import Model, Plant, compose
from transmpc_mjx.plants.mjx_plant import MJCF_DIR, Ctrl, PlanarBody, load_model, make_step, step_info

SUBSTEPS = 10
V_MIN = 1.0  # m/s: floor on vx in the slip angle


def _weld_steering(spec) -> None:
    """Drop the visual steering hinges and their servos: the tyre law steers with delta itself,
    and three chassis joints compile to a smaller (faster to build) MJX program than five."""
    for name in ("steer_fl", "steer_fr"):
        spec.delete(spec.actuator(name))
        spec.delete(spec.joint(name))


TYRE_FRAMES = ("chassis", "wheel")


def vehicle_model(n_substeps: int = SUBSTEPS, xml=MJCF_DIR / "vehicle.xml", steering_drag: bool = False,
                  steering_gain_range: tuple[float, float] | None = None, tyre_frame: str = "chassis",
                  gradient: str | None = None, unroll: int = 1, linalg: str | None = None) -> Model:
    """The vehicle of docs/problem.md on MJX: s = [qpos, qvel] of ``vehicle.xml`` with the steering welded
    (s = [px, py, phi, vx_world, vy_world, w]), x = [px, py, phi, vx, vy, w] with body-frame
    speeds, input [ax, delta]. ``gradient``, ``unroll`` and ``linalg`` choose how the step is compiled
    (:func:`~transmpc_mjx.plants.mjx_plant.make_step`).

    ``steering_gain_range`` ([low, high], 0 < low <= high) randomises the steering for training:
    the front wheels turn by g * delta, with g drawn per training episode uniformly from the range
    (``Model.randomize``) and carried as s[6]; ``embed`` sets g = 1, so evaluation and planners run
    the nominal car. Real steering stands short of its command (compliance, servo and tyre
    friction; MuJoCo's contact twin turns its wheels to 0.6-1.0 of it, docs/results.md), so a
    controller trained for one exact gain can overfit to it.

    ``tyre_frame="wheel"`` (a study variant) turns the front tyre with the wheel: its force
    kf * v_lat / vx acts along the steered wheel's lateral axis, with v_lat the front axle's
    velocity along that axis (the front_slip actuator's gear turned by delta each control step;
    front_steer is then idle). The documented law ("chassis") applies kf * alpha_f along the
    chassis y axis: it drops the force's component -F_yf sin delta along the chassis but keeps
    MuJoCo's rotating-frame term vy * w, which it would cancel to first order in a steady turn, so
    the car gains speed in every turn (+0.15 m/s over 3 s at 5 m/s and 0.1 rad, where the wheel-frame
    tyre loses 0.04, the contact twin 0.10 and Ge's model, which drops both, nothing).

    ``steering_drag`` adds the front tyre force's component along the
    chassis (-F_yf sin delta), which the law's small-steering-angle form leaves out (a study variant,
    ``scripts/contact_gap_factors.py``, trained through with ``--set 'physics={"steering_drag":true}'``;
    the training plant keeps the documented law). It takes F_yf
    from the explicit law, 1.2-1.5x the force MuJoCo's implicit step applies at 8-3 m/s, and has no
    friction limit: hard-steered states brake far harder than on the contact twin (docs/results.md)."""
    model = load_model(xml, timestep=vehicle.T / n_substeps, edit=_weld_steering)
    chassis = PlanarBody(model)
    ctrl = Ctrl(model, ("drive", "front_slip", "front_steer", "rear_slip"))
    mass = float(model.body_subtreemass[model.body("chassis").id])
    gain = chassis.size  # s[gain]: the episode's steering gain, where randomised
    if tyre_frame not in TYRE_FRAMES:
        raise ValueError(f"tyre_frame must be one of {TYRE_FRAMES}, got {tyre_frame!r}")
    if tyre_frame == "wheel" and steering_drag:
        raise ValueError("steering_drag adds by hand what tyre_frame='wheel' applies through MuJoCo: choose one")
    front_slip = model.actuator("front_slip").id
    randomize = None
    if steering_gain_range is not None:
        try:
            low, high = (float(v) for v in steering_gain_range)
        except (TypeError, ValueError):
            low = high = float("nan")
        if not 0.0 < low <= high:
            raise ValueError(f"steering_gain_range must be [low, high] with 0 < low <= high, got {steering_gain_range!r}")

        def randomize(key, s):
            return s.at[gain].set(jax.random.uniform(key, (), s.dtype, low, high))

    def wheel_angle(s0, u):
        return u[1] if steering_gain_range is None else s0[gain] * u[1]

    def tyre_law(s0, data, u):
        vx, vy = chassis.body_velocity(data)
        inverse_speed = 1.0 / jnp.maximum(vx, V_MIN)
        delta = wheel_angle(s0, u)
        drive = mass * u[0]
        if steering_drag:
            front = vehicle.KF * ((vy + vehicle.LF * data.qvel[chassis.dofs[2]]) * inverse_speed - delta)
            drive = drive - front * jnp.sin(delta)
        steer = -delta if tyre_frame == "chassis" else jnp.zeros_like(delta)
        return ctrl(drive=drive, front_slip=inverse_speed, front_steer=steer, rear_slip=inverse_speed)

    def turn_front_tyre(mx, s0, u):
        delta = wheel_angle(s0, u)
        gear = mx.actuator_gear.at[front_slip, 0].set(-jnp.sin(delta)).at[front_slip, 1].set(jnp.cos(delta))
        return mx.replace(actuator_gear=gear)

    def embed(x):
        s = chassis.state(*(x[i] for i in range(6)))
        return s if steering_gain_range is None else jnp.concatenate([s, jnp.ones(1, s.dtype)])

    info = step_info(xml, n_substeps, gradient, unroll, linalg)
    if steering_gain_range is not None:
        info["steering_gain_range"] = [low, high]
    if tyre_frame != "chassis":
        info["tyre_frame"] = tyre_frame
    step = make_step(model, tyre_law, n_substeps, gradient, unroll,
                     model_law=turn_front_tyre if tyre_frame == "wheel" else None, linalg=linalg)
    return Model(
        name="vehicle", kind="mjx", dt=vehicle.T, state_names=vehicle.STATE_NAMES, input_names=vehicle.INPUT_NAMES,
        u_low=vehicle.U_LOW, u_high=vehicle.U_HIGH, step=step,
        observe=lambda s: jnp.stack(chassis.pose_velocity(s)), embed=embed, state_limits=vehicle.STATE_LIMITS,
        info=info, randomize=randomize)


def diffdrive_model(n_substeps: int = SUBSTEPS, xml=MJCF_DIR / "diffdrive.xml", **step_options) -> Model:
    """The robot of docs/problem.md on MJX: s = [qpos, qvel, ox, oy, r_obs] with the obstacle static in the
    world, x = [px, py, phi, v, w, ox-px, oy-py, r_obs] as in the analytic model, input [dv, dw]."""
    model = load_model(xml, timestep=diffdrive.T / n_substeps)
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

    return Model(
        name="diffdrive", kind="mjx", dt=diffdrive.T, state_names=diffdrive.STATE_NAMES,
        input_names=diffdrive.INPUT_NAMES, u_low=diffdrive.U_LOW, u_high=diffdrive.U_HIGH,
        step=make_step(model, wheel_law, n_substeps, **step_options), observe=observe, embed=embed,
        state_limits=diffdrive.STATE_LIMITS, info=step_info(xml, n_substeps, **step_options))


def make_vehicle_mjx(n_substeps: int = SUBSTEPS, xml=MJCF_DIR / "vehicle.xml", **step_options) -> Plant:
    """The vehicle task on :func:`vehicle_model`."""
    return compose(vehicle_model(n_substeps, xml, **step_options), vehicle.make_task())


def make_diffdrive_mjx(n_substeps: int = SUBSTEPS, xml=MJCF_DIR / "diffdrive.xml",
                       variant: str = "diffdrive", **step_options) -> Plant:
    """The task ``variant`` (``plants.diffdrive.VARIANTS``) on :func:`diffdrive_model`."""
    return compose(diffdrive_model(n_substeps, xml, **step_options), diffdrive.make_task(variant))
