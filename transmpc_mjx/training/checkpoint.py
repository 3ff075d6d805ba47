"""Orbax checkpoints: the full training state for resuming, and a small policy folder for use.

``train_state/<step>`` holds the full TrainState (parameters, optimiser, environments, buffer,
RNG, step), written by orbax's CheckpointManager, which finalises each step atomically (a
temporary folder renamed when complete), so a killed run never leaves a half-written checkpoint
behind. ``policy/`` holds the final parameters only, ``best/`` the policy the validation score
chose (a run folder of its own); reading it checks every file it needs and every
parameter's shape, so a damaged or mismatched folder is an error that names the file. The rest
of the run folder (config, log) is :mod:`transmpc_mjx.training.run_folder`.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import jax
import orbax.checkpoint as ocp

from transmpc_mjx.training.run_folder import (BEST_DIR, BEST_FILE, CONFIG_FILE, POLICY_DIR, STATE_DIR,  # noqa: F401
                                              load_config, swap_siblings)

# orbax's metadata files, JSON; array data lives in OCDBT files (manifest.ocdbt, d/).
POLICY_METADATA = ("_METADATA", "_sharding")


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
    _replace_folder(Path(run_dir).absolute() / POLICY_DIR, lambda staging: _write_params(staging, params))


def save_best(run_dir: Path, params, config_text: str, choice: dict) -> None:
    """Write ``run_dir/best``, a run folder of its own (``config.json``, ``policy/`` and
    ``best.json`` saying which iteration it is and why), atomically as one folder: it is what
    ``load_controller(run_dir / "best")`` reads."""
    def write(staging: Path) -> None:
        staging.mkdir(parents=True)
        _write_params(staging / POLICY_DIR, params)
        (staging / CONFIG_FILE).write_text(config_text)
        (staging / BEST_FILE).write_text(json.dumps(choice, indent=2) + "\n")
    _replace_folder(Path(run_dir).absolute() / BEST_DIR, write)


def _write_params(folder: Path, params) -> None:
    checkpointer = ocp.StandardCheckpointer()
    checkpointer.save(folder, params)
    checkpointer.wait_until_finished()


def _replace_folder(target: Path, write) -> None:
    """``write(staging)`` into a temporary sibling of ``target``, then swap it in by renames, so
    a killed run leaves either the old folder or the new one, never half of one."""
    staging, old = swap_siblings(target)
    shutil.rmtree(staging, ignore_errors=True)
    write(staging)
    shutil.rmtree(old, ignore_errors=True)
    if target.exists():
        os.replace(target, old)
    os.replace(staging, target)
    shutil.rmtree(old, ignore_errors=True)


def policy_digest(run_dir: Path) -> str:
    """SHA-256 over the files of ``run_dir/policy`` (names and contents, in sorted order): which
    parameters a run folder held, even after the folder is retrained or deleted."""
    digest = hashlib.sha256()
    root = Path(run_dir) / POLICY_DIR
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def load_policy_params(run_dir: Path, template):
    """The parameters in ``run_dir/policy``, checked against ``template`` (the shapes the config's
    architecture has, e.g. ``jax.eval_shape(policy.init, key)``).

    Raises ValueError naming the damaged file (empty or truncated metadata, an unreadable array)
    or the parameters whose shape or dtype differ from what config.json describes.
    """
    path = Path(run_dir).absolute() / POLICY_DIR
    if not path.is_dir():
        raise ValueError(f"{run_dir} holds no trained policy (no {POLICY_DIR}/ folder)")
    for name in POLICY_METADATA:
        _check_json(path / name)
    try:
        params = _restore_here(path)
    except Exception as error:  # orbax and TensorStore raise many types, each with pages of spec
        reason = str(error).split(" [tensorstore_spec=")[0].strip()
        raise ValueError(f"{path} is damaged: {reason[:600]}") from None
    mismatches = _mismatches(params, template)
    if mismatches:
        raise ParameterMismatch(mismatches, f"{path} does not match {Path(run_dir) / CONFIG_FILE} (was one of them edited?): "
                         + "; ".join(mismatches[:5]) + (f"; and {len(mismatches) - 5} more" if len(mismatches) > 5 else ""))
    return params


def _restore_here(path: Path):
    """The arrays of an orbax folder on this process's first device (where JAX puts arrays unless
    ``jax_default_device`` is set). orbax would otherwise place
    each array where it was saved (``_sharding`` names the device), so a policy saved from a GPU
    could not be read on a machine without one ("topology mismatch")."""
    checkpointer = ocp.StandardCheckpointer()
    saved = checkpointer.metadata(path).item_metadata
    here = jax.sharding.SingleDeviceSharding(jax.devices()[0])
    return checkpointer.restore(path, jax.tree.map(lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype, sharding=here), saved))


def _check_json(path: Path) -> None:
    if not path.is_file():
        raise ValueError(f"{path.parent} is damaged: {path.name} is missing")
    text = path.read_text(errors="replace")
    try:
        json.loads(text)
    except json.JSONDecodeError as error:
        state = "empty" if not text.strip() else f"not valid JSON ({error}; truncated?)"
        raise ValueError(f"{path} is damaged: {state}") from None


class ParameterMismatch(ValueError):
    """Saved parameters that do not fit an architecture; ``lines`` names each difference."""

    def __init__(self, lines: list[str], message: str):
        super().__init__(message)
        self.lines = lines


def _mismatches(params, template) -> list[str]:
    """Differences between saved parameters and the architecture's, one line each."""
    flat = lambda tree: {jax.tree_util.keystr(k): v for k, v in jax.tree_util.tree_flatten_with_path(tree)[0]}
    saved, expected = flat(params), flat(template)
    lines = [f"{key} is missing from policy/" for key in sorted(expected.keys() - saved.keys())]
    lines += [f"{key} is in policy/ but not in the architecture" for key in sorted(saved.keys() - expected.keys())]
    for key in sorted(saved.keys() & expected.keys()):
        a, b = saved[key], expected[key]
        if tuple(a.shape) != tuple(b.shape) or a.dtype != b.dtype:
            lines.append(f"{key} is {a.dtype}{list(a.shape)} in policy/ but {b.dtype}{list(b.shape)} in the architecture")
    return lines
