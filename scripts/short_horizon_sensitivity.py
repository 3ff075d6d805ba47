"""How much does the closed-loop J move under a small input error, horizon by horizon?

IPOPT's closed loop on the benchmark paths with its applied action perturbed by white noise of a
given share of the input range, several seeds; printed as J / J of the unperturbed loop.

    python scripts/short_horizon_sensitivity.py --shares 0.005 0.015 --seeds 6
"""
from __future__ import annotations

import argparse

import numpy as np

from transmpc_mjx.closed_loop import N_STEPS, simulate_controller, tracking_metrics
from transmpc_mjx.mpc import IpoptMPC
from transmpc_mjx.plants import get_plant
from transmpc_mjx.references import resolve_path


class Perturbed:
    """IPOPT whose first action is moved by N(0, (share * range)^2) per input, clipped to the box."""

    def __init__(self, mpc: IpoptMPC, share: float, seed: int):
        self.mpc, self.share, self.rng = mpc, share, np.random.default_rng(seed)
        self.span = np.asarray(mpc.plant.u_high) - np.asarray(mpc.plant.u_low)

    def __call__(self, state, reference):
        actions = np.array(self.mpc(state, reference), float)
        noise = self.rng.normal(0.0, self.share, len(self.span)) * self.span
        actions[0] = np.clip(actions[0] + noise, self.mpc.plant.u_low, self.mpc.plant.u_high)
        return actions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shares", type=float, nargs="+", default=[0.005, 0.015])
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--horizons", type=int, nargs="+", default=[5, 10, 20])
    args = parser.parse_args()
    plant = get_plant("vehicle", "analytic")
    n_rows = N_STEPS + 22
    for name in ("sine", "dlc"):
        path = resolve_path(name, n_rows, plant.dt)
        table = plant.reference_from_path(path, n_rows)
        for horizon in args.horizons:
            mpc = IpoptMPC(plant, 20)
            cost = lambda controller: tracking_metrics(  # noqa: E731
                plant, simulate_controller(plant, controller, table, horizon, N_STEPS), path.curve)["J"]
            mpc.reset()
            base = cost(mpc)
            for share in args.shares:
                ratios = []
                for seed in range(args.seeds):
                    mpc.reset()
                    ratios.append(cost(Perturbed(mpc, share, seed)) / base)
                print(f"{name} N={horizon} noise {100 * share:.1f}% of the range: J/J_IPOPT "
                      f"min {min(ratios):.3f} median {np.median(ratios):.3f} max {max(ratios):.3f}", flush=True)


if __name__ == "__main__":
    main()
