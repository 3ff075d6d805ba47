"""Plants: a model (how a system moves) running a task (what it is asked to do).

Every plant is found by one name, ``<task>[:<model kind>]`` (``vehicle``, ``vehicle:mjx``,
``vehicle:contact``, ``diffdrive-smooth:mjx``, ``path/to/robot.toml``, ``cartpole``), read by
:func:`resolve` (:mod:`transmpc_mjx.plants.naming`); ``train``, ``eval``, ``eval plants`` and
the tests all use it. Models, tasks and their composition: :mod:`transmpc_mjx.plants.base`.

The names below load on first use, so parsing a name imports no jax or MuJoCo.
"""
import importlib

_EXPORTS = {"Plant": "base", "Model": "base", "Task": "base", "Mirror": "base", "Obstacles": "base",
            "compose": "base", "PlantRef": "naming", "parse": "naming", "resolve": "naming",
            "list_names": "naming", "get_plant": "naming", "list_plants": "naming", "register_plant": "naming"}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'transmpc_mjx.plants' has no attribute {name!r}")
    return getattr(importlib.import_module(f"transmpc_mjx.plants.{_EXPORTS[name]}"), name)
