import jax, jax.numpy as jnp, numpy as np
from pathlib import Path
from transmpc_mjx import refine
from transmpc_mjx.training import build, preset_config
from transmpc_mjx.training.checkpoint import load_policy_params
cfg = preset_config("default")
policy, trainer = build(cfg)
template = jax.jit(policy.init)(jax.random.PRNGKey(0))
envs = trainer._reset(jax.random.PRNGKey(123), 256)
states, refs = envs.states, trainer._windows(envs)
hs = 1 + jnp.arange(256, dtype=jnp.int32) % 20
plant = trainer.plant
half = 0.5*(jnp.asarray(plant.u_high)-jnp.asarray(plant.u_low))
@jax.jit
def miss(params):
    def one(s, r, h):
        x = plant.observe(s); a = policy.apply(params, x, r, h)
        g = refine.gauss_newton(plant, x, a, r, h, steps=1)
        return jnp.sum(((a[0]-g[0])/half)**2), jnp.abs(a[0,1]-g[0,1])/(2*half[1])
    return jax.vmap(one)(states, refs, hs)
for name, path in [("init", "checkpoints/vehicle-transmpc-default"), ("w0", "runs/fa/w0"), ("w10", "runs/fa/w10"), ("w100", "runs/fa/w100")]:
    p = load_policy_params(Path(path), template)
    m, dd = miss(p)
    print(f"{name}: miss mean {float(m.mean()):.5f}  median {float(jnp.median(m)):.5f}  |delta0-GN| mean {100*float(dd.mean()):.3f}% of range")
