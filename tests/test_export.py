"""The StableHLO export reproduces the in-process controller and runs without the training code."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from transmpc_mjx import load_controller
from transmpc_mjx.export import export_policy, load_exported, sidecar_path

# Modules a deployed runtime must not need: the network library, the optimiser, checkpoints,
# the training loop, the architecture and the plant model.
FORBIDDEN = ("flax", "optax", "orbax", "mujoco", "casadi", "transmpc_mjx.training",
             "transmpc_mjx.policies.transmpc", "transmpc_mjx.plants.vehicle")


def random_problem(rng, horizon):
    """A state near the vehicle's operating range and ``horizon`` reference rows ahead of it."""
    state = np.array([rng.normal(), rng.normal(), rng.normal(0, 0.3), rng.uniform(2, 8),
                      rng.normal(0, 0.2), rng.normal(0, 0.2)])
    steps = np.arange(1, horizon + 1)[:, None]
    reference = np.concatenate([steps * 0.5 + rng.normal(0, 0.3, (horizon, 2)),
                                rng.normal(0, 0.3, (horizon, 1)), rng.uniform(2, 8, (horizon, 1))], axis=1)
    return state, reference


@pytest.fixture(scope="module")
def artifacts(tiny_run, tmp_path_factory):
    run_dir, _ = tiny_run
    folder = tmp_path_factory.mktemp("export")
    controller = load_controller(run_dir)
    return (controller, export_policy(controller, folder / "policy.jaxexport"),
            export_policy(run_dir, folder / "policy_batch.jaxexport", batch=True))


def test_sidecar_describes_the_policy(artifacts):
    controller, single, batch = artifacts
    meta = json.loads(sidecar_path(single).read_text())
    plant = controller.plant
    assert (meta["n_x"], meta["n_ref"], meta["n_u"], meta["n_max"]) == (plant.n_x, plant.n_ref, plant.n_u,
                                                                        controller.n_max)
    assert meta["input_names"] == list(plant.input_names) and meta["u_high"] == list(plant.u_high)
    assert not meta["batch"] and json.loads(sidecar_path(batch).read_text())["batch"]
    assert {"cpu", "cuda"} <= set(meta["platforms"])


def test_export_reproduces_controller_exactly(artifacts):
    """Bit-for-bit: the same XLA program on the same backend, with the parameters as constants."""
    controller, single, _ = artifacts
    exported = load_exported(single)
    rng = np.random.default_rng(0)
    for horizon in (1, 2, 5, controller.n_max):
        for _ in range(3):
            state, reference = random_problem(rng, horizon)
            expected = controller(state, reference)
            actions = exported(state, reference)
            assert actions.shape == (horizon, controller.plant.n_u)
            np.testing.assert_array_equal(actions, expected)


def test_batch_export_matches_controller(artifacts):
    """Float32 rounding only: the batched program runs batched matmuls, whose summation order may
    differ from the single-sequence program's, so rows agree to ~1e-6 rather than bit for bit."""
    controller, _, batch = artifacts
    exported = load_exported(batch)
    rng = np.random.default_rng(1)
    for horizon, size in ((1, 3), (4, 3), (controller.n_max, 3)):
        problems = [random_problem(rng, horizon) for _ in range(size)]
        states, references = map(np.stack, zip(*problems))
        expected = np.stack([controller(s, r) for s, r in problems])
        np.testing.assert_allclose(exported(states, references), expected, rtol=1e-5, atol=1e-6)


def test_artifact_runs_without_training_code(artifacts, tmp_path):
    """A fresh interpreter that imports only jax, numpy and the loader reproduces the actions."""
    controller, single, _ = artifacts
    state, reference = random_problem(np.random.default_rng(2), 5)
    np.save(tmp_path / "state.npy", state)
    np.save(tmp_path / "reference.npy", reference)
    script = f"""
import json, sys
import numpy as np
from transmpc_mjx.export import load_exported
ctrl = load_exported({str(single)!r})
actions = ctrl(np.load({str(tmp_path / 'state.npy')!r}), np.load({str(tmp_path / 'reference.npy')!r}))
print(json.dumps({{"actions": actions.tolist(), "loaded": [m for m in {FORBIDDEN!r} if m in sys.modules]}}))
"""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1]), "JAX_PLATFORMS": "cpu"}
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                          cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.splitlines()[-1])
    assert result["loaded"] == []
    np.testing.assert_array_equal(np.array(result["actions"]), controller(state, reference))


@pytest.mark.parametrize("state, reference, message", [
    (np.zeros(5), np.ones((3, 4)), "state must have shape"),
    (np.ones(6), np.ones((3, 5)), "reference must have shape"),
    (np.ones(6), np.ones((0, 4)), "out of range"),
    (np.ones(6), np.ones((9, 4)), "out of range"),
    (np.full(6, np.nan), np.ones((3, 4)), "NaN or inf"),
    (np.ones(6), np.full((3, 4), np.inf), "NaN or inf"),
])
def test_bad_inputs_rejected(artifacts, state, reference, message):
    _, single, _ = artifacts
    with pytest.raises(ValueError, match=message):
        load_exported(single)(state, reference)


def test_bad_batch_and_missing_files_rejected(artifacts, tmp_path):
    _, _, batch = artifacts
    with pytest.raises(ValueError, match="batch controller"):
        load_exported(batch)(np.ones((2, 6)), np.ones((3, 4, 4)))
    with pytest.raises(ValueError, match="NaN or inf"):
        load_exported(batch)(np.stack([np.ones(6), np.full(6, np.nan)]), np.ones((2, 4, 4)))
    with pytest.raises(ValueError, match="not an exported policy"):
        load_exported(tmp_path / "missing.jaxexport")


def test_export_run_writes_checks_and_times(tiny_run, tmp_path):
    """The ``eval export`` body: both artifacts, exact agreement, latency in a fresh runtime."""
    import json as _json

    from transmpc_mjx.export import export_run

    run_dir, _ = tiny_run
    controller = load_controller(run_dir)
    text = export_run(run_dir, tmp_path, horizons=[1, controller.n_max], repeats=3)
    result = _json.loads((tmp_path / "export.json").read_text())
    assert {"policy.jaxexport", "policy_batch.jaxexport"} <= set(result["files"])
    assert result["max_abs_diff"]["policy.jaxexport"] == 0.0
    assert result["max_abs_diff"]["policy_batch.jaxexport"] < 1e-5
    assert result["runtime_loaded_training_modules"] == []
    assert set(result["latency_us"]) == {"1", str(controller.n_max)}
    assert all(v > 0 for row in result["latency_us"].values() for v in row.values())
    assert "| N | controller |" in text and (tmp_path / "export.md").is_file()
