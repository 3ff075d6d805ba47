"""Flax modules traced as single ONNX nodes: LayerNorm, self-attention and GELU.

Lowered primitive by primitive, a LayerNorm is ten nodes, an attention block about twenty and a
GELU eight; at batch 1 a runtime pays per node, so :func:`fused_modules` intercepts these while
a policy is traced and records each as one ``onnx_block`` equation (an export-only marker with no
JAX evaluation rule) holding its inputs and parameters. :mod:`.lowering` then emits
``LayerNormalization``, ``Gelu`` and either the fused ``Attention`` operator (opset 23) or the
plain MatMul/Softmax form. A module in a configuration this file does not reproduce (cross-attention,
dropout, decoding, QK normalisation) is traced normally instead, so the export stays exact.
"""
from __future__ import annotations

import contextlib
from unittest import mock

import flax.linen as nn
import numpy as np
from jax.extend import core as jcore
from jax._src.core import ShapedArray

from transmpc_mjx.deploy.lowering import RULES, Graph, Tensor, i64

BLOCK = jcore.Primitive("onnx_block")
BLOCK.def_abstract_eval(lambda *avals, kind, attrs, out_shape, out_dtype: ShapedArray(out_shape, out_dtype))
ATTENTION_MODES = ("fused", "plain")


def _layer_norm(module: nn.LayerNorm, x):
    if not (module.use_scale and module.use_bias and module.reduction_axes == -1 and module.feature_axes == -1):
        return None
    params = module.variables["params"]
    return BLOCK.bind(x, params["scale"], params["bias"], kind="layer_norm", attrs=(("epsilon", module.epsilon),),
                      out_shape=x.shape, out_dtype=x.dtype)


def _attention(module: nn.MultiHeadDotProductAttention, args, kwargs, mode: str):
    inputs = list(args) + [kwargs.get("inputs_k"), kwargs.get("inputs_v")][len(args) - 1:]
    query, keys, values = (inputs + [None, None])[:3]
    mask = kwargs.get("mask")
    standard = (module.attention_fn is nn.dot_product_attention and not module.decode and not module.normalize_qk
             and (module.dropout_rate == 0.0 or module.deterministic or kwargs.get("deterministic"))
             and module.use_bias and module.out_features is None and query.ndim == 2
             and all(v is None or v is query for v in (keys, values)) and kwargs.get("inputs_kv") is None
             and mask is not None and mask.shape == (1, query.shape[0], query.shape[0]))
    if not standard:  # traced primitive by primitive instead
        return None
    p = module.variables["params"]
    weights = [p[name][leaf] for name in ("query", "key", "value", "out") for leaf in ("kernel", "bias")]
    return BLOCK.bind(query, mask, *weights, kind="attention",
                      attrs=(("heads", module.num_heads), ("mode", mode)), out_shape=query.shape,
                      out_dtype=query.dtype)


def _gelu(x, approximate: bool = True):
    return BLOCK.bind(x, kind="gelu", attrs=(("approximate", bool(approximate)),), out_shape=x.shape,
                      out_dtype=x.dtype)


@contextlib.contextmanager
def fused_modules(attention: str = "fused"):
    """While tracing inside this context, LayerNorm and self-attention modules and ``nn.gelu``
    (which the policies call as ``flax.linen.gelu``) become blocks."""
    if attention not in ATTENTION_MODES:
        raise ValueError(f"attention must be one of {ATTENTION_MODES}, got {attention!r}")

    def interceptor(next_fun, args, kwargs, context):
        module, out = context.module, None
        if context.method_name == "__call__" and type(module) is nn.LayerNorm and len(args) == 1 and not kwargs:
            out = _layer_norm(module, args[0])
        elif context.method_name == "__call__" and type(module) is nn.MultiHeadDotProductAttention:
            out = _attention(module, args, kwargs, attention)
        return next_fun(*args, **kwargs) if out is None else out

    with nn.intercept_methods(interceptor), mock.patch.object(nn, "gelu", _gelu):
        yield


# ----------------------------------------------------------------------------- ONNX emission
def _emit_block(g: Graph, eqn, a):
    attrs = dict(eqn.params["attrs"])
    if eqn.params["kind"] == "layer_norm":
        return g.op("LayerNormalization", *a, axis=-1, epsilon=float(attrs["epsilon"]))
    if eqn.params["kind"] == "gelu":
        return g.op("Gelu", *a, approximate="tanh" if attrs["approximate"] else "none")
    return _emit_attention(g, a, attrs["heads"], attrs["mode"])


def _emit_attention(g: Graph, a, heads: int, mode: str):
    """Self-attention of tokens (T, d) with a key mask (1, T, T), as Flax computes it:
    per-head projections, softmax(q k^T / sqrt(d_head)) over unmasked keys, output projection."""
    x, mask, wq, bq, wk, bk, wv, bv, wo, bo = a
    d_in, d_head = wq.shape[0], wq.shape[-1]
    width = heads * d_head
    kernel = np.concatenate([w.reshape(d_in, width) for w in (wq, wk, wv)], axis=1)
    bias = np.concatenate([b.reshape(width) for b in (bq, bk, bv)])
    if mode == "plain":  # fold the 1/sqrt(d_head) scale into the query projection
        scale = np.concatenate([np.full(width, 1 / np.sqrt(d_head)), np.ones(2 * width)]).astype(kernel.dtype)
        kernel, bias = kernel * scale, bias * scale
    qkv = g.op("Add", g.op("MatMul", x, kernel), bias)  # 2-D, so the runtime fuses it into one Gemm
    if not isinstance(mask, Tensor) and np.all(mask):  # a fixed-N graph: every key valid, no mask input
        mask = None
    if mode == "fused":  # the operator wants a batch axis: (1, T, width)
        q, k, v = g.op("Split", g.op("Unsqueeze", qkv, i64([0])), i64([width] * 3), axis=-1, outputs=3)
        mixed = g.op("Attention", q, k, v, None if mask is None else g.op("Unsqueeze", mask, i64([0])),
                     q_num_heads=heads, kv_num_heads=heads)
        return g.op("Add", g.op("MatMul", g.op("Squeeze", mixed, i64([0])), wo.reshape(width, -1)), bo)
    q, k, v = g.op("Split", qkv, i64([width] * 3), axis=-1, outputs=3)
    split = lambda t, perm: g.op("Transpose", g.op("Reshape", t, i64([0, heads, d_head])), perm=perm)  # noqa: E731
    scores = g.op("MatMul", split(q, [1, 0, 2]), split(k, [1, 2, 0]))  # (heads, T, T)
    masked = scores if mask is None else g.op("Where", mask, scores, np.asarray(np.finfo(np.float32).min, np.float32))
    mixed = g.op("MatMul", g.op("Softmax", masked, axis=-1), split(v, [1, 0, 2]))
    mixed = g.op("Reshape", g.op("Transpose", mixed, perm=[1, 0, 2]), i64([0, width]))
    return g.op("Add", g.op("MatMul", mixed, wo.reshape(width, -1)), bo)


RULES["onnx_block"] = _emit_block
