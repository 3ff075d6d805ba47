"""Which difference between the MJX plant and the contact twin makes MJX-trained controllers worse there.

Drives the given controllers (no training) on four vehicle physics: the MJX plant as trained on,
the MJX plant with the front tyre's drag along the chassis (``steering_drag``: the component
-F_yf sin delta that the small-steering-angle law leaves out, while MuJoCo keeps the vy * w
coupling), the contact twin, and the contact twin whose drive torque also spins up the wheels
(``drive_spin_inertia``: it otherwise gains 2.7% less speed than commanded), and the contact twin
with steering servos three times as fast (``steering_bandwidth``: its wheels otherwise reach 55% of
a steering step in 20 ms). Prints each
controller's closed-loop J and its ratio to the first controller's (170 steps from the
reference start, as ``python -m eval closed-loop``).

    python scripts/contact_gap_factors.py REFERENCE_RUN RUN [RUN ...] --paths sine dlc --horizons 10 20
"""
from __future__ import annotations

import argparse
import functools

from transmpc_mjx.cli.eval import host_step, load_learned
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
from transmpc_mjx.plants import contact, mjx_robots, vehicle
from transmpc_mjx.plants.base import compose

PHYSICS = {
    "MJX (as trained on)": mjx_robots.vehicle_model,
    "MJX with the steering drag": functools.partial(mjx_robots.vehicle_model, steering_drag=True),
    "contact twin": contact.vehicle_model,
    "contact twin, drive torque for the wheels' spin too": functools.partial(contact.vehicle_model, drive_spin_inertia=True),
    "contact twin, steering servos 3x as fast": functools.partial(contact.vehicle_model, steering_bandwidth=3.0),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="the first is the reference of the ratios")
    parser.add_argument("--paths", nargs="+", default=["sine", "dlc"])
    parser.add_argument("--horizons", nargs="+", type=int, default=[10, 20])
    args = parser.parse_args()
    controllers = load_learned(args.runs)
    reference, *others = controllers
    print("| physics | path | N | J " + reference + " | " + " | ".join(f"J {name} (ratio)" for name in others) + " |")
    print("|" + " --- |" * (4 + len(others)))
    for label, build in PHYSICS.items():
        plant = compose(build(), vehicle.make_task())
        metrics, _ = run_closed_loop(plant, controllers, args.paths, args.horizons, step_fn=host_step(plant),
                                     progress=False)
        for path in args.paths:
            for n in args.horizons:
                base = metrics[reference][path][n]["J"]
                cells = " | ".join(f"{metrics[name][path][n]['J']:.4f} ({metrics[name][path][n]['J'] / base:.3f})"
                                   for name in others)
                print(f"| {label} | {path} | {n} | {base:.4f} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
