"""Closed loop of MJX fine-tunes on lane-change / arc at N = 10, driven on the MJX law and on the wheel-frame variant:
J, the px / py terms, lag, mean actions and speed error.
    PYTHONPATH=.:scripts python docs/data/gpu-2026-12-25g/own_plant.py RUN [RUN ...]      (output: own_plant.txt)
"""
import numpy as np, sys
from transmpc_mjx.plants import resolve
from transmpc_mjx.cli.eval import host_step, load_learned
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
sys.path.insert(0, 'scripts')
from closed_loop_terms import term_sums
runs = sys.argv[1:]
controllers = load_learned(runs)
for label, opts in (("law", {}), ("wheel", {"tyre_frame": "wheel"})):
    plant = resolve("vehicle:mjx", model_options=opts)
    metrics, traj = run_closed_loop(plant, controllers, ["lane-change", "arc"], [10], step_fn=host_step(plant), progress=False)
    for name in controllers:
        for path in ("lane-change", "arc"):
            t = traj[name][path][10]; terms = term_sums(t)
            us = np.asarray(t.actions); xs = np.asarray(t.states)
            print(f"{label:5s} {name:24s} {path:11s} J {metrics[name][path][10]['J']:.4f} px {terms['px']:.4f} py {terms['py']:.4f} "
                  f"lag {terms['lag']:+.4f} mean ax {us[:,0].mean():+.3f} mean delta {us[:,1].mean():+.4f} mean |delta| {np.abs(us[:,1]).mean():.4f} mean vx-rv {np.mean(xs[1:,3]-np.asarray(t.reference)[1:,3]):+.4f}")
