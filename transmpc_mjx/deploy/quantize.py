"""int8 weights for an exported policy graph: ONNX Runtime's dynamic quantisation of its wide products.

``quantize="int8"`` replaces every MatMul whose weight has both dimensions at least
:data:`MIN_WIDTH` (the encoder's attention and feed-forward products, the action head's hidden
product) by an integer product: int8 weights with one scale per output channel, and the
activations quantised to uint8 with one scale per tensor, computed at each call
(``DynamicQuantizeLinear`` + ``MatMulInteger``, standard ONNX operators that ONNX Runtime fuses
when it loads the graph). The products where the raw inputs' and the actions' range lives (the
feature embedding, the 2-wide output) stay float32: quantising them as well tripled the action
error of the paper-size vehicle model for no time (docs/benchmarks.md, *int8 without the ends*).
"""
from __future__ import annotations

import logging
import tempfile
from contextlib import contextmanager
from pathlib import Path

QUANTIZATIONS = ("int8",)
MIN_WIDTH = 64


def check_quantize(quantize: str | None) -> None:
    """Refuse a precision this module does not write (None: float32 throughout)."""
    if quantize is not None and quantize not in QUANTIZATIONS:
        raise ValueError(f"quantize must be one of {QUANTIZATIONS} or None, got {quantize!r}")


@contextmanager
def _quiet_quantiser():
    """Drop the quantiser's advice, which it logs on the root logger at every call, without
    touching the host program's logging: a NullHandler keeps ``logging.warning`` from installing
    a default handler (``basicConfig``) on an unconfigured root, and both are removed after."""
    root = logging.getLogger()
    drop = logging.Filter()
    drop.filter = lambda record: "onnxruntime" not in record.pathname  # keep everything else
    placeholder = logging.NullHandler() if not root.handlers else None
    root.addFilter(drop)
    if placeholder:
        root.addHandler(placeholder)
    try:
        yield
    finally:
        root.removeFilter(drop)
        if placeholder:
            root.removeHandler(placeholder)


def quantize_int8(model: "onnx.ModelProto", min_width: int = MIN_WIDTH) -> tuple[bytes, dict]:
    """``model`` with its wide products (every weight dimension >= ``min_width``) in int8,
    serialised, and what the sidecar records of it."""
    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic

    model = onnx.ModelProto.FromString(model.SerializeToString())  # a copy whose nodes get names to choose by
    weights = {init.name: tuple(init.dims) for init in model.graph.initializer}
    weighted = []
    for i, node in enumerate(model.graph.node):
        node.name = node.name or f"{node.op_type}_{i}"
        if node.op_type == "MatMul" and node.input[1] in weights:
            weighted.append(node)
    chosen = [node.name for node in weighted if min(weights[node.input[1]]) >= min_width]
    if not chosen:
        raise ValueError(f"int8: no product of this policy has a weight with both dimensions >= {min_width}, "
                         "so quantisation would change nothing (a model this small is fast in float32)")
    with tempfile.TemporaryDirectory() as folder, _quiet_quantiser():
        source, target = Path(folder) / "float32.onnx", Path(folder) / "int8.onnx"
        source.write_bytes(model.SerializeToString())
        quantize_dynamic(source, target, weight_type=QuantType.QInt8, per_channel=True,
                         nodes_to_quantize=chosen, op_types_to_quantize=["MatMul"])
        data = target.read_bytes()
    record = {"scheme": "int8", "method": "onnxruntime dynamic quantisation",
              "weights": "int8, one scale per output channel", "activations": "uint8, one scale per tensor, per call",
              "min_width": min_width, "products_int8": len(chosen), "products_float32": len(weighted) - len(chosen)}
    return data, record
