"""Is the first-action error a shrinkage of the optimum? Regress the policy's first action on IPOPT's, per input.
    PYTHONPATH=. python docs/data/cpu-2026-12-25d-first-action-checks/shrinkage.py checkpoints/vehicle-transmpc-paper 1   (output: shrinkage.txt)
"""
import sys
import numpy as np
from transmpc_mjx import load_controller
from transmpc_mjx.plants import resolve
from transmpc_mjx.evaluation.accuracy import accuracy_set, ipopt_optima, batch_actions
from transmpc_mjx.mpc import IpoptOptions

run, seed = sys.argv[1], int(sys.argv[2])
plant = resolve("vehicle"); ctrl = load_controller(run)
states, refs = accuracy_set(plant, 200, seed, 20)
span = np.asarray(plant.u_high) - np.asarray(plant.u_low)
for n in (1, 5, 10, 20):
    opt = ipopt_optima(plant, states, refs, n, IpoptOptions.tight(), progress=False)
    ok = opt["success"]; a = batch_actions(ctrl, states, refs, n)[ok, 0]; u = opt["U"][ok, 0]
    row = []
    for j, name in enumerate(plant.input_names):
        slope, icpt = np.polyfit(u[:, j], a[:, j], 1)
        err = (a[:, j] - u[:, j]) / span[j]
        resid = (a[:, j] - (slope * u[:, j] + icpt)) / span[j]
        big = np.abs(u[:, j]) >= np.quantile(np.abs(u[:, j]), 0.75)
        row.append(f"{name}: slope {slope:.4f} mean|err| {100*np.abs(err).mean():.3f}% after linear fit {100*np.abs(resid).mean():.3f}% "
                   f"| largest quarter of |u*| (ties at the box included) {100*np.abs(err[big]).mean():.3f}% rest {100*np.abs(err[~big]).mean():.3f}%")
    print(f"N={n}: " + " || ".join(row))
