"""The ONNX export equals the in-process controller, refuses what it should, and drives the loop."""
from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import onnx
import onnxruntime as ort
import pytest
from onnx import helper

from transmpc_mjx import Controller, get_plant, load_controller, make_policy
from transmpc_mjx.deploy import onnx_export, transmpc_onnx
from transmpc_mjx.deploy.lowering import Graph, Tensor, lower_jaxpr, prune
from transmpc_mjx.deploy.onnx_export import IR_VERSION, action_differences, export_onnx, export_onnx_run, graphs_of
from transmpc_mjx.export import sample_problems
from transmpc_mjx.training import checkpoint, preset_config, run_folder

BAD_INPUTS = [  # (state, reference): shapes, horizon out of range, NaN and inf, outside the input domain
    (np.zeros(5), np.ones((3, 4))), (np.ones(6), np.ones((3, 5))), (np.ones(6), np.ones(4)),
    (np.ones(6), np.ones((0, 4))), (np.ones(6), np.ones((9, 4))), (np.full(6, np.nan), np.ones((3, 4))),
    (np.ones(6), np.full((3, 4), np.inf)), (np.array([1e12, 0, 0, 5, 0, 0]), np.ones((3, 4))),
    (np.ones(6), np.full((3, 4), -1e12)),
]


def max_differences(onnx_controller, controller, problems) -> dict:
    """``{N: largest |action difference|}`` of the two controllers on ``problems``."""
    return {n: d["max_abs"] for n, d in action_differences(onnx_controller, controller, problems).items()}


def noisy(params):
    """Parameters plus noise: no zero bias or unit scale can hide a wrong lowering."""
    leaves, tree = jax.tree.flatten(params)
    keys = jax.random.split(jax.random.PRNGKey(1), len(leaves))
    return jax.tree.unflatten(tree, [x + 0.1 * jax.random.normal(k, x.shape) for x, k in zip(leaves, keys)])


def perturbed_controller(policy_name: str, n_max: int = 8, plant: str = "vehicle", **sizes) -> Controller:
    policy = make_policy(policy_name, get_plant(plant), n_max, **sizes)
    return Controller(policy, noisy(policy.init(jax.random.PRNGKey(0))), name=policy_name)


def noisy_run_folder(tmp_path_factory, name: str, config):
    """A run folder of ``config`` holding noisy random parameters (no training needed: the export
    is checked against the controller of the same parameters)."""
    folder = tmp_path_factory.mktemp("runs") / name
    folder.mkdir()
    policy = make_policy(config.policy, get_plant(config.plant), config.n_max, **config.model)
    run_folder.save_config(folder, config)
    checkpoint.save_policy(folder, noisy(policy.init(jax.random.PRNGKey(0))))
    return folder


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A run folder of the ``tiny`` preset."""
    return noisy_run_folder(tmp_path_factory, "vehicle-transmpc-tiny", preset_config("tiny"))


@pytest.fixture(scope="module")
def wide_run_dir(tmp_path_factory):
    """A run folder like ``run_dir`` whose encoder products are wide enough (64) for int8."""
    model = {"d_embed": 64, "n_heads": 2, "d_ff": 64, "n_layers": 1}
    return noisy_run_folder(tmp_path_factory, "vehicle-transmpc-wide", dataclasses.replace(preset_config("tiny"), model=model))


@pytest.fixture(scope="module")
def exported(run_dir, tmp_path_factory):
    """The run exported (any-N graph and per-N graphs) and its JAX controller."""
    folder = tmp_path_factory.mktemp("onnx")
    export_onnx(run_dir, folder, per_horizon=True)
    return load_controller(run_dir), folder


def test_any_n_graph_equals_controller_on_thousands_of_problems(exported):
    controller, folder = exported
    graph = transmpc_onnx.load(folder / "policy.onnx")
    problems = sample_problems(controller.plant, controller.n_max, range(1, controller.n_max + 1), count=2000)
    differences = max_differences(graph, controller, problems)
    assert set(differences) == set(range(1, controller.n_max + 1))
    assert max(differences.values()) < 1e-5, differences


def test_fixed_shape_graphs_and_folder_loading(exported):
    """A folder loads every graph; the per-N graphs (N + 1 tokens) serve their N and agree too."""
    controller, folder = exported
    ctrl = load_controller(folder, backend="onnxruntime")
    assert ctrl.horizons == list(range(1, controller.n_max + 1))
    assert all(ctrl.graphs[n].meta["fixed_shape"] for n in ctrl.horizons)
    problems = sample_problems(controller.plant, controller.n_max, ctrl.horizons, count=200, seed=1)
    assert max(max_differences(ctrl, controller, problems).values()) < 1e-5


def test_a_spinning_thread_pool_gives_the_same_actions_and_bad_settings_are_refused(exported):
    """Two busy-waiting intra-op threads (the paper model's fastest CPU setting) change the speed,
    not the actions; a pool setting that cannot apply is an error, not a silent no-op."""
    controller, folder = exported
    problems = sample_problems(controller.plant, controller.n_max, range(1, controller.n_max + 1), count=200, seed=2)
    for pooled in (load_controller(folder, backend="onnxruntime", threads=2, spin=True),
                   transmpc_onnx.load(folder / "policy.onnx", threads=2, spin=True)):
        for graph in set(pooled.graphs.values()):
            options = graph.session.get_session_options()
            assert options.intra_op_num_threads == 2
            assert options.get_session_config_entry("session.intra_op.allow_spinning") == "1"
        assert max(max_differences(pooled, controller, problems).values()) < 1e-5
    for threads, spin, message in [(1, True, "spin needs threads >= 2"), (0, False, "threads must be"),
                                   (1.5, False, "threads must be")]:
        with pytest.raises(ValueError, match=message):
            transmpc_onnx.session_options(threads, spin=spin)
    with pytest.raises(ValueError, match="backend 'jax' takes its threads from XLA_FLAGS"):
        load_controller(folder.parent, threads=2)


def test_int8_export_quantises_the_wide_products_and_stays_close(wide_run_dir, tmp_path):
    """``quantize="int8"``: the 5 wide products (QKV, attention output, both feed-forward products,
    the head's hidden product) become integer products, the embeddings and the 2-wide output stay
    float32; the standalone loader runs it, the sidecar says so, and the actions stay within a
    small share of the input range (a wrong scale or zero point would be off by tens of percent)."""
    export_onnx(wide_run_dir, tmp_path, quantize="int8")
    meta = json.loads((tmp_path / "policy.onnx.json").read_text())
    assert meta["quantization"]["products_int8"] == 5 and meta["quantization"]["products_float32"] == 3
    ops = [node.op_type for node in onnx.load(tmp_path / "policy.onnx").graph.node]
    assert ops.count("MatMulInteger") == 5 and ops.count("MatMul") == 4  # + the frame rotation's product
    controller, graph = load_controller(wide_run_dir), transmpc_onnx.load(tmp_path)
    problems = sample_problems(controller.plant, controller.n_max, range(1, controller.n_max + 1), count=300, seed=4)
    differences = action_differences(graph, controller, problems)
    assert all(d["mean_rel_half_range"] < 0.02 for d in differences.values()), differences
    assert all(d["max_abs"] > 1e-4 for d in differences.values()), differences  # it is not the float32 graph
    float32 = load_controller(wide_run_dir, backend="onnxruntime")
    int8 = load_controller(wide_run_dir, backend="onnxruntime", quantize="int8")
    assert float32.meta["quantization"] is None and int8.meta["quantization"] == meta["quantization"]
    state, reference = problems[8][0][0], problems[8][1][0]
    np.testing.assert_allclose(int8(state, reference), graph(state, reference), atol=1e-6)  # in memory = on disk


def test_int8_settings_that_cannot_apply_are_refused(run_dir, wide_run_dir, exported, tmp_path, monkeypatch):
    _, folder = exported
    export_onnx(wide_run_dir, tmp_path / "both", per_horizon=True)
    with monkeypatch.context() as patch:  # the folder is refused before any graph is built or quantised
        patch.setattr(onnx_export, "policy_model", lambda *args, **kwargs: pytest.fail("a graph was built first"))
        with pytest.raises(ValueError, match=r"holds other graphs \(policy_N01.onnx"):
            export_onnx(wide_run_dir, tmp_path / "both", quantize="int8")  # float32 per-N graphs would win on load
    export_onnx(wide_run_dir, tmp_path / "int8", quantize="int8")
    shutil.copy(tmp_path / "both" / "policy_N03.onnx", tmp_path / "int8")
    shutil.copy(tmp_path / "both" / "policy_N03.onnx.json", tmp_path / "int8")
    with pytest.raises(ValueError, match="differ in precision"):
        transmpc_onnx.load(tmp_path / "int8")
    with pytest.raises(ValueError, match="no product of this policy has a weight with both dimensions >= 64"):
        load_controller(run_dir, backend="onnxruntime", quantize="int8")  # the tiny model is 16 wide
    with pytest.raises(ValueError, match="quantize when exporting"):
        load_controller(folder, backend="onnxruntime", quantize="int8")
    with pytest.raises(ValueError, match="use backend='onnxruntime'"):
        load_controller(run_dir, quantize="int8")
    with pytest.raises(ValueError, match="quantize must be one of"):
        load_controller(run_dir, backend="onnxruntime", quantize="int4")


def test_fixed_shape_graph_spends_no_node_on_constants(exported):
    """Per-N graphs carry no all-true mask, no constant select and no identity node, and the
    vehicle's feature scalings are folded into the embedding weights (a runtime pays per node)."""
    _, folder = exported
    nodes = onnx.load(folder / "policy_N05.onnx").graph.node
    ops = {node.op_type for node in nodes}
    assert not ops & {"Where", "Div", "Identity", "Sin", "Neg"}, ops
    assert all(len([i for i in node.input if i]) == 3 for node in nodes if node.op_type == "Attention")
    assert nodes[-1].output[0] == "actions"


def lowered(fn, *shapes, dtype=np.float32):
    """``fn`` traced at ``shapes`` of ``dtype`` and lowered: (the ONNX op types, a session)."""
    jaxpr = jax.make_jaxpr(fn)(*(jax.ShapeDtypeStruct(s, dtype) for s in shapes))
    g = Graph()
    inputs = [Tensor(f"x{i}", s, np.dtype(dtype)) for i, s in enumerate(shapes)]
    (out,) = lower_jaxpr(g, jaxpr.jaxpr, jaxpr.consts, inputs)
    kind = helper.np_dtype_to_tensor_dtype(np.dtype(dtype))
    graph = helper.make_graph(g.nodes, "f", [helper.make_tensor_value_info(t.name, kind, t.shape) for t in inputs],
                              [helper.make_tensor_value_info(out.name, kind, None)], initializer=g.initializers)
    prune(graph)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 20)], ir_version=IR_VERSION)
    return [n.op_type for n in graph.node], ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])


def test_affine_feature_chains_fold_into_the_next_matmul():
    """(x / s - o) @ W + b lowers to one MatMul and one Add with folded weights, and equals JAX;
    a chain something else also reads keeps its nodes for that reader."""
    rng = np.random.default_rng(0)
    s, o, w, b = (rng.uniform(0.5, 2, 3), rng.normal(size=3), rng.normal(size=(3, 4)), rng.normal(size=4))
    x = rng.normal(size=(5, 3)).astype(np.float32)
    folded = lambda v: (v / s - o) @ w + b  # noqa: E731
    ops, session = lowered(folded, (5, 3))
    assert ops == ["MatMul", "Add"]
    np.testing.assert_allclose(session.run(None, {"x0": x})[0], folded(x.astype(np.float64)), rtol=1e-5, atol=1e-5)
    def shared(v):
        z = v / s - o
        return jnp.concatenate([z @ w + b, z], axis=1)

    ops, session = lowered(shared, (5, 3))
    assert ops.count("MatMul") == 1 and "Div" in ops
    np.testing.assert_allclose(session.run(None, {"x0": x})[0], shared(x.astype(np.float64)), rtol=1e-5, atol=1e-5)


def test_chains_that_folding_would_change_keep_their_nodes():
    """Integer division rounds, and a large shift moved past the MatMul would cancel in float32:
    neither folds, and both equal JAX."""
    v = np.arange(-4, 6, dtype=np.int32)
    ops, session = lowered(lambda a: jax.lax.div(a, 2) * 2, (10,), dtype=np.int32)
    np.testing.assert_array_equal(session.run(None, {"x0": v})[0], np.asarray(jax.lax.div(v, 2) * 2))
    rng = np.random.default_rng(1)
    nominal, w = np.full(3, 1e3), rng.normal(size=(3, 4))
    x = (1e3 + rng.normal(size=(5, 3))).astype(np.float32)
    ops, session = lowered(lambda a: (a - nominal) @ w, (5, 3))
    assert "Sub" in ops
    np.testing.assert_allclose(session.run(None, {"x0": x})[0], (x.astype(np.float64) - nominal) @ w, atol=1e-4)


@pytest.mark.parametrize("name, sizes, attention", [
    ("transmpc", {"d_embed": 16, "n_heads": 2, "d_ff": 16, "n_layers": 1}, "plain"),
    ("mlp", {"d_embed": 16, "horizon": 5}, "fused"),
    ("transmpc", {"plant": "diffdrive-smooth", "mirror": True, "d_embed": 16, "n_heads": 2, "d_ff": 16,
                  "n_layers": 1}, "fused"),  # another feature map, and the mirror's argmin and dynamic slices
    pytest.param("bigru", {"d_embed": 8, "d_ff": 8, "gru_layers": 1}, "fused", marks=pytest.mark.slow),
])
def test_other_architectures_plants_and_attention_forms(name, sizes, attention):
    controller = perturbed_controller(name, **sizes)
    models = graphs_of(controller, attention=attention)
    options = transmpc_onnx.session_options()
    ctrl = transmpc_onnx.assemble([transmpc_onnx.Graph(model, meta, options) for _, model, meta in models])
    assert ctrl.horizons == ([5] if name == "mlp" else list(range(1, 9)))
    problems = sample_problems(controller.plant, 8, ctrl.horizons, count=50, seed=2)
    assert ctrl.meta["plant"] == controller.plant.name
    assert max(max_differences(ctrl, controller, problems).values()) < 1e-5


def test_horizon_set_serves_each_n_from_its_members_graph():
    """MPC-MLP's horizon set: one fixed-shape graph per member, its name and its refusals."""
    from transmpc_mjx.controller import HorizonSet
    from transmpc_mjx.deploy.runtime import onnx_controller

    horizon_set = HorizonSet({n: perturbed_controller("mlp", d_embed=16, horizon=n) for n in (3, 5)}, name="mlp-set")
    ctrl = onnx_controller(horizon_set)
    assert ctrl.horizons == [3, 5] and ctrl.name == "mlp-set"
    state, reference = np.array([0.0, 0.0, 0.1, 5.0, 0.0, 0.0]), np.ones((4, 4))
    with pytest.raises(ValueError) as expected:
        horizon_set(state, reference)
    with pytest.raises(ValueError) as got:
        ctrl(state, reference)
    assert str(got.value) == str(expected.value)
    problems = sample_problems(horizon_set.plant, 8, [3, 5], count=50, seed=3)
    assert max(max_differences(ctrl, horizon_set, problems).values()) < 1e-5


def test_sidecar_records_what_deployment_needs(exported):
    controller, folder = exported
    meta = json.loads((folder / "policy.onnx.json").read_text())
    assert meta["n_max"] == controller.n_max and meta["horizons"] == list(range(1, controller.n_max + 1))
    assert meta["input_names"] == ["ax", "delta"] and meta["units"]["delta"] == "rad"
    assert meta["u_low"] == list(controller.plant.u_low) and meta["training_config"]["seed"] == 0
    assert meta["inputs"] == {"state": [6], "reference": ["N", 4]}


def test_bad_inputs_get_the_controllers_messages(exported):
    """Library (controller.check_inputs) and standalone loader alike raise what load_controller does."""
    controller, folder = exported
    for ctrl in (load_controller(folder / "policy.onnx", backend="onnxruntime"),
                 transmpc_onnx.load(folder / "policy.onnx")):
        for state, reference in BAD_INPUTS:
            with pytest.raises(ValueError) as expected:
                controller(state, reference)
            with pytest.raises(ValueError) as got:
                ctrl(state, reference)
            assert str(got.value) == str(expected.value)


def test_corrupted_or_mismatched_artifacts_are_refused(exported, tmp_path):
    _, folder = exported
    for name in ("policy.onnx", "policy.onnx.json"):
        shutil.copy(folder / name, tmp_path / name)
    model, side = tmp_path / "policy.onnx", tmp_path / "policy.onnx.json"
    data = bytearray(model.read_bytes())
    data[len(data) // 2] ^= 0xFF
    model.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="SHA-256 does not match"):
        transmpc_onnx.load(model)
    shutil.copy(folder / "policy.onnx", model)
    meta = json.loads(side.read_text())
    side.write_text(json.dumps({**meta, "n_max": meta["n_max"] + 1}))
    with pytest.raises(ValueError, match="do not match"):
        transmpc_onnx.load(model)
    side.unlink()
    with pytest.raises(ValueError, match="not an exported ONNX policy"):
        transmpc_onnx.load(model)


def test_standalone_loader_needs_only_numpy_and_onnxruntime(exported, tmp_path):
    controller, folder = exported
    shutil.copy(transmpc_onnx.__file__, tmp_path / "transmpc_onnx.py")
    state, reference = np.array([0.0, 0.0, 0.1, 5.0, 0.1, 0.0]), np.array([[0.5 * i, 0.1, 0.0, 5.0] for i in range(1, 6)])
    script = (f"import json, sys, numpy as np, transmpc_onnx\n"
              f"ctrl = transmpc_onnx.load({str(folder / 'policy.onnx')!r})\n"
              f"a = ctrl(np.array({state.tolist()}), np.array({reference.tolist()}))\n"
              f"print(json.dumps({{'actions': a.tolist(), 'jax': [m for m in ('jax', 'flax', 'transmpc_mjx') "
              f"if m in sys.modules]}}))")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.splitlines()[-1])
    assert result["jax"] == []
    np.testing.assert_allclose(result["actions"], controller(state, reference), atol=1e-5)


def test_closed_loop_through_onnxruntime_matches_jax(run_dir):
    from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop

    controller = load_controller(run_dir)
    onnx = load_controller(run_dir, backend="onnxruntime")
    metrics, _ = run_closed_loop(controller.plant, {"jax": controller, "onnx": onnx}, ["sine", "dlc"], [3, 8],
                                 n_steps=60, progress=False)
    for path in ("sine", "dlc"):
        for n in (3, 8):
            j_jax, j_onnx = metrics["jax"][path][n]["J"], metrics["onnx"][path][n]["J"]
            assert abs(j_onnx - j_jax) <= 1e-4 * abs(j_jax), (path, n, j_jax, j_onnx)


def test_eval_export_onnx_command(run_dir, tmp_path):
    """``eval export --format onnx`` writes the graphs, its check and its report."""
    from transmpc_mjx.cli.eval import main

    assert main(["export", "--format", "onnx", "--checkpoint", str(run_dir), "--out", str(tmp_path),
                 "--no-latency"]) == 0
    result = json.loads((tmp_path / "export_onnx.json").read_text())
    assert max(result["max_abs_diff"].values()) < 1e-5 and "policy.onnx" in result["files"]
    text = export_onnx_run(run_dir, tmp_path / "timed", count=20, repeats=5)
    assert "| N | JAX controller | ONNX Runtime |" in text
    assert Path(tmp_path / "timed" / "export_onnx.md").is_file()


def test_eval_export_onnx_int8_and_the_studies_on_it(wide_run_dir, tmp_path, capsys):
    """``--quantize int8`` writes an int8 export whose report gives the quantisation's error; the
    studies run it with ``--onnx-quantize int8`` under its own name; misplaced flags are refused."""
    from transmpc_mjx.cli.eval import main

    assert main(["export", "--format", "onnx", "--quantize", "int8", "--checkpoint", str(wide_run_dir),
                 "--out", str(tmp_path / "int8"), "--no-latency"]) == 0
    result = json.loads((tmp_path / "int8" / "export_onnx.json").read_text())
    assert result["quantization"]["products_int8"] == 5
    assert 0 < max(result["mean_diff_rel_half_range"].values()) < 0.02
    assert "int8 in 5 products" in (tmp_path / "int8" / "export_onnx.md").read_text()
    assert main(["closed-loop", "--checkpoint", str(wide_run_dir), "--backend", "onnxruntime", "--onnx-quantize",
                 "none", "int8", "--horizons", "4", "--steps", "20", "--paths", "sine", "--out", str(tmp_path / "cl")]) == 0
    metrics = json.loads((tmp_path / "cl" / "closed_loop.json").read_text())
    assert set(metrics) == {f"{wide_run_dir.name} [onnxruntime]", f"{wide_run_dir.name} [onnxruntime int8]"}
    runs = [metrics[name]["sine"]["4"]["J"] for name in sorted(metrics)]
    assert runs[0] != runs[1]  # two precisions, two closed loops
    capsys.readouterr()
    for argv, message in [(["export", "--quantize", "int8"], "--quantize applies to --format onnx"),
                          (["closed-loop", "--onnx-quantize", "int8"], "add --backend onnxruntime"),
                          (["timing", "--onnx-quantize", "int8"], "add --backends onnxruntime")]:
        assert main([*argv, "--checkpoint", str(wide_run_dir), "--out", str(tmp_path / "refused")]) == 2
        assert message in capsys.readouterr().err
