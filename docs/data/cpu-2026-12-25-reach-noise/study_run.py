"""Shared by this folder's diagnostics: a run folder loaded as its trainer sees it, and fresh training resets of
its own task (the trainer's reset sampler: reset spread, reference family and horizons of the run's config)."""
import jax

from transmpc_mjx.training import load_run as load_training_run


def load_run(run):
    """(config, policy, trainer, plant, params) of a run folder."""
    policy, trainer, params = load_training_run(run)
    return trainer.config, policy, trainer, trainer.plant, params


def training_resets(trainer, seed: int, n: int):
    """``n`` fresh episodes' start states, reference windows and horizons (drawn by the trainer's own sampler)."""
    return trainer.sample_problems(jax.random.PRNGKey(seed), n)
