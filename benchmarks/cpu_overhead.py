"""Where the batch-1 CPU latency goes: jax call overhead against XLA compute, per model size.

For each size (random parameters, perturbed so that no zero bias or unit scale can be folded
away: beyond that the cost of a fixed-shape program does not depend on their values) and
N = N_max, in one process, median microseconds of:

  noop           a jitted function of the same three inputs doing almost nothing: the floor of one
                 jax call (dispatch, argument handling, output buffer)
  jit_params     ``jax.jit(policy.apply)(params, x, R, N)``: parameters passed as a pytree per call
  jit_closure    the jitted closure with the parameters compiled in (what Controller runs)
  aot            the same closure compiled ahead of time (``jit(f).lower(...).compile()``), called
  export_raw     the jax.export artifact (``jit(exported.call)``) on device arrays
  controller     the user's call: input checks, padding, numpy -> device -> numpy
  checks_pad     the host part of that call alone (checks, padding, casts)
  jit_closure_numpy  the closure on numpy inputs with the output copied back to numpy
  compute        XLA compute alone: K dependent applications in one ``lax.fori_loop``, / K
  onnx           the ONNX Runtime controller of the standalone loader (transmpc_onnx): checks, bound
                 session call, copy back
  onnx_checks    its input checks alone
  onnx_graph     its any-N graph alone (feature map, padding and mask inside), no checks
  onnx_fixed_graph  the fixed-shape N = N_max graph alone (no padding or mask nodes)
  onnx_empty     an ONNX Runtime session of one Identity node: the floor of one session call

(each also as the minimum over the repeats: on a shared machine the least disturbed call)

The variants are timed in alternating blocks of consecutive calls. In fresh interpreters, the same minus the
full-only ones (jit_params, aot, export_raw) again under each configuration of
``--variants`` (XLA_FLAGS and jax options such as synchronous CPU dispatch), so their effect on
the floor is measured in the same run.
"""
from __future__ import annotations

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import _common as c  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

# name -> (extra XLA_FLAGS, jax config updates) for the fresh-interpreter variants
VARIANTS = {
    "default": ("", {}),
    "sync_dispatch": ("", {"jax_cpu_enable_async_dispatch": False}),
    "one_thread": ("--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1", {}),
    "sync_one_thread": ("--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
                        {"jax_cpu_enable_async_dispatch": False}),
}


def build(d_embed: int, n_layers: int, n_max: int, n_heads: int):
    from transmpc_mjx import Controller, get_plant, make_policy

    plant = get_plant("vehicle")
    policy = make_policy("transmpc", plant, n_max, d_embed=d_embed, n_heads=min(n_heads, d_embed // 8),
                         d_ff=2 * d_embed if d_embed < 256 else 256, n_layers=n_layers)
    params = c.perturbed(policy.init(jax.random.PRNGKey(0)))  # no zero biases for XLA to fold away
    return policy, params, Controller(policy, params)


def compute_time(policy, params, device_args, repeats: int, k: int = 200) -> float:
    """Seconds of one application inside a fori_loop of ``k`` dependent applications (state and
    reference both carried and perturbed by the actions, so nothing can be hoisted out of the loop)."""
    x0, reference0, horizon = device_args[0]

    def loop(x, reference, horizon):
        def body(_, carry):
            x, reference = carry
            change = 1e-9 * policy.apply(params, x, reference, horizon).sum()
            return x + change, reference + change
        return jax.lax.fori_loop(0, k, body, (x, reference))
    compiled = jax.jit(loop).lower(x0, reference0, horizon).compile()
    return c.median_time(compiled, [(x0, reference0, horizon)], max(5, repeats // 20), warmup=2)["median_s"] / k


def interleaved(timed: dict, repeats: int, blocks: int = 5, warmup: int = 5) -> dict:
    """Median and min seconds of each ``name: (fn, arg_sets)``, timed in ``blocks`` rounds of
    ``repeats / blocks`` consecutive calls of each variant in turn: a variant runs warm as in
    deployment (calls of different programs one after another are slower: caches), and a change
    of machine load touches every variant alike."""
    for fn, arg_sets in timed.values():
        for i in range(warmup):
            jax.block_until_ready(fn(*arg_sets[i % len(arg_sets)]))
    times = {name: [] for name in timed}
    for _ in range(blocks):
        for name, (fn, arg_sets) in timed.items():
            for i in range(max(1, repeats // blocks)):
                start = time.perf_counter()
                jax.block_until_ready(fn(*arg_sets[i % len(arg_sets)]))
                times[name].append(time.perf_counter() - start)
    return {name: {"median_s": float(np.median(t)), "min_s": float(np.min(t))} for name, t in times.items()}


def measure(d_embed: int, n_layers: int, n_max: int, n_heads: int, repeats: int, full: bool) -> dict:
    from transmpc_mjx.export import ExportedController, export_policy, load_exported, sample_problems
    from transmpc_mjx.policies import count_parameters
    import tempfile
    from pathlib import Path

    policy, params, controller = build(d_embed, n_layers, n_max, n_heads)
    states, references = sample_problems(policy.plant, n_max, [n_max])[n_max]
    pairs = list(zip(states, references))
    device = [(jnp.asarray(s, jnp.float32), jnp.asarray(r, jnp.float32), jnp.int32(n_max)) for s, r in pairs]
    row = {"d_embed": d_embed, "n_layers": n_layers, "parameters": count_parameters(params)}
    onnx_nodes = {}
    closure = lambda x, r, h: policy.apply(params, x, r, h)  # noqa: E731
    jit_closure = jax.jit(closure)
    # the pieces of the controller's wrapper: host checks and padding, numpy in and out
    from transmpc_mjx.controller import check_inputs

    plant = policy.plant

    def checks(state, reference):
        state, reference = check_inputs(state, reference, plant.n_x, plant.n_ref, n_max, policy.fixed_horizon)
        tail = np.repeat(reference[-1:], n_max - reference.shape[0], axis=0)
        return state.astype(np.float32), np.concatenate([reference, tail]).astype(np.float32)
    host = [(*checks(s, r), np.int32(n_max)) for s, r in pairs]
    timed = {"controller": (controller, pairs),
             "noop": (jax.jit(lambda x, r, h: jnp.zeros((n_max, plant.n_u)) + x[0] + r[0, 0] + h), device),
             "jit_closure": (jit_closure, device), "checks_pad": (checks, pairs),
             "jit_closure_numpy": (lambda *a: np.asarray(jit_closure(*a)).astype(float), host)}
    if full:
        jit_params = jax.jit(policy.apply)
        aot = jax.jit(closure).lower(*device[0]).compile()
        with tempfile.TemporaryDirectory() as folder:
            exported = load_exported(export_policy(controller, Path(folder) / "p.jaxexport", platforms=("cpu",)))
        assert isinstance(exported, ExportedController)
        timed.update(jit_params=(lambda *a: jit_params(params, *a), device), aot=(aot, device),
                     export_raw=(exported.raw, device), **onnx_variants(controller, pairs, onnx_nodes))
        np.testing.assert_array_equal(np.asarray(aot(*device[0])), np.asarray(jit_closure(*device[0])))
    for name, timing in interleaved(timed, repeats).items():
        row[f"{name}_us"], row[f"{name}_min_us"] = 1e6 * timing["median_s"], 1e6 * timing["min_s"]
    row["compute_us"] = 1e6 * compute_time(policy, params, device, repeats)
    row.update(onnx_nodes)
    row["overhead_us"] = row["controller_us"] - row["compute_us"]
    return row


def onnx_variants(controller, pairs, nodes: dict) -> dict:
    """The ONNX Runtime entries of :func:`measure` (name -> (fn, arg sets)); fills ``nodes`` with
    the node counts of the two graphs."""
    import onnx

    from transmpc_mjx.deploy import transmpc_onnx
    from transmpc_mjx.deploy.onnx_export import graphs_of, policy_model, sidecar

    options, n_max = transmpc_onnx.session_options(), controller.n_max
    (_, model, meta), = graphs_of(controller)
    fixed_model = policy_model(controller.policy, controller.params, horizon=n_max).SerializeToString()
    fixed = transmpc_onnx.Graph(fixed_model, sidecar(controller, fixed_model, [n_max], True, "fused", None,
                                                     controller.name), options)
    graph = transmpc_onnx.Graph(model, meta, options)
    ctrl = transmpc_onnx.assemble([graph])
    nodes.update(onnx_graph_nodes=len(onnx.load_from_string(model).graph.node),
                 onnx_fixed_graph_nodes=len(onnx.load_from_string(fixed_model).graph.node))
    session = c.identity_session([n_max, controller.plant.n_ref], options)
    reference32 = pairs[0][1].astype(np.float32)
    return {"onnx": (ctrl, pairs), "onnx_checks": (lambda s, r: transmpc_onnx.validate(s, r, meta), pairs),
            "onnx_graph": (graph, pairs), "onnx_fixed_graph": (fixed, pairs),
            "onnx_empty": (lambda: session.run(None, {"x": reference32}), [()])}


def fresh(variant: str, sizes, n_max: int, n_heads: int, repeats: int) -> list[dict]:
    """``controller`` and ``compute`` per size in a fresh interpreter under ``variant``."""
    flags, config = VARIANTS[variant]
    env = {**os.environ, "XLA_FLAGS": f"{os.environ.get('XLA_FLAGS', '')} {flags}".strip(),
           "JAX_PLATFORMS": "cpu"}
    script = (f"import sys, json; sys.path.insert(0, {str(c.ROOT / 'benchmarks')!r}); import jax\n"
              f"for k, v in {config!r}.items(): jax.config.update(k, v)\n"
              f"import cpu_overhead as m\n"
              f"print(json.dumps([m.measure(d, l, {n_max}, {n_heads}, {repeats}, False) for d, l in {sizes!r}]))")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=1800)
    if done.returncode != 0:
        return [{"variant": variant, "error": done.stderr.strip().splitlines()[-1][:200]}]
    return [{"variant": variant, **row} for row in json.loads(done.stdout.strip().splitlines()[-1])]


def main() -> None:
    p = c.parser("cpu_overhead", __doc__.splitlines()[0])
    p.add_argument("--sizes", default="16x1,32x1,32x2,64x1,64x2,256x3", help="d_embed x n_layers list")
    p.add_argument("--n-max", type=int, default=20)
    p.add_argument("--n-heads", type=int, default=4, help="heads (at most d_embed / 8)")
    p.add_argument("--repeats", type=int, default=500)
    p.add_argument("--variants", default=",".join(VARIANTS), help="fresh-interpreter variants ('' for none)")
    args = c.parse(p, {"sizes": "16x1,32x1", "repeats": 50, "variants": "default,sync_dispatch"})
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",") if s]
    rows = []
    for d_embed, n_layers in sizes:
        rows.append(measure(d_embed, n_layers, args.n_max, args.n_heads, args.repeats, True))
        print(rows[-1], flush=True)
    variants = []
    for variant in [v for v in args.variants.split(",") if v]:
        variants += fresh(variant, sizes, args.n_max, args.n_heads, args.repeats)
        print(variants[-1], flush=True)
    c.print_table(rows, ["d_embed", "n_layers", "parameters", "noop_us", "jit_params_us", "jit_closure_us", "aot_us",
                         "export_raw_us", "controller_us", "compute_us", "overhead_us"])
    c.print_table(rows, ["d_embed", "n_layers", "noop_min_us", "jit_closure_min_us", "checks_pad_us",
                         "jit_closure_numpy_us", "controller_min_us"])
    c.print_table(rows, ["d_embed", "n_layers", "onnx_us", "onnx_min_us", "onnx_checks_us", "onnx_graph_us",
                         "onnx_graph_nodes", "onnx_fixed_graph_us", "onnx_fixed_graph_nodes", "onnx_empty_us"])
    c.print_table(variants, ["variant", "d_embed", "n_layers", "noop_us", "jit_closure_us", "checks_pad_us",
                             "jit_closure_numpy_us", "controller_us",
                             "controller_min_us", "compute_us", "overhead_us", "error"])
    c.write_json(args.out, args, {"n_max": args.n_max, "load_average": os.getloadavg(), "in_process": rows,
                                  "variants": variants})


if __name__ == "__main__":
    main()
