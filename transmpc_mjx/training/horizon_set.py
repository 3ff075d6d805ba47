"""Horizon sets: one fixed-horizon network per N, trained one after another (MPC-MLP).

An architecture whose horizon is part of its shape (``Policy.fixed_horizon``) cannot change N, so
serving N = 5, 10, 15, 20 takes four networks. ``train_horizon_set`` trains them with the same
config (only ``model["horizon"]`` differs) into ``run_dir/N<n>/`` and writes a manifest, so
``load_controller(run_dir)`` returns one controller that serves every listed N.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from transmpc_mjx.training.config import TrainConfig

if TYPE_CHECKING:
    from transmpc_mjx.training.run import TrainResult

MANIFEST = "horizon_set.json"


def member_folder(run_dir: Path, horizon: int) -> Path:
    return Path(run_dir) / f"N{horizon}"


def member_config(config: TrainConfig, horizon: int) -> TrainConfig:
    """The config of the member serving ``horizon``."""
    if not 1 <= horizon <= config.n_max:
        raise ValueError(f"horizon {horizon} is out of range 1..n_max={config.n_max}")
    return config.replace(model={**config.model, "horizon": int(horizon)})


def train_horizon_set(config: TrainConfig, horizons, run_dir: str | Path, make_callback=None,
                      **train_kwargs) -> dict[int, TrainResult]:
    """Train one member per horizon, in order of N.

    ``make_callback(horizon, member_config)``, if given, returns the progress callback of that
    member's run; ``train_kwargs`` go to :func:`train` (resume, time_limit, ...).
    """
    from transmpc_mjx.training.run import train  # jax; the layout helpers here need none

    horizons = sorted({int(n) for n in horizons})
    if not horizons:
        raise ValueError("a horizon set needs at least one horizon")
    configs = {n: member_config(config, n) for n in horizons}  # validate every N before training any
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / MANIFEST).write_text(json.dumps({"horizons": horizons, "policy": config.policy}, indent=2))
    callback = lambda n: make_callback(n, configs[n]) if make_callback else None
    return {n: train(configs[n], member_folder(run_dir, n), callback=callback(n), **train_kwargs) for n in horizons}


def member_folders(run_dir: str | Path) -> dict[int, Path]:
    """``{N: folder}`` of a horizon set's manifest (checked to exist)."""
    run_dir = Path(run_dir)
    try:
        horizons = json.loads((run_dir / MANIFEST).read_text())["horizons"]
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise ValueError(f"{run_dir / MANIFEST} is malformed: {error}") from None
    folders = {int(n): member_folder(run_dir, int(n)) for n in horizons}
    missing = [str(f) for f in folders.values() if not f.is_dir()]
    if missing:
        raise ValueError(f"horizon set {run_dir} lacks member folder(s) {missing}")
    return folders
