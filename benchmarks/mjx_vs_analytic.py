"""MJX vehicle vs the analytic (Ge) model and vs the continuous single-track ODE, same inputs.

For several seeds, a smooth random input sequence (ax, delta) is applied open loop from a state at
5 m/s to three models: the MJX plant (10 implicitfast sub-steps of 0.01 s), Ge's discrete model
(docs/problem.md#vehicle) and the continuous-time single-track model with the same tyre law integrated by RK4 at
1 ms ("ode"). MJX - ode measures MuJoCo's integration of the documented law; MJX - Ge adds Ge's
discretisation and the dropped vy*w term. Runs on CPU in about a minute (mostly compilation) and
unchanged on GPU:

    python benchmarks/mjx_vs_analytic.py [--seeds 5] [--quick] [--out FILE.json]
"""
from __future__ import annotations

import _common as c
import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.plants import get_plant
from transmpc_mjx.plants.mjx_robots import SUBSTEPS, V_MIN, make_vehicle_mjx
from transmpc_mjx.plants.vehicle import IZ, KF, KR, LF, LR, MASS, T

HORIZONS = (20, 170)


def single_track(x, u):
    """dx/dt of the continuous single-track model with linear tyres (the MJX plant's force law)."""
    px, py, phi, vx, vy, w = x
    ax, delta = u
    front = KF * ((vy + LF * w) / max(vx, V_MIN) - delta)
    rear = KR * (vy - LR * w) / max(vx, V_MIN)
    return np.array([vx * np.cos(phi) - vy * np.sin(phi), vx * np.sin(phi) + vy * np.cos(phi), w,
                     ax + vy * w, (front + rear) / MASS - vx * w, (LF * front - LR * rear) / IZ])


def ode_rollout(x0, actions, substeps: int = 100):
    """RK4 of :func:`single_track`, inputs held for each control period."""
    x, h, out = np.asarray(x0, float), T / substeps, []
    for u in actions:
        for _ in range(substeps):
            k1 = single_track(x, u)
            k2 = single_track(x + 0.5 * h * k1, u)
            k3 = single_track(x + 0.5 * h * k2, u)
            k4 = single_track(x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return np.stack(out)


def smooth_inputs(seed: int, n: int) -> np.ndarray:
    """Low-pass filtered random (ax, delta): |ax| <= 1 m/s^2, |delta| <= 0.15 rad, mean ax ~ 0."""
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=(n, 2))
    kernel = np.exp(-np.arange(15) / 5.0)
    filtered = np.stack([np.convolve(noise[:, j], kernel)[:n] for j in range(2)], axis=1)
    filtered /= np.abs(filtered).max(axis=0)
    return filtered * np.array([1.0, 0.15])


def scan_rollout(step, s0, actions):
    return jax.lax.scan(lambda s, u: (step(s, u), step(s, u)), s0, actions)[1]


def compare(seeds: int, substeps: int) -> list[dict]:
    mjx_plant, analytic = make_vehicle_mjx(n_substeps=substeps), get_plant("vehicle")
    x0 = np.array([0.0, 0.0, 0.0, 5.0, 0.0, 0.0])
    s0 = mjx_plant.embed(jnp.asarray(x0))
    mjx_roll = jax.jit(lambda a: jax.vmap(mjx_plant.observe)(scan_rollout(mjx_plant.step, s0, a)))
    ge_roll = jax.jit(lambda a: scan_rollout(analytic.step, jnp.asarray(x0), a))
    rows = []
    for seed in range(seeds):
        actions = jnp.asarray(smooth_inputs(seed, max(HORIZONS)))
        xs = {"mjx": np.asarray(mjx_roll(actions)), "ge": np.asarray(ge_roll(actions)),
              "ode": ode_rollout(x0, np.asarray(actions))}
        for n in HORIZONS:
            for other in ("ge", "ode"):
                diff = np.abs(xs["mjx"][:n] - xs[other][:n])
                rows.append({"substeps": substeps, "seed": seed, "N": n, "vs": other,
                             "pos_max": float(np.hypot(diff[:, 0], diff[:, 1]).max()),
                             "pos_end": float(np.hypot(diff[-1, 0], diff[-1, 1])),
                             "phi": float(diff[:, 2].max()), "vx": float(diff[:, 3].max()),
                             "vy": float(diff[:, 4].max()), "w": float(diff[:, 5].max())})
    return rows


def main() -> None:
    p = c.parser("mjx_vs_analytic", __doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--substeps", type=int, nargs="+", default=[SUBSTEPS], help="MJX sub-steps per control step")
    args = c.parse(p, {"seeds": 1})
    with jax.enable_x64(True):
        rows = [row for substeps in args.substeps for row in compare(args.seeds, substeps)]
    print(f"device: {jax.devices()[0].platform}")
    print("max |MJX - model| over the horizon (pos: planar distance, m; phi rad; vx, vy m/s; w rad/s)")
    print(" ".join(f"{name:>{width}}" for name, width in zip(
        ("sub", "seed", "N", "vs", "pos_max", "pos_end", "phi", "vx", "vy", "w"), (4, 4, 4, 4, 8, 8, 7, 7, 7, 7))))
    for r in rows:
        print(f"{r['substeps']:>4} {r['seed']:>4} {r['N']:>4} {r['vs']:>4} {r['pos_max']:8.4f} {r['pos_end']:8.4f} "
              f"{r['phi']:7.4f} {r['vx']:7.4f} {r['vy']:7.4f} {r['w']:7.4f}")
    for substeps in args.substeps:
        for vs in ("ge", "ode"):
            for n in HORIZONS:
                sel = [r for r in rows if r["substeps"] == substeps and r["vs"] == vs and r["N"] == n]
                print(f"{substeps:2d} sub-steps, mean over seeds, N = {n:3d}, vs {vs:3s}: pos_max "
                      f"{np.mean([r['pos_max'] for r in sel]):.4f} m, phi {np.mean([r['phi'] for r in sel]):.4f} rad, "
                      f"vx {np.mean([r['vx'] for r in sel]):.4f} m/s")
    c.write_json(args.out, args, rows)


if __name__ == "__main__":
    main()
