"""How long compiling a training run takes, for the train CLI's "compiling (about N s)".

The time measured for the same kind of run (plant, dynamics, policy, preset) on this machine is
remembered in ``$XDG_CACHE_HOME/transmpc_mjx/compile_seconds.json`` (``~/.cache`` by default);
before the first such run the estimate comes from :data:`MEASURED`.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from transmpc_mjx.training.config import TrainConfig
from transmpc_mjx.training.run_folder import write_text_atomic

# Seconds before the first chunk (building, the initial evaluation and validation, compiling) of
# `python -m train --dynamics D --preset P`, 2026-12-16, 2 AMD EPYC cores shared with other jobs
# (load 3-4); the MJX default had not finished compiling after 200 s.
MEASURED = {("analytic", "default"): 80, ("analytic", "tiny"): 80, ("mjx", "default"): 200}
WHERE = "a 2-core CPU shared with other jobs"


def _file() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "transmpc_mjx" / "compile_seconds.json"


def _key(config: TrainConfig) -> str:
    return "|".join((config.plant, config.dynamics, config.policy, config.preset))


def _load() -> dict:
    try:
        return json.loads(_file().read_text())
    except (OSError, ValueError):  # none yet, or unreadable: no remembered times
        return {}


def estimate(config: TrainConfig) -> str | None:
    """``about N s, ...`` for a run of ``config`` (None where nothing is known)."""
    seconds = _load().get(_key(config))
    if seconds is not None:
        return f"about {seconds:.0f} s, as last time on this machine"
    measured = MEASURED.get((config.dynamics, config.preset))
    return None if measured is None else f"about {measured} s on {WHERE}"


def remember(config: TrainConfig, seconds: float) -> None:
    """Keep ``seconds`` as the estimate of the next such run (a read-only cache is skipped)."""
    times = {**_load(), _key(config): round(seconds, 1)}
    try:
        write_text_atomic(_file(), json.dumps(times, indent=1, sort_keys=True))
    except OSError:
        pass
