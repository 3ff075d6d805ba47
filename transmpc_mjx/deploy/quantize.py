"""int8 weights for an exported policy graph: ONNX Runtime's dynamic quantisation of its wide products.

``quantize="int8"`` replaces every MatMul whose weight has both dimensions at least
:data:`MIN_WIDTH` (the encoder's attention and feed-forward products, the action head's hidden
product) by ONNX Runtime's integer form: int8 weights with one scale per output channel, and the
activations quantised to uint8 with one scale per tensor, computed at each call. The products
where the raw inputs' and the actions' range lives (the feature embedding, the 2-wide output)
stay float32: quantising them tripled the action error of the paper-size vehicle model for no
time (docs/benchmarks.md, *The paper-size model in int8*). The quantised graph uses ONNX Runtime's
own operators (``com.microsoft`` domain): it runs in ONNX Runtime, not in other ONNX runtimes.
"""
from __future__ import annotations

import logging
import tempfile
from pathlib import Path

QUANTIZATIONS = ("int8",)
MIN_WIDTH = 64


def check_quantize(quantize: str | None) -> None:
    if quantize is not None and quantize not in QUANTIZATIONS:
        raise ValueError(f"quantize must be one of {QUANTIZATIONS} or None, got {quantize!r}")


def wide_products(model: "onnx.ModelProto", min_width: int = MIN_WIDTH) -> list[str]:
    """Names of the MatMul nodes whose second input is a weight with every dimension >= ``min_width``."""
    weights = {init.name: tuple(init.dims) for init in model.graph.initializer}
    return [node.name for node in model.graph.node if node.op_type == "MatMul" and node.input[1] in weights
            and min(weights[node.input[1]]) >= min_width]


def quantize_int8(model: "onnx.ModelProto", min_width: int = MIN_WIDTH) -> tuple[bytes, dict]:
    """``model`` with its wide products in int8, serialised, and what the sidecar records of it."""
    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic

    model = onnx.ModelProto.FromString(model.SerializeToString())  # a copy whose nodes get names to choose by
    for i, node in enumerate(model.graph.node):
        node.name = node.name or f"{node.op_type}_{i}"
    chosen = wide_products(model, min_width)
    weighted = [n for n in model.graph.node if n.op_type == "MatMul"
                and n.input[1] in {init.name for init in model.graph.initializer}]
    if not chosen:
        raise ValueError(f"int8: no product of this policy has a weight with both dimensions >= {min_width}, "
                         "so quantisation would change nothing (a model this small is fast in float32)")
    previous = logging.root.manager.disable
    logging.disable(logging.WARNING)  # the quantiser advises pre-processing on the root logger at every call
    try:
        with tempfile.TemporaryDirectory() as folder:
            source, target = Path(folder) / "float32.onnx", Path(folder) / "int8.onnx"
            source.write_bytes(model.SerializeToString())
            quantize_dynamic(source, target, weight_type=QuantType.QInt8, per_channel=True,
                             nodes_to_quantize=chosen, op_types_to_quantize=["MatMul"])
            data = target.read_bytes()
    finally:
        logging.disable(previous)
    record = {"scheme": "int8", "method": "onnxruntime dynamic quantisation",
              "weights": "int8, one scale per output channel", "activations": "uint8, one scale per tensor, per call",
              "min_width": min_width, "products_int8": len(chosen), "products_float32": len(weighted) - len(chosen)}
    return data, record
