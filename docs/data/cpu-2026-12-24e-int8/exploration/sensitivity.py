"""Exploration (2026-12-24, before the int8 PLAN): which of the paper graph's products cost closed-loop J in int8.

Any-N graph, one thread; closed loop on the five validation paths at N = 10, 15, 20 and the mean action error
against the float32 graph on 200 seeded problems (seed 7), for int8-body, each wide product alone in int8, and
int8-body with each product back in float32.  Run from the repository root:
    python docs/data/cpu-2026-12-24e-int8/exploration/sensitivity.py > docs/data/cpu-2026-12-24e-int8/exploration/sensitivity.txt
"""
import json, sys, tempfile, time
from pathlib import Path
import numpy as np, onnx
from onnxruntime.quantization import QuantType, quantize_dynamic
from transmpc_mjx.controller import load_controller
from transmpc_mjx.deploy import transmpc_onnx
from transmpc_mjx.deploy.onnx_export import policy_model, sidecar
from transmpc_mjx.deploy.runtime import package_checks
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
from transmpc_mjx.export import sample_problems
from transmpc_mjx.references import VALIDATION_PATHS

c = load_controller(sys.argv[1] if len(sys.argv) > 1 else "checkpoints/vehicle-transmpc-paper")
m = policy_model(c.policy, c.params, horizon=None)
for i, node in enumerate(m.graph.node):
    node.name = node.name or f"{node.op_type}_{i}"
w = {i.name: tuple(i.dims) for i in m.graph.initializer}
wide = [n.name for n in m.graph.node if n.op_type == "MatMul" and all(min(w.get(x, (0,))) >= 64 for x in n.input[1:2])]
print(wide)

def quant(names):
    if not names:
        return m.SerializeToString()
    with tempfile.TemporaryDirectory() as d:
        s, t = Path(d) / "a.onnx", Path(d) / "b.onnx"
        s.write_bytes(m.SerializeToString())
        quantize_dynamic(s, t, weight_type=QuantType.QInt8, per_channel=True, nodes_to_quantize=list(names), op_types_to_quantize=["MatMul"])
        return t.read_bytes()

def ctrl(data):
    meta = sidecar(c, data, range(1, c.n_max + 1), False, "fused", None, c.name)
    return transmpc_onnx.assemble([transmpc_onnx.Graph(data, meta, transmpc_onnx.session_options(1))], check=package_checks(c.plant), plant=c.plant)

variants = {"fp32": [], "body": wide}
variants.update({f"only {n}": [n] for n in wide})
variants.update({f"body-{n}": [x for x in wide if x != n] for n in wide})
ctrls = {k: ctrl(quant(v)) for k, v in variants.items()}
H = [10, 15, 20]
probs = sample_problems(c.plant, c.n_max, H, count=200, seed=7)
ref = {n: np.stack([ctrls["fp32"](s, r) for s, r in zip(*probs[n])]) for n in H}
half = (np.asarray(c.plant.u_high) - np.asarray(c.plant.u_low)) / 2
t = time.time()
metrics, _ = run_closed_loop(c.plant, ctrls, list(VALIDATION_PATHS), H, progress=False)
out = {}
for k, cc in ctrls.items():
    err = {n: float((np.abs(np.stack([cc(s, r) for s, r in zip(*probs[n])]) - ref[n]) / half).mean()) for n in H}
    ratios = {p: {n: metrics[k][p][n]["J"] / metrics["fp32"][p][n]["J"] for n in H} for p in metrics[k]}
    worst = max(abs(v - 1) for r in ratios.values() for v in r.values())
    out[k] = {"err": err, "ratios": ratios, "worst": worst}
    print(f"{k:28s} err {np.mean(list(err.values()))*100:.3f}%  worst |J/J32-1| {worst*100:.2f}%  " + " ".join(f"{p[:5]}:" + ",".join(f"{v:.4f}" for v in r.values()) for p, r in ratios.items()), flush=True)
Path(__file__).with_name("sensitivity.json").write_text(json.dumps(out, indent=1))
print("closed loop", time.time() - t)
