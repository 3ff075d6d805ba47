"""Run an exported TransMPC-MJX controller with ONNX Runtime. Needs only numpy and onnxruntime.

Copy this one file next to your robot code (``python -m eval export --format onnx`` writes the
model), then::

    import transmpc_onnx
    ctrl = transmpc_onnx.load("export/policy.onnx")      # or the export folder
    actions = ctrl(state, reference)                      # (N, n_u) inside the input box

``state`` is the raw plant state (n_x,), ``reference`` the next N reference rows (N, n_ref),
1 <= N <= N_max, exactly as for ``transmpc_mjx.load_controller``; the feature map, the padding
mask and the input box are inside the graph. Each ``.onnx`` file has a JSON sidecar
``<file>.json`` (names, units, bounds, N_max, the training config and the file's SHA-256); a
file whose checksum or shapes disagree with its sidecar is refused. A folder may hold one graph
for every N and/or fixed-shape graphs for single horizons (the latter win for their N).
``load(path, threads=2, spin=True)`` gives the session a second, busy-waiting thread
(:func:`session_options`): faster for large models where a core can be spared.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

FORMAT = "transmpc-onnx/1"
SIZES = ("n_max", "n_x", "n_ref", "n_u")  # stored in the graph's metadata too, and compared on load


def runtime():
    """onnxruntime, imported on first use: ``transmpc_mjx.controller`` shares :func:`check_inputs`
    with this file (which must not import the package) without needing the runtime."""
    import onnxruntime

    return onnxruntime


def check_inputs(state, reference, n_x: int, n_ref: int, n_max: int, fixed_horizon: int | None = None):
    """Validate one (state, reference) pair; float64 arrays back: shapes, horizon range, NaN/inf."""
    state = np.asarray(state, dtype=float)
    reference = np.asarray(reference, dtype=float)
    if state.shape != (n_x,):
        raise ValueError(f"state must have shape ({n_x},), got {state.shape}")
    if reference.ndim != 2 or reference.shape[1] != n_ref:
        raise ValueError(f"reference must have shape (N, {n_ref}) with one row per step, got {reference.shape}")
    horizon = reference.shape[0]
    if fixed_horizon is not None and horizon != fixed_horizon:
        raise ValueError(f"this controller was trained for horizon N = {fixed_horizon} only, got N = {horizon}")
    if not 1 <= horizon <= n_max:
        raise ValueError(f"horizon N = {horizon} (reference rows) is out of range 1..{n_max}")
    if not np.all(np.isfinite(state)):
        raise ValueError(f"state contains NaN or inf: {state}")
    if not np.all(np.isfinite(reference)):
        raise ValueError("reference contains NaN or inf")
    return state, reference


def check_domain(state: np.ndarray, reference: np.ndarray, meta: dict) -> None:
    """Refuse finite inputs outside the sidecar's ``input_domain`` (where float32 arithmetic could
    overflow); messages as in ``transmpc_mjx.controller.check_domain``."""
    domain = meta["input_domain"]
    for values, limits, names, what in ((state[None], domain["state"], meta["state_names"], "state"),
                                        (reference, domain["reference"], meta["reference_names"], "reference")):
        outside = np.abs(values) > np.asarray(limits)
        if outside.any():
            row, col = np.argwhere(outside)[0]
            where = "" if what == "state" else f" (row {row})"
            raise ValueError(f"{what} {names[col]} = {values[row, col]:.6g}{where} is outside the controller's input "
                             f"domain |{names[col]}| <= {limits[col]:.6g} (docs/problem.md#input-domain)")


def validate(state, reference, meta: dict, fixed_horizon: int | None = None):
    """:func:`check_inputs` and :func:`check_domain` for the graph described by ``meta``.

    Valid inputs take a quick path (shapes, and |value| <= limit, which NaN fails too: about
    3 µs instead of 10); anything else runs the two checks for their messages.
    """
    state = np.asarray(state, dtype=float)
    reference = np.asarray(reference, dtype=float)
    domain = meta["input_domain"]
    if (state.shape == (meta["n_x"],) and reference.ndim == 2 and reference.shape[1] == meta["n_ref"]
            and 1 <= len(reference) <= meta["n_max"] and fixed_horizon in (None, len(reference))
            and (np.abs(state) <= domain["state"]).all() and (np.abs(reference) <= domain["reference"]).all()):
        return state, reference
    state, reference = check_inputs(state, reference, meta["n_x"], meta["n_ref"], meta["n_max"], fixed_horizon)
    check_domain(state, reference, meta)
    return state, reference


def session_options(threads: int = 1, optimization: str = "all", spin: bool = False) -> "onnxruntime.SessionOptions":
    """Batch-1 settings: ``threads`` intra-op threads (1: no thread pool), one inter-op thread,
    sequential execution, and the graph optimisation level. ``spin``: the pool's workers busy-wait
    instead of sleeping, which is what made a second thread pay for the paper-size model's products
    (docs/benchmarks.md, *Two spinning threads*), at the price of a core kept busy during each call
    and for a while after it. Each graph's session has its own pool (a folder of per-N graphs
    loaded with ``threads=2`` starts one worker per graph)."""
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be a whole number >= 1, got {threads!r}")
    if spin and threads == 1:
        raise ValueError("spin needs threads >= 2: one thread has no worker pool to spin")
    ort = runtime()
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = {"none": ort.GraphOptimizationLevel.ORT_DISABLE_ALL,
                                        "basic": ort.GraphOptimizationLevel.ORT_ENABLE_BASIC,
                                        "extended": ort.GraphOptimizationLevel.ORT_ENABLE_EXTENDED,
                                        "all": ort.GraphOptimizationLevel.ORT_ENABLE_ALL}[optimization]
    options.add_session_config_entry("session.intra_op.allow_spinning", "1" if spin else "0")
    return options


class Graph:
    """One ONNX session and its sidecar: actions for the horizons it serves.

    A call copies the inputs into float32 buffers bound to the session once per N (I/O binding:
    no per-call tensor allocation, a few microseconds less at batch 1), so one Graph serves one
    call at a time, as a control loop makes them.
    """

    def __init__(self, model: bytes, meta: dict, options: "onnxruntime.SessionOptions"):
        self.meta, self._bound = meta, {}
        self.session = runtime().InferenceSession(model, options, providers=["CPUExecutionProvider"])
        stored = self.session.get_modelmeta().custom_metadata_map
        for key in SIZES:
            if stored.get(key) != str(meta[key]):
                raise ValueError(f"{meta['name']}: the graph's {key} is {stored.get(key)}, its sidecar's "
                                 f"{meta[key]} (graph and sidecar do not match)")
        inputs = {i.name: i.shape for i in self.session.get_inputs()}
        rows = meta["horizons"][0] if len(meta["horizons"]) == 1 and meta["fixed_shape"] else "N"
        expected = {"state": [meta["n_x"]], "reference": [rows, meta["n_ref"]]}
        got = {name: [d if isinstance(d, int) else "N" for d in shape] for name, shape in inputs.items()}
        if got != expected:
            raise ValueError(f"{meta['name']}: the graph's inputs {got} and its sidecar's {expected} "
                             f"do not match")

    def _binding(self, horizon: int):
        """(binding, state buffer, reference buffer, actions buffer) for ``horizon`` rows."""
        if horizon not in self._bound:
            buffers = {"state": np.zeros(self.meta["n_x"], np.float32),
                       "reference": np.zeros((horizon, self.meta["n_ref"]), np.float32),
                       "actions": np.zeros((horizon, self.meta["n_u"]), np.float32)}
            binding = self.session.io_binding()
            for name, buffer in buffers.items():
                bind = binding.bind_output if name == "actions" else binding.bind_input
                bind(name, "cpu", 0, np.float32, list(buffer.shape), buffer.ctypes.data)
            self._bound[horizon] = (binding, buffers["state"], buffers["reference"], buffers["actions"])
        return self._bound[horizon]

    def __call__(self, state: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """Actions (N, n_u) float64 for a checked state (n_x,) and reference (N, n_ref)."""
        binding, state_buffer, reference_buffer, actions = self._binding(len(reference))
        np.copyto(state_buffer, state)
        np.copyto(reference_buffer, reference)
        self.session.run_with_iobinding(binding)
        return actions.astype(float)


class OnnxController:
    """``ctrl(state, reference) -> (N, n_u)`` through ONNX Runtime, like the in-process controller.

    ``graphs`` maps each served horizon to its :class:`Graph`; ``check(state, reference, meta,
    fixed_horizon)`` validates the inputs (default :func:`validate`).
    ``plant`` is whatever the caller attaches (the training package passes its Plant object).
    """

    def __init__(self, graphs: dict[int, Graph], check=validate, plant=None):
        self.graphs = dict(sorted(graphs.items()))
        self.meta = next(iter(self.graphs.values())).meta
        self.name, self.n_max, self.check, self.plant = self.meta["name"], self.meta["n_max"], check, plant
        self.horizons = list(self.graphs)

    def serves(self, horizon: int) -> bool:
        return horizon in self.graphs

    def at(self, horizon: int) -> "OnnxController":
        return self

    def __call__(self, state, reference) -> np.ndarray:
        fixed = self.horizons[0] if len(self.horizons) == 1 else None
        state, reference = self.check(state, reference, self.meta, fixed)
        if not self.serves(len(reference)):
            raise ValueError(f"{self.name}: trained for horizons {self.horizons} only, got N = {len(reference)}")
        return self.graphs[len(reference)](state, reference)


def sidecar_path(model_file) -> Path:
    return Path(f"{model_file}.json")


def read_graph(model_file, options: "onnxruntime.SessionOptions") -> Graph:
    """The graph in ``model_file``, refused unless its sidecar's checksum and shapes match."""
    model_file, side = Path(model_file), sidecar_path(model_file)
    if not model_file.is_file() or not side.is_file():
        raise ValueError(f"{model_file} is not an exported ONNX policy (needs the file and {side.name})")
    meta = json.loads(side.read_text())
    if meta.get("format") != FORMAT:
        raise ValueError(f"{side}: format {meta.get('format')!r}, this loader reads {FORMAT!r}")
    model = model_file.read_bytes()
    if hashlib.sha256(model).hexdigest() != meta["sha256"]:
        raise ValueError(f"{model_file}: SHA-256 does not match its sidecar (corrupted or replaced file)")
    return Graph(model, meta, options)


def load(path, threads: int = 1, optimization: str = "all", spin: bool = False, check=validate,
         plant=None) -> OnnxController:
    """The controller in an ``.onnx`` file or in a folder of them (see the module docstring);
    ``threads``, ``optimization``, ``spin``: :func:`session_options`."""
    path = Path(path)
    files = sorted(path.glob("*.onnx")) if path.is_dir() else [path]
    if not files:
        raise ValueError(f"{path}: no .onnx file in this folder")
    options = session_options(threads, optimization, spin)
    return assemble([read_graph(f, options) for f in files], check=check, plant=plant)


def assemble(graphs: list[Graph], check=validate, plant=None) -> OnnxController:
    """One controller from graphs of one policy: fixed-shape graphs take their N from the others."""
    shapes = {(g.meta["plant"], g.meta["n_max"], g.meta["n_x"], g.meta["n_ref"], g.meta["n_u"]) for g in graphs}
    if len(shapes) != 1:
        raise ValueError(f"these graphs belong to different plants or N_max: {sorted(shapes)}")
    precisions = {json.dumps(g.meta.get("quantization")) for g in graphs}
    if len(precisions) != 1:
        raise ValueError(f"these graphs differ in precision (quantization {sorted(precisions)}): export them again, "
                         "into one folder per precision")
    served: dict[int, Graph] = {}
    for graph in sorted(graphs, key=lambda g: g.meta["fixed_shape"]):  # fixed-shape graphs last: they win
        served.update({n: graph for n in graph.meta["horizons"]})
    return OnnxController(served, check=check, plant=plant)
