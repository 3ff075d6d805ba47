"""Every registered policy: shapes, bounds, padding invariance, gradients, learning, capacity.

Parametrised over ``list_policies()``, so a newly registered architecture is covered without
editing this file. Models are tiny here (compilation dominates the run time).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.plants import get_plant
from transmpc_mjx.policies import count_parameters, list_policies, make_policy
from transmpc_mjx.policies.bidirectional import reverse_valid
from transmpc_mjx.training import build, preset_config, train

N_MAX = 8
SIZES = {"d_embed": 16, "n_heads": 2, "d_ff": 16, "n_layers": 1, "mamba_layers": 1, "ttt_layers": 1}  # shared by name; each reads its keys
MLP_HORIZON = 5  # the one N the fixed-horizon MLP serves in these tests
PAPER_SIZES = {"d_embed": 256, "n_heads": 4, "d_ff": 256, "n_layers": 3}
PAPER_N_MAX = 20
# The paper (Sec. V-B) fixes MPC-MLP at 3 x 256, about 0.17 M parameters at N = 20: it is not
# capacity-matched (despite the paper's "similar parameter counts"), so it is exempt below.
NOT_CAPACITY_MATCHED = {"mlp"}


def sizes_for(name, sizes=SIZES):
    return {**sizes, "horizon": MLP_HORIZON} if name == "mlp" else dict(sizes)


@pytest.fixture(scope="module")
def plant():
    return get_plant("vehicle")


@pytest.fixture(scope="module", params=list_policies())
def built(request, plant):
    """A policy and its initial parameters plus noise: zero-initialised biases would make the
    padding tokens exactly zero, and a leak of them into real rows invisible."""
    policy = make_policy(request.param, plant, N_MAX, **sizes_for(request.param))
    params = jax.jit(policy.init)(jax.random.PRNGKey(0))
    leaves, tree = jax.tree.flatten(params)
    keys = jax.random.split(jax.random.PRNGKey(1), len(leaves))
    return policy, jax.tree.unflatten(tree, [p + 0.1 * jax.random.normal(k, p.shape) for p, k in zip(leaves, keys)])


def horizons_of(policy):
    return [policy.fixed_horizon] if policy.fixed_horizon else [1, 4, N_MAX - 1]


def sample_inputs(key, plant, batch):
    """Perturbed reset states with their reference windows (rows r_{t+1} .. r_{t+N_MAX})."""
    k_ref, k_state = jax.random.split(key)
    tables = jax.vmap(lambda k: plant.sample_training_reference(k, N_MAX + 1))(jax.random.split(k_ref, batch))
    states = jax.vmap(plant.sample_initial_state)(jax.random.split(k_state, batch), tables)
    return states, tables[:, 1:]


def test_reverse_valid_reverses_real_rows_only():
    x = jnp.arange(6.0)
    np.testing.assert_array_equal(reverse_valid(x, 4), [3, 2, 1, 0, 4, 5])
    np.testing.assert_array_equal(reverse_valid(reverse_valid(x, 4), 4), x)


def test_shape_and_bounds(built, plant):
    policy, params = built
    states, references = sample_inputs(jax.random.PRNGKey(1), plant, 16)
    references = references * 50.0  # far outside the training range: outputs must still be in the box
    apply = jax.jit(jax.vmap(policy.apply, in_axes=(None, 0, 0, None)))
    actions = apply(params, states, references, horizons_of(policy)[-1])
    assert actions.shape == (16, N_MAX, plant.n_u)
    assert np.all(np.isfinite(actions))
    assert np.all(actions >= np.asarray(plant.u_low)) and np.all(actions <= np.asarray(plant.u_high))


def test_padding_invariance(built, plant):
    """Actions for horizon N ignore the padding (random or NaN) and match an unpadded model.

    Where parameter shapes depend on N_max (the Transformer's positional table) no unpadded
    model exists with the same parameters; then only padding content is varied.
    """
    policy, params = built
    apply = jax.jit(policy.apply)
    states, references = sample_inputs(jax.random.PRNGKey(2), plant, 1)
    x, reference = states[0], references[0]
    for n in horizons_of(policy):
        real = jnp.arange(N_MAX)[:, None] < n
        base = apply(params, x, reference, n)[:n]
        garbage = jnp.where(real, reference, 1e3 * jax.random.normal(jax.random.PRNGKey(n), reference.shape))
        nan = jnp.where(real, reference, jnp.nan)
        np.testing.assert_allclose(apply(params, x, garbage, n)[:n], base, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(apply(params, x, nan, n)[:n], base, rtol=1e-5, atol=1e-6)
        unpadded = make_policy(policy.name, plant, n, **sizes_for(policy.name))
        if jax.tree.map(jnp.shape, jax.eval_shape(unpadded.init, jax.random.PRNGKey(0))) == jax.tree.map(jnp.shape, params):
            np.testing.assert_allclose(jax.jit(unpadded.apply)(params, x, reference[:n], n), base, rtol=1e-5, atol=1e-6)


def test_gradients_ignore_nan_padding(built, plant):
    """Parameter gradients stay finite and non-zero when the padding holds NaN (finite
    rollout-cost gradients are checked at every step of the learning test)."""
    policy, params = built
    states, references = sample_inputs(jax.random.PRNGKey(3), plant, 1)
    n = horizons_of(policy)[-1]
    nan = jnp.where(jnp.arange(N_MAX)[:, None] < n, references[0], jnp.nan)
    grads = jax.jit(jax.grad(lambda p: jnp.sum(policy.apply(p, plant.observe(states[0]), nan, n)[:n])))(params)
    leaves = jax.tree.leaves(grads)
    assert all(np.all(np.isfinite(g)) for g in leaves)
    assert sum(float(jnp.sum(jnp.abs(g))) for g in leaves) > 0.0


# The recurrent, state-space and test-time-training baselines compile the slowest (1-2 min each on 2
# cores): their learning check runs under `slow`; TransMPC and the MLP run in every test run.
LEARNING_CHECKS = [pytest.param(name, marks=pytest.mark.slow) if name in ("bigru", "mamba", "ttt") else name
                   for name in list_policies()]


@pytest.mark.parametrize("name", LEARNING_CHECKS)
def test_learns_on_tiny_problem(name):
    """Training lowers the held-out cost well below the box-centre (zero) action's, and every
    step's rollout-cost gradient is finite (the trainer counts the steps it had to skip).

    No input-independent action sequence beats the box centre by more than 0.1% on this set
    (checked by optimising one shared sequence, with the arc-length references of earlier
    versions), so a policy that ignores its inputs fails.
    The resets keep the full spread: the starts far from the reference are what an
    input-blind policy cannot serve.
    """
    config = preset_config("tiny").replace(policy=name, model=sizes_for(name), n_max=N_MAX, steps=80, chunk=80,
                                           checkpoint_every=80, task={"reset_spread": 1.0})
    result = train(config)
    evaluation = [m["eval_cost_per_step"] for m in result.metrics]
    centre = centre_action_cost(config)
    print(f"{name}: held-out cost per step {evaluation}, box centre {centre:.3f}")
    assert np.all(np.isfinite(evaluation))
    assert sum(m.get("skipped", 0.0) for m in result.metrics) == 0
    assert evaluation[-1] < 0.9 * centre


def centre_action_cost(config):
    """Held-out cost per step of always applying the centre of the input box."""
    _, trainer = build(config)
    states, references, horizons = trainer.evaluation_set
    centre = 0.5 * (jnp.asarray(trainer.plant.u_low) + jnp.asarray(trainer.plant.u_high))
    actions = jnp.broadcast_to(centre, (config.n_max, trainer.plant.n_u))
    values = jax.vmap(lambda s, r, n: rollout_cost(trainer.plant, s, actions, r, n)[0])(states, references, horizons)
    return float(jnp.mean(values / horizons))


@pytest.mark.parametrize("name", sorted(set(list_policies()) - NOT_CAPACITY_MATCHED))
def test_paper_size_parameters_match_transformer(name, plant):
    def parameters(policy_name):
        policy = make_policy(policy_name, plant, PAPER_N_MAX, **PAPER_SIZES)
        return count_parameters(jax.eval_shape(policy.init, jax.random.PRNGKey(0)))

    reference, count = parameters("transmpc"), parameters(name)
    print(f"{name}: {count:,} parameters at paper size (transmpc {reference:,})")
    assert abs(count / reference - 1.0) <= 0.2


def test_unrolled_rollout_matches_the_loop(plant):
    """rollout_unroll (a GPU speed option) changes the program, not the cost or its gradient."""
    states, references = sample_inputs(jax.random.PRNGKey(7), plant, 4)
    actions = 0.5 * jax.random.uniform(jax.random.PRNGKey(8), (4, N_MAX, plant.n_u), minval=-1, maxval=1) \
        * jnp.asarray(plant.u_high)
    horizons = jnp.array([1, 3, 6, N_MAX])

    def total(acts, unroll):
        return jax.vmap(lambda s, a, r, h: rollout_cost(plant, s, a, r, h, unroll)[0])(states, acts, references,
                                                                                       horizons).sum()
    for unroll in (1, N_MAX):
        value, grad = jax.jit(jax.value_and_grad(total), static_argnums=1)(actions, unroll)
        if unroll == 1:
            reference_value, reference_grad = value, grad
    np.testing.assert_allclose(value, reference_value, rtol=1e-6)
    np.testing.assert_allclose(grad, reference_grad, rtol=1e-5, atol=1e-7)
    assert np.any(np.asarray(grad) != 0)


def test_bfloat16_transmpc_follows_float32(plant):
    """Mixed precision (model dtype bfloat16) keeps the float32 parameters and stays within
    bfloat16 rounding of the float32 policy's actions."""
    f32 = make_policy("transmpc", plant, N_MAX, **SIZES)
    bf16 = make_policy("transmpc", plant, N_MAX, **SIZES, dtype="bfloat16")
    params = jax.jit(f32.init)(jax.random.PRNGKey(0))
    assert jax.tree.structure(params) == jax.tree.structure(jax.eval_shape(bf16.init, jax.random.PRNGKey(0)))
    states, references = sample_inputs(jax.random.PRNGKey(2), plant, 16)
    batched = lambda policy: jax.jit(jax.vmap(policy.apply, in_axes=(None, 0, 0, None)), static_argnums=3)
    run = lambda policy: np.asarray(batched(policy)(params, states, references, 6))
    u32, u16 = run(f32), run(bf16)
    assert u16.dtype == np.float32
    span = np.asarray(plant.u_high) - np.asarray(plant.u_low)
    error = np.abs(u16 - u32)[:, :6] / span
    assert 0 < error.max() < 0.02
