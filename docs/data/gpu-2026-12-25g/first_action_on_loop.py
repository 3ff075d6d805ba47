"""First actions of learned controllers against IPOPT's on the states of IPOPT's own closed loop (those whose
reference window lies inside the recorded rows), IPOPT planning on the MJX plant it drives (the documented law or
the wheel-frame variant): signed mean (a bias integrates into lag) and mean |error|, in % of each input's range.
    PYTHONPATH=. python docs/data/gpu-2026-12-25g/first_action_on_loop.py wheel lane-change 10 RUN [RUN ...]   (output: first_action_on_loop.txt)
    PYTHONPATH=. python docs/data/gpu-2026-12-25g/first_action_on_loop.py law sine 20 RUN [RUN ...]           (first_action_on_law.txt)
"""
import sys
import numpy as np, jax.numpy as jnp
from transmpc_mjx.plants import resolve
from transmpc_mjx.mpc import ipopt_for
from transmpc_mjx.cli.eval import host_step, load_learned
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop

variant, path, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
learned = load_learned(sys.argv[4:])
plant = resolve("vehicle:mjx", model_options={"law": {}, "wheel": {"tyre_frame": "wheel"}}[variant])
mpc = ipopt_for(plant, n)
metrics, traj = run_closed_loop(plant, {"ipopt": mpc}, [path], [n], step_fn=host_step(plant), progress=False)
t = traj["ipopt"][path][n]
states, actions, reference = np.asarray(t.states)[:-1], np.asarray(t.actions), np.asarray(t.reference)
span = np.asarray(plant.u_high) - np.asarray(plant.u_low)
for name, controller in learned.items():
    ctrl = controller.at(n)
    first = []
    inside = len(reference) - ctrl.policy.n_max  # windows r_{k+1..k+N_max} inside the recorded rows
    for k, x in enumerate(states[:inside]):
        window = reference[k + 1:k + 1 + ctrl.policy.n_max]
        first.append(np.asarray(ctrl.policy.apply(ctrl.params, jnp.asarray(x, jnp.float32), jnp.asarray(window, jnp.float32), n))[0])
    err = (np.asarray(first) - actions[:inside]) / span * 100
    print(f"{name:36s} {variant} {path} N={n}, {len(err)} states: signed mean ax {err[:,0].mean():+.3f}% delta {err[:,1].mean():+.3f}% | "
          f"mean |err| ax {np.abs(err[:,0]).mean():.3f}% delta {np.abs(err[:,1]).mean():.3f}%", flush=True)
