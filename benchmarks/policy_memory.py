"""Device memory of each policy's gradient at a preset's batch: XLA's temporary bytes (memory analysis).

For every architecture, the compiled gradient of the mean squared action over ``batch`` problems
of the training distribution, each with its own horizon N ~ U[1, N_max]. This is the policy's part
of a learning step (the rollout through the model adds little) and decides which runs fit on one
card side by side. Memory analysis needs no accelerator: the numbers come from compiling for the
local backend. The GPU build's layout differs somewhat: an H100 refused Mamba's paper-preset
training chunk a 17.95 GiB (19.3 GB) buffer, where this CPU analysis gives 17.8 GB for its gradient.

    python benchmarks/policy_memory.py --preset paper [--policies transmpc ttt]
"""
from __future__ import annotations

import _common as c
import jax
import jax.numpy as jnp

from transmpc_mjx.policies import count_parameters, list_policies


def gradient_memory(preset: str, policy_name: str, batch: int | None, seed: int = 0) -> dict:
    config, policy, params = c.build_policy(preset, policy=policy_name, seed=seed)
    batch = batch or config.batch_size
    x, reference = c.random_problems(policy.plant, policy.n_max, batch, seed)
    low = policy.fixed_horizon or 1
    horizon = jax.random.randint(jax.random.PRNGKey(seed + 1), (batch,), low, policy.n_max + 1)

    def loss(p):
        actions = jax.vmap(lambda s, r, n: policy.apply(p, s, r, n))(x, reference, horizon)
        return jnp.mean(actions ** 2)

    _, cost = c.compile_with_cost(jax.jit(jax.grad(loss)), params)
    return {"policy": policy_name, "batch": batch, "parameters": count_parameters(params),
            "temp_GB": cost["temp_bytes"] / 1e9 if cost["temp_bytes"] is not None else None}


def main():
    p = c.parser("policy_memory", __doc__.split("\n")[0])
    p.add_argument("--preset", default="paper")
    p.add_argument("--policies", nargs="+", default=list_policies(), choices=list_policies())
    p.add_argument("--batch", type=int, help="problems per gradient (default: the preset's batch)")
    args = c.parse(p, {"preset": "tiny"})
    rows = [gradient_memory(args.preset, name, args.batch) for name in args.policies]
    c.print_table(rows, ["policy", "batch", "parameters", "temp_GB"])
    c.write_json(args.out, args, rows)


if __name__ == "__main__":
    main()
