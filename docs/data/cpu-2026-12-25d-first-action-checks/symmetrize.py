"""First-action error of the paper checkpoint against IPOPT, plain and averaged with its mirror image
(u = (pi(x, r) + S pi(S x, S r)) / 2, S the reflection y -> -y), on the accuracy states of a seed.
    PYTHONPATH=. python docs/data/cpu-2026-12-25d-first-action-checks/symmetrize.py checkpoints/vehicle-transmpc-paper 1   (output: symmetrize.txt)
"""
import sys
import numpy as np, jax.numpy as jnp
from transmpc_mjx import load_controller
from transmpc_mjx.plants import resolve
from transmpc_mjx.evaluation.accuracy import accuracy_set, ipopt_optima, compare, batch_actions
from transmpc_mjx.mpc import IpoptOptions

run, seed = sys.argv[1], int(sys.argv[2])
plant = resolve("vehicle")
ctrl = load_controller(run)
states, refs = accuracy_set(plant, 200, seed, 20)
S_x = np.array([1, -1, -1, 1, -1, -1.0]); S_r = np.array([1, -1, -1, 1.0]); S_u = np.array([1, -1.0])
for n in (1, 2, 5, 10, 20):
    opt = ipopt_optima(plant, states, refs, n, IpoptOptions.tight(), progress=False)
    plain = batch_actions(ctrl, states, refs, n)
    mirrored = batch_actions(ctrl, states * S_x, refs * S_r, n) * S_u
    sym = 0.5 * (plain + mirrored)
    out = []
    for name, a in (("plain", plain), ("mirror", mirrored), ("average", sym)):
        c = compare(plant, a, opt, states, refs, n)
        out.append(f"{name}: ax {100*c['first_action']['ax']['mean']:.3f}% delta {100*c['first_action']['delta']['mean']:.3f}% gap {100*c['cost_gap']['mean']:.3f}%")
    ok = opt["success"]; span = np.asarray(plant.u_high) - np.asarray(plant.u_low)
    e1 = (plain[ok, 0] - opt["U"][ok, 0]) / span; e2 = (mirrored[ok, 0] - opt["U"][ok, 0]) / span
    corr = [np.corrcoef(e1[:, j], e2[:, j])[0, 1] for j in range(2)]
    print(f"N={n}: " + " | ".join(out) + f" | corr(plain, mirror errors) ax {corr[0]:.2f} delta {corr[1]:.2f}")
