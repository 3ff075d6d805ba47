"""Helpers shared by the benchmark scripts: CLI, timing, ceilings, cost analysis, FLOP counts, output.

Every script is run as ``python benchmarks/<name>.py`` from the repository root; this module puts
the repository on ``sys.path`` so no install is needed on the GPU machine.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402


# ---------------------------------------------------------------------- CLI and output
def parser(name: str, description: str) -> argparse.ArgumentParser:
    """An argument parser with the flags every benchmark has: --quick and --out."""
    out = Path(os.environ.get("OUT", ROOT / "runs" / "benchmarks")) / f"{name}.json"
    p = argparse.ArgumentParser(prog=f"python benchmarks/{name}.py", description=description)
    p.add_argument("--quick", action="store_true", help="tiny sizes and few repeats: a CPU smoke run")
    p.add_argument("--out", type=Path, default=out, help=f"JSON results file (default {out})")
    return p


ONE_THREAD_FLAGS = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def add_cpu_options(p: argparse.ArgumentParser) -> None:
    """--sync-dispatch and --one-thread: the batch-1 CPU settings that cpu_overhead.py measures."""
    p.add_argument("--sync-dispatch", action="store_true",
                   help="run jax CPU computations inline (jax_cpu_enable_async_dispatch=False)")
    p.add_argument("--one-thread", action="store_true",
                   help="XLA CPU without its intra-op thread pool (XLA_FLAGS, set before the backend starts)")


def apply_cpu_options(args: argparse.Namespace) -> dict:
    """Apply :func:`add_cpu_options`'s flags; call before the first jax computation. Returns the
    jax config options set (for fresh interpreters, which inherit XLA_FLAGS)."""
    config = {"jax_cpu_enable_async_dispatch": False} if args.sync_dispatch else {}
    for name, value in config.items():
        jax.config.update(name, value)
    if args.one_thread:
        os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {ONE_THREAD_FLAGS}".strip()
    return config


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (Linux), else what ``platform`` knows."""
    cpuinfo = Path("/proc/cpuinfo")
    lines = cpuinfo.read_text().splitlines() if cpuinfo.is_file() else []
    names = [line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")]
    return names[0] if names else platform.processor() or platform.machine()


def parse(p: argparse.ArgumentParser, quick: dict) -> argparse.Namespace:
    """Parse the command line; with --quick, ``quick`` replaces the defaults (explicit flags still win)."""
    if p.parse_args().quick:
        p.set_defaults(**quick)
    return p.parse_args()


def environment() -> dict:
    """Hardware, software and command of this run (recorded with every result)."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                                timeout=10).stdout.strip() or None
    except OSError:
        commit = None
    device = jax.devices()[0]
    return {"date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "command": " ".join([Path(sys.executable).name, *sys.argv]), "jax_version": jax.__version__,
            "backend": jax.default_backend(), "device_kind": device.device_kind, "n_devices": jax.device_count(),
            "cpu": cpu_model(), "cpu_count": os.cpu_count(), "git_commit": commit,
            "xla_flags": os.environ.get("XLA_FLAGS"),
            "cpu_async_dispatch": getattr(jax.config, "values", {}).get("jax_cpu_enable_async_dispatch"),
            "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None}


def write_json(path: Path, args: argparse.Namespace, results) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {"environment": environment(), "args": {k: str(v) for k, v in vars(args).items()}, "results": results}
    path.write_text(json.dumps(record, indent=2, default=float))
    print(f"wrote {path}")


def print_table(rows: list[dict], columns: list[str]) -> None:
    """A fixed-width table of ``rows`` (missing cells print as '-')."""
    def cell(value):
        if isinstance(value, float):
            return f"{value:.4g}"
        return "-" if value is None else str(value)
    cells = [[cell(row.get(c)) for c in columns] for row in rows]
    widths = [max([len(c)] + [len(r[i]) for r in cells]) for i, c in enumerate(columns)]
    print("  ".join(c.rjust(w) for c, w in zip(columns, widths)))
    for r in cells:
        print("  ".join(v.rjust(w) for v, w in zip(r, widths)))


# ---------------------------------------------------------------------- timing
def median_time(fn, arg_sets: list[tuple], repeats: int, warmup: int = 2) -> dict:
    """Seconds per call of ``fn`` (median, min, p90), cycling through ``arg_sets``.

    Each call's result is waited for with ``jax.block_until_ready`` before the clock is read, so
    the time covers the device work; the warm-up calls (compilation included) are not counted.
    """
    for i in range(warmup):
        jax.block_until_ready(fn(*arg_sets[i % len(arg_sets)]))
    times = []
    for i in range(repeats):
        args = arg_sets[i % len(arg_sets)]
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
    return {"median_s": float(np.median(times)), "min_s": float(np.min(times)),
            "p90_s": float(np.percentile(times, 90)), "repeats": repeats}


def is_out_of_memory(error: Exception) -> bool:
    text = str(error)
    return "RESOURCE_EXHAUSTED" in text or "out of memory" in text.lower()


# ---------------------------------------------------------------------- ceilings
def matmul_rate(dtype, n: int, repeats: int, precision=None) -> float:
    """Measured FLOP/s of an n x n x n matrix product (random data, 3 input sets in rotation).

    ``precision`` is a ``jax.default_matmul_precision`` name ("tensorfloat32", "float32", ...);
    None keeps jax's default.
    """
    keys = jax.random.split(jax.random.PRNGKey(0), 6)
    mats = [jax.random.normal(k, (n, n), jnp.float32).astype(dtype) for k in keys]
    with jax.default_matmul_precision(precision):
        product = jax.jit(lambda a, b: jnp.matmul(a, b)).lower(*mats[:2]).compile()
    seconds = median_time(product, [tuple(mats[i:i + 2]) for i in range(0, 6, 2)], repeats)["median_s"]
    return 2.0 * n ** 3 / seconds


def matmul_error(dtype, precision=None, n: int = 1024) -> float:
    """||A B - ref|| / ||ref|| of one product in ``dtype`` / ``precision`` against float32 at
    "highest" precision on upcast inputs (fresh random data): about 1e-6 is float32, 3e-4 tf32,
    1e-3..1e-2 bf16. Tells which mode jax's default float32 precision really uses on this device."""
    k1, k2 = jax.random.split(jax.random.PRNGKey(11))
    a = jax.random.normal(k1, (n, n), jnp.float32).astype(dtype)
    b = jax.random.normal(k2, (n, n), jnp.float32).astype(dtype)
    with jax.default_matmul_precision("highest"):
        ref = jax.jit(jnp.matmul)(a.astype(jnp.float32), b.astype(jnp.float32))
    with jax.default_matmul_precision(precision):
        out = jax.jit(jnp.matmul)(a, b).astype(jnp.float32)
    return float(jnp.linalg.norm(out - ref) / jnp.linalg.norm(ref))


def copy_bandwidth(n_bytes: int, repeats: int) -> float:
    """Measured device-memory bandwidth in B/s of an elementwise pass (bytes read + bytes written)."""
    x = jax.random.normal(jax.random.PRNGKey(1), (n_bytes // 4,), jnp.float32)
    seconds = median_time(jax.jit(lambda a: a * 1.0001), [(x,)], repeats)["median_s"]
    return 2.0 * x.nbytes / seconds


def compile_with_cost(jitted, *args):
    """``jitted`` compiled for ``args`` (call it with the same args) and its cost: XLA's FLOPs and
    bytes accessed (cost analysis), and the bytes of the arguments and outputs (memory analysis:
    the least a call must move, each input read once and each output written once).

    XLA's cost analysis counts the body of a while loop (``lax.scan``) once, not once per trip.
    """
    compiled = jitted.lower(*args).compile()
    analysis = compiled.cost_analysis()
    if isinstance(analysis, (list, tuple)):  # older jax returns one dict per device
        analysis = analysis[0]
    cost = {"flops": float(analysis.get("flops", 0.0)), "bytes": float(analysis.get("bytes accessed", 0.0))}
    try:
        memory = compiled.memory_analysis()
        cost["io_bytes"] = float(memory.argument_size_in_bytes + memory.output_size_in_bytes)
        cost["temp_bytes"] = float(memory.temp_size_in_bytes)
    except Exception:  # noqa: BLE001 -- not every backend reports memory
        cost["io_bytes"] = cost["temp_bytes"] = None
    return compiled, cost


def cost_counts_loop_trips() -> bool:
    """Whether XLA's cost analysis multiplies a scan body by its trip count on this backend."""
    def scanned(length):
        fn = jax.jit(lambda a: jax.lax.scan(lambda c, _: (c @ a, None), a, None, length=length)[0])
        return compile_with_cost(fn, jnp.ones((64, 64)))[1]["flops"]
    return scanned(10) > 5 * scanned(1)


# ---------------------------------------------------------------------- the policy
def transformer_flops(n_max: int, d_embed: int, d_ff: int, n_layers: int, n_u: int,
                      n_state_features: int, n_reference_features: int) -> float:
    """Hand count of one TransMPC forward pass's matmul FLOPs (2 per multiply-add), T = n_max + 1 tokens.

    Per block: Q, K, V and output projections 4 * 2 T d^2, scores and weighted values 2 * 2 T^2 d,
    feed-forward 2 * 2 T d d_ff; plus embeddings and the row-wise decoder.
    """
    t, d = n_max + 1, d_embed
    block = 8 * t * d * d + 4 * t * t * d + 4 * t * d * d_ff
    embed = 2 * d * (n_state_features + n_max * n_reference_features)
    decode = 2 * n_max * (d * d_ff + d_ff * n_u)
    return float(n_layers * block + embed + decode)


def policy_flops(policy) -> float:
    """:func:`transformer_flops` for a built ``transmpc`` policy."""
    m, plant = policy.module, policy.plant
    state_features, reference_features = plant.features(jnp.zeros(plant.n_x), jnp.zeros((policy.n_max, plant.n_ref)))
    return transformer_flops(policy.n_max, m.d_embed, m.d_ff, m.n_layers, plant.n_u,
                             state_features.shape[-1], reference_features.shape[-1])


def build_policy(preset: str, plant: str = "vehicle", dynamics: str = "analytic", seed: int = 0, **overrides):
    """(config, policy, params) of ``preset`` with random parameters."""
    from transmpc_mjx import get_plant, make_policy
    from transmpc_mjx.training import preset_config

    config = preset_config(preset, plant=plant, dynamics=dynamics, **overrides)
    policy = make_policy(config.policy, get_plant(config.plant, config.dynamics), config.n_max, **config.model)
    return config, policy, policy.init(jax.random.PRNGKey(seed))


def perturbed(params, seed: int = 5, scale: float = 0.02):
    """``params`` plus Gaussian noise on every leaf. Fresh initialisations have zero biases and unit
    LayerNorm scales, which XLA folds away when the parameters are compiled in as constants (a
    fresh default-size controller then runs ~40% faster than a trained one): time these instead."""
    leaves, tree = jax.tree.flatten(params)
    keys = jax.random.split(jax.random.PRNGKey(seed), len(leaves))
    return jax.tree.unflatten(tree, [x + scale * jax.random.normal(k, x.shape, x.dtype) for x, k in zip(leaves, keys)])


def random_problems(plant, n_max: int, count: int, seed: int):
    """``count`` (state, reference window) pairs from the plant's training distribution (jax arrays)."""
    def one(key):
        k_ref, k_state = jax.random.split(key)
        table = plant.sample_training_reference(k_ref, n_max + 1)
        return plant.sample_initial_state(k_state, table), table[1:]
    return jax.jit(jax.vmap(one))(jax.random.split(jax.random.PRNGKey(seed), count))


def identity_session(shape, options):
    """An ONNX Runtime session of one Identity node on a float32 input ``x`` of ``shape``: what a
    call into the runtime costs with no arithmetic in it."""
    import onnx
    from onnx import helper

    from transmpc_mjx.deploy.onnx_export import IR_VERSION
    from transmpc_mjx.deploy.transmpc_onnx import runtime

    x, y = (helper.make_tensor_value_info(name, onnx.TensorProto.FLOAT, list(shape)) for name in "xy")
    graph = helper.make_graph([helper.make_node("Identity", ["x"], ["y"])], "identity", [x], [y])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 20)], ir_version=IR_VERSION)
    return runtime().InferenceSession(model.SerializeToString(), options, providers=["CPUExecutionProvider"])
