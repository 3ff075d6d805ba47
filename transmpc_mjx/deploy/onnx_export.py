"""A trained policy as ONNX graphs that take the raw state and N reference rows.

The whole call ``policy.apply(params, x, R, N)`` is traced, the plant's feature map, the padding
mask and the squash into the input box included, and lowered by :mod:`.lowering` (LayerNorm and
attention as single nodes, :mod:`.fusion`); the parameters are initializers. Two graph kinds:

- *any N* (``policy.onnx``): inputs ``state`` (n_x,) and ``reference`` (N, n_ref) with N
  symbolic; the graph reads N from the reference's shape, pads it to N_max by repeating the last
  row (as :class:`transmpc_mjx.Controller` does) and returns ``actions`` (N, n_u).
- *fixed N* (``policy_N07.onnx``): reference (N, n_ref) static. The policy is rebuilt for
  N_max = N (per-position tables cut to their first N + 1 rows), so it computes N + 1 tokens,
  not N_max + 1; fixed-horizon architectures (MPC-MLP) export only this kind.

Each file gets the JSON sidecar that :mod:`.transmpc_onnx` checks on load.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import onnx
from onnx import helper

from transmpc_mjx.deploy import fusion
from transmpc_mjx.deploy.lowering import Graph, Tensor, i64, lower_jaxpr, prune
from transmpc_mjx.deploy.quantize import check_quantize, quantize_int8
from transmpc_mjx.deploy.transmpc_onnx import FORMAT, sidecar_path

IR_VERSION = 10  # onnx 1.23 writes a newer IR by default, which onnxruntime 1.30 refuses to load
# Units of the built-in plants' named quantities (the plant registry names them without units).
UNITS = {"px": "m", "py": "m", "phi": "rad", "vx": "m/s", "vy": "m/s", "w": "rad/s", "v": "m/s",
         "ox_rel": "m", "oy_rel": "m", "r_obs": "m", "rx": "m", "ry": "m", "rphi": "rad", "rv": "m/s",
         "ax": "m/s^2", "delta": "rad", "dv": "m/s^2", "dw": "rad/s^2"}


def at_horizon(policy, params, horizon: int):
    """``(policy, params)`` for exactly ``horizon`` reference rows: a module with an ``n_max``
    field is rebuilt for N_max = horizon and parameters shaped by N_max keep their first rows
    (TransMPC's positions; rows past the horizon are masked, so the actions are unchanged)."""
    module = policy.module.clone(n_max=horizon) if hasattr(policy.module, "n_max") else policy.module
    small = dataclasses.replace(policy, n_max=horizon, module=module)
    template = jax.eval_shape(small.init, jax.random.PRNGKey(0))

    def cut(leaf, like):
        leaf = leaf[: like.shape[0]] if leaf.shape != like.shape else leaf
        if leaf.shape != like.shape:
            raise ValueError(f"cannot cut a parameter of shape {leaf.shape} to {like.shape} for N = {horizon}")
        return leaf
    return small, jax.tree.map(cut, params, template)


def _trace(fn, *shapes, attention: str):
    with fusion.fused_modules(attention):
        return jax.make_jaxpr(fn)(*(jax.ShapeDtypeStruct(s, d) for s, d in shapes))


def graph_sizes(policy) -> dict:
    """The sizes stored in the model's metadata, which the loader checks against the sidecar."""
    plant = policy.plant
    return {"n_max": policy.n_max, "n_x": plant.n_x, "n_ref": plant.n_ref, "n_u": plant.n_u}


def policy_model(policy, params, horizon: int | None = None, attention: str = "fused") -> onnx.ModelProto:
    """The ONNX model of ``policy`` with ``params``: any N (``horizon=None``) or exactly ``horizon``."""
    policy.require_network_only("the ONNX export")
    plant, g = policy.plant, Graph()
    state = Tensor("state", (plant.n_x,), np.dtype(np.float32))
    rows = "N" if horizon is None else horizon
    reference = Tensor("reference", (rows, plant.n_ref), np.dtype(np.float32))
    if horizon is None:
        if policy.fixed_horizon is not None:
            raise ValueError(f"{policy.name} serves N = {policy.fixed_horizon} only: export it with a fixed horizon")
        n_max = policy.n_max
        jaxpr = _trace(lambda x, r, h: policy.apply(params, x, r, h), ((plant.n_x,), jnp.float32),
                       ((n_max, plant.n_ref), jnp.float32), ((), jnp.int32), attention=attention)
        rows_1d = g.op("Shape", reference, start=0, end=1)
        pads = g.op("Concat", i64([0, 0]), g.op("Sub", i64([n_max]), rows_1d), i64([0]), axis=0)
        padded = Tensor(g.op("Pad", reference, pads, mode="edge"), (n_max, plant.n_ref), np.dtype(np.float32))
        steps = Tensor(g.op("Cast", g.op("Squeeze", rows_1d, i64([0])), to=onnx.TensorProto.INT32), (), np.dtype(np.int32))
        (actions,) = lower_jaxpr(g, jaxpr.jaxpr, jaxpr.consts, [state, padded, steps])
        actions = g.op("Slice", actions, i64([0]), rows_1d, i64([0]))
    else:
        small, small_params = at_horizon(policy, params, horizon)
        jaxpr = _trace(lambda x, r: small.apply(small_params, x, r, horizon), ((plant.n_x,), jnp.float32),
                       ((horizon, plant.n_ref), jnp.float32), attention=attention)
        (actions,) = lower_jaxpr(g, jaxpr.jaxpr, jaxpr.consts, [state, reference])
    _name_output(g, actions)
    float32 = onnx.TensorProto.FLOAT
    graph = helper.make_graph(g.nodes, f"{policy.name}-{plant.name}",
                              [helper.make_tensor_value_info("state", float32, [plant.n_x]),
                               helper.make_tensor_value_info("reference", float32, [rows, plant.n_ref])],
                              [helper.make_tensor_value_info("actions", float32, [rows, plant.n_u])],
                              initializer=g.initializers)
    prune(graph)
    opset = 23 if any(n.op_type == "Attention" for n in graph.node) else 20
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)], ir_version=IR_VERSION,
                              producer_name="transmpc_mjx.deploy")
    helper.set_model_props(model, {key: str(value) for key, value in graph_sizes(policy).items()})
    onnx.checker.check_model(model)
    return model


def _name_output(g: Graph, actions) -> None:
    """Call the tensor ``actions`` "actions": its producer's output is renamed (an Identity node
    only where it is a graph input or a constant, or something else reads it)."""
    name = actions.name if isinstance(actions, Tensor) else actions if isinstance(actions, str) else None
    producers = [node for node in g.nodes if name in node.output] if name else []
    readers = [node for node in g.nodes if name in node.input] if name else []
    if not producers or readers:
        g.op("Identity", actions)
        g.nodes[-1].output[0] = "actions"
        return
    outputs = producers[0].output
    outputs[list(outputs).index(name)] = "actions"


def sidecar(controller, model_bytes: bytes, horizons, fixed_shape: bool, attention: str, config: dict | None,
            name: str, quantization: dict | None = None) -> dict:
    """What a deployment needs to know beside the graph (read by :mod:`.transmpc_onnx`); ``name``
    is the controller's (a horizon set's, for its members); ``quantization``: what
    :func:`.quantize.quantize_int8` did to the graph (None: float32 throughout)."""
    plant, policy = controller.plant, controller.policy
    names = [*plant.state_names, *plant.reference_names, *plant.input_names]
    return {"format": FORMAT, "name": name, "policy": policy.name, "plant": plant.name,
            "dynamics": plant.dynamics_kind, "dt": plant.dt, "n_x": plant.n_x, "n_ref": plant.n_ref,
            "n_u": plant.n_u, "n_max": controller.n_max, "horizons": [int(n) for n in horizons],
            "fixed_shape": fixed_shape, "state_names": list(plant.state_names),
            "reference_names": list(plant.reference_names), "input_names": list(plant.input_names),
            "units": {n: UNITS.get(n) for n in names}, "u_low": list(plant.u_low), "u_high": list(plant.u_high),
            "input_domain": dict(zip(("state", "reference"), (limits.tolist() for limits in plant.input_domain))),
            "inputs": {"state": [plant.n_x], "reference": ["N" if not fixed_shape else int(horizons[0]), plant.n_ref]},
            "outputs": {"actions": ["N" if not fixed_shape else int(horizons[0]), plant.n_u]},
            "dtype": "float32", "quantization": quantization, "attention": attention, "training_config": config,
            "versions": {"onnx": onnx.__version__, "jax": jax.__version__},
            "sha256": hashlib.sha256(model_bytes).hexdigest()}


def graph_plan(controller, per_horizon: bool = False) -> list:
    """``[(file name, member, N or None)]``: the graphs an export of a Controller or HorizonSet writes,
    one any-N graph (N None) per member, plus a fixed-shape graph per N with ``per_horizon``;
    fixed-horizon members give their N only. Cheap: nothing is traced."""
    from transmpc_mjx.controller import HorizonSet

    members = controller.members.values() if isinstance(controller, HorizonSet) else [controller]
    plan = []
    for member in members:
        fixed = member.policy.fixed_horizon
        if fixed is None:
            plan.append(("policy.onnx", member, None))
        for n in [fixed] if fixed is not None else (range(1, member.n_max + 1) if per_horizon else []):
            plan.append((f"policy_N{n:02d}.onnx", member, n))
    return plan


def graphs_of(controller, per_horizon: bool = False, attention: str = "fused", config: dict | None = None,
              quantize: str | None = None):
    """``[(file name, model bytes, sidecar)]`` of the graphs of :func:`graph_plan`.
    ``quantize="int8"``: every graph's wide products in int8 (:mod:`.quantize`)."""
    check_quantize(quantize)
    out = []
    for file_name, member, horizon in graph_plan(controller, per_horizon):
        model = policy_model(member.policy, member.params, horizon=horizon, attention=attention)
        data, record = quantize_int8(model) if quantize == "int8" else (model.SerializeToString(), None)
        horizons = range(1, member.n_max + 1) if horizon is None else [horizon]
        out.append((file_name, data, sidecar(member, data, horizons, horizon is not None, attention, config,
                                             controller.name, record)))
    return out


def run_config(run_dir: Path) -> dict | None:
    """The training config of a run folder (a horizon set's first member's), as a dict."""
    from transmpc_mjx.training import checkpoint, horizon_set

    run_dir = Path(run_dir)
    if (run_dir / horizon_set.MANIFEST).is_file():
        run_dir = next(iter(horizon_set.member_folders(run_dir).values()))
    return dataclasses.asdict(checkpoint.load_config(run_dir))


def export_onnx(run_dir, out_dir, per_horizon: bool = False, attention: str = "fused",
                quantize: str | None = None) -> list[Path]:
    """Write the graphs of run folder ``run_dir`` and their sidecars into ``out_dir``."""
    from transmpc_mjx.controller import load_controller

    out_dir = Path(out_dir)
    check_quantize(quantize)
    controller = load_controller(run_dir)
    names = {name for name, _, _ in graph_plan(controller, per_horizon)}
    others = sorted(f.name for f in out_dir.glob("*.onnx") if f.name not in names)
    if others:  # a folder loads every graph in it: an older export's graphs would serve their N instead
        raise ValueError(f"{out_dir} holds other graphs ({', '.join(others)}) that a load of the folder would mix "
                         "with this export: export into an empty folder")
    graphs = graphs_of(controller, per_horizon, attention, run_config(run_dir), quantize)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, model, meta in graphs:
        (out_dir / name).write_bytes(model)
        sidecar_path(out_dir / name).write_text(json.dumps(meta, indent=2))
        paths.append(out_dir / name)
    return paths


# ----------------------------------------------------------------------------- the check
def action_differences(onnx_controller, controller, problems: dict) -> dict:
    """``{N: {"max_abs", "mean_rel_half_range"}}``: the largest |action difference| of the ONNX
    controller against the in-process one (vmapped over each N's problems) on ``problems``
    ``{N: (states, references)}``, and the mean difference as a share of each input's half range."""
    from transmpc_mjx.evaluation.accuracy import batched_apply

    plant = controller.plant
    half_range = (np.asarray(plant.u_high) - np.asarray(plant.u_low)) / 2
    result, applies = {}, {}
    for horizon, (states, references) in problems.items():
        member = controller.at(horizon)  # one compilation per member: the horizon is traced
        apply = applies.setdefault(id(member), batched_apply(member.policy))
        padded = np.concatenate([references, np.repeat(references[:, -1:], member.n_max - horizon, axis=1)], axis=1)
        expected = np.asarray(apply(member.params, states.astype(np.float32), padded.astype(np.float32),
                                    np.int32(horizon)))[:, :horizon]
        difference = np.abs(np.stack([onnx_controller(s, r) for s, r in zip(states, references)]) - expected)
        result[int(horizon)] = {"max_abs": float(difference.max()),
                                "mean_rel_half_range": float((difference / half_range).mean())}
    return result


def export_onnx_run(run_dir, out_dir, per_horizon: bool = False, attention: str = "fused", count: int = 2000,
                    repeats: int = 200, latency: bool = True, seed: int = 0, quantize: str | None = None) -> str:
    """``python -m eval export --format onnx``: write the graphs, reload them as a deployment would
    (checksums checked), compare with the in-process controller on ``count`` seeded problems per
    N, and time both at batch 1 (median and p99); Markdown back, ``export_onnx.json`` beside it.
    With ``quantize`` the differences are the quantisation's error, reported as such."""
    from transmpc_mjx.controller import load_controller
    from transmpc_mjx.deploy import transmpc_onnx
    from transmpc_mjx.evaluation.timing import call_times
    from transmpc_mjx.export import sample_problems

    out_dir = Path(out_dir)
    files = export_onnx(run_dir, out_dir, per_horizon, attention, quantize)
    controller, onnx_controller = load_controller(run_dir), transmpc_onnx.load(out_dir)
    problems = sample_problems(controller.plant, controller.n_max, onnx_controller.horizons, count=count, seed=seed)
    diff = action_differences(onnx_controller, controller, problems)
    largest = max(d["max_abs"] for d in diff.values())
    mean = max(d["mean_rel_half_range"] for d in diff.values())
    quantization = onnx_controller.meta["quantization"]
    result = {"run_dir": str(run_dir), "controller": controller.name, "attention": attention,
              "quantization": quantization, "files": {p.name: p.stat().st_size for p in files},
              "problems_per_horizon": count, "seed": seed, "max_abs_diff": {n: d["max_abs"] for n, d in diff.items()},
              "mean_diff_rel_half_range": {n: d["mean_rel_half_range"] for n, d in diff.items()},
              "onnxruntime_version": transmpc_onnx.runtime().__version__}
    precision = ("float32" if quantization is None else
                 f"int8 in {quantization['products_int8']} products, float32 in {quantization['products_float32']}")
    lines = [f"## ONNX export of `{controller.name}`", "",
             f"Graphs in `{out_dir}` ({attention} attention, {precision}): "
             + ", ".join(f"`{name}` {size / 1e3:.1f} kB" for name, size in result["files"].items()) + ".", "",
             f"Largest |action difference| against the in-process controller over {len(diff)} horizons x "
             f"{count} seeded problems: {largest:.3g}; mean difference at most {100 * mean:.3g}% of an input's "
             "half range (worst N)" + ("." if quantization is None else ": the int8 quantisation's error.")]
    if latency:
        result["latency_us"] = {}
        for horizon, (states, references) in problems.items():
            pairs = list(zip(states[:50], references[:50]))
            result["latency_us"][horizon] = {
                name: call_times(fn, pairs, repeats) for name, fn in
                (("jax", controller.at(horizon)), ("onnxruntime", onnx_controller))}
        lines += ["", f"Batch-1 latency on this CPU ({os.cpu_count()} cores), {repeats} calls per N, microseconds "
                  "(median / p99):", "", "| N | JAX controller | ONNX Runtime |", "| --- | --- | --- |"]
        lines += [f"| {n} | " + " | ".join(f"{1e6 * t['wall']:.0f} / {1e6 * t['wall_p99']:.0f}" for t in row.values())
                  + " |" for n, row in result["latency_us"].items()]
    (out_dir / "export_onnx.json").write_text(json.dumps(result, indent=2))
    text = "\n".join(lines)
    (out_dir / "export_onnx.md").write_text(text + "\n")
    return text
