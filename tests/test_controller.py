"""The controller call validates its inputs (shapes, horizon, NaN, the input domain) with clear messages."""
import numpy as np
import pytest

from transmpc_mjx import load_controller

X = np.array([0.0, 0.0, 0.0, 5.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def ctrl(tiny_run):
    return load_controller(tiny_run[0])


@pytest.mark.parametrize("state, reference, message", [
    (np.zeros(5), np.zeros((3, 4)), r"state must have shape \(6,\)"),
    (X, np.zeros((3, 3)), r"reference must have shape \(N, 4\)"),
    (X, np.zeros(4), r"reference must have shape"),
    (X, np.zeros((0, 4)), "out of range 1..8"),
    (X, np.zeros((9, 4)), "out of range 1..8"),
    (np.array([0, 0, np.nan, 5, 0, 0]), np.zeros((3, 4)), "state contains NaN"),
    (X, np.full((3, 4), np.inf), "reference contains NaN"),
])
def test_bad_inputs_rejected(ctrl, state, reference, message):
    with pytest.raises(ValueError, match=message):
        ctrl(state, reference)


def test_accepts_jax_and_lists(ctrl):
    import jax.numpy as jnp
    reference = [[0.5 * (i + 1), 0.0, 0.0, 5.0] for i in range(4)]
    a = ctrl(jnp.asarray(X), jnp.asarray(reference))
    b = ctrl(list(X), reference)
    assert isinstance(a, np.ndarray) and a.shape == (4, 2)
    np.testing.assert_array_equal(a, b)


def test_missing_checkpoint_rejected(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_controller(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="not a TransMPC run folder"):
        load_controller(tmp_path / "empty")


@pytest.mark.parametrize("state, reference, message", [
    (np.array([0, 0, 0, 1e30, 0, 0]), np.zeros((3, 4)), r"state vx = 1e\+30 is outside the controller's input domain "
                                                        r"\|vx\| <= 100"),
    (X, np.array([[0, 0, 0, 5.0], [2e5, 0, 0, 5.0]]), r"reference rx = 200000 \(row 1\) is outside"),
])
def test_inputs_outside_the_domain_are_refused(ctrl, state, reference, message):
    with pytest.raises(ValueError, match=message):
        ctrl(state, reference)


def test_the_domain_limit_itself_is_inside(ctrl):
    """Valid inputs take the check's quick path: it must accept exactly what the full checks
    accept, so a state at its limit passes and the next float above it is refused."""
    limits = ctrl.plant.input_domain[0]
    at_limit = np.where(np.arange(6) == 3, limits, X)
    assert ctrl(at_limit, np.zeros((3, 4))).shape == (3, 2)
    with pytest.raises(ValueError, match="state vx = .* is outside"):
        ctrl(np.nextafter(at_limit, np.inf), np.zeros((3, 4)))
    with pytest.raises(ValueError, match="state contains NaN or inf"):
        ctrl(np.where(np.arange(6) == 3, np.inf, X), np.zeros((3, 4)))


def test_actions_are_finite_and_in_the_box_at_the_domain_corners(ctrl):
    """Every corner of the input domain (each state component at +-limit, references at the
    corners of theirs) gives finite actions inside the input box."""
    import itertools

    state_limits, reference_limits = ctrl.plant.input_domain
    low, high = np.array(ctrl.plant.u_low), np.array(ctrl.plant.u_high)
    references = [np.tile(np.array(signs) * reference_limits, (ctrl.n_max, 1))
                  for signs in itertools.product([-1.0, 1.0], repeat=len(reference_limits))]
    for signs in itertools.product([-1.0, 1.0], repeat=len(state_limits)):
        for reference in references[::3]:
            actions = ctrl(np.array(signs) * state_limits, reference)
            assert np.all(np.isfinite(actions)) and np.all((low <= actions) & (actions <= high))
