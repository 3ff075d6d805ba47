"""Is the slow call after idle time the sleep (the core idling) or the gap itself? Per-call wall times (us) of
d48 x 2 and the int8 paper graph on sampled inputs after a 50 ms time.sleep, after 50 ms of busy-waiting in Python,
and back to back (2026-12-24, the 2-core EPYC). Run from the repository root (the committed idle_probe.txt was run
with OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 in the environment; the script now sets them itself):
    python docs/data/cpu-2026-12-24e-int8/idle-probe/idle_probe.py > docs/data/cpu-2026-12-24e-int8/idle-probe/idle_probe.txt
"""
import os

os.environ.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")  # before numpy: its product on one thread
import time  # noqa: E402

import numpy as np  # noqa: E402

from transmpc_mjx import load_controller  # noqa: E402
from transmpc_mjx.export import sample_problems  # noqa: E402


def spin(seconds):
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


controllers = {"d48x2": load_controller("checkpoints/vehicle-pareto/d48x2", backend="onnxruntime"),
               "paper int8": load_controller("checkpoints/vehicle-transmpc-paper", backend="onnxruntime", quantize="int8")}
plant = controllers["d48x2"].plant
states, references = sample_problems(plant, 20, [20], count=40, seed=3)[20]
gaps = {"after 50 ms sleep": lambda: time.sleep(0.05), "after 50 ms busy-wait": lambda: spin(0.05), "back to back": None}
for name, ctrl in controllers.items():
    for _ in range(20):
        ctrl(states[0], references[0])
    for gap, before in gaps.items():
        times = []
        for x, r in zip(states, references):
            if before:
                before()
            start = time.perf_counter()
            ctrl(x, r)
            times.append(1e6 * (time.perf_counter() - start))
        print(f"{name:11s} {gap:22s} median {np.median(times):6.0f} us  p90 {np.percentile(times, 90):6.0f}  "
              f"first five {' '.join(f'{t:.0f}' for t in times[:5])}", flush=True)


def time_after_gaps(work: dict) -> None:
    """Median and p90 of 40 calls of each function after each gap (20 untimed calls first)."""
    for name, fn in work.items():
        for _ in range(20):
            fn()
        for gap, before in gaps.items():
            times = []
            for _ in range(40):
                if before:
                    before()
                start = time.perf_counter()
                fn()
                times.append(1e6 * (time.perf_counter() - start))
            print(f"{name:26s} {gap:22s} median {np.median(times):6.0f} us  p90 {np.percentile(times, 90):6.0f}",
                  flush=True)


# The same gaps before a piece of work that is neither the controller nor ONNX Runtime: a float32 product of the
# paper model's size (21 x 256 by 256 x 768, numpy on one thread), and an IPOPT-free numpy loop of small ops.
a, b = np.random.rand(21, 256).astype(np.float32), np.random.rand(256, 768).astype(np.float32)
work = {"numpy 21x256x768 product": lambda: a @ b,
        "200 small numpy ops": lambda: [np.sin(a[0]) for _ in range(200)]}
time_after_gaps(work)

# ONNX Runtime's own call path: a one-node graph (Identity on the state vector) bound like the controllers' graphs,
# timed raw (session.run_with_iobinding, no input checks) after the same gaps.
import onnxruntime as ort  # noqa: E402
from onnx import TensorProto, helper  # noqa: E402

graph = helper.make_graph([helper.make_node("Identity", ["x"], ["y"])], "identity",
                          [helper.make_tensor_value_info("x", TensorProto.FLOAT, [6])],
                          [helper.make_tensor_value_info("y", TensorProto.FLOAT, [6])])
options = ort.SessionOptions()
options.intra_op_num_threads, options.inter_op_num_threads = 1, 1
session = ort.InferenceSession(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 20)],
                                                 ir_version=10).SerializeToString(), options,
                               providers=["CPUExecutionProvider"])
x, y = np.zeros(6, np.float32), np.zeros(6, np.float32)
binding = session.io_binding()
binding.bind_input("x", "cpu", 0, np.float32, [6], x.ctypes.data)
binding.bind_output("y", "cpu", 0, np.float32, [6], y.ctypes.data)
raw = {"ORT one-node graph (raw)": lambda: session.run_with_iobinding(binding),
       "d48x2 graph (raw)": (lambda g, b: lambda: g.session.run_with_iobinding(b))(
           controllers["d48x2"].graphs[20], controllers["d48x2"].graphs[20]._binding(20)[0])}
time_after_gaps(raw)
