"""CPU latency per control sequence at batch 1 for N = 1..N_max: the in-process jitted controller,
the exported StableHLO artifact, and IPOPT where it is available; then a size sweep (d_embed x
layers) at N = N_max.

"controller" columns time the user's call (input checks, padding, device call, copy back);
"raw" columns time the compiled function alone on device arrays.
"""
from __future__ import annotations

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")  # the robot's CPU, also on a machine with a GPU

import importlib.util  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import _common as c  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402


def problems(plant, n_max: int, horizon: int, count: int):
    """``count`` numpy (state, reference[:horizon]) pairs."""
    states, references = c.random_problems(plant, n_max, count, seed=horizon)
    return [(s, r[:horizon]) for s, r in zip(np.asarray(states, float), np.asarray(references, float))]


def raw_args(controller, pairs):
    """Device arguments of the compiled call for each pair (reference padded as the controller does)."""
    def padded(reference):
        return np.concatenate([reference, np.repeat(reference[-1:], controller.n_max - len(reference), axis=0)])
    return [(jnp.asarray(s, jnp.float32), jnp.asarray(padded(r), jnp.float32), jnp.int32(len(r))) for s, r in pairs]


def ipopt_controller(plant, n_max: int):
    """A cold-started IPOPT call (warm start forgotten before every call), or None without the module."""
    if importlib.util.find_spec("transmpc_mjx.mpc.ipopt") is None:
        print("note: transmpc_mjx.mpc.ipopt is absent; IPOPT is skipped")
        return None
    from transmpc_mjx.mpc.ipopt import IpoptMPC, IpoptOptions

    mpc = IpoptMPC(plant, n_max, IpoptOptions(strict=False))

    def call(state, reference):
        mpc.reset()
        return mpc(state, reference)
    return call


def latency_rows(controller, exported, ipopt, horizons, repeats: int, ipopt_repeats: int) -> list[dict]:
    jit_raw = jax.jit(controller.policy.apply)
    rows = []
    for horizon in horizons:
        pairs = problems(controller.plant, controller.n_max, horizon, 16)
        device = raw_args(controller, pairs)
        timed = {"controller": (controller, pairs), "controller_raw": (lambda *a: jit_raw(controller.params, *a), device),
                 "export": (exported, pairs), "export_raw": (exported.raw, device)}
        if ipopt is not None:
            timed["ipopt"] = (ipopt, pairs)
        row = {"N": horizon}
        for name, (fn, args) in timed.items():
            n = ipopt_repeats if name == "ipopt" else repeats
            row[f"{name}_us"] = 1e6 * c.median_time(fn, args, n, warmup=3)["median_s"]
        if ipopt is not None:
            row["ipopt_over_controller"] = row["ipopt_us"] / row["controller_us"]
        rows.append(row)
        print(row, flush=True)
    return rows


def size_sweep(plant, n_max: int, sizes: list[tuple[int, int]], repeats: int) -> list[dict]:
    """Controller latency at N = n_max for random parameters of each (d_embed, n_layers)."""
    from transmpc_mjx import Controller, make_policy
    from transmpc_mjx.policies import count_parameters

    rows, pairs = [], problems(plant, n_max, n_max, 16)
    for d_embed, n_layers in sizes:
        policy = make_policy("transmpc", plant, n_max, d_embed=d_embed, n_heads=4, d_ff=2 * d_embed,
                             n_layers=n_layers)
        params = policy.init(jax.random.PRNGKey(0))
        latency = c.median_time(Controller(policy, params), pairs, repeats, warmup=3)["median_s"]
        rows.append({"d_embed": d_embed, "n_layers": n_layers, "d_ff": 2 * d_embed,
                     "parameters": count_parameters(params), "controller_us": 1e6 * latency})
    return rows


def main() -> None:
    p = c.parser("cpu_latency", __doc__.splitlines()[0])
    p.add_argument("--run-dir", type=Path, help="trained run folder (default: random parameters of --preset)")
    p.add_argument("--preset", default="default", help="model sizes when no --run-dir is given")
    p.add_argument("--repeats", type=int, default=300, help="timed calls per N of the learned controllers")
    p.add_argument("--ipopt-repeats", type=int, default=20, help="timed IPOPT calls per N")
    p.add_argument("--no-ipopt", action="store_true", help="skip IPOPT")
    p.add_argument("--sweep", default="32x1,64x1,64x2,128x2,128x3,256x3",
                   help="d_embed x n_layers sizes for the latency/size sweep ('' for none)")
    args = c.parse(p, {"preset": "tiny", "repeats": 20, "ipopt_repeats": 3, "sweep": "16x1,32x1"})
    from transmpc_mjx import Controller, load_controller
    from transmpc_mjx.export import export_policy, load_exported

    if args.run_dir:
        controller = load_controller(args.run_dir)
    else:
        _, policy, params = c.build_policy(args.preset)
        controller = Controller(policy, params, name=f"random-{args.preset}")
    with tempfile.TemporaryDirectory() as folder:
        exported = load_exported(export_policy(controller, Path(folder) / "policy.jaxexport", platforms=("cpu",)))
    ipopt = None if args.no_ipopt else ipopt_controller(controller.plant, controller.n_max)
    n_max = controller.n_max
    horizons = sorted({h for h in (1, 2, 5, 10) if h < n_max} | {n_max}) if args.quick else range(1, n_max + 1)
    rows = latency_rows(controller, exported, ipopt, horizons, args.repeats, args.ipopt_repeats)
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sweep.split(",") if s]
    sweep = size_sweep(controller.plant, n_max, sizes, args.repeats)
    columns = ["N", "controller_us", "controller_raw_us", "export_us", "export_raw_us"]
    c.print_table(rows, columns + (["ipopt_us", "ipopt_over_controller"] if ipopt else []))
    c.print_table(sweep, ["d_embed", "n_layers", "d_ff", "parameters", "controller_us"])
    c.write_json(args.out, args, {"controller": controller.name, "latency": rows, "size_sweep": sweep})


if __name__ == "__main__":
    main()
