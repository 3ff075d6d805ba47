"""One naming scheme for every plant: ``<task>[:<model kind>]``.

* A registered task on one of its models: ``vehicle`` (the analytic model), ``vehicle:mjx``
  (``mjcf/vehicle.xml`` through MJX), ``vehicle:contact`` (its MuJoCo contact twin, for
  validation); the same for ``diffdrive`` and ``diffdrive-smooth``, two tasks on one robot.
* A plant spec file, an MJCF model with its task: ``path/to/robot.toml`` or a shipped example by
  name (``cartpole``: ``mjcf/examples/cartpole.toml``); its model is MJX (``:mjx`` may be written).
* Older spellings are aliases of these: ``vehicle-mjx``, ``vehicle-contact`` (``eval``'s
  suffixes), and a model kind given apart (``train --dynamics mjx``, the ``"dynamics"`` of a
  checkpoint's config.json), which must agree with one written in the name.

:func:`parse` reads a name (no jax or MuJoCo imported: the command lines check names before
compiling anything); :func:`resolve` builds its :class:`~transmpc_mjx.plants.base.Plant`,
composed of the task and the model (``plants.compose``); :func:`list_names` lists every name.
"""
from __future__ import annotations

import functools
import importlib
import inspect
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

from transmpc_mjx.mjcf_files import example_specs

KINDS = ("analytic", "mjx", "contact")
TRAINABLE_KINDS = ("analytic", "mjx")  # a contact twin steps on the host: no gradient
SPEC_KINDS = ("mjx",)
ALIAS_SUFFIXES = {"-mjx": "mjx", "-contact": "contact"}

# Registered tasks: name -> (model family, "module:factory", factory keyword arguments).
TASKS = {
    "vehicle": ("vehicle", "transmpc_mjx.plants.vehicle:make_task", {}),
    "diffdrive": ("diffdrive", "transmpc_mjx.plants.diffdrive:make_task", {"variant": "diffdrive"}),
    "diffdrive-smooth": ("diffdrive", "transmpc_mjx.plants.diffdrive:make_task", {"variant": "diffdrive-smooth"}),
}
# The models of each family: (family, kind) -> "module:factory" (no arguments).
MODELS = {
    ("vehicle", "analytic"): "transmpc_mjx.plants.vehicle:make_model",
    ("vehicle", "mjx"): "transmpc_mjx.plants.mjx_robots:vehicle_model",
    ("vehicle", "contact"): "transmpc_mjx.plants.contact:vehicle_model",
    ("diffdrive", "analytic"): "transmpc_mjx.plants.diffdrive:make_model",
    ("diffdrive", "mjx"): "transmpc_mjx.plants.mjx_robots:diffdrive_model",
    ("diffdrive", "contact"): "transmpc_mjx.plants.contact:diffdrive_model",
}
_CUSTOM: dict[tuple[str, str], Callable] = {}  # register_plant: whole plants under (name, kind)


@dataclass(frozen=True)
class PlantRef:
    """A parsed plant name: the task (a registered name or a spec file) and the model kind."""

    task: str
    kind: str

    @property
    def is_spec(self) -> bool:
        return self.task not in TASKS and all(name != self.task for name, _ in _CUSTOM)

    @property
    def name(self) -> str:
        """The canonical spelling: ``task`` on its default model, else ``task:kind``."""
        return self.task if self.kind == _default_kind(self.task) else f"{self.task}:{self.kind}"


def _default_kind(task: str) -> str:
    return "analytic" if task in TASKS or (task, "analytic") in _CUSTOM else SPEC_KINDS[0]


def _known() -> str:
    return (", ".join(list_names()) + "; or a plant spec file (.toml)")


def parse(name: str, dynamics: str | None = None) -> PlantRef:
    """The :class:`PlantRef` of ``name`` (module docstring); ``dynamics`` is the kind given apart.

    Raises ValueError naming the problem: an unknown task, kind or spec name, a kind the task has
    no model of, or a kind given twice, differently.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"a plant name must be a non-empty string, got {name!r}")
    if dynamics is not None and dynamics not in KINDS:
        raise ValueError(f"unknown model kind {dynamics!r}; choose from {', '.join(KINDS)}")
    task, kind = name, None
    head, sep, tail = name.rpartition(":")
    if sep and tail in KINDS:
        task, kind = head, tail
    elif sep and not name.endswith(".toml"):
        raise ValueError(f"plant {name!r}: unknown model kind {tail!r}; choose from {', '.join(KINDS)}")
    if kind is None and not _registered(task):
        for suffix, alias in ALIAS_SUFFIXES.items():  # the older "vehicle-mjx" spelling
            if task.endswith(suffix) and _registered(task[: -len(suffix)]):
                task, kind = task[: -len(suffix)], alias
    if kind is not None and dynamics is not None and kind != dynamics:
        raise ValueError(f"plant {name!r} names the {kind!r} model, but dynamics {dynamics!r} was given")
    kind = kind or dynamics
    if _registered(task):
        kinds = kinds_of(task)
        kind = kind or _default_kind(task)
        if kind not in kinds:
            raise ValueError(f"plant {task!r} has no {kind!r} model; it has: {', '.join(kinds)}")
        return PlantRef(task, kind)
    if task.endswith(".toml") or task in example_specs():
        kind = kind or SPEC_KINDS[0]
        if kind not in SPEC_KINDS:
            raise ValueError(f"plant {task!r} is a plant spec (an MJCF plant): use dynamics {SPEC_KINDS[0]!r} "
                             f"(its model kind), not {kind!r}")
        return PlantRef(task, kind)
    raise ValueError(f"unknown plant {task!r}; known: {_known()}")


def _registered(task: str) -> bool:
    return task in TASKS or any(name == task for name, _ in _CUSTOM)


def kinds_of(task: str) -> tuple[str, ...]:
    """The model kinds a registered task runs on."""
    if task in TASKS:
        family = TASKS[task][0]
        return tuple(kind for kind in KINDS if (family, kind) in MODELS)
    return tuple(kind for kind in KINDS if (task, kind) in _CUSTOM)


def list_names(kinds: tuple[str, ...] = KINDS) -> list[str]:
    """Every plant name on a model of ``kinds``: each registered task on each of its models, then
    the shipped specs."""
    tasks = list(TASKS) + sorted({name for name, _ in _CUSTOM} - set(TASKS))
    specs = list(example_specs()) if set(SPEC_KINDS) & set(kinds) else []
    return [PlantRef(task, kind).name for task in tasks for kind in kinds_of(task) if kind in kinds] + specs


def _load(target: str) -> Callable:
    module, function = target.split(":")
    return getattr(importlib.import_module(module), function)


def resolve(name: str, dynamics: str | None = None, task_options: dict | None = None,
            model_options: dict | None = None):
    """The plant ``name`` names (:func:`parse`), composed of its task and model.

    ``task_options`` are keyword arguments of the task's factory that shape its training task
    (for the vehicle: ``reference_family``, ``reset_spread``); ``model_options`` those of its
    model's factory (for the MJX vehicle: ``steering_gain_range``, the training episodes' domain
    randomisation). An MJX plant (built in JAX's
    default float32) can build itself again in float64 (``Plant.in_float64``), for planners
    that need exact gradients; it builds that copy once, so the planners on one plant share it
    (and what is compiled per plant object, ``mpc.mjx_ipopt.compiled_cost``).
    """
    plant = _build(name, dynamics, task_options, model_options)
    if plant.dynamics_kind != "mjx":
        return plant

    @functools.cache
    def in_float64():
        import jax

        with jax.enable_x64(True):
            return _build(name, dynamics, task_options, model_options)
    return replace(plant, in_float64=in_float64)


def _build(name: str, dynamics: str | None, task_options: dict | None, model_options: dict | None = None):
    from transmpc_mjx.plants.base import compose

    ref = parse(name, dynamics)
    if (ref.task, ref.kind) in _CUSTOM or ref.is_spec:
        where = "in the spec file" if ref.is_spec else "fixed by its factory"
        for what, options in (("task", task_options), ("model", model_options)):
            if options:
                raise ValueError(f"plant {ref.task!r} takes no {what} options {sorted(options)} (they are {where})")
        if ref.is_spec:
            from transmpc_mjx.plants.spec import load_spec_plant

            return load_spec_plant(example_specs().get(ref.task, Path(ref.task)))
        return _CUSTOM[(ref.task, ref.kind)]()
    family, factory, arguments = TASKS[ref.task]
    task = _call(_load(factory), arguments, task_options, f"plant {ref.task!r}", "task")
    target = MODELS[(family, ref.kind)]
    try:
        make_model = _load(target)
    except ImportError as error:
        raise ValueError(f"plant {ref.name!r} needs {target.split(':')[0]}, which is not available ({error})") from None
    return compose(_call(make_model, {}, model_options, f"the {ref.kind} model of {ref.task!r}", "model"),
                   task)


def _call(factory: Callable, arguments: dict, options: dict | None, subject: str, kind: str):
    """``factory(**arguments, **options)``. Options it has no parameter for raise a ValueError saying
    that ``subject`` takes no such ``kind`` options and naming those it takes; values it rejects
    raise the factory's own ValueError."""
    parameters = inspect.signature(factory).parameters.values()
    takes = [p.name for p in parameters if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name not in arguments]
    unknown = sorted(set(options or {}) - set(takes))
    if unknown and not any(p.kind == p.VAR_KEYWORD for p in parameters):
        raise ValueError(f"{subject} takes no {kind} options {unknown} (it takes: {', '.join(takes) or 'none'})")
    return factory(**arguments, **(options or {}))


def get_plant(name: str, dynamics: str | None = None, task_options: dict | None = None):
    """:func:`resolve` under its older name: ``get_plant("vehicle", "mjx")`` is ``resolve("vehicle:mjx")``."""
    return resolve(name, dynamics, task_options)


def list_plants() -> list[tuple[str, str]]:
    """Every registered ``(task, model kind)`` pair, sorted (the specs: :func:`list_names`)."""
    tasks = set(TASKS) | {name for name, _ in _CUSTOM}
    return sorted((task, kind) for task in tasks for kind in kinds_of(task))


def register_plant(name: str, dynamics: str, factory: Callable) -> None:
    """Make the plant ``factory()`` resolvable as ``name:dynamics`` (experiments beside the
    registered tasks; a new robot is a spec file instead)."""
    if dynamics not in KINDS:
        raise ValueError(f"unknown model kind {dynamics!r}; choose from {', '.join(KINDS)}")
    _CUSTOM[(name, dynamics)] = factory
