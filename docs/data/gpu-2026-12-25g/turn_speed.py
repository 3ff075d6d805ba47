"""Speed, yaw rate and vy after a 3 s steady turn from 5 m/s with ax = 0: the MJX law, the MJX vehicle with its
front tyre in the wheel frame (``tyre_frame="wheel"``), the contact twin and Ge's model.
    PYTHONPATH=. python docs/data/gpu-2026-12-25g/turn_speed.py      (output: turn_speed.txt)
"""
import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.ops import JAX_OPS
from transmpc_mjx.plants import contact, mjx_robots, vehicle

START = [0.0, 0.0, 0.0, 5.0, 0.0, 0.0]


def end_state(model, u, steps=30, host=False):
    array = np.asarray if host else jnp.asarray
    step = model.step if host else jax.jit(model.step)
    s = model.embed(array(START))
    for _ in range(steps):
        s = step(s, array(u))
    return np.asarray(model.observe(s))


def ge_end_state(u, steps=30):
    x = np.asarray(START)
    for _ in range(steps):
        x = np.asarray(vehicle.dynamics(x, np.asarray(u), JAX_OPS))
    return x


models = {"MJX law": mjx_robots.vehicle_model(), "wheel frame": mjx_robots.vehicle_model(tyre_frame="wheel")}
twin = contact.vehicle_model()
for delta in (0.02, 0.05, 0.1):
    u = [0.0, delta]
    rows = {name: end_state(model, u) for name, model in models.items()}
    rows["twin"], rows["Ge"] = end_state(twin, u, host=True), ge_end_state(u)
    print(f"delta {delta}: " + "; ".join(f"{k}: vx {v[3]:.4f} w {v[5]:.4f} vy {v[4]:.4f}" for k, v in rows.items()))
