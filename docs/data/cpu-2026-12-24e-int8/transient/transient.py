"""Per-call times (us) of the int8 paper graph right after 30 IPOPT solves, after a 50 ms sleep, and back to back
(2026-12-24, 21:03-21:04 UTC, the 2-core EPYC). Run from the repository root: python docs/data/cpu-2026-12-24e-int8/transient/transient.py"""
import numpy as np, time, logging
logging.disable(logging.WARNING)
from transmpc_mjx import load_controller
from transmpc_mjx.evaluation import timing
from transmpc_mjx.closed_loop import simulate_controller
from transmpc_mjx.evaluation.closed_loop_study import reference_runs
from transmpc_mjx.mpc import ipopt_for, IpoptOptions
c = load_controller("checkpoints/vehicle-transmpc-paper", backend="onnxruntime", quantize="int8")
plant = c.plant
_, table, _ = reference_runs(plant, ["sine"], 200, draws=1)[0]
mpc = ipopt_for(plant, 20, IpoptOptions())
states = simulate_controller(plant, mpc, table, 20, 120).states
inputs = [(states[k], table[k + 1: k + 21]) for k in range(120)]
def pol(k):
    return [timing.timed_call(c, *inputs[i % 100])[1][0] * 1e6 for i in range(k)]
pol(50)
for trial in range(4):
    mpc.reset()
    for x, r in inputs[:30]: mpc(x, r)   # ~30 IPOPT solves
    a = pol(30)
    print("after IPOPT:", " ".join(f"{v:.0f}" for v in a))
    time.sleep(0.05)
    b = pol(30)
    print("after 50ms sleep:", " ".join(f"{v:.0f}" for v in b))
    b = pol(30)
    print("back to back:", " ".join(f"{v:.0f}" for v in b))
