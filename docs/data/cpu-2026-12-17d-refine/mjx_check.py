"""Refinement through MJX physics: three Gauss-Newton steps from random plans on vehicle:mjx (N = 8, three
accuracy states) against IPOPT on the same MJX model. Run from the repository root; output in mjx_check.txt."""
import time, jax, jax.numpy as jnp, numpy as np
from transmpc_mjx.plants import resolve
from transmpc_mjx.evaluation.accuracy import accuracy_set
from transmpc_mjx.refine import gauss_newton
from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.mpc import IpoptOptions, ipopt_for
p = resolve("vehicle:mjx"); n_max = 8
states, refs = accuracy_set(p, 3, 0, n_max)
low, high = np.asarray(p.u_low), np.asarray(p.u_high)
start = jnp.asarray(np.random.default_rng(0).uniform(low, high, (3, n_max, 2)) * 0.3, jnp.float32)
t0 = time.time()
f = jax.jit(jax.vmap(lambda x, u, r: gauss_newton(p, x, u, r, n_max, 3)))
U = f(jnp.asarray(states, jnp.float32), start, jnp.asarray(refs, jnp.float32)); U.block_until_ready()
print("compile+run", time.time() - t0)
c = jax.jit(jax.vmap(lambda x, u, r: rollout_cost(p, p.embed(x), u, r, n_max)[0]))
print("V start", np.asarray(c(jnp.asarray(states, jnp.float32), start, jnp.asarray(refs, jnp.float32))))
print("V refined", np.asarray(c(jnp.asarray(states, jnp.float32), U, jnp.asarray(refs, jnp.float32))))
mpc = ipopt_for(p, n_max, IpoptOptions(n_starts=1))
print("IPOPT on MJX", [round(mpc.solve(x, r)[1]["objective"], 5) for x, r in zip(states, refs)])
