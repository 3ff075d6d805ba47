"""User MJCF plants from a TOML spec: ``python -m train --plant my_robot.toml --dynamics mjx``.

A spec names an MJCF file and says what the policy sees (named joints; for a path, the planar
pose of a named site or body, on a fixed base or on a mobile one: a free joint or slide x /
slide y / hinge z), what it controls (named actuators through an action map: ``direct``,
``scaled`` or ``increment`` on a held command, inside an input box), what it pays (weighted
terms on positions, velocities, inputs, input increments, path tracking errors and an obstacle)
and what it tracks (``setpoint``: a constant target for some joints per episode; ``path``: the
library's reference family in training and any named path or CSV file in evaluation, scaled and
placed for the robot). The format, key by key: ``docs/spec-format.md``; examples in
``mjcf/examples/`` (``cartpole``, ``arm``, ``rover``).

Every problem (malformed TOML, unknown or missing key, wrong type or length, unknown joint,
actuator, site or body, a feature MJX does not support) is one ValueError naming the file, the
key and the problem, raised before anything is compiled.
"""
from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp

from transmpc_mjx.plants.base import Model, Plant, Task, compose
from transmpc_mjx.plants.mjx_plant import step_info
from transmpc_mjx.plants.spec.model import SpecModel
from transmpc_mjx.plants.spec.schema import PlantSpec, read_spec
from transmpc_mjx.plants.spec.task import SpecTask


def load_spec_plant(path: str | Path, **step_options) -> Plant:
    """The MJX plant a spec file describes: its model and its task, composed. ``step_options``
    (``gradient``, ``unroll``, ``linalg``) choose how the physics step is differentiated
    (``mjx_plant.make_step``)."""
    spec = read_spec(path)
    model = SpecModel(spec)
    task = SpecTask(model)
    path_task = spec.kind == "path"
    mjx_model = Model(
        name=spec.name, kind="mjx", dt=spec.control_dt, state_names=model.state_names, input_names=spec.actuators,
        u_low=tuple(spec.u_low), u_high=tuple(spec.u_high), step=model.make_step(**step_options),
        observe=model.observe, embed=model.embed, info=step_info(spec.xml, spec.substeps, **step_options))
    kind = ("obstacle_avoidance" if spec.obstacle else "path_tracking") if path_task else "setpoint"
    return compose(mjx_model, Task(
        name=spec.name, kind=kind, dt=spec.control_dt, state_names=model.state_names, input_names=spec.actuators,
        reference_names=("rx", "ry", "rphi", "rv") if path_task else tuple(f"{j}_target" for j in spec.setpoint_joints),
        input_weights=tuple(spec.input_weights), stage_cost=task.stage_cost, features=task.features,
        reference_from_path=task.reference_from_path if path_task else None,
        sample_training_reference=task.sample_training_reference, sample_initial_state=task.sample_initial_state,
        initial_state=task.initial_state, check_state=lambda x: jnp.all(jnp.isfinite(x)),
        validation_paths=spec.validation_paths, obstacles=task.obstacle_geometry(),
        **({"place_path": task.place_path} if path_task else {})))


__all__ = ["PlantSpec", "load_spec_plant", "read_spec"]
