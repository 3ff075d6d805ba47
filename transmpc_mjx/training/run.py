"""``train(config, run_dir)``: the whole training run behind one call, with checkpoints and resume."""
from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import jaxlib
import numpy as np

from transmpc_mjx.plants import Plant, resolve
from transmpc_mjx.plants.naming import TRAINABLE_KINDS
from transmpc_mjx.policies import Policy, count_parameters, make_policy
from transmpc_mjx.training import checkpoint, run_folder
from transmpc_mjx.training.config import TrainConfig
from transmpc_mjx.training.loop import Trainer, TrainState, initial_policy
from transmpc_mjx.training.validation import score_description


@dataclass
class TrainResult:
    config: TrainConfig
    policy: Policy
    params: dict
    metrics: list[dict]
    state: TrainState


def build(config: TrainConfig) -> tuple[Policy, Trainer]:
    """The policy and trainer a config describes (validates plant and policy names)."""
    plant = resolve(config.plant, config.dynamics, config.task, config.physics)
    if plant.dynamics_kind not in TRAINABLE_KINDS:
        raise ValueError(f"plant {config.plant!r} on its {plant.dynamics_kind} model steps on the host and cannot be "
                         f"trained through; train on one of {', '.join(TRAINABLE_KINDS)}")
    policy = make_policy(config.policy, plant, config.n_max, **config.model)
    return policy, Trainer(config, plant, policy)


def load_run(run_dir: str | Path) -> tuple[Policy, Trainer, dict]:
    """A trained run folder as its trainer sees it: the policy and trainer its ``config.json``
    describes and the parameters in its ``policy/``; for diagnostics that need the run's own task
    (``trainer.evaluate``, ``trainer.sample_problems``). Deployment loads with ``load_controller``."""
    policy, trainer = build(run_folder.load_config(run_dir))
    params = checkpoint.load_policy_params(run_dir, jax.eval_shape(policy.init, jax.random.PRNGKey(0)))
    return policy, trainer, params


def train(config: TrainConfig, run_dir: str | Path | None = None, resume: bool = False,
          callback: Callable[[dict], None] | None = None, stop_after: int | None = None,
          time_limit: float | None = None, overwrite: bool = False) -> TrainResult:
    """Train a policy; checkpoint into ``run_dir`` every ``config.checkpoint_every`` iterations,
    and keep the policy with the best validation score (``val_score``) as ``run_dir/best``.

    Args:
      config: the run's configuration.
      run_dir: folder for config, checkpoints, policy and log (None: nothing is written).
      resume: continue from the last checkpoint in ``run_dir`` (its config must equal ``config``;
        a run killed before its first checkpoint starts again from iteration 0).
      callback: called with each chunk's metrics (the CLI draws its progress bar from it); the
        first chunk's record also says how long everything before it took (``compile_seconds``:
        building, the initial evaluation and compiling the chunk).
      stop_after: stop after this many iterations in total (simulates an interrupted run).
      time_limit: stop after the first chunk that ends past this many seconds; the state is
        checkpointed (``--resume`` continues it) and the policy written, and the log's last line
        says ``stopped_early`` (the learning-rate schedule was not finished).
      overwrite: delete the run ``run_dir`` holds and start over.
    Returns:
      the policy, its final parameters, per-chunk metrics and the final training state.
    """
    started = time.perf_counter()
    plan = None if run_dir is None else run_folder.plan_run(run_dir, config, resume, overwrite)
    policy, trainer = build(config)
    state = trainer.init(jax.random.PRNGKey(config.seed))
    manager = None
    if run_dir is not None:
        run_dir = Path(run_dir)
        run_folder.recover_swaps(run_dir)
        if plan.clear:
            run_folder.clear_run(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        run_folder.save_config(run_dir, config)
        manager = checkpoint.state_manager(run_dir)
        if plan.restore:
            state = checkpoint.restore_train_state(manager, state)
            run_folder.truncate_log(run_dir, int(state.step))
        run_folder.append_log(run_dir, environment(trainer.plant, int(state.step)), run_folder.ENVIRONMENT_FILE)
    if config.init_from and not (plan is not None and plan.restore):  # a resumed run has its own state
        params, source = initial_policy(config, state.params)
        state = trainer.start_from(state, params)
        if run_dir is not None:
            run_folder.write_text_atomic(run_dir / run_folder.INIT_FILE, json.dumps(source, indent=2) + "\n")
    metrics: list[dict] = []
    out_of_time = False
    best = None if run_dir is None else BestPolicy(run_dir, config, score_description(trainer.validation),
                                                   run_folder.truncate_best(run_dir, int(state.step)))
    if int(state.step) == 0:
        initial = {"step": 0, **{k: float(v) for k, v in jax.device_get(jax.jit(trainer.evaluate)(state.average)).items()}}
        metrics.append(initial)
        if run_dir is not None:
            run_folder.append_log(run_dir, initial)
            best.offer(initial, state.average)
    total = config.steps if stop_after is None else min(stop_after, config.steps)
    run_started = time.perf_counter()
    if int(state.step) < total:  # compiled apart, so that chunk times (and the CLI's ETA) exclude it
        trainer.run_chunk.lower(state).compile()
    compile_seconds = time.perf_counter() - started
    while int(state.step) < total:
        chunk_started = time.perf_counter()
        state, summary = trainer.run_chunk(state)
        record = {k: float(v) for k, v in jax.device_get(summary).items()}
        record.update(step=int(state.step), seconds=time.perf_counter() - chunk_started,
                      parameters=count_parameters(state.params))
        if compile_seconds is not None:  # the first chunk of this process
            record["compile_seconds"], compile_seconds = compile_seconds, None
        metrics.append(record)
        out_of_time = time_limit is not None and time.perf_counter() - run_started > time_limit
        if out_of_time and record["step"] < config.steps:
            record["stopped_early"] = True
        if run_dir is not None:
            run_folder.append_log(run_dir, record)
            best.offer(record, state.average)
            if record["step"] % config.checkpoint_every == 0 or record["step"] == config.steps or out_of_time:
                best.write()
                checkpoint.save_train_state(manager, record["step"], state)
        if callback is not None:
            callback(record)
        if out_of_time:
            break
    if run_dir is not None and (int(state.step) == config.steps or out_of_time):
        checkpoint.save_policy(run_dir, state.average)
    if manager is not None:
        manager.close()
    params = jax.device_get(state.average)
    return TrainResult(config=config, policy=policy, params=params, metrics=metrics, state=state)


def environment(plant: Plant, step: int) -> dict:
    """Where this process trains from iteration ``step``: what the config does not say but the result
    can depend on at the level of rounding (the backend, and through it the MJX differentiation mode;
    the compiler's version and flags; the default matmul precision, which a GPU runs as TF32)."""
    record = {"step": step, "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "python": platform.python_version(), "jax": jax.__version__, "jaxlib": jaxlib.__version__,
              "backend": jax.default_backend(), "devices": [device.device_kind for device in jax.devices()],
              "cpu_architecture": platform.machine(), "xla_flags": os.environ.get("XLA_FLAGS", ""),
              "matmul_precision": jax.config.jax_default_matmul_precision or "default"}
    if plant.dynamics_kind == "mjx":
        import mujoco

        info = plant.model.info  # a hand-built MJX model may not say how its step is differentiated
        record.update(mujoco=mujoco.__version__, mjx_gradient=info.get("gradient"), mjx_unroll=info.get("unroll"),
                      mjx_linalg=info.get("linalg"))
    return record


class BestPolicy:
    """The run's policy with the lowest validation score so far (``val_score``; ties keep the
    earlier, less trained one), written as ``run_dir/best`` with the training-state checkpoints,
    so ``best/`` never names an iteration that a resumed run would repeat."""

    def __init__(self, run_dir: Path, config: TrainConfig, label: str, score: float = float("inf")):
        self.run_dir, self.config, self.label, self.score = run_dir, config, label, score
        self.pending = None  # (choice, host parameters) better than what best/ holds, not yet written

    def offer(self, record: dict, params) -> None:
        score = record.get("val_score")
        if score is not None and np.isfinite(score) and score < self.score:
            self.score = score
            choice = {"step": record["step"], "val_score": score, "val_ratio": record.get("val_ratio"),
                      "score": self.label}
            self.pending = choice, jax.device_get(params)  # a host copy: the next chunk donates the state

    def write(self) -> None:
        if self.pending is not None:
            choice, params = self.pending
            checkpoint.save_best(self.run_dir, jax.tree.map(jnp.asarray, params), self.config.to_json(), choice)
            self.pending = None
