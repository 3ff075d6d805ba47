"""First actions of learned controllers against IPOPT's on the states of IPOPT's own closed loop (the
states whose reference window lies inside the recorded rows), on the analytic vehicle: signed mean (a bias integrates into lag) and mean |error|, in % of each input's range.
    PYTHONPATH=. python docs/data/cpu-2026-12-25d-first-action-checks/on_closed_loop_states.py checkpoints/vehicle-transmpc-paper checkpoints/vehicle-transmpc-small   (output: on_closed_loop_states.txt)
"""
import sys

import numpy as np

from transmpc_mjx.cli.eval import load_learned
from transmpc_mjx.evaluation.accuracy import batch_actions
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
from transmpc_mjx.mpc import ipopt_for
from transmpc_mjx.plants import resolve

learned = load_learned(sys.argv[1:])
plant = resolve("vehicle")
span = np.asarray(plant.u_high) - np.asarray(plant.u_low)
for path in ("sine", "dlc", "lane-change", "arc"):
    for n in (5, 10, 20):
        metrics, traj = run_closed_loop(plant, {"ipopt": ipopt_for(plant, n)}, [path], [n], progress=False)
        t = traj["ipopt"][path][n]
        states, actions, reference = np.asarray(t.states)[:-1], np.asarray(t.actions), np.asarray(t.reference)
        for name, controller in learned.items():
            n_max = controller.at(n).policy.n_max
            inside = len(reference) - n_max  # states whose window r_{k+1..k+N_max} lies inside the recorded reference
            windows = np.stack([reference[k + 1:k + 1 + n_max] for k in range(inside)])
            err = (batch_actions(controller, states[:inside], windows, n)[:, 0] - actions[:inside]) / span * 100
            print(f"{path:11s} N={n:2d} {name:24s} signed ax {err[:,0].mean():+.3f}% delta {err[:,1].mean():+.3f}% | |err| ax {np.abs(err[:,0]).mean():.3f}% delta {np.abs(err[:,1]).mean():.3f}%", flush=True)
