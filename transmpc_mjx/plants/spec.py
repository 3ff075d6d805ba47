"""User MJCF plants from a TOML spec: ``python -m train --plant my_robot.toml --dynamics mjx``.

A spec names an MJCF file and says what the policy sees (joints by name: their positions, then
their velocities), what it controls (actuators by name, one action each, written to ``ctrl``,
inside a box), what it pays (a quadratic cost on the state against the target and on the
inputs) and what it tracks (``setpoint``: each training episode draws a constant target for the
tracked joints' positions inside a box). See ``mjcf/examples/cartpole.toml``.

Every problem (malformed TOML, unknown key, missing value, wrong list length, unknown joint or
actuator, a feature MJX does not support) is a ValueError naming the file and the problem,
raised before anything is compiled.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.plants.base import Plant
from transmpc_mjx.plants.mjx_plant import Ctrl, JointState, load_model, make_step

# section -> {key: required}; top-level keys are in the "" section
SCHEMA = {
    "": {"name": False, "xml": True, "control_dt": True, "substeps": True, "solver": False, "state": True,
         "actuators": True, "cost": True, "reference": True, "reset": True},
    "state": {"joints": True, "scale": False},
    "actuators": {"names": True, "low": True, "high": True},
    "cost": {"state": True, "input": True},
    "reference": {"kind": True, "track": True, "low": True, "high": True},
    "reset": {"low": True, "high": True},
}
REFERENCE_KINDS = ("setpoint",)


@dataclass(frozen=True)
class PlantSpec:
    """A validated plant spec (lengths checked against each other, not yet against the XML)."""

    name: str
    xml: Path
    control_dt: float
    substeps: int
    solver: dict
    joints: tuple[str, ...]
    scale: np.ndarray
    actuators: tuple[str, ...]
    u_low: np.ndarray
    u_high: np.ndarray
    state_weights: np.ndarray
    input_weights: np.ndarray
    track: tuple[str, ...]
    target_low: np.ndarray
    target_high: np.ndarray
    reset_low: np.ndarray
    reset_high: np.ndarray


def read_spec(path: str | Path) -> PlantSpec:
    """Parse and check a plant spec file (no MuJoCo involved)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"plant spec {path} does not exist")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"plant spec {path}: malformed TOML: {error}") from None
    fail = lambda message: ValueError(f"plant spec {path}: {message}")
    for section, keys in SCHEMA.items():
        table = data if section == "" else data.get(section, {})
        where = f"[{section}]" if section else "top level"
        if not isinstance(table, dict):
            raise fail(f"{section} must be a table ([{section}])")
        unknown = sorted(set(table) - set(keys) - (set(SCHEMA) if section == "" else set()))
        if unknown:
            raise fail(f"unknown key(s) {unknown} at {where}; allowed: {sorted(keys)}")
        missing = [k for k, required in keys.items() if required and k not in table]
        if missing:
            raise fail(f"missing key(s) {missing} at {where}")

    def numbers(section, key, length, what):
        value = data[section][key]
        if not isinstance(value, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                  for v in value):
            raise fail(f"[{section}] {key} must be a list of numbers")
        if len(value) != length:
            raise fail(f"[{section}] {key} has {len(value)} entries; {what} needs {length}")
        return np.asarray(value, float)

    def names(section, key):
        value = data[section][key]
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise fail(f"[{section}] {key} must be a non-empty list of names")
        if len(set(value)) != len(value):
            raise fail(f"[{section}] {key} repeats a name: {value}")
        return tuple(value)

    joints, actuators = names("state", "joints"), names("actuators", "names")
    track = names("reference", "track")
    n_x, n_u, n_r = 2 * len(joints), len(actuators), len(track)
    state_what = f"the state ({len(joints)} joint positions and velocities)"
    if data["reference"]["kind"] not in REFERENCE_KINDS:
        raise fail(f"reference kind {data['reference']['kind']!r} is not supported; use one of {REFERENCE_KINDS}")
    if not set(track) <= set(joints):
        raise fail(f"[reference] track names {sorted(set(track) - set(joints))}, which are not state joints {joints}")
    control_dt, substeps = data["control_dt"], data["substeps"]
    if not isinstance(control_dt, (int, float)) or not control_dt > 0:
        raise fail(f"control_dt must be a positive number, got {control_dt!r}")
    if not isinstance(substeps, int) or isinstance(substeps, bool) or substeps < 1:
        raise fail(f"substeps must be a positive integer, got {substeps!r}")
    spec = PlantSpec(
        name=str(data.get("name", path.stem)), xml=(path.parent / str(data["xml"])).resolve(),
        control_dt=float(control_dt), substeps=substeps, solver=dict(data.get("solver", {})),
        joints=joints, actuators=actuators, track=track,
        scale=numbers("state", "scale", n_x, state_what) if "scale" in data["state"] else np.ones(n_x),
        u_low=numbers("actuators", "low", n_u, f"{n_u} actuator(s)"),
        u_high=numbers("actuators", "high", n_u, f"{n_u} actuator(s)"),
        state_weights=numbers("cost", "state", n_x, state_what),
        input_weights=numbers("cost", "input", n_u, f"{n_u} actuator(s)"),
        target_low=numbers("reference", "low", n_r, f"{n_r} tracked joint(s)"),
        target_high=numbers("reference", "high", n_r, f"{n_r} tracked joint(s)"),
        reset_low=numbers("reset", "low", n_x, state_what), reset_high=numbers("reset", "high", n_x, state_what))
    for low, high, what in ((spec.u_low, spec.u_high, "[actuators]"), (spec.target_low, spec.target_high, "[reference]"),
                            (spec.reset_low, spec.reset_high, "[reset]")):
        if np.any(low > high):
            raise fail(f"{what} low must not exceed high")
    if np.any(spec.u_low >= spec.u_high):
        raise fail("[actuators] low must be below high")
    if np.any(spec.scale <= 0) or np.any(spec.state_weights < 0) or np.any(spec.input_weights < 0):
        raise fail("[state] scale must be positive and [cost] weights non-negative")
    return spec


def load_spec_plant(path: str | Path) -> Plant:
    """The MJX plant a spec file describes, with its set-point tracking task."""
    spec = read_spec(path)
    try:
        model = load_model(spec.xml, timestep=spec.control_dt / spec.substeps, options=spec.solver)
        joints = JointState(model, spec.joints)
        ctrl = Ctrl(model, spec.actuators)
    except ValueError as error:
        raise ValueError(f"plant spec {path}: {error}") from None
    tracked = np.asarray([spec.joints.index(name) for name in spec.track])
    targets = np.zeros((len(spec.track), 2 * len(spec.joints)))
    targets[np.arange(len(tracked)), tracked] = 1.0   # maps a reference token onto the state
    weights, input_weights, scale = spec.state_weights, spec.input_weights, spec.scale

    def stage_cost(x_next, r, u, ops):
        del ops
        target = [sum(targets[j, i] * r[j] for j in range(len(tracked))) for i in range(len(weights))]
        return (sum(w * (x_next[i] - target[i]) ** 2 for i, w in enumerate(weights) if w)
                + sum(w * u[j] ** 2 for j, w in enumerate(input_weights) if w))

    def features(x, reference):
        tracked_scale = jnp.asarray(scale[tracked])
        error = (reference - x[tracked]) / tracked_scale
        return x / jnp.asarray(scale), jnp.concatenate([error, reference / tracked_scale], axis=1)

    def sample_training_reference(key, length):
        target = jax.random.uniform(key, (len(tracked),), minval=spec.target_low, maxval=spec.target_high)
        return jnp.broadcast_to(target, (length, len(tracked)))

    def sample_initial_state(key, table):
        del table
        return jax.random.uniform(key, (len(weights),), minval=spec.reset_low, maxval=spec.reset_high)

    def reference_from_path(path, n_rows):
        raise ValueError(f"plant {spec.name!r} tracks set-points, not paths")

    law = lambda s0, data, u: ctrl(**{name: u[j] for j, name in enumerate(spec.actuators)})
    return Plant(
        name=spec.name, dt=spec.control_dt, state_names=joints.names, input_names=spec.actuators,
        reference_names=tuple(f"{name}_target" for name in spec.track),
        u_low=tuple(spec.u_low), u_high=tuple(spec.u_high), input_weights=tuple(input_weights),
        stage_cost=stage_cost, features=features, reference_from_path=reference_from_path,
        sample_training_reference=sample_training_reference, sample_initial_state=sample_initial_state,
        initial_state=lambda r0: np.zeros(len(weights)),
        check_state=lambda x: jnp.all(jnp.isfinite(x)),
        step=make_step(model, law, spec.substeps), observe=joints.observe, embed=joints.embed,
        dynamics_kind="mjx", extra={"task": "setpoint", "xml": str(spec.xml), "substeps": spec.substeps})
