"""IPOPT MPC planning on the plant it drives (float64 MJX), on the MJX law and on the wheel-frame variant:
the closed-loop J the N-step objective itself gives on each plant, beside the learned controllers.
    PYTHONPATH=. python docs/data/gpu-2026-12-25g/mpc_own.py lane-change 10 RUN [RUN ...]      (output: mpc_own.txt)
"""
import sys, time
import numpy as np
from transmpc_mjx.plants import resolve
from transmpc_mjx.mpc import ipopt_for
from transmpc_mjx.cli.eval import host_step, load_learned
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
paths, n = sys.argv[1].split(","), int(sys.argv[2])
learned = load_learned(sys.argv[3:])
for label, opts in (("law", {}), ("wheel", {"tyre_frame": "wheel"})):
    plant = resolve("vehicle:mjx", model_options=opts)
    t0 = time.time()
    controllers = {**learned, f"ipopt on the {label}": ipopt_for(plant, n)}
    metrics, _ = run_closed_loop(plant, controllers, paths, [n], step_fn=host_step(plant), progress=False)
    for name in controllers:
        print(f"{label:5s} plant, {name:22s} " + "  ".join(f"{p} N={n} J {metrics[name][p][n]['J']:.4f}" for p in paths), flush=True)
    print(f"  ({time.time() - t0:.0f} s)", flush=True)
