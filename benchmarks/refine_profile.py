"""Where a Gauss-Newton refinement step's time goes at batch 1 on the CPU (transmpc_mjx/refine.py).

Times, at one horizon N on the 200 seeded accuracy states of one checkpoint: the controller call
alone and with one refinement step (host path: checks, padding, jit call); the jitted step alone;
its parts (the rollout's V, the forward-mode Jacobian of the predicted states); and the box QP on
two synthetic 2N-input problems: one solved by its first iteration (optimum inside the box), and
one whose unconstrained optimum lies far outside in every entry, so that the method adds one bound
per iteration (40 iterations at N = 20, 39 entries end on a bound): the difference is the cost of
the iterations.

    python benchmarks/refine_profile.py checkpoints/vehicle-pareto/d48x2 [--horizon 20] [--repeats 300]
"""
from __future__ import annotations

import _common as c
import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx import load_controller, refine
from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.evaluation.accuracy import accuracy_set


def main() -> None:
    p = c.parser("refine_profile", __doc__.splitlines()[0])
    p.add_argument("checkpoint", nargs="?", default="checkpoints/vehicle-pareto/d48x2")
    p.add_argument("--horizon", type=int, default=20)
    p.add_argument("--repeats", type=int, default=300)
    args = c.parse(p, {"repeats": 20})
    network, refined = load_controller(args.checkpoint), load_controller(args.checkpoint, refine_steps=1)
    plant, n_max, horizon = network.plant, network.n_max, args.horizon
    states, references = accuracy_set(plant, n_states=200, seed=0, n_max=n_max)
    host = [(s, r[:horizon]) for s, r in zip(states, references)]
    padded = [(jnp.asarray(s, jnp.float32),  # the accuracy set's references already have N_max rows
               jnp.zeros((n_max, plant.n_u), jnp.float32).at[:horizon].set(jnp.asarray(network(s, r[:horizon]))),
               jnp.asarray(r, jnp.float32))
              for s, r in zip(states[:20], references[:20])]

    step = jax.jit(lambda x, u, r: refine.gauss_newton(plant, x, u, r, horizon, steps=1))
    value = jax.jit(lambda x, u, r: rollout_cost(plant, plant.embed(x), u, r, horizon)[0])
    jacobian = jax.jit(lambda x, u, r: jax.jacfwd(
        lambda v: rollout_cost(plant, plant.embed(x), v.reshape(u.shape), r, horizon)[1])(u.ravel()))
    size = n_max * plant.n_u
    rng = np.random.default_rng(0)
    basis = rng.standard_normal((size, size))
    hessian = basis @ basis.T / size + np.eye(size)
    bound, real = jnp.full(size, 0.5, jnp.float32), jnp.ones(size, bool)
    qp = jax.jit(lambda g: refine.box_qp(jnp.asarray(hessian, jnp.float32), g, -bound, bound, real))
    outside = rng.uniform(2.0, 20.0, size) * rng.choice([-1.0, 1.0], size)  # the unconstrained optimum, far out
    pushed = jnp.asarray(-(hessian @ outside), jnp.float32)                 # (39 of the 40 end on a bound)
    timings = {
        "controller": c.median_time(network, host, args.repeats, warmup=5),
        "controller_gn1": c.median_time(refined, host, args.repeats, warmup=5),
        "gn_step_jit": c.median_time(step, padded, args.repeats),
        "rollout_value_jit": c.median_time(value, padded, args.repeats),
        "state_jacobian_jit": c.median_time(jacobian, padded, args.repeats),
        "box_qp_interior": c.median_time(qp, [(pushed * 1e-3,)], args.repeats),
        "box_qp_bounds": c.median_time(qp, [(pushed,)], args.repeats),
    }
    rows = [{"part": name, "median_us": t["median_s"] * 1e6, "p90_us": t["p90_s"] * 1e6} for name, t in timings.items()]
    c.print_table(rows, ["part", "median_us", "p90_us"])
    c.write_json(args.out, args, {"horizon": horizon, "inputs": size, "timings": timings})


if __name__ == "__main__":
    main()
