"""ONNX Runtime's fused Attention operator with few valid keys: why the any-N graph is slowest at small N.

The any-N ONNX graph pads the reference to N_max rows and masks the padding out of attention, so
at N = 1 twenty of the 21 keys are masked. This times the bare operator (one (1, 21, 64) input,
4 heads, batch 1, one thread) with every key valid and with 2 valid, for a boolean mask and for
additive float masks of several values, with and without ONNX Runtime's denormals-as-zero option.

    python benchmarks/ort_masked_attention.py
"""
from __future__ import annotations

import time

import numpy as np
import onnxruntime as ort
from onnx import TensorProto, helper

from transmpc_mjx.deploy import transmpc_onnx

TOKENS, WIDTH, HEADS = 21, 64, 4


def session(mask_type, denormals_as_zero: bool) -> ort.InferenceSession:
    query = helper.make_tensor_value_info("q", TensorProto.FLOAT, [1, TOKENS, WIDTH])
    mask = helper.make_tensor_value_info("m", mask_type, [1, 1, TOKENS, TOKENS])
    node = helper.make_node("Attention", ["q", "q", "q", "m"], ["y"], q_num_heads=HEADS, kv_num_heads=HEADS)
    graph = helper.make_graph([node], "attention", [query, mask], [helper.make_tensor_value_info("y", TensorProto.FLOAT, None)])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 23)], ir_version=10)
    options = transmpc_onnx.session_options(1)
    if denormals_as_zero:
        options.add_session_config_entry("session.set_denormal_as_zero", "1")
    return ort.InferenceSession(model.SerializeToString(), options, providers=["CPUExecutionProvider"])


def microseconds(sess, feeds, calls: int = 4000) -> float:
    """20th percentile of the call time (robust to other jobs on the cores)."""
    for _ in range(300):
        sess.run(None, feeds)
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        sess.run(None, feeds)
        times.append(time.perf_counter() - start)
    return float(np.percentile(times, 20) * 1e6)


def main() -> None:
    x = np.random.default_rng(0).standard_normal((1, TOKENS, WIDTH)).astype(np.float32)
    print("valid keys | denormals as zero | bool mask | additive -inf | finfo.min | -1e9 | -1e4 | -100  (us)")
    for valid in (TOKENS, 2):
        keys = np.broadcast_to(np.arange(TOKENS) < valid, (1, 1, TOKENS, TOKENS)).copy()
        for daz in (False, True):
            row = [microseconds(session(TensorProto.BOOL, daz), {"q": x, "m": keys})]
            for value in (-np.inf, np.finfo(np.float32).min, -1e9, -1e4, -100.0):
                additive = np.where(keys, 0.0, value).astype(np.float32)
                row.append(microseconds(session(TensorProto.FLOAT, daz), {"q": x, "m": additive}))
            print(f"{valid} | {daz} | " + " | ".join(f"{t:.1f}" for t in row))


if __name__ == "__main__":
    main()
