"""The controller call validates its inputs with clear messages."""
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
