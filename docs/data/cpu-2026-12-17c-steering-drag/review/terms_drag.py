import sys, time, numpy as np
sys.path.insert(0, "/tmp/dev/scripts")
from closed_loop_terms import term_sums, TERMS
from transmpc_mjx.cli.eval import load_learned
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
from transmpc_mjx.plants import mjx_robots, vehicle
from transmpc_mjx.plants.base import compose
runs = ["checkpoints/vehicle-transmpc-paper", "runs/vehicle-mjx-finetune-iteration400", "runs/cpu-2026-12-17c/vehicle-mjx-drag-finetune"]
ctrl = load_learned(runs)
for drag in (True, False):
    t = time.time()
    plant = compose(mjx_robots.vehicle_model(steering_drag=drag), vehicle.make_task())
    metrics, traj = run_closed_loop(plant, ctrl, ["sine", "dlc"], [10, 20], progress=False)
    print("drag" if drag else "plain", f"{time.time()-t:.0f}s")
    print("| controller | path | N | J | " + " | ".join(TERMS) + " | lag | mean vx-rv | rms delta | max|delta| | mean|ax| | rms d(delta) |")
    for name, by_path in traj.items():
        for path, by_n in by_path.items():
            for n, tr in sorted(by_n.items()):
                ts = term_sums(tr); xs, us, refs = tr.states[1:], tr.actions, tr.reference[1:]
                np.save(f"/tmp/review_drag/traj_{'drag' if drag else 'plain'}_{name}_{path}_{n}.npy", np.concatenate([xs, us, refs], 1))
                print(f"| {name} | {path} | {n} | {metrics[name][path][n]['J']:.4f} | " + " | ".join(f"{ts[k]:.4f}" for k in TERMS)
                      + f" | {ts['lag']:+.4f} | {np.mean(xs[:,3]-refs[:,3]):+.4f} | {np.sqrt(np.mean(us[:,1]**2)):.4f} | {np.abs(us[:,1]).max():.4f} | {np.abs(us[:,0]).mean():.4f} | {np.sqrt(np.mean(np.diff(us[:,1])**2)):.4f} |", flush=True)
