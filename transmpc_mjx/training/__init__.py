"""Training: configuration, the compiled loop, checkpoints, and the ``train`` entry point."""
from transmpc_mjx.training.config import PRESETS, TrainConfig, parse_overrides, preset_config
from transmpc_mjx.training.run import TrainResult, build, train

__all__ = ["PRESETS", "TrainConfig", "TrainResult", "build", "parse_overrides", "preset_config", "train"]
