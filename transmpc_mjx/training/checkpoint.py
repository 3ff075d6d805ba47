"""Orbax checkpoints: the full training state for resuming, and a small policy folder for use.

Layout of a run folder::

    config.json        the TrainConfig (every value that affects the result)
    train_state/<step> full TrainState (parameters, optimiser, environments, buffer, RNG, step),
                       written by orbax's CheckpointManager, which finalises each step atomically
                       (a temporary folder renamed when complete), so a killed run never leaves a
                       half-written checkpoint behind
    policy/            parameters only, what :func:`transmpc_mjx.load_controller` reads
    log.jsonl          one line of metrics per chunk
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import jax
import orbax.checkpoint as ocp

from transmpc_mjx.training.config import TrainConfig

CONFIG_FILE, LOG_FILE, POLICY_DIR, STATE_DIR = "config.json", "log.jsonl", "policy", "train_state"


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def state_manager(run_dir: Path, max_to_keep: int = 2) -> ocp.CheckpointManager:
    options = ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True)
    return ocp.CheckpointManager(Path(run_dir).absolute() / STATE_DIR, options=options)


def save_train_state(manager: ocp.CheckpointManager, step: int, state) -> None:
    manager.save(step, args=ocp.args.StandardSave(state))
    manager.wait_until_finished()


def restore_train_state(manager: ocp.CheckpointManager, template):
    """The latest saved TrainState, shaped like ``template`` (None if there is none)."""
    step = manager.latest_step()
    if step is None:
        return None
    abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, template)
    return manager.restore(step, args=ocp.args.StandardRestore(abstract))


def save_policy(run_dir: Path, params) -> None:
    """Write the parameters to ``run_dir/policy`` atomically (temporary folder, then rename)."""
    run_dir = Path(run_dir).absolute()
    target = run_dir / POLICY_DIR
    staging = run_dir / f".{POLICY_DIR}.tmp"
    shutil.rmtree(staging, ignore_errors=True)
    checkpointer = ocp.StandardCheckpointer()
    checkpointer.save(staging, params)
    checkpointer.wait_until_finished()
    old = run_dir / f".{POLICY_DIR}.old"
    shutil.rmtree(old, ignore_errors=True)
    if target.exists():
        os.replace(target, old)
    os.replace(staging, target)
    shutil.rmtree(old, ignore_errors=True)


def load_policy_params(run_dir: Path):
    path = Path(run_dir).absolute() / POLICY_DIR
    if not path.is_dir():
        raise ValueError(f"{run_dir} holds no trained policy (no {POLICY_DIR}/ folder)")
    return ocp.StandardCheckpointer().restore(path)


def save_config(run_dir: Path, config: TrainConfig) -> None:
    write_text_atomic(Path(run_dir) / CONFIG_FILE, config.to_json())


def load_config(run_dir: Path) -> TrainConfig:
    path = Path(run_dir) / CONFIG_FILE
    if not path.is_file():
        raise ValueError(f"{run_dir} is not a TransMPC run folder (no {CONFIG_FILE})")
    return TrainConfig.from_json(path.read_text())


def append_log(run_dir: Path, record: dict) -> None:
    with (Path(run_dir) / LOG_FILE).open("a") as fh:
        fh.write(json.dumps(record) + "\n")


def truncate_log(run_dir: Path, step: int) -> None:
    """Drop log lines written after ``step`` (a resumed run rewrites them)."""
    path = Path(run_dir) / LOG_FILE
    if path.is_file():
        kept = [line for line in path.read_text().splitlines() if line and json.loads(line)["step"] <= step]
        write_text_atomic(path, "".join(line + "\n" for line in kept))
