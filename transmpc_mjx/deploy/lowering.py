"""Lower a jaxpr to ONNX nodes: one rule per JAX primitive, constants folded at export time.

A traced policy (``jax.make_jaxpr``) is walked equation by equation. A value is either a numpy
constant (the parameters, literals, ``iota``, and anything computed from constants only, which is
evaluated here with JAX) or a :class:`Tensor` of the graph. Only equations that touch a graph
tensor become nodes, so parameter reshapes and casts never reach the runtime. Sub-jaxprs (``jit``,
``custom_jvp_call``, ``checkpoint``) are inlined and ``scan`` is unrolled (its length is static).
Fused blocks (LayerNorm, attention, GELU) arrive as ``onnx_block`` equations (see :mod:`.fusion`).
A runtime pays per node at batch 1, so ``x[i]`` (a one-element slice and its squeeze) becomes
one ``Gather``.

A primitive without a rule raises :class:`NotImplementedError` naming it: that architecture has
no ONNX export yet.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
import onnx
from jax.extend import core as jcore
from onnx import helper, numpy_helper


@dataclass(frozen=True)
class Tensor:
    """A tensor of the ONNX graph: its name, and the shape and dtype JAX gave it."""

    name: str
    shape: tuple
    dtype: np.dtype


class Graph:
    """Nodes and initializers being built, with fresh names."""

    def __init__(self):
        self.nodes: list[onnx.NodeProto] = []
        self.initializers: list[onnx.TensorProto] = []
        self._ids = itertools.count()
        self.picks: dict[str, tuple] = {}  # one-element slices: name -> (source, axis, index)
        self.affine: dict[str, tuple] = {}  # per-feature affine chains: name -> (root Tensor, scale, shift)

    def fresh(self, hint: str) -> str:
        return f"{hint}_{next(self._ids)}"

    def name(self, value) -> str:
        """The graph name of a tensor (or a name), or of a constant (added as an initializer)."""
        if isinstance(value, (Tensor, str)):
            return getattr(value, "name", value)
        name = self.fresh("const")
        self.initializers.append(numpy_helper.from_array(np.asarray(value), name))
        return name

    def op(self, op_type: str, *inputs, outputs: int = 1, domain: str = "", **attrs):
        """Add one node; returns its output name (or names, for ``outputs > 1``). ``None`` inputs
        are omitted optional inputs."""
        names = [self.fresh(op_type.lower()) for _ in range(outputs)]
        self.nodes.append(helper.make_node(op_type, ["" if v is None else self.name(v) for v in inputs], names,
                                           domain=domain, **attrs))
        return names[0] if outputs == 1 else names


Rule = Callable[[Graph, Any, list], list]  # (graph, eqn, args) -> output names (or constants)
RULES: dict[str, Rule] = {}


def rule(*names: str):
    def register(fn):
        for name in names:
            RULES[name] = fn
        return fn
    return register


def i64(values) -> np.ndarray:
    return np.asarray(values, dtype=np.int64)


# ----------------------------------------------------------------------------- the walk
def lower_jaxpr(g: Graph, jaxpr: jcore.Jaxpr, consts, args) -> list:
    """Lower ``jaxpr`` applied to ``args`` (constants or Tensors); returns its outputs likewise."""
    env: dict = {}

    def read(var):
        if isinstance(var, jcore.Literal):
            return np.asarray(var.val, dtype=var.aval.dtype)
        return env[var]

    for var, value in zip(jaxpr.constvars, consts):
        env[var] = np.asarray(value)
    for var, value in zip(jaxpr.invars, args):
        env[var] = value
    for eqn in jaxpr.eqns:
        inputs = [read(v) for v in eqn.invars]
        outputs = lower_eqn(g, eqn, inputs)
        for var, value in zip(eqn.outvars, outputs):
            if isinstance(value, str):
                value = Tensor(value, tuple(var.aval.shape), np.dtype(var.aval.dtype))
            env[var] = value
    return [read(v) for v in jaxpr.outvars]


def lower_eqn(g: Graph, eqn, inputs: list) -> list:
    """The outputs of one equation: evaluated with JAX when every input is a constant."""
    name = eqn.primitive.name
    if not any(isinstance(v, Tensor) for v in inputs) and name not in UNFOLDABLE:
        out = eqn.primitive.bind(*(jnp.asarray(v) for v in inputs), **eqn.params)
        return [_host(o) for o in out] if eqn.primitive.multiple_results else [_host(out)]
    if name not in RULES:
        raise NotImplementedError(f"the JAX primitive {name!r} has no ONNX lowering (transmpc_mjx.deploy.lowering)")
    outputs = RULES[name](g, eqn, inputs)
    return outputs if isinstance(outputs, list) else [outputs]


UNFOLDABLE = {"onnx_block"}  # export-only markers: no JAX evaluation rule


def _host(value):
    """A folded constant as numpy (PRNG keys stay JAX arrays: they only feed other folded equations)."""
    return value if jax.dtypes.issubdtype(value.dtype, jax.dtypes.prng_key) else np.asarray(value)


def closed(params, *keys):
    """The first sub-jaxpr among ``keys`` of an equation's params, as (jaxpr, consts)."""
    for key in keys:
        if key in params:
            sub = params[key]
            return (sub.jaxpr, sub.consts) if isinstance(sub, jcore.ClosedJaxpr) else (sub, ())
    raise KeyError(keys)


# ----------------------------------------------------------------------------- elementwise
BINARY = {"add": "Add", "add_any": "Add", "sub": "Sub", "mul": "Mul", "div": "Div", "max": "Max", "min": "Min",
          "pow": "Pow", "lt": "Less", "le": "LessOrEqual", "gt": "Greater", "ge": "GreaterOrEqual", "eq": "Equal",
          "and": "And", "or": "Or"}
UNARY = {"neg": "Neg", "exp": "Exp", "log": "Log", "tanh": "Tanh", "sin": "Sin", "cos": "Cos", "tan": "Tan",
         "sqrt": "Sqrt", "abs": "Abs", "logistic": "Sigmoid", "erf": "Erf", "floor": "Floor", "ceil": "Ceil",
         "sign": "Sign", "not": "Not"}

# x + 0, x - 0, x * 1 and x / 1 with a constant 0 or 1 that does not widen x: x itself, no node
IDENTITY_OPERAND = {"Add": (0.0, (0, 1)), "Sub": (0.0, (1,)), "Mul": (1.0, (0, 1)), "Div": (1.0, (1,))}


def _binary(g, eqn, a, op):
    out = eqn.outvars[0].aval
    tensors = [i for i, v in enumerate(a) if isinstance(v, Tensor)]
    if len(tensors) != 1 or tuple(a[tensors[0]].shape) != tuple(out.shape) or a[tensors[0]].dtype != out.dtype:
        return g.op(op, *a)  # two tensors, or the constant widens or casts the tensor
    tensor_side = tensors[0]
    x, constant = a[tensor_side], np.asarray(a[1 - tensor_side])
    neutral, sides = IDENTITY_OPERAND.get(op, (None, ()))
    if 1 - tensor_side in sides and np.all(constant == neutral):
        return x
    chain = _affine_chain(g, x, constant, op, tensor_side)
    if chain is None:
        return g.op(op, *a)
    root, scale, shift = chain
    if root is not x and np.all(scale == 1):  # a bias after a folded chain: one Add from its root
        result = g.op("Add", root, shift.astype(out.dtype))
    else:
        result = g.op(op, *a)
    g.affine[result] = chain
    return result


def _affine_chain(g, x: Tensor, constant, op: str, tensor_side: int):
    """``x op constant`` as ``root * scale + shift`` (per last-axis feature), or None when ``op``
    with this constant is not such a map. A MatMul that consumes it folds the chain into its
    weights (:func:`_fold_affine`): feature scalings before an embedding then cost no node."""
    if not x.shape or not np.issubdtype(x.dtype, np.floating):  # integer division rounds: not affine
        return None
    width = x.shape[-1]
    if constant.ndim > len(x.shape) or any(d != 1 for d in constant.shape[:-1]) \
            or (constant.ndim and constant.shape[-1] not in (1, width)):
        return None
    c = np.broadcast_to(constant.reshape(-1) if constant.ndim else constant, (width,)).astype(np.float64)
    if op == "Add":
        scale, shift = np.ones(width), c
    elif op == "Sub":
        scale, shift = (np.ones(width), -c) if tensor_side == 0 else (-np.ones(width), c)
    elif op == "Mul":
        scale, shift = c, np.zeros(width)
    elif op == "Div" and tensor_side == 0 and np.all(c != 0):
        scale, shift = 1 / c, np.zeros(width)
    else:
        return None
    root, scale0, shift0 = g.affine.get(x.name, (x, np.ones(width), np.zeros(width)))
    return root, scale0 * scale, shift0 * scale + shift


for _jax_name, _onnx_name in BINARY.items():
    RULES[_jax_name] = lambda g, eqn, a, op=_onnx_name: _binary(g, eqn, a, op)
for _jax_name, _onnx_name in UNARY.items():
    RULES[_jax_name] = lambda g, eqn, a, op=_onnx_name: g.op(op, *a)


@rule("stop_gradient", "copy", "copy_p", "optimization_barrier")
def _identity(g, eqn, a):
    return list(a)


@rule("ne")
def _ne(g, eqn, a):
    return g.op("Not", g.op("Equal", *a))


@rule("square")
def _square(g, eqn, a):
    return g.op("Mul", a[0], a[0])


@rule("rsqrt")
def _rsqrt(g, eqn, a):
    return g.op("Reciprocal", g.op("Sqrt", a[0]))


@rule("log1p")
def _log1p(g, eqn, a):
    return g.op("Log", g.op("Add", a[0], np.ones((), a[0].dtype)))


@rule("integer_pow")
def _integer_pow(g, eqn, a):
    x, y = a[0], eqn.params["y"]
    if y == 2:
        return g.op("Mul", x, x)
    if y == 3:
        return g.op("Mul", g.op("Mul", x, x), x)
    return g.op("Pow", x, np.asarray(y, x.dtype))


@rule("clamp")
def _clamp(g, eqn, a):
    low, x, high = a
    return g.op("Max", g.op("Min", x, high), low)


@rule("convert_element_type")
def _convert(g, eqn, a):
    new = np.dtype(eqn.params["new_dtype"])
    if new == np.dtype(jnp.bfloat16):
        raise NotImplementedError("bfloat16 compute has no ONNX export: export a float32 model")
    if new == a[0].dtype:
        return list(a)
    return g.op("Cast", a[0], to=helper.np_dtype_to_tensor_dtype(new))


@rule("select_n")
def _select_n(g, eqn, a):
    predicate, *cases = a
    if len(cases) != 2:
        raise NotImplementedError("select_n with more than two cases has no ONNX lowering")
    out_shape = tuple(eqn.outvars[0].aval.shape)
    if not isinstance(predicate, Tensor) and np.size(predicate) and np.all(predicate == predicate.flat[0]):
        chosen = cases[int(predicate.flat[0])]  # a constant predicate (a fixed-N graph's mask): no node
        if tuple(chosen.shape if isinstance(chosen, Tensor) else np.shape(chosen)) == out_shape:
            return chosen
    if predicate.dtype != np.bool_:
        predicate = g.op("Cast", predicate, to=onnx.TensorProto.BOOL)
    return g.op("Where", predicate, cases[1], cases[0])


# ----------------------------------------------------------------------------- shapes
@rule("broadcast_in_dim")
def _broadcast_in_dim(g, eqn, a):
    x, shape, dims = a[0], tuple(eqn.params["shape"]), eqn.params["broadcast_dimensions"]
    ranked = [1] * len(shape)
    for out_dim, size in zip(dims, x.shape):
        ranked[out_dim] = size
    out = x if tuple(ranked) == tuple(x.shape) else g.op("Reshape", x, i64(ranked))
    return out if tuple(ranked) == shape else g.op("Expand", out, i64(shape))


@rule("reshape")
def _reshape(g, eqn, a):
    if eqn.params.get("dimensions") is not None:
        raise NotImplementedError("reshape with dimensions has no ONNX lowering")
    return g.op("Reshape", a[0], i64(eqn.params["new_sizes"]))


@rule("squeeze")
def _squeeze(g, eqn, a):
    pick = g.picks.get(a[0].name)
    if pick is not None and tuple(eqn.params["dimensions"]) == (pick[1],):
        source, axis, index = pick
        return g.op("Gather", source, np.asarray(index, np.int64), axis=axis)
    return g.op("Squeeze", a[0], i64(eqn.params["dimensions"]))


@rule("expand_dims")
def _expand_dims(g, eqn, a):
    return g.op("Unsqueeze", a[0], i64(eqn.params["dimensions"]))


@rule("transpose")
def _transpose(g, eqn, a):
    return g.op("Transpose", a[0], perm=list(eqn.params["permutation"]))


@rule("concatenate")
def _concatenate(g, eqn, a):
    return g.op("Concat", *a, axis=eqn.params["dimension"])


@rule("stack")
def _stack(g, eqn, a):
    axis = eqn.params["axis"]
    return g.op("Concat", *(g.op("Unsqueeze", v, i64([axis])) if isinstance(v, Tensor) else np.expand_dims(v, axis)
                            for v in a), axis=axis)


@rule("slice")
def _slice(g, eqn, a):
    p = eqn.params
    starts, limits = p["start_indices"], p["limit_indices"]
    strides = p["strides"] or (1,) * len(starts)
    axes = [i for i, (s, e, n) in enumerate(zip(starts, limits, a[0].shape)) if (s, e) != (0, n)]
    out = g.op("Slice", a[0], i64([starts[i] for i in axes]), i64([limits[i] for i in axes]), i64(axes),
               i64([strides[i] for i in axes]))
    if len(axes) == 1 and limits[axes[0]] - starts[axes[0]] == 1:
        g.picks[out] = (a[0], axes[0], starts[axes[0]])
    return out


@rule("dynamic_slice")
def _dynamic_slice(g, eqn, a):
    """Slice at run-time starts, clamped into range as JAX clamps them."""
    x, *starts = a
    sizes = eqn.params["slice_sizes"]
    parts = []
    for start, size, dim in zip(starts, sizes, x.shape):
        if isinstance(start, Tensor):
            start = g.op("Reshape", g.op("Cast", start, to=onnx.TensorProto.INT64), i64([1]))
            parts.append(g.op("Min", g.op("Max", start, i64([0])), i64([dim - size])))
        else:
            parts.append(i64([min(max(int(start), 0), dim - size)]))
    begin = g.op("Concat", *parts, axis=0)
    return g.op("Slice", x, begin, g.op("Add", begin, i64(sizes)), i64(range(len(sizes))))


@rule("pad")
def _pad(g, eqn, a):
    config = eqn.params["padding_config"]
    if any(interior for _, _, interior in config):
        raise NotImplementedError("pad with interior padding has no ONNX lowering")
    pads = i64([lo for lo, _, _ in config] + [hi for _, hi, _ in config])
    return g.op("Pad", a[0], pads, a[1])


@rule("split")
def _split(g, eqn, a):
    sizes = eqn.params["sizes"]
    return g.op("Split", a[0], i64(sizes), axis=eqn.params["axis"], outputs=len(sizes))


# ----------------------------------------------------------------------------- reductions
REDUCTIONS = {"reduce_sum": "ReduceSum", "reduce_max": "ReduceMax", "reduce_min": "ReduceMin",
              "reduce_prod": "ReduceProd"}
for _jax_name, _onnx_name in REDUCTIONS.items():
    RULES[_jax_name] = lambda g, eqn, a, op=_onnx_name: g.op(op, a[0], i64(eqn.params["axes"]), keepdims=0)


@rule("argmin", "argmax")
def _arg(g, eqn, a):
    (axis,) = eqn.params["axes"]
    index = g.op("ArgMin" if eqn.primitive.name == "argmin" else "ArgMax", a[0], axis=axis, keepdims=0)
    return g.op("Cast", index, to=helper.np_dtype_to_tensor_dtype(np.dtype(eqn.params["index_dtype"])))


# ----------------------------------------------------------------------------- contractions
@rule("dot_general")
def _dot_general(g, eqn, a):
    """MatMul where the contraction is numpy's (last lhs axis with the first of a 1-D/2-D rhs),
    Einsum otherwise."""
    (lhs_contract, rhs_contract), (lhs_batch, rhs_batch) = eqn.params["dimension_numbers"]
    lhs, rhs = a
    lhs_rank, rhs_rank = len(lhs.shape), len(rhs.shape)
    if (not lhs_batch and tuple(lhs_contract) == (lhs_rank - 1,) and tuple(rhs_contract) == (0,)
            and rhs_rank <= 2):
        chain = g.affine.get(lhs.name) if isinstance(lhs, Tensor) and not isinstance(rhs, Tensor) else None
        if chain is not None and np.max(np.abs(chain[2])) <= FOLDED_SHIFT_LIMIT:
            return _fold_affine(g, chain, lhs.shape, rhs)
        return g.op("MatMul", lhs, rhs)
    letters = iter("abcdefghijklmnopqrstuvwxyz")
    lhs_idx, rhs_idx = [next(letters) for _ in range(lhs_rank)], [None] * rhs_rank
    for l_dim, r_dim in zip([*lhs_contract, *lhs_batch], [*rhs_contract, *rhs_batch]):
        rhs_idx[r_dim] = lhs_idx[l_dim]
    rhs_idx = [i or next(letters) for i in rhs_idx]
    free = lambda idx, used: [c for d, c in enumerate(idx) if d not in used]
    out = ([lhs_idx[d] for d in lhs_batch] + free(lhs_idx, {*lhs_contract, *lhs_batch})
           + free(rhs_idx, {*rhs_contract, *rhs_batch}))
    return g.op("Einsum", lhs, rhs, equation=f"{''.join(lhs_idx)},{''.join(rhs_idx)}->{''.join(out)}")


# Folding moves a chain's shift past the MatMul: root W' + shift W instead of (root * s + shift) W.
# The two terms cancel where the feature is small, so a large shift (a nominal value subtracted
# from a large input) would cost float32 precision: such chains keep their nodes.
FOLDED_SHIFT_LIMIT = 10.0


def _fold_affine(g, chain, lhs_shape, weights) -> str:
    """``(root * scale + shift) @ W`` as ``root @ (scale W) + shift W``: the chain's nodes are left
    unused (and pruned) unless something else reads them; the shift joins the next bias Add."""
    root, scale, shift = chain
    w = np.asarray(weights, np.float64)
    folded = (scale[:, None] * w if w.ndim == 2 else scale * w).astype(weights.dtype)
    product = g.op("MatMul", root, folded)
    offset = (shift @ w).astype(weights.dtype)
    if not np.any(offset):
        return product
    out = g.op("Add", product, offset)
    if np.ndim(offset):
        g.affine[out] = (Tensor(product, lhs_shape[:-1] + w.shape[1:], weights.dtype), np.ones(offset.shape[-1]),
                         offset.astype(np.float64))
    return out


@rule("conv_general_dilated")
def _conv(g, eqn, a):
    """Conv in ONNX's (batch, channel, spatial...) layout, transposed in and out."""
    p = eqn.params
    lhs, rhs = a
    dn = p["dimension_numbers"]
    if p["batch_group_count"] != 1 or any(d != 1 for d in p["lhs_dilation"]):
        raise NotImplementedError("conv_general_dilated with batch groups or input dilation has no ONNX lowering")
    kernel = np.transpose(rhs, dn.rhs_spec) if not isinstance(rhs, Tensor) else g.op("Transpose", rhs, perm=list(dn.rhs_spec))
    y = g.op("Conv", g.op("Transpose", lhs, perm=list(dn.lhs_spec)), kernel, group=p["feature_group_count"],
             pads=[lo for lo, _ in p["padding"]] + [hi for _, hi in p["padding"]],
             strides=list(p["window_strides"]), dilations=list(p["rhs_dilation"]))
    return g.op("Transpose", y, perm=[int(k) for k in np.argsort(dn.out_spec)])


@rule("gather")
def _gather(g, eqn, a):
    """``x[i, j, ...]`` on leading axes (what jnp indexing emits): GatherND."""
    operand, indices = a
    dn, sizes = eqn.params["dimension_numbers"], tuple(eqn.params["slice_sizes"])
    k = len(dn.start_index_map)
    leading = tuple(range(k))
    if (tuple(dn.start_index_map) != leading or tuple(dn.collapsed_slice_dims) != leading
            or sizes != (1,) * k + tuple(operand.shape[k:]) or getattr(dn, "operand_batching_dims", ())):
        raise NotImplementedError(f"gather with dimension numbers {dn} has no ONNX lowering")
    return g.op("GatherND", operand, g.op("Cast", indices, to=onnx.TensorProto.INT64)
                if isinstance(indices, Tensor) else i64(indices))


# ----------------------------------------------------------------------------- calls and loops
@rule("jit", "pjit", "closed_call", "core_call", "remat2", "checkpoint", "custom_jvp_call", "custom_vjp_call")
def _inline(g, eqn, a):
    jaxpr, consts = closed(eqn.params, "jaxpr", "call_jaxpr", "fun_jaxpr")
    return lower_jaxpr(g, jaxpr, consts, a)


@rule("scan")
def _scan(g, eqn, a):
    """Unrolled: ``length`` copies of the body, the carry threaded through, ys stacked on axis 0."""
    p = eqn.params
    jaxpr, consts = closed(p, "jaxpr")
    n_consts, n_carry = p["num_consts"], p["num_carry"]
    fixed, carry, xs = a[:n_consts], list(a[n_consts:n_consts + n_carry]), a[n_consts + n_carry:]
    steps = range(p["length"] - 1, -1, -1) if p["reverse"] else range(p["length"])
    ys = {}
    for i in steps:
        x_i = [Tensor(g.op("Gather", x, np.asarray(i, np.int64), axis=0), x.shape[1:], x.dtype)
               if isinstance(x, Tensor) else x[i] for x in xs]
        out = lower_jaxpr(g, jaxpr, consts, [*fixed, *carry, *x_i])
        carry, ys[i] = out[:n_carry], out[n_carry:]
    stacked = []
    for j in range(len(jaxpr.outvars) - n_carry):
        rows = [ys[i][j] for i in range(p["length"])]
        if not any(isinstance(r, Tensor) for r in rows):
            stacked.append(np.stack(rows))
        else:
            stacked.append(g.op("Concat", *(g.op("Unsqueeze", r, i64([0])) if isinstance(r, Tensor)
                                            else np.expand_dims(r, 0) for r in rows), axis=0))
    return [*carry, *stacked]


# ----------------------------------------------------------------------------- the model
def prune(graph: onnx.GraphProto) -> None:
    """Drop nodes and initializers that no graph output depends on."""
    needed = {o.name for o in graph.output}
    kept = []
    for node in reversed(graph.node):
        if any(o in needed for o in node.output):
            kept.append(node)
            needed.update(i for i in node.input if i)
    del graph.node[:]
    graph.node.extend(reversed(kept))
    initializers = [t for t in graph.initializer if t.name in needed]
    del graph.initializer[:]
    graph.initializer.extend(initializers)
