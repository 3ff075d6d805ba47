"""Shared by this folder's diagnostics: a run folder loaded as its trainer sees it, and fresh training resets of
its own task (the trainer's reset sampler: reset spread, reference family and horizons of the run's config)."""
import jax

from transmpc_mjx.training import build
from transmpc_mjx.training.checkpoint import load_config, load_policy_params


def load_run(run):
    """(config, policy, trainer, plant, params) of a run folder."""
    config = load_config(run)
    policy, trainer = build(config)
    params = load_policy_params(run, trainer.init(jax.random.PRNGKey(0)).params)
    return config, policy, trainer, trainer.plant, params


def training_resets(trainer, seed: int, n: int):
    """``n`` fresh episodes' start states, reference windows and horizons (drawn by the trainer's own sampler)."""
    return trainer.sample_problems(jax.random.PRNGKey(seed), n)
