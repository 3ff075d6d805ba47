"""Data parallelism: one chunk of the tiny preset on 2 host devices equals the same chunk on 1.

The learning step shards its minibatch and the environments over ``config.devices`` devices
(0: all visible) with replicated parameters (issue 6). The test runs in a subprocess so that
``--xla_force_host_platform_device_count=2`` takes effect before jax starts.

Sums over the batch are split in two, so results agree to float32 rounding, not bit for bit. One
leaf is left out of the parameter comparison: the attention key bias, whose gradient is zero in
exact arithmetic (it shifts every score of a query equally, and softmax ignores that), so Adam
turns rounding noise into full-size steps; it has no effect on the actions, which are compared.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

SCRIPT = """
import json
import jax
import numpy as np
from transmpc_mjx.training import build, preset_config

assert jax.device_count() == 2, jax.devices()

def one_chunk(devices):
    config = preset_config("tiny", devices=devices, steps=20, chunk=20, checkpoint_every=20)
    _, trainer = build(config)
    state, summary = trainer.run_chunk(trainer.init(jax.random.PRNGKey(config.seed)))
    spread = {name: len(leaf.sharding.device_set) for name, leaf in
              (("params", jax.tree.leaves(state.params)[0]), ("envs", state.envs.states))}
    params = jax.tree.map(np.asarray, jax.device_get(state.params))
    return trainer.policy, params, float(summary["loss"]), spread

def relative(a, b):
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-30))

policy, single, loss_1, spread_1 = one_chunk(1)
_, double, loss_2, spread_2 = one_chunk(2)
errors = {jax.tree_util.keystr(path): relative(a, b) for (path, a), b in
          zip(jax.tree_util.tree_leaves_with_path(double), jax.tree.leaves(single))}
params_error = max(e for name, e in errors.items() if not ("['key']" in name and "bias" in name))
x = np.array([0.3, -0.2, 0.1, 5.0, 0.1, -0.1], np.float32)
reference = np.stack([np.arange(1, policy.n_max + 1) * 0.5, np.full(policy.n_max, 0.2),
                      np.zeros(policy.n_max), np.full(policy.n_max, 5.0)], axis=1).astype(np.float32)
actions = [np.asarray(policy.apply(p, x, reference, policy.n_max)) for p in (single, double)]
print(json.dumps({"params_error": params_error, "actions_error": relative(actions[1], actions[0]),
                  "loss": [loss_1, loss_2], "spread": [spread_1, spread_2]}))
"""


def test_two_devices_match_one():
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu",
           "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.splitlines()[-1])
    assert result["spread"] == [{"params": 1, "envs": 1}, {"params": 2, "envs": 2}], result
    assert result["params_error"] < 1e-5 and result["actions_error"] < 1e-5, result
    assert abs(result["loss"][1] - result["loss"][0]) <= 1e-5 * abs(result["loss"][0]), result
