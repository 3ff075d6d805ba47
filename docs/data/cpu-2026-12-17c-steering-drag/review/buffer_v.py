"""Where on the replay states the drag fine-tune's open-loop V gain comes from (N = 10, drag plant)."""
import numpy as np, jax, jax.numpy as jnp
from transmpc_mjx.cli.eval import load_learned
from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.plants import mjx_robots, vehicle
from transmpc_mjx.plants.base import compose
b = np.load("/tmp/review_drag/buffer.npz"); S, R = b["states"].astype(np.float32), b["references"].astype(np.float32)
rng = np.random.default_rng(0); idx = rng.choice(len(S), 2000, replace=False); S, R = S[idx], R[idx]
plant = compose(mjx_robots.vehicle_model(steering_drag=True), vehicle.make_task())
plainm = mjx_robots.vehicle_model()
ctrl = load_learned(["checkpoints/vehicle-transmpc-paper", "runs/cpu-2026-12-17c/vehicle-mjx-drag-finetune"])
x = np.asarray(jax.jit(jax.vmap(plant.observe))(jnp.asarray(S)))
V, U = {}, {}
for name, c in ctrl.items():
    def f(s, x, r):
        a = c.policy.apply(c.params, x, r, 10); return rollout_cost(plant, s, a, r, 10)[0], a[0]
    V[name], U[name] = map(np.asarray, jax.jit(jax.vmap(f))(jnp.asarray(S), jnp.asarray(x), jnp.asarray(R)))
src, ft = V["vehicle-transmpc-paper"], V["vehicle-mjx-drag-finetune"]
# drag decel of the source's first action over one step
u = U["vehicle-transmpc-paper"]
sp = jax.jit(jax.vmap(plainm.step)); sd = jax.jit(jax.vmap(plant.step)); ob = jax.jit(jax.vmap(plant.observe))
dec = (np.asarray(ob(sd(jnp.asarray(S), jnp.asarray(u))))[:, 3] - np.asarray(ob(sp(jnp.asarray(S), jnp.asarray(u))))[:, 3]) / 0.1
order = np.argsort(dec)  # most braking first
tot = (src - ft).sum()
print(f"mean V N=10: source {src.mean():.4f}, drag FT {ft.mean():.4f} ({ft.mean()/src.mean()-1:+.3f})")
for q in (0.05, 0.10, 0.25):
    k = int(q*len(order)); sel = order[:k]
    print(f"states with the {q:.0%} largest drag decel (<= {dec[order[k]]:.2f} m/s^2): share of the V gain {((src-ft)[sel]).sum()/tot:.2f}, V there source {src[sel].mean():.3f} FT {ft[sel].mean():.3f}")
rest = order[int(0.25*len(order)):]
print(f"the other 75%: V source {src[rest].mean():.4f} FT {ft[rest].mean():.4f} ({ft[rest].mean()/src[rest].mean()-1:+.3f})")
print("first-action ax mean, all / mild-drag 75%: source", u[:,0].mean().round(4), u[rest,0].mean().round(4), " FT", U["vehicle-mjx-drag-finetune"][:,0].mean().round(4), U["vehicle-mjx-drag-finetune"][rest,0].mean().round(4))
