"""Reflection symmetry (plants.base.Mirror) and mirrored, exactly equivariant policies."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from transmpc_mjx import get_plant
from transmpc_mjx.ops import JAX_OPS
from transmpc_mjx.plants import diffdrive
from transmpc_mjx.plants.base import Mirror
from transmpc_mjx.policies import make_policy

ROBOT = get_plant("diffdrive-smooth")
N_MAX = 8
# The world reflected about the x-axis: y, headings and turns change sign.
REFLECT_STATE = jnp.array([1.0, -1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0])   # px py phi v w ox oy r
REFLECT_REFERENCE = jnp.array([1.0, -1.0, -1.0, 1.0])                     # rx ry rphi rv


def random_problems(seed, count=16):
    """States with an obstacle on either side of the robot, and references around it."""
    keys = jax.random.split(jax.random.PRNGKey(seed), count)
    tables = jax.vmap(lambda k: ROBOT.sample_training_reference(k, N_MAX + 1))(keys)
    states = jax.vmap(ROBOT.sample_initial_state)(keys, tables)
    return states, tables[:, 1:]


def test_reflection_is_a_symmetry_of_the_diffdrive_task():
    states, references = random_problems(0)
    mirror = ROBOT.mirror
    u = jnp.array([0.03, -0.02])
    u_reflected = u * jnp.asarray(mirror.action_signs)
    for x, ref in zip(states, references):
        xr, refr = x * REFLECT_STATE, ref * REFLECT_REFERENCE
        np.testing.assert_allclose(ROBOT.step(xr, u_reflected), ROBOT.step(x, u) * REFLECT_STATE, atol=1e-6)
        assert float(ROBOT.stage_cost(xr, refr[0], u_reflected, JAX_OPS)) == pytest.approx(
            float(ROBOT.stage_cost(x, ref[0], u, JAX_OPS)), rel=1e-6)
        (s, r), (s_r, r_r) = ROBOT.features(x, ref), ROBOT.features(xr, refr)
        np.testing.assert_allclose(s_r, s * jnp.asarray(mirror.state_signs), atol=1e-6)
        np.testing.assert_allclose(r_r, r * jnp.asarray(mirror.reference_signs), atol=1e-6)


@pytest.mark.parametrize("name, sizes", [("transmpc", dict(d_embed=16, n_heads=2, d_ff=16, n_layers=1)),
                                         ("bigru", dict(d_embed=16, d_ff=16))])
def test_mirrored_policy_is_equivariant_and_plain_on_the_canonical_side(name, sizes):
    mirrored = make_policy(name, ROBOT, N_MAX, mirror=True, **sizes)
    plain = make_policy(name, ROBOT, N_MAX, **sizes)
    params = jax.jit(mirrored.init)(jax.random.PRNGKey(1))
    states, references = random_problems(2)
    action_signs = jnp.asarray(ROBOT.mirror.action_signs)
    batched = lambda policy: jax.jit(jax.vmap(policy.apply, in_axes=(None, 0, 0, None)), static_argnums=3)
    mirrored_apply, plain_apply = batched(mirrored), batched(plain)
    reflected_states, reflected_references = states * REFLECT_STATE, references * REFLECT_REFERENCE
    for horizon in (3, N_MAX):
        actions = mirrored_apply(params, states, references, horizon)[:, :horizon]
        reflected = mirrored_apply(params, reflected_states, reflected_references, horizon)[:, :horizon]
        np.testing.assert_allclose(reflected, actions * action_signs, atol=1e-6)
        sides = jax.vmap(ROBOT.mirror.side, in_axes=(0, 0, None))(states, references, horizon)
        assert float(sides.min()) < 0 < float(sides.max())  # both branches are exercised
        left = (sides >= 0)[:, None, None]
        expected = jnp.where(left, plain_apply(params, states, references, horizon),
                             plain_apply(params, reflected_states, reflected_references, horizon) * action_signs)
        np.testing.assert_allclose(actions, expected[:, :horizon], atol=1e-6)
        assert np.all(np.abs(actions) <= np.asarray(ROBOT.u_high) + 1e-7)
    # without the mirror the same network is not equivariant: the test can tell them apart
    gap = plain_apply(params, reflected_states, reflected_references, N_MAX) - plain_apply(params, states, references, N_MAX) * action_signs
    assert float(jnp.abs(gap).max()) > 1e-4


def test_mirror_refused_where_the_plant_has_no_symmetry():
    with pytest.raises(ValueError, match="declares no reflection symmetry"):
        make_policy("transmpc", get_plant("vehicle"), N_MAX, mirror=True, d_embed=16, n_heads=2, d_ff=16, n_layers=1)


def test_bad_mirror_signs_are_rejected():
    with pytest.raises(ValueError, match="only \\+1 and -1"):
        Mirror(side=lambda x, reference, horizon: x[0], state_signs=(1.0, 0.5), reference_signs=(1.0,),
               action_signs=(-1.0,))


def test_path_side_is_the_obstacle_offset_from_the_path_within_the_horizon():
    reference = np.zeros((N_MAX, 4))
    reference[:, 0] = 0.04 * np.arange(1, N_MAX + 1)  # along +x
    reference[5:, 2] = np.pi  # rows past the horizon point the other way: they must not count
    x = jnp.array([0.0, 0.0, 0.0, 0.4, 0.0, 2.0, 0.3, 0.2])  # obstacle centre (2, 0.3)
    assert float(diffdrive.path_side(x, jnp.asarray(reference), 5)) == pytest.approx(0.3, abs=1e-6)
    assert float(diffdrive.path_side(x, jnp.asarray(reference), N_MAX)) == pytest.approx(-0.3, abs=1e-6)
    x_below = x.at[6].set(-0.1)
    assert float(diffdrive.path_side(x_below, jnp.asarray(reference), 5)) == pytest.approx(-0.1, abs=1e-6)


def test_mirror_needs_a_symmetric_box_in_the_inputs_it_negates():
    import dataclasses
    with pytest.raises(ValueError, match="symmetric about 0"):
        dataclasses.replace(ROBOT, u_low=(-0.08, -0.02))

