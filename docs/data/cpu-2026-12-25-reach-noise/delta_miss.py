"""Where the first steering angle's miss lies, for one run folder, on the 200 accuracy states of seed 1
(validation states; IPOPT optima from the accuracy cache): per N the mean miss |d - d*| / range, how much of it
is a gain error (the least-squares fit d = a d* + b, and the mean miss left after removing it), the mean miss
split by the size of the optimum |d*| and by whether IPOPT's first steering is at its bound, and the correlation
of the first and second steps' signed misses over the states (strongly negative: the second step undoes the
first's miss, the direction in which V is flat).
    python docs/data/cpu-2026-12-25-reach-noise/delta_miss.py RUN [--horizons 1 2 5 10 20]   (output: delta_miss.txt)
"""
import argparse

import numpy as np

from transmpc_mjx import load_controller
from transmpc_mjx.evaluation.accuracy import accuracy_set, batch_actions, ipopt_optima
from transmpc_mjx.mpc import IpoptOptions
from transmpc_mjx.plants import get_plant

p = argparse.ArgumentParser()
p.add_argument("run")
p.add_argument("--horizons", type=int, nargs="+", default=[1, 2, 5, 10, 20])
args = p.parse_args()
plant = get_plant("vehicle")
controller = load_controller(args.run)
states, references = accuracy_set(plant, 200, 1, 20)
span = plant.u_high[1] - plant.u_low[1]
print(f"{args.run}: first steering angle on the 200 accuracy states of seed 1; miss = |d - d*| / {span:.2f} rad")
for n in args.horizons:
    optima = ipopt_optima(plant, states, references, n, IpoptOptions.tight(), progress=False)["U"][:, :, 1]
    plans = batch_actions(controller, states, references, n)[:, :, 1]
    optimum, first = optima[:, 0], plans[:, 0]
    miss = np.abs(first - optimum) / span
    a, b = np.polyfit(optimum, first, 1)
    left = np.abs(first - (a * optimum + b)) / span
    at_bound = np.abs(optimum) > 0.99 * plant.u_high[1]
    size = np.abs(optimum)
    edges = np.quantile(size, [0, 1 / 3, 2 / 3, 1])
    bins = [np.mean(miss[(size >= lo) & (size <= hi)]) for lo, hi in zip(edges[:-1], edges[1:])]
    print(f"N = {n:2d}: mean miss {100 * miss.mean():.3f}%; fit d = {a:.4f} d* {b:+.5f} rad, miss left after it "
          f"{100 * left.mean():.3f}%; by |d*| terciles ({edges[1]:.3f}, {edges[2]:.3f} rad) "
          + " / ".join(f"{100 * m:.3f}" for m in bins) + f" %; at the bound: {at_bound.sum()} states"
          + (f" (miss {100 * miss[at_bound].mean():.3f}%)" if at_bound.any() else "")
          + f"; corr(d - d*, d*) {np.corrcoef(first - optimum, optimum)[0, 1]:+.2f}"
          + (f"; corr(first miss, second miss) {np.corrcoef(plans[:, 0] - optima[:, 0], plans[:, 1] - optima[:, 1])[0, 1]:+.2f}"
             if n > 1 else ""))
