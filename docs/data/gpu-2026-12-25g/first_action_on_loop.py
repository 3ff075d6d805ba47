"""First actions of learned controllers against IPOPT's on the states of IPOPT's own closed loop (those whose
reference window lies inside the recorded rows), IPOPT planning on the MJX plant it drives (the documented law or
the wheel-frame variant): signed mean (a bias integrates into lag) and mean |error|, in % of each input's range.
    PYTHONPATH=. python docs/data/gpu-2026-12-25g/first_action_on_loop.py wheel lane-change 10 RUN [RUN ...]   (output: first_action_on_loop.txt)
    PYTHONPATH=. python docs/data/gpu-2026-12-25g/first_action_on_loop.py law sine 20 RUN [RUN ...]           (first_action_on_law.txt)
"""
import sys

import numpy as np

from transmpc_mjx.cli.eval import host_step, load_learned
from transmpc_mjx.evaluation.accuracy import batch_actions
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
from transmpc_mjx.mpc import ipopt_for
from transmpc_mjx.plants import resolve

variant, path, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
learned = load_learned(sys.argv[4:])
plant = resolve("vehicle:mjx", model_options={"law": {}, "wheel": {"tyre_frame": "wheel"}}[variant])
metrics, traj = run_closed_loop(plant, {"ipopt": ipopt_for(plant, n)}, [path], [n], step_fn=host_step(plant),
                                progress=False)
t = traj["ipopt"][path][n]
states, actions, reference = np.asarray(t.states)[:-1], np.asarray(t.actions), np.asarray(t.reference)
span = np.asarray(plant.u_high) - np.asarray(plant.u_low)
for name, controller in learned.items():
    n_max = controller.at(n).policy.n_max
    inside = len(reference) - n_max  # windows r_{k+1..k+N_max} inside the recorded rows
    windows = np.stack([reference[k + 1:k + 1 + n_max] for k in range(inside)])
    err = (batch_actions(controller, states[:inside], windows, n)[:, 0] - actions[:inside]) / span * 100
    print(f"{name:36s} {variant} {path} N={n}, {len(err)} states: signed mean ax {err[:,0].mean():+.3f}% delta {err[:,1].mean():+.3f}% | "
          f"mean |err| ax {np.abs(err[:,0]).mean():.3f}% delta {np.abs(err[:,1]).mean():.3f}%", flush=True)
