"""Algorithm 1 of the paper as one compiled function per chunk of iterations.

Each iteration: every environment applies the first action of the current policy and its new
state (with its reference window) enters the replay buffer, environments reset every M steps, when
they leave the model's validity, or when they have lost the reference (stage cost above
``reset_cost``: a car 50 m off its path teaches nothing about tracking, and its huge V would
dominate the mean cost); then one Adam step on the mean N-step cost V of a minibatch
of buffered states, each with its own horizon N ~ U[1, N_max]. ``lax.scan`` runs ``chunk``
iterations per device call, so the host only logs and checkpoints.

Data parallelism: the environments and the minibatch are sharded over ``config.devices``
accelerators (0: all visible) along one mesh axis, the parameters, optimiser state and buffer are
replicated, and XLA inserts the gradient all-reduce; on one device this is the plain program.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.plants import Plant
from transmpc_mjx.policies import Policy
from transmpc_mjx.training.buffer import ReplayBuffer
from transmpc_mjx.training.checkpoint import ParameterMismatch, load_policy_params, policy_digest
from transmpc_mjx.training.config import TrainConfig
from transmpc_mjx.training.run_folder import load_config
from transmpc_mjx.training.validation import closed_loop_costs, make_validation_set, validation_metrics


@struct.dataclass
class Environments:
    states: jax.Array    # (n_envs, n_s)
    tables: jax.Array    # (n_envs, episode_len + n_max + 1, n_ref) reference rows of each episode
    t: jax.Array         # (n_envs,) row of ``tables`` the current state belongs to
    horizons: jax.Array  # (n_envs,) horizon used for acting in this episode


@struct.dataclass
class TrainState:
    params: Any          # the current iterate, which the optimiser updates
    average: Any         # the policy: the moving average of the iterates (``TrainConfig.ema_decay``)
    opt_state: Any
    envs: Environments
    buffer: ReplayBuffer
    key: jax.Array
    step: jax.Array


def make_optimizer(config: TrainConfig) -> optax.GradientTransformation:
    schedule = optax.cosine_decay_schedule(config.learning_rate, config.steps,
                                           alpha=config.final_learning_rate / config.learning_rate)
    return optax.chain(optax.clip_by_global_norm(config.grad_clip), optax.adam(schedule))


def update_average(average, params, step, decay: float):
    """The moving average after iterate number ``step`` (0-based): its decay ramps up as
    min(decay, (1 + step) / (10 + step)), so early iterates do not linger; decay 0 is the iterate."""
    rate = jnp.minimum(decay, (1.0 + step) / (10.0 + step))
    return jax.tree.map(lambda a, p: rate * a + (1.0 - rate) * p, average, params)


def initial_policy(config: TrainConfig, template):
    """The trained policy of run folder ``config.init_from`` as a run's starting parameters, and a
    record of it (the folder and the SHA-256 of its policy files). The source must have the same
    policy, N_max and parameter shapes; the plant may differ (its model, e.g. analytic -> MJX), and
    so may what leaves the parameters alone (the compute dtype, defaults spelled out or not)."""
    source = Path(config.init_from)
    try:
        saved = load_config(source)
        differences = [f"{name} {getattr(saved, name)!r} (this run: {getattr(config, name)!r})"
                       for name in ("policy", "n_max") if getattr(saved, name) != getattr(config, name)]
        if differences:
            raise ValueError("fine-tuning needs the same policy and N_max; the source has " + "; ".join(differences))
        try:
            params = load_policy_params(source, template)
        except ParameterMismatch as mismatch:
            raise ValueError(f"fine-tuning needs the same architecture; the source has model {saved.model!r} "
                             f"(this run: {config.model!r}), whose parameters differ: " + "; ".join(mismatch.lines[:3])) from None
    except ValueError as error:
        raise ValueError(f"init_from={config.init_from!r}: {error}") from None
    return jax.tree.map(jnp.asarray, params), {"init_from": str(source.resolve()), "policy_sha256": policy_digest(source)}


def reference_window(table, t, n_max: int):
    """Tokens r_{t+1} .. r_{t+n_max} from an episode's reference table."""
    return jax.lax.dynamic_slice_in_dim(table, t + 1, n_max, axis=0)


def sample_horizons(key, shape, policy: Policy):
    if policy.fixed_horizon is not None:
        return jnp.full(shape, policy.fixed_horizon, jnp.int32)
    return jax.random.randint(key, shape, 1, policy.n_max + 1)


def data_mesh(config: TrainConfig) -> Mesh:
    """A one-axis ("data") mesh over the devices the config asks for."""
    available = jax.devices()
    count = config.devices or len(available)
    if count > len(available):
        raise ValueError(f"config asks for {count} devices but only {len(available)} are visible")
    for name in ("n_envs", "batch_size"):
        if getattr(config, name) % count:
            raise ValueError(f"{name} ({getattr(config, name)}) must be divisible by the {count} devices")
    return Mesh(np.array(available[:count]), ("data",))


class Trainer:
    """Builds the pure functions of a training run: ``init(key)`` and ``run_chunk(state)``."""

    def __init__(self, config: TrainConfig, plant: Plant, policy: Policy):
        self.config, self.plant, self.policy = config, plant, policy
        self.optimizer = make_optimizer(config)
        self.table_len = config.episode_len + config.n_max + 1
        self.mesh = data_mesh(config)
        self.replicated = NamedSharding(self.mesh, PartitionSpec())
        self.sharded = NamedSharding(self.mesh, PartitionSpec("data"))
        self.evaluation_set = jax.jit(self._evaluation_set)(jax.random.fold_in(jax.random.PRNGKey(config.seed), 1))
        self.validation = make_validation_set(plant, policy)
        self.run_chunk = jax.jit(self._run_chunk, donate_argnums=0)

    # ----------------------------------------------------------------- environments
    def _start(self, k_ref, k_state, k_physics):
        """The plant's part of a reset: an episode's reference table and its start state (with
        the episode's physical parameters where the model randomises them)."""
        table = self.plant.sample_training_reference(k_ref, self.table_len)
        s = self.plant.embed(self.plant.sample_initial_state(k_state, table))
        if self.plant.randomize is not None:
            s = self.plant.randomize(k_physics, s)
        return s, table

    def _reset(self, key, n, start=None):
        """``n`` fresh episodes; ``start`` is the batched :meth:`_start` (``init`` passes it
        compiled, so that its program is the plant's alone, shared by every policy on it)."""
        # split in 4 (the physics key last): the first three keys are those of a split in 3, as before it existed
        k_ref, k_state, k_h, k_physics = jnp.moveaxis(
            jax.vmap(lambda k: jax.random.split(k, 4))(jax.random.split(key, n)), 1, 0)
        states, tables = (start or jax.vmap(self._start))(k_ref, k_state, k_physics)
        horizons = jax.vmap(lambda k: sample_horizons(k, (), self.policy))(k_h)
        return Environments(states=states, tables=tables, t=jnp.zeros(n, jnp.int32), horizons=horizons)

    def sample_problems(self, key, n: int):
        """``(states, references, horizons)`` of ``n`` fresh episodes' first steps, drawn as training
        draws its resets (the task's reference family, reset spread and horizon sampler): the
        training distribution's start problems, for diagnostics of a run on the states it trains on."""
        envs = self._reset(key, n)
        return envs.states, self._windows(envs), envs.horizons

    def _windows(self, envs: Environments):
        return jax.vmap(reference_window, in_axes=(0, 0, None))(envs.tables, envs.t, self.config.n_max)

    def _act(self, params, envs: Environments):
        def first_action(s, reference, horizon):
            return self.policy.apply(params, self.plant.observe(s), reference, horizon)[0]
        return jax.vmap(first_action)(envs.states, self._windows(envs), envs.horizons)

    def _sample_phase(self, params, envs: Environments, key):
        actions = self._act(params, envs)
        stepped = Environments(states=jax.vmap(self.plant.step)(envs.states, actions), tables=envs.tables,
                               t=envs.t + 1, horizons=envs.horizons)
        observed = jax.vmap(self.plant.observe)(stepped.states)
        valid = jax.vmap(self.plant.check_state)(observed)
        rows = jax.vmap(lambda table, t: table[t])(stepped.tables, stepped.t)
        lost = jax.vmap(self.plant.jax_cost)(observed, rows, actions) > self.config.reset_cost
        done = (~valid) | lost | (stepped.t >= self.config.episode_len)
        fresh = self._reset(key, envs.t.shape[0])
        envs = jax.tree.map(lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b),
                            fresh, stepped)
        return envs, {"invalid_env_fraction": jnp.mean(~valid), "lost_env_fraction": jnp.mean(lost & valid)}

    # ----------------------------------------------------------------- learning
    def state_costs(self, params, states, references, horizons):
        """V of the policy's actions for each state."""
        def cost(s, reference, horizon):
            actions = self.policy.apply(params, self.plant.observe(s), reference, horizon)
            return rollout_cost(self.plant, s, actions, reference, horizon, self.config.rollout_unroll)[0]
        return jax.vmap(cost)(states, references, horizons)

    def loss(self, params, states, references, horizons):
        """(objective, V of each state): what the gradient step minimises, by ``config.objective``."""
        values = self.state_costs(params, states, references, horizons)
        if self.config.objective == "mean_log_cost":
            return jnp.log(values + 1e-6).mean(), values
        return values.mean(), values

    def _learn_phase(self, params, opt_state, buffer: ReplayBuffer, key):
        k_batch, k_h = jax.random.split(key)
        states, references = buffer.sample(k_batch, self.config.batch_size)
        horizons = sample_horizons(k_h, (self.config.batch_size,), self.policy)
        states, references, horizons = jax.lax.with_sharding_constraint((states, references, horizons), self.sharded)
        (loss, values), grads = jax.value_and_grad(self.loss, has_aux=True)(params, states, references, horizons)
        updates, new_opt_state = self.optimizer.update(grads, opt_state, params)
        new_params = optax.apply_updates(params, updates)
        finite = jnp.isfinite(loss) & jnp.all(jnp.array([jnp.all(jnp.isfinite(g)) for g in jax.tree.leaves(grads)]))
        keep = lambda new, old: jax.tree.map(lambda a, b: jnp.where(finite, a, b), new, old)
        metrics = {"loss": values.mean(), "objective": loss, "cost_per_step": jnp.mean(values / horizons),
                   "grad_norm": optax.global_norm(grads), "skipped": 1.0 - finite}
        return keep(new_params, params), keep(new_opt_state, opt_state), metrics

    def _evaluation_set(self, key, size: int = 256):
        """Held-out reset states with every horizon in turn: the cost curve logged per chunk."""
        states, references, _ = self.sample_problems(key, size)
        horizons = 1 + jnp.arange(size, dtype=jnp.int32) % self.policy.n_max
        if self.policy.fixed_horizon is not None:
            horizons = jnp.full(size, self.policy.fixed_horizon, jnp.int32)
        return states, references, horizons

    def evaluation_cost(self, params):
        """Mean cost per step, V / N, of the policy on the held-out set."""
        states, references, horizons = self.evaluation_set
        return jnp.mean(self.state_costs(params, states, references, horizons) / horizons)

    def evaluate(self, params) -> dict:
        """What every chunk logs about the current policy: the held-out cost per step and, for
        plants with validation paths, the closed-loop J there (``training.validation``)."""
        metrics = {"eval_cost_per_step": self.evaluation_cost(params)}
        if self.validation is not None:
            costs = closed_loop_costs(self.plant, self.policy, params, self.validation)
            metrics.update(validation_metrics(costs, self.validation))
        return metrics

    # ----------------------------------------------------------------- the run
    def init(self, key) -> TrainState:
        # The policy's init and the resets' plant part run compiled: op by op, the reference
        # sampling and (for MJX) the embedding compile hundreds of small programs, tens of seconds
        # on a CPU.
        k_params, k_envs, k_fill, k_run = jax.random.split(key, 4)
        params = jax.jit(self.policy.init)(k_params)
        start = jax.jit(jax.vmap(self._start))
        envs = self._reset(k_envs, self.config.n_envs, start)
        n_s = envs.states.shape[1]
        buffer = ReplayBuffer.empty(self.config.buffer_size, n_s, self.config.n_max, self.plant.n_ref)
        seed_envs = self._reset(k_fill, min(self.config.buffer_size, 8 * self.config.batch_size), start)
        buffer = buffer.add(seed_envs.states, self._windows(seed_envs))
        state = TrainState(params=params, average=params, opt_state=self.optimizer.init(params), envs=envs,
                           buffer=buffer, key=k_run, step=jnp.zeros((), jnp.int32))
        return self.start_from(state, params)

    def start_from(self, state: TrainState, params) -> TrainState:
        """``state`` with ``params`` as both the iterate and its moving average, placed on the mesh
        (a run's start, random or a fine-tune's: Adam's moments start at zero whatever the parameters)."""
        state = state.replace(params=params, average=jax.tree.map(jnp.copy, params))
        return jax.device_put(state, self.shardings(state))

    def shardings(self, state: TrainState) -> TrainState:
        """Where each part of the training state lives: environments split, the rest replicated."""
        placement = jax.tree.map(lambda _: self.replicated, state)
        return placement.replace(envs=jax.tree.map(lambda _: self.sharded, state.envs))

    def _iteration(self, state: TrainState, _):
        key, k_reset, k_learn = jax.random.split(state.key, 3)
        envs, env_metrics = self._sample_phase(state.average, state.envs, k_reset)
        envs = jax.lax.with_sharding_constraint(envs, self.sharded)
        buffer = state.buffer.add(envs.states, self._windows(envs))
        params, opt_state, metrics = self._learn_phase(state.params, state.opt_state, buffer, k_learn)
        metrics.update(env_metrics)
        average = update_average(state.average, params, state.step, self.config.ema_decay)
        return TrainState(params=params, average=average, opt_state=opt_state, envs=envs, buffer=buffer,
                          key=key, step=state.step + 1), metrics

    def _run_chunk(self, state: TrainState):
        state, metrics = jax.lax.scan(self._iteration, state, None, length=self.config.chunk)
        summary = {k: jnp.mean(v) for k, v in metrics.items()}
        summary["loss_last"] = metrics["loss"][-1]
        summary["skipped"] = jnp.sum(metrics["skipped"])
        summary.update(self.evaluate(state.average))
        return state, summary
