"""Training: configuration, the compiled loop, checkpoints, and the ``train`` entry point.

The configuration imports no jax; ``train``, ``build``, ``load_run`` and ``TrainResult`` load on first use.
"""
import importlib

from transmpc_mjx.training.config import PRESETS, TrainConfig, parse_overrides, preset_config

_RUN = ("TrainResult", "build", "load_run", "train")
__all__ = ["PRESETS", "TrainConfig", "TrainResult", "build", "load_run", "parse_overrides", "preset_config", "train"]


def __getattr__(name: str):
    if name not in _RUN:
        raise AttributeError(f"module 'transmpc_mjx.training' has no attribute {name!r}")
    return getattr(importlib.import_module("transmpc_mjx.training.run"), name)
