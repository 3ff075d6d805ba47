import sys, time, numpy as np, jax
jax.config.update("jax_enable_x64", True)
from transmpc_mjx.evaluation.closed_loop_study import reference_runs
from transmpc_mjx.mpc import ipopt_for
from transmpc_mjx.plants import mjx_robots, vehicle
from transmpc_mjx.plants.base import compose
K, n, path, drag = int(sys.argv[1]), int(sys.argv[3]), sys.argv[2], sys.argv[4] == "drag"
plant = compose(mjx_robots.vehicle_model(steering_drag=drag), vehicle.make_task())
table = {lab: tab for lab, tab, _ in reference_runs(plant, [path], 191)}[path]
c = ipopt_for(plant, n); step = jax.jit(plant.step)
t0 = time.time(); s = plant.embed(np.asarray(plant.initial_state(table[0]), float)); x = np.asarray(plant.observe(s), float)
terms = np.zeros(8); fails = 0
for k in range(K):
    try:
        u = np.asarray(c(x, table[k + 1:k + 1 + n]), float)[0]
    except Exception:
        fails += 1; u = last  # an unsolved step repeats the last action
    last = u
    s = step(s, u); x = np.asarray(plant.observe(s), float)
    terms += np.array([float(v) for v in vehicle.stage_cost_terms(x, table[k + 1], u)])
    if k % 20 == 19: print(f"  step {k+1} {time.time()-t0:.0f}s J so far {terms.sum():.4f} fails {fails}", flush=True)
print(f"ipopt-through-{'drag' if drag else 'plain'} {path} N={n}: J over {K} steps {terms.sum():.4f} terms {dict(zip(vehicle.COST_TERMS, terms.round(4)))} fails {fails} {time.time()-t0:.0f}s", flush=True)
