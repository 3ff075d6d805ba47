"""Trace-level comparison of the forward-mode wrappers: the old custom_vjp and the new custom_jvp."""
import jax, jax.numpy as jnp, collections, time
from transmpc_mjx.plants import mjx_robots, mjx_plant

def old_wrapper(step):
    @jax.custom_vjp
    def wrapped(s, u):
        return step(s, u)
    def forward(s, u):
        both = lambda s, u: (step(s, u),) * 2
        jacobians, s_next = jax.jacfwd(both, argnums=(0, 1), has_aux=True)(s, u)
        return s_next, jacobians
    def backward(jacobians, cotangent):
        return tuple(cotangent @ jacobian for jacobian in jacobians)
    wrapped.defvjp(forward, backward)
    return wrapped

model = mjx_robots.vehicle_model(gradient="remat")   # plain step inside; wrap it two ways
raw = model.step  # remat step (checkpointed substeps)
plain = mjx_robots.vehicle_model(gradient="reverse").step
s0 = model.embed(jnp.asarray([0.0, 0.0, 0.0, 5.0, 0.1, 0.05])); 
U = jnp.tile(jnp.asarray([0.3, 0.02]), (20, 1))
def loss(step):
    def f(U):
        def body(s, u):
            s = jax.vmap(step)(s, u)
            return s, jnp.sum(s ** 2)
        S = jnp.tile(s0, (64, 1))
        _, c = jax.lax.scan(body, S, jnp.broadcast_to(U[:, None], (20, 64, 2)))
        return c.sum()
    return f
for name, step in (("custom_vjp", old_wrapper(plain)), ("custom_jvp", mjx_plant.through_jacobian(plain))):
    t = time.time()
    jaxpr = jax.make_jaxpr(jax.grad(loss(step)))(U)
    def count(j, c):
        for e in j.eqns:
            c[e.primitive.name] += 1
            for p in e.params.values():
                for sub in (p if isinstance(p, (list, tuple)) else [p]):
                    if hasattr(sub, "jaxpr"): count(sub.jaxpr if hasattr(sub.jaxpr, "eqns") else sub.jaxpr.jaxpr, c)
                    elif hasattr(sub, "eqns"): count(sub, c)
        return c
    c = count(jaxpr.jaxpr, collections.Counter())
    hlo = jax.jit(jax.grad(loss(step))).lower(U).as_text()
    print(name, "eqns", sum(c.values()), "dot_general", c["dot_general"], "hlo lines", hlo.count("\n"), f"{time.time()-t:.0f}s")
    g = jax.jit(jax.grad(loss(step)))(U)
    print("  grad norm", float(jnp.linalg.norm(g)))
