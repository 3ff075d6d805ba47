"""Closed loop on the wheel-frame MJX vehicle (its own training plant for the wf runs): steering activity (mean |change
of delta| per step, the share of steps where its change reverses), mean ax and |vy|.
    PYTHONPATH=. python docs/data/gpu-2026-12-25g/activity.py RUN [RUN ...]      (output: activity.txt)
"""
import numpy as np, sys
from transmpc_mjx.plants import resolve
from transmpc_mjx.cli.eval import host_step, load_learned
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
controllers = load_learned(sys.argv[1:])
plant = resolve("vehicle:mjx", model_options={"tyre_frame": "wheel"})
metrics, traj = run_closed_loop(plant, controllers, ["lane-change", "sine"], [10, 20], step_fn=host_step(plant), progress=False)
for name in controllers:
    for path in ("lane-change", "sine"):
        for n in (10, 20):
            t = traj[name][path][n]; us = np.asarray(t.actions); xs = np.asarray(t.states)
            dd = np.abs(np.diff(us[:, 1])); sign_changes = np.mean(np.diff(np.sign(np.diff(us[:, 1]))) != 0)
            print(f"{name:24s} {path:11s} N={n}: J {metrics[name][path][n]['J']:.4f} mean|d delta| {1000*dd.mean():.2f} mrad/step, "
                  f"reversals {sign_changes:.2f}, mean ax {us[:,0].mean():+.4f}, mean |vy| {np.abs(xs[1:,4]).mean():.4f}")
