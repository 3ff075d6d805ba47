"""The analytic vehicle and the N-step cost."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from transmpc_mjx import get_plant, list_plants
from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.ops import JAX_OPS

VEHICLE = get_plant("vehicle")


def test_vehicle_is_registered():
    assert ("vehicle", "analytic") in list_plants()


def test_dynamics_match_hand_computed_values():
    x = np.array([1.0, 2.0, 0.1, 5.0, 0.2, 0.1])
    u = np.array([1.0, 0.1])
    m, iz, lf, lr, kf, kr, T = 1412.0, 1536.7, 1.06, 1.85, -128915.5, -85943.6, 0.1
    px, py, phi, vx, vy, w = x
    expected = [
        px + T * (vx * np.cos(phi) - vy * np.sin(phi)),
        py + T * (vy * np.cos(phi) + vx * np.sin(phi)),
        phi + T * w,
        vx + T * u[0],
        (m * vx * vy + T * (lf * kf - lr * kr) * w - T * kf * u[1] * vx - T * m * vx**2 * w) / (m * vx - T * (kf + kr)),
        (iz * vx * w + T * (lf * kf - lr * kr) * vy - T * lf * kf * u[1] * vx) / (iz * vx - T * (lf**2 * kf + lr**2 * kr)),
    ]
    with jax.enable_x64(True):
        got = np.asarray(VEHICLE.step(jnp.asarray(x), jnp.asarray(u)))
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    # The numbers themselves, so a change of constants is caught too.
    np.testing.assert_allclose(got[:4], [1.495505, 2.069817, 0.11, 5.1], atol=1e-5)


def test_straight_driving_stays_straight():
    x = jnp.array([0.0, 0.0, 0.0, 5.0, 0.0, 0.0])
    nxt = VEHICLE.step(x, jnp.zeros(2))
    np.testing.assert_allclose(np.asarray(nxt), [0.5, 0.0, 0.0, 5.0, 0.0, 0.0], atol=1e-7)


def test_left_steer_turns_left():
    x = jnp.array([0.0, 0.0, 0.0, 5.0, 0.0, 0.0])
    for _ in range(5):
        x = VEHICLE.step(x, jnp.array([0.0, 0.2]))
    assert x[2] > 0.05 and x[1] > 0 and x[5] > 0


def test_stage_cost_hand_computed():
    x = jnp.array([1.0, 2.0, 0.3, 4.0, 0.5, -0.2])
    r = jnp.array([0.0, 1.0, 0.1, 5.0])
    u = jnp.array([2.0, -0.4])
    expected = 0.2 * 1 + 0.3 * 1 + 0.2 * 0.04 + 0.3 * 1 + 0.1 * 0.25 + 0.1 * 0.04 + 0.05 * 4 + 0.05 * 0.16
    assert float(VEHICLE.stage_cost(x, r, u, JAX_OPS)) == pytest.approx(expected, rel=1e-6)


def _random_problem(seed, n):
    rng = np.random.default_rng(seed)
    x0 = np.array([0.3, -0.2, 0.1, 5.0, 0.1, -0.05])
    t = np.arange(1, n + 1) * 0.1
    reference = np.stack([5 * t, 0.5 * np.sin(t), 0.1 * np.cos(t), np.full(n, 5.0)], axis=1)
    actions = rng.uniform([-2, -0.3], [2, 0.3], size=(n, 2))
    return x0, reference, actions


def test_cost_charges_each_action_with_the_state_it_produces():
    x0, reference, actions = _random_problem(0, 6)
    with jax.enable_x64(True):
        value, xs = rollout_cost(VEHICLE, jnp.asarray(x0), jnp.asarray(actions), jnp.asarray(reference), 6)
        x, expected = jnp.asarray(x0), 0.0
        for i in range(6):
            x = VEHICLE.step(x, jnp.asarray(actions[i]))
            expected += VEHICLE.stage_cost(x, jnp.asarray(reference[i]), jnp.asarray(actions[i]), JAX_OPS)
            np.testing.assert_allclose(np.asarray(xs[i]), np.asarray(x), rtol=1e-12)
    assert float(value) == pytest.approx(float(expected), rel=1e-12)


def test_padded_steps_carry_no_cost():
    x0, reference, actions = _random_problem(1, 10)
    short, _ = rollout_cost(VEHICLE, jnp.asarray(x0), jnp.asarray(actions[:4]), jnp.asarray(reference[:4]), 4)
    garbage = actions.copy()
    garbage[4:] = 1e3
    padded, _ = rollout_cost(VEHICLE, jnp.asarray(x0), jnp.asarray(garbage), jnp.asarray(reference), 4)
    assert float(padded) == pytest.approx(float(short), rel=1e-6)


def test_gradient_of_cost_matches_finite_differences():
    x0, reference, actions = _random_problem(2, 8)
    with jax.enable_x64(True):
        def value(a):
            return rollout_cost(VEHICLE, jnp.asarray(x0), a, jnp.asarray(reference), 8)[0]
        a = jnp.asarray(actions)
        grad = np.asarray(jax.grad(value)(a))
        eps = 1e-6
        numeric = np.zeros_like(actions)
        for i in range(actions.shape[0]):
            for j in range(actions.shape[1]):
                step = np.zeros_like(actions)
                step[i, j] = eps
                numeric[i, j] = (value(a + step) - value(a - step)) / (2 * eps)
    np.testing.assert_allclose(grad, numeric, rtol=1e-6, atol=1e-8)


def test_vehicle_frame_features_are_invariant_to_world_pose():
    """Translating and rotating the world leaves what the policy sees unchanged."""
    x0, reference, _ = _random_problem(3, 5)
    angle, shift = 1.1, np.array([30.0, -7.0])
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    moved_x = x0.copy()
    moved_x[:2] = rot @ x0[:2] + shift
    moved_x[2] += angle
    moved_ref = reference.copy()
    moved_ref[:, :2] = reference[:, :2] @ rot.T + shift
    moved_ref[:, 2] += angle
    for a, b in zip(VEHICLE.features(jnp.asarray(x0), jnp.asarray(reference)),
                    VEHICLE.features(jnp.asarray(moved_x), jnp.asarray(moved_ref))):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-5)


def test_check_state_flags_reverse_driving_and_nan():
    assert bool(VEHICLE.check_state(jnp.array([0, 0, 0, 1.0, 0, 0])))
    assert not bool(VEHICLE.check_state(jnp.array([0, 0, 0, -0.1, 0, 0])))
    assert not bool(VEHICLE.check_state(jnp.array([0, jnp.nan, 0, 1.0, 0, 0])))


def test_unknown_plant_is_rejected_clearly():
    with pytest.raises(ValueError, match="unknown plant 'boat'"):
        get_plant("boat")
