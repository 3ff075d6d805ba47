"""The vehicle's closed-loop cost J split by term, and the signed lag along the path.

Where a controller's J differs from another's, this says which term carries the difference
(position along / across the path, heading, speed, vy, yaw rate, each input) and whether the car
trails or leads its reference. Same runs as ``python -m eval closed-loop`` (170 steps from the
reference start); each term is summed as J is, and a row whose terms do not add up to its J stops
the script (the split would no longer be the plant's cost).

    python scripts/closed_loop_terms.py RUN [RUN ...] [--ipopt] --plant vehicle:contact --paths sine dlc --horizons 10 20
"""
from __future__ import annotations

import argparse

import numpy as np

from transmpc_mjx.cli.eval import host_step, load_learned, resolve_plant
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
from transmpc_mjx.mpc import ipopt_for
from transmpc_mjx.plants import vehicle

TERMS = vehicle.COST_TERMS


def term_sums(trajectory) -> dict:
    """Each weighted term of the vehicle's stage cost summed over the run, and the mean lag [m]."""
    xs, us, refs = trajectory.states[1:], trajectory.actions, trajectory.reference[1:]
    terms = vehicle.stage_cost_terms(xs.T, refs.T, us.T)  # each a (steps,) array
    heading = refs[:, 2]
    along = (xs[:, 0] - refs[:, 0]) * np.cos(heading) + (xs[:, 1] - refs[:, 1]) * np.sin(heading)
    return {**{t: float(v.sum()) for t, v in zip(TERMS, terms)}, "lag": float(-along.mean())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--ipopt", action="store_true")
    parser.add_argument("--plant", default="vehicle")
    parser.add_argument("--paths", nargs="+", default=["sine", "dlc"])
    parser.add_argument("--horizons", nargs="+", type=int, default=[10, 20])
    args = parser.parse_args()
    controllers = load_learned(args.runs)
    plant, planner = resolve_plant(args.plant, controllers, contact_ok=True)  # as eval closed-loop does
    if plant.name != "vehicle":
        raise SystemExit(f"{args.plant}: the split knows the vehicle's cost terms only")
    if args.ipopt:
        controllers["ipopt"] = ipopt_for(planner, max(args.horizons))
    metrics, trajectories = run_closed_loop(plant, controllers, args.paths, args.horizons, step_fn=host_step(plant),
                                            progress=False)
    print("| controller | path | N | J | " + " | ".join(TERMS) + " | mean lag [m] |")
    print("|" + " --- |" * (len(TERMS) + 5))
    for name, by_path in trajectories.items():
        for path, by_n in by_path.items():
            for n, trajectory in sorted(by_n.items()):
                terms, total = term_sums(trajectory), metrics[name][path][n]["J"]
                # 1e-5: the learned controllers' actions are float32 (rounding moves the sum by ~1e-6);
                # a term left out or reweighted moves it by orders of magnitude more
                if abs(sum(terms[t] for t in TERMS) - total) > 1e-5 * max(1.0, total):
                    raise SystemExit(f"{name} {path} N={n}: the terms do not add up to J ({sum(terms[t] for t in TERMS)} against {total}): the vehicle's cost changed")
                cells = " | ".join(f"{terms[t]:.4f}" for t in TERMS)
                print(f"| {name} | {path} | {n} | {metrics[name][path][n]['J']:.4f} | {cells} | {terms['lag']:+.4f} |")


if __name__ == "__main__":
    main()
