"""CPU latency per control sequence at batch 1 for N = 1..N_max: the in-process jitted controller,
the exported StableHLO artifact (in this process and in a fresh runtime interpreter that imports
only jax, numpy and the loader), the ONNX export under ONNX Runtime (one graph for every N with
one and two intra-op threads, plain MatMul/Softmax attention, fixed-shape per-N graphs), and
IPOPT in the same run; then a size sweep (d_embed x layers) at N = N_max.

IPOPT ("warm", the default) drives the plant along the sine path for each N, warm-started from
its previous solution as in deployment (as ``python -m eval timing`` does), and every learned
variant is timed on exactly the inputs IPOPT saw; "cold" forgets the warm start before each call
on sampled problems. "controller" and "onnx" columns time the user's call (input checks,
padding, device call, copy back); "raw" columns time the compiled function alone (ONNX Runtime:
the graph's bound session call without the input checks). Medians, and the 99th percentile (``*_p99_us``) where the jitter matters.

    python benchmarks/cpu_latency.py --checkpoint checkpoints/vehicle-transmpc-paper --sweep ''
"""
from __future__ import annotations

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")  # the robot's CPU, also on a machine with a GPU
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):  # IPOPT/MUMPS on one thread, as eval does
    os.environ.setdefault(_var, "1")

import importlib.util  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import _common as c  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from transmpc_mjx.export import wall_time_us  # noqa: E402


def raw_args(controller, pairs):
    """Device arguments of the compiled call for each pair (reference padded as the controller does)."""
    def padded(reference):
        return np.concatenate([reference, np.repeat(reference[-1:], controller.n_max - len(reference), axis=0)])
    return [(jnp.asarray(s, jnp.float32), jnp.asarray(padded(r), jnp.float32), jnp.int32(len(r))) for s, r in pairs]


def ipopt_available() -> bool:
    if importlib.util.find_spec("casadi") is None:
        print("note: casadi is absent; IPOPT is skipped")
        return False
    return True


def timed(fn, arg_sets, repeats: int, warmup: int = 3) -> dict:
    """``{"median_us", "p99_us"}`` of ``fn(*args)`` (:func:`transmpc_mjx.export.wall_time_us`)."""
    return wall_time_us(fn, arg_sets, repeats, warmup)


def ipopt_warm(plant, horizon: int, n_calls: int, path: str = "sine"):
    """IPOPT in closed loop along ``path`` at horizon N: ({"median_us", "p99_us"} per call after 3
    warm-up calls, the (state, reference) inputs of those calls, failures)."""
    from transmpc_mjx.closed_loop import simulate_controller
    from transmpc_mjx.mpc import IpoptMPC, IpoptOptions
    from transmpc_mjx.references import resolve_path

    n_rows = n_calls + 3 + horizon + 1
    table = plant.reference_from_path(resolve_path(path, n_rows, plant.dt), n_rows)
    mpc = IpoptMPC(plant, horizon, IpoptOptions(strict=False))
    inputs, times = [], []

    def recorder(state, reference):
        start = time.perf_counter()
        actions = mpc(state, reference)
        times.append(time.perf_counter() - start)
        inputs.append((np.array(state, float), np.array(reference, float)))
        return actions
    simulate_controller(plant, recorder, table, horizon, n_calls + 3)
    stats = {"median_us": 1e6 * float(np.median(times[3:])), "p99_us": 1e6 * float(np.percentile(times[3:], 99))}
    return stats, inputs[3:], mpc.n_failures


def ipopt_cold(plant, horizon: int, pairs, repeats: int) -> float:
    """Median seconds of a cold-started IPOPT call (warm start forgotten before each call)."""
    from transmpc_mjx.mpc import IpoptMPC, IpoptOptions

    mpc = IpoptMPC(plant, horizon, IpoptOptions(strict=False))

    def call(state, reference):
        mpc.reset()
        return mpc(state, reference)
    return c.median_time(call, pairs, repeats, warmup=2)["median_s"]


def onnx_variants(controller) -> dict:
    """The ONNX Runtime controllers timed: name -> controller (each exported in memory)."""
    from transmpc_mjx.deploy.runtime import onnx_controller

    return {"onnx": onnx_controller(controller), "onnx_2threads": onnx_controller(controller, threads=2),
            "onnx_plain": onnx_controller(controller, attention="plain"),
            "onnx_fixed": onnx_controller(controller, per_horizon=True)}


def latency_rows(controller, exported, artifact, ipopt: str, horizons, repeats: int, ipopt_calls: int,
                 jax_config: dict) -> list[dict]:
    from transmpc_mjx.export import runtime_latency, sample_problems

    jit_params = jax.jit(controller.policy.apply)
    onnx = onnx_variants(controller)
    rows, inputs = [], {}
    for horizon in horizons:
        row = {"N": horizon}
        if ipopt == "warm":
            stats, pairs, failures = ipopt_warm(controller.plant, horizon, ipopt_calls)
            row.update(ipopt_us=stats["median_us"], ipopt_p99_us=stats["p99_us"], ipopt_failures=failures)
        else:
            states, references = sample_problems(controller.plant, controller.n_max, [horizon])[horizon]
            pairs = list(zip(states, references))
            if ipopt == "cold":
                row["ipopt_us"] = 1e6 * ipopt_cold(controller.plant, horizon, pairs, ipopt_calls)
        inputs[horizon] = (np.stack([s for s, _ in pairs]), np.stack([r for _, r in pairs]))
        device = raw_args(controller, pairs)
        graph = onnx["onnx"].graphs[horizon]
        variants = {"controller": (controller, pairs),
                    "controller_raw": (lambda *a: jit_params(controller.params, *a), device),
                    "export": (exported, pairs), "export_raw": (exported.raw, device),
                    "onnx_raw": (graph, pairs),
                    **{name: (ctrl, pairs) for name, ctrl in onnx.items()}}
        for name, (fn, args) in variants.items():
            stats = timed(fn, args, repeats)
            row[f"{name}_us"], row[f"{name}_p99_us"] = stats["median_us"], stats["p99_us"]
        rows.append(row)
        print(row, flush=True)
    runtime = runtime_latency(artifact, inputs, repeats, warmup=3, jax_config=jax_config)
    for row in rows:
        row["runtime_us"] = runtime["latency"][row["N"]]["call_us"]
        row["runtime_raw_us"] = runtime["latency"][row["N"]]["raw_us"]
        if "ipopt_us" in row:
            for name in ("controller", "runtime", "onnx", "onnx_fixed"):
                row[f"ipopt_over_{name}"] = row["ipopt_us"] / row[f"{name}_us"]
    return rows, runtime["loaded"]


def size_sweep(plant, n_max: int, sizes: list[tuple[int, int]], repeats: int) -> list[dict]:
    """Controller latency at N = n_max for random parameters of each (d_embed, n_layers)."""
    from transmpc_mjx import Controller, make_policy
    from transmpc_mjx.export import sample_problems
    from transmpc_mjx.policies import count_parameters

    states, references = sample_problems(plant, n_max, [n_max])[n_max]
    rows, pairs = [], list(zip(states, references))
    for d_embed, n_layers in sizes:
        policy = make_policy("transmpc", plant, n_max, d_embed=d_embed, n_heads=min(4, max(1, d_embed // 8)),
                             d_ff=2 * d_embed, n_layers=n_layers)
        params = c.perturbed(policy.init(jax.random.PRNGKey(0)))  # see _common.perturbed
        latency = c.median_time(Controller(policy, params), pairs, repeats, warmup=3)["median_s"]
        rows.append({"d_embed": d_embed, "n_layers": n_layers, "d_ff": 2 * d_embed,
                     "parameters": count_parameters(params), "controller_us": 1e6 * latency})
    return rows


def main() -> None:
    p = c.parser("cpu_latency", __doc__.splitlines()[0])
    p.add_argument("--run-dir", "--checkpoint", type=Path,
                   help="trained run folder (default: random parameters of --preset)")
    p.add_argument("--preset", default="default", help="model sizes when no --run-dir is given")
    p.add_argument("--repeats", type=int, default=300, help="timed calls per N of the learned controllers")
    p.add_argument("--ipopt", choices=("warm", "cold", "none"), default="warm", help="IPOPT timing (see above)")
    p.add_argument("--ipopt-calls", type=int, default=40, help="timed IPOPT calls per N")
    p.add_argument("--no-ipopt", action="store_true", help="same as --ipopt none")
    p.add_argument("--horizons", help="comma list of N (default 1..N_max)")
    c.add_cpu_options(p)
    p.add_argument("--sweep", default="32x1,64x1,64x2,128x2,128x3,256x3",
                   help="d_embed x n_layers sizes for the latency/size sweep ('' for none)")
    args = c.parse(p, {"preset": "tiny", "repeats": 20, "ipopt_calls": 5, "sweep": "16x1,32x1"})
    jax_config = c.apply_cpu_options(args)
    from transmpc_mjx import Controller, load_controller
    from transmpc_mjx.export import export_policy, load_exported

    if args.run_dir:
        controller = load_controller(args.run_dir)
    else:
        _, policy, params = c.build_policy(args.preset)
        controller = Controller(policy, c.perturbed(params), name=f"random-{args.preset}")
    ipopt = "none" if args.no_ipopt or (args.ipopt != "none" and not ipopt_available()) else args.ipopt
    n_max = controller.n_max
    if args.horizons:
        horizons = [int(h) for h in args.horizons.split(",")]
    elif args.quick:
        horizons = sorted({h for h in (1, 2, 5, 10) if h < n_max} | {n_max})
    else:
        horizons = list(range(1, n_max + 1))
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as folder:
        artifact = export_policy(controller, Path(folder) / "policy.jaxexport", platforms=("cpu",))
        exported = load_exported(artifact)
        rows, loaded = latency_rows(controller, exported, artifact, ipopt, horizons, args.repeats, args.ipopt_calls,
                                    jax_config)
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sweep.split(",") if s]
    sweep = size_sweep(controller.plant, n_max, sizes, args.repeats)
    columns = ["N", "controller_us", "controller_raw_us", "export_us", "export_raw_us", "runtime_us", "runtime_raw_us"]
    with_ipopt = ipopt != "none"
    c.print_table(rows, columns + (["ipopt_us", "ipopt_over_controller", "ipopt_over_runtime"] if with_ipopt else []))
    c.print_table(rows, ["N", "onnx_us", "onnx_p99_us", "onnx_raw_us", "onnx_2threads_us", "onnx_plain_us",
                         "onnx_fixed_us", "onnx_fixed_p99_us", "controller_p99_us"]
                  + (["ipopt_us", "ipopt_p99_us", "ipopt_over_onnx", "ipopt_over_onnx_fixed"] if with_ipopt else []))
    print(f"training modules imported by the runtime interpreter: {loaded or 'none'}; load average {load}")
    if sweep:
        c.print_table(sweep, ["d_embed", "n_layers", "d_ff", "parameters", "controller_us"])
    c.write_json(args.out, args, {"controller": controller.name, "ipopt": ipopt, "load_average_at_start": load,
                                  "runtime_loaded_training_modules": loaded, "latency": rows, "size_sweep": sweep})


if __name__ == "__main__":
    main()
