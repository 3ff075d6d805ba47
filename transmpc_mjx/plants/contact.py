"""Contact twins: the MJCF robots with wheels in frictional contact, simulated by CPU MuJoCo.

A controller trained through the MJX plant (explicit tyre law, no contacts) is validated here on
physics it never trained on: a free-floating chassis under gravity whose wheels roll on the floor
with MuJoCo's soft frictional contacts, driven by wheel torques and steering servos. The twin is
generated from the training MJCF (``mjcf/vehicle.xml``, ``mjcf/diffdrive.xml``) with ``MjSpec``,
so geometry and inertia have one source; ``python -m transmpc_mjx.plants.contact`` writes the
generated models to ``mjcf/*_contact.xml`` for the viewer.

:func:`vehicle_model` and :func:`diffdrive_model` are models of kind "contact": host-side (numpy)
``observe`` / ``embed`` on the contact state ``s = [qpos, qvel, extra]`` and a ``step(s, u)`` that
runs ``mj_step`` for one control period. They observe the analytic models' policy states, so the
analytic tasks run on them (``plants.resolve("vehicle:contact")``), stepped by
``closed_loop.simulate_controller(plant, controller, table, horizon, step_fn=plant.step)``.
"""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from transmpc_mjx.plants import diffdrive, vehicle
from transmpc_mjx.plants.base import Model, Plant
from transmpc_mjx.plants.mjx_plant import MJCF_DIR

TIMESTEP = 0.002            # s: contact dynamics need a finer step than the MJX training model
TYRE_FRICTION = (1.0, 0.005, 0.0001)
STEER_KP, STEER_KV = 20000.0, 250.0   # N m / rad, N m s / rad: turns the wheels against tyre scrub
WHEEL_KV = 200.0  # N m s / rad: robot wheel servos stiff enough to turn against tyre scrub


def _free_chassis(spec: mujoco.MjSpec, tyres, frictionless=()) -> None:
    """Replace the planar joints by a free joint, put ``tyres`` (and ``frictionless`` geoms) in
    contact with the floor, turn on gravity and contacts, and drop the training force law."""
    for name in ("x", "y", "yaw"):
        spec.delete(spec.joint(name))
    spec.body("chassis").add_freejoint(name="root")
    for name in tyres:
        geom = spec.geom(name)
        geom.contype, geom.conaffinity, geom.condim, geom.friction = 1, 1, 3, TYRE_FRICTION
    for name in frictionless:  # priority: their condim wins over the floor's
        geom = spec.geom(name)
        geom.contype, geom.conaffinity, geom.condim, geom.priority = 1, 1, 1, 1
    spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_GRAVITY)
    spec.option.timestep = TIMESTEP
    for actuator in list(spec.actuators):
        if actuator.trntype != mujoco.mjtTrn.mjTRN_JOINT:
            spec.delete(actuator)


def vehicle_contact_spec(steering_bandwidth: float = 1.0) -> mujoco.MjSpec:
    """``vehicle.xml`` with rolling wheels on the floor: rear-wheel drive torques, steered fronts
    (servos ``steering_bandwidth`` times as fast as the twin's and its square as stiff)."""
    spec = mujoco.MjSpec.from_file(str(MJCF_DIR / "vehicle.xml"))
    spec.modelname = "vehicle_contact"
    _free_chassis(spec, [f"tyre_{w}" for w in ("fl", "fr", "rl", "rr")])
    for wheel in ("fl", "fr", "rl", "rr"):
        spec.body(f"wheel_{wheel}").add_joint(name=f"spin_{wheel}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
    for wheel in ("rl", "rr"):
        spec.add_actuator(name=f"drive_{wheel}", target=f"spin_{wheel}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    for wheel in ("fl", "fr"):
        spec.actuator(f"steer_{wheel}").set_to_position(kp=STEER_KP * steering_bandwidth**2,
                                                        kv=STEER_KV * steering_bandwidth)
    return spec


def diffdrive_contact_spec() -> mujoco.MjSpec:
    """``diffdrive.xml`` with spinning drive wheels in contact (velocity servos) and casters."""
    spec = mujoco.MjSpec.from_file(str(MJCF_DIR / "diffdrive.xml"))
    spec.modelname = "diffdrive_contact"
    _free_chassis(spec, ["tyre_left", "tyre_right"], frictionless=["caster_front", "caster_rear"])
    for side in ("left", "right"):
        spec.body(f"wheel_{side}").add_joint(name=f"spin_{side}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
        actuator = spec.add_actuator(name=f"wheel_{side}", target=f"spin_{side}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_velocity(kv=WHEEL_KV)
    return spec


class FreeChassis:
    """Host-side pose and body-frame velocity of the free chassis, and states built from them."""

    def __init__(self, model: mujoco.MjModel, wheels: dict[str, float]):
        self.model = model
        root = model.joint("root").id
        self.qpos, self.qvel = int(model.jnt_qposadr[root]), int(model.jnt_dofadr[root])
        self.size = model.nq + model.nv
        self.height = float(model.qpos0[self.qpos + 2])
        # spin joint -> lateral offset of the wheel (its rolling speed is vx - w * offset)
        self.wheels = {int(model.nq + model.jnt_dofadr[model.joint(n).id]): y for n, y in wheels.items()}

    def pose_velocity(self, s):
        """(px, py, phi, vx, vy, w): yaw from the quaternion, planar speeds in the yaw frame, and
        the chassis' angular rate about its own z axis (roll and pitch stay below a degree)."""
        qw, qx, qy, qz = s[self.qpos + 3: self.qpos + 7]
        phi = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy**2 + qz**2))
        vxw, vyw = s[self.model.nq + self.qvel], s[self.model.nq + self.qvel + 1]
        c, sn = np.cos(phi), np.sin(phi)
        return s[self.qpos], s[self.qpos + 1], phi, c * vxw + sn * vyw, -sn * vxw + c * vyw, s[self.model.nq + self.qvel + 5]

    def state(self, px, py, phi, vx, vy, w, wheel_radius):
        """A level chassis at rest height with this planar motion, its wheels rolling without slip."""
        s = np.zeros(self.size)
        s[: self.model.nq] = self.model.qpos0
        s[self.qpos: self.qpos + 7] = [px, py, self.height, np.cos(phi / 2), 0.0, 0.0, np.sin(phi / 2)]
        c, sn = np.cos(phi), np.sin(phi)
        v = self.model.nq + self.qvel
        s[v: v + 6] = [c * vx - sn * vy, sn * vx + c * vy, 0.0, 0.0, 0.0, w]
        for dof, offset in self.wheels.items():
            s[dof] = (vx - w * offset) / wheel_radius
        return s


def _stepper(model: mujoco.MjModel, ctrl_law, dt: float, n_extra: int):
    """``step_fn(s, u)``: ``dt`` seconds of ``mj_step`` with ``ctrl = ctrl_law(s0, u)`` held."""
    data = mujoco.MjData(model)
    n_sub = int(round(dt / model.opt.timestep))

    def step_fn(s, u):
        s = np.asarray(s, float)
        data.qpos[:], data.qvel[:] = s[: model.nq], s[model.nq: model.nq + model.nv]
        data.ctrl[:] = ctrl_law(s, np.asarray(u, float))
        for _ in range(n_sub):
            mujoco.mj_step(model, data)
        return np.concatenate([data.qpos, data.qvel, s[model.nq + model.nv: model.nq + model.nv + n_extra]])

    return step_fn


def vehicle_model(drive_spin_inertia: bool = False, steering_bandwidth: float = 1.0) -> Model:
    """The vehicle rolling on its wheels (:func:`vehicle_contact_spec`): rear-wheel torques for
    m * ax, front steering servos at delta. The torque accelerates the wheels' spin too, so the
    car gains 2.7% less speed than commanded; ``drive_spin_inertia`` asks for (m + sum I / r^2) * ax
    instead. The servos reach 55% of a steering step in 20 ms and 99% in 50 ms, and in a
    steady turn the wheels stand short of the command (70% at 0.05 rad and 5 m/s: each tyre's
    two floor contacts form a friction couple about the steering axis); ``steering_bandwidth`` b
    makes the servos b times as fast and b^2 times as stiff (kp * b^2, kv * b: the same damping
    ratio). Both are study variants (``scripts/contact_gap_factors.py``)."""
    model = vehicle_contact_spec(steering_bandwidth).compile()
    radius = float(model.geom("tyre_rl").size[0])
    wheels = ("fl", "fr", "rl", "rr")
    chassis = FreeChassis(model, {f"spin_{w}": model.body(f"wheel_{w}").pos[1] for w in wheels})
    mass = float(model.body_subtreemass[model.body("chassis").id])
    if drive_spin_inertia:
        mass += sum(float(model.body_inertia[model.body(f"wheel_{w}").id][1]) for w in wheels) / radius**2
    ids = {n: model.actuator(n).id for n in ("drive_rl", "drive_rr", "steer_fl", "steer_fr")}

    def ctrl_law(s0, u):
        ctrl = np.zeros(model.nu)
        ctrl[[ids["drive_rl"], ids["drive_rr"]]] = 0.5 * mass * u[0] * radius  # wheel torque for m * ax
        ctrl[[ids["steer_fl"], ids["steer_fr"]]] = u[1]
        return ctrl

    return Model(
        name="vehicle", kind="contact", dt=vehicle.T, state_names=vehicle.STATE_NAMES,
        input_names=vehicle.INPUT_NAMES, u_low=vehicle.U_LOW, u_high=vehicle.U_HIGH,
        step=_stepper(model, ctrl_law, vehicle.T, 0),
        observe=lambda s: np.array(chassis.pose_velocity(np.asarray(s, float))),
        embed=lambda x: chassis.state(*np.asarray(x, float)[:6], wheel_radius=radius),
        state_limits=vehicle.STATE_LIMITS, info={"model": model})


def diffdrive_model() -> Model:
    """The robot on its spinning wheels and casters (:func:`diffdrive_contact_spec`), wheel velocity
    servos at the targets v + dv -/+ (w + dw) * track / 2; the obstacle rides in the state."""
    model = diffdrive_contact_spec().compile()
    radius = float(model.geom("tyre_left").size[0])
    half_track = float(model.body("wheel_left").pos[1])
    chassis = FreeChassis(model, {"spin_left": half_track, "spin_right": -half_track})
    left, right = model.actuator("wheel_left").id, model.actuator("wheel_right").id

    def observe(s):
        s = np.asarray(s, float)
        px, py, phi, v, _, w = chassis.pose_velocity(s)
        ox, oy, r_obs = s[chassis.size: chassis.size + 3]
        return np.array([px, py, phi, v, w, ox - px, oy - py, r_obs])

    def embed(x):
        x = np.asarray(x, float)
        return np.concatenate([chassis.state(x[0], x[1], x[2], x[3], 0.0, x[4], wheel_radius=radius),
                               [x[0] + x[5], x[1] + x[6], x[7]]])

    def ctrl_law(s0, u):
        _, _, _, v, _, w = chassis.pose_velocity(s0)
        v_target, w_target = v + u[0], w + u[1]
        ctrl = np.zeros(model.nu)
        ctrl[left] = (v_target - half_track * w_target) / radius
        ctrl[right] = (v_target + half_track * w_target) / radius
        return ctrl

    return Model(
        name="diffdrive", kind="contact", dt=diffdrive.T, state_names=diffdrive.STATE_NAMES,
        input_names=diffdrive.INPUT_NAMES, u_low=diffdrive.U_LOW, u_high=diffdrive.U_HIGH,
        step=_stepper(model, ctrl_law, diffdrive.T, 3), observe=observe, embed=embed,
        state_limits=diffdrive.STATE_LIMITS, info={"model": model})


def contact_twin(name: str) -> tuple[Plant, callable]:
    """``(plant, plant.step)`` of ``name`` ("vehicle-contact", "diffdrive-smooth-contact": the older
    spelling of ``plants.resolve("<task>:contact")``)."""
    from transmpc_mjx.plants.naming import resolve

    plant = resolve(name)
    if plant.dynamics_kind != "contact":
        raise ValueError(f"plant {name!r} is not a contact twin (its model is {plant.dynamics_kind})")
    return plant, plant.step


def write_contact_xml(directory: Path = MJCF_DIR) -> list[Path]:
    """Write the generated contact models as MJCF files (for ``python -m mujoco.viewer``)."""
    paths = []
    for robot, make in (("vehicle", vehicle_contact_spec), ("diffdrive", diffdrive_contact_spec)):
        path = Path(directory) / f"{robot}_contact.xml"
        spec = make()
        spec.compile()
        path.write_text(f"<!-- generated from {robot}.xml by transmpc_mjx/plants/contact.py; do not edit -->\n"
                        + spec.to_xml())
        paths.append(path)
    return paths


if __name__ == "__main__":
    for written in write_contact_xml():
        print(written)
