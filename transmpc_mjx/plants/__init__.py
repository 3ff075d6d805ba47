"""Plant registry: every plant is found by name, and the CLIs and tests enumerate it.

Names are ``<plant>`` for the analytic model and ``<plant>`` with ``dynamics="mjx"`` for its MJX
twin; a path to a plant spec file (``.toml``) loads a user's MJCF plant without library edits,
and a shipped example spec loads by its name (``cartpole``: ``mjcf/examples/cartpole.toml``).
"""
from __future__ import annotations

import dataclasses
from typing import Callable

from transmpc_mjx.plants.base import Plant
from transmpc_mjx.mjcf_files import example_specs

_FACTORIES: dict[tuple[str, str], Callable[[], Plant]] = {}


def register_plant(name: str, dynamics: str, factory: Callable[[], Plant]) -> None:
    """Make ``factory`` loadable as ``get_plant(name, dynamics)``."""
    _FACTORIES[(name, dynamics)] = factory


def list_plants() -> list[tuple[str, str]]:
    """All registered (name, dynamics) pairs, sorted."""
    _register_builtin()
    return sorted(_FACTORIES)


def get_plant(name: str, dynamics: str = "analytic", task_options: dict | None = None) -> Plant:
    """Build the plant ``name`` on the ``dynamics`` backend ("analytic" or "mjx").

    ``task_options`` are keyword arguments of the analytic plant's factory that shape its
    training task (for the vehicle: ``reference_family``, ``reset_spread``); the MJX twin takes
    its training references and resets from the analytic task built with them.
    """
    plant = _build(name, dynamics)
    if not task_options:
        return plant
    try:
        task = _FACTORIES[(name, "analytic")](**task_options)
    except (KeyError, TypeError) as error:
        raise ValueError(f"plant {name!r} takes no task options {sorted(task_options)} ({error})") from None
    return dataclasses.replace(plant, sample_training_reference=task.sample_training_reference,
                               sample_initial_state=task.sample_initial_state)


def _build(name: str, dynamics: str) -> Plant:
    _register_builtin()
    examples = example_specs()
    if name.endswith(".toml") or name in examples:
        from transmpc_mjx.plants.spec import load_spec_plant

        if dynamics != "mjx":
            raise ValueError(f"plant {name!r} is a plant spec (an MJCF plant): use dynamics 'mjx'")
        return load_spec_plant(examples.get(name, name))
    key = (name, dynamics)
    if key not in _FACTORIES:
        known = ", ".join(f"{n} ({d})" for n, d in sorted(_FACTORIES)) + f"; example specs (mjx): {', '.join(examples)}"
        if any(n == name for n, _ in _FACTORIES):
            raise ValueError(f"plant {name!r} has no {dynamics!r} dynamics; registered: {known}")
        raise ValueError(f"unknown plant {name!r}; registered: {known}")
    return _FACTORIES[key]()


_BUILTIN_DONE = False


def _register_builtin() -> None:
    global _BUILTIN_DONE
    if _BUILTIN_DONE:
        return
    _BUILTIN_DONE = True
    from transmpc_mjx.plants import diffdrive, vehicle

    def mjx_factory(name, **options):
        def make():  # imported on first use: loading MuJoCo MJX is slow and chatty
            from transmpc_mjx.plants import mjx_robots
            return getattr(mjx_robots, f"make_{name}_mjx")(**options)
        return make

    register_plant("vehicle", "analytic", vehicle.make_vehicle)
    register_plant("vehicle", "mjx", mjx_factory("vehicle"))
    for variant in diffdrive.VARIANTS:  # "diffdrive" (the hinge) and "diffdrive-smooth"
        register_plant(variant, "analytic", lambda variant=variant: diffdrive.make_diffdrive(variant))
        register_plant(variant, "mjx", mjx_factory("diffdrive", variant=variant))


__all__ = ["Plant", "get_plant", "list_plants", "register_plant"]
