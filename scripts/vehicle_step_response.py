"""The vehicle's three physics side by side on one open-loop input: where they part.

From 5 m/s straight ahead: ax = 1 m/s^2 for 1 s, then coasting, with a steering pulse of
0.05 rad from 1.5 to 2 s. Printed per plant (the Ge model, the MJX plant, the contact twin):
the speed gained while accelerating (as a share of the 1 m/s commanded), the speed change over
the turn and after it, the distance along x, and the peak yaw rate. A controller trained on one
of them learns that plant's answer to the same command; the parts where they differ are where
it can be wrong on another.

    python scripts/vehicle_step_response.py
"""
from __future__ import annotations

import jax
import numpy as np

from transmpc_mjx.cli.eval import named_plant, host_step
from transmpc_mjx.plants.vehicle import T

PLANTS = ("vehicle", "vehicle:mjx", "vehicle:contact")
START = np.array([0.0, 0.0, 0.0, 5.0, 0.0, 0.0])  # px, py, phi, vx, vy, w
STEPS, ACCELERATE, TURN = 30, range(0, 10), range(15, 20)


def inputs() -> np.ndarray:
    u = np.zeros((STEPS, 2))
    u[list(ACCELERATE), 0] = 1.0
    u[list(TURN), 1] = 0.05
    return u


def drive(name: str) -> np.ndarray:
    """Observed states (STEPS + 1, 6) of plant ``name`` under :func:`inputs`."""
    plant = named_plant(name)
    step = host_step(plant) or jax.jit(plant.step)
    x = plant.embed(START)
    states = [START]
    for u in inputs():
        x = step(x, u)
        states.append(np.asarray(plant.observe(x), float))
    return np.stack(states)


def main() -> None:
    print("| plant | speed gained / commanded (0-1 s) | vx change over the turn (1.5-2.5 s) [m/s] | "
          "px at 3 s [m] | py at 3 s [m] | peak yaw rate [rad/s] |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in PLANTS:
        x = drive(name)
        gained = (x[ACCELERATE.stop, 3] - x[0, 3]) / (inputs()[:, 0].sum() * T)
        turn = x[TURN.stop + 5, 3] - x[TURN.start, 3]
        print(f"| {name} | {gained:.4f} | {turn:+.4f} | {x[-1, 0]:.3f} | {x[-1, 1]:.3f} | {np.abs(x[:, 5]).max():.4f} |")


if __name__ == "__main__":
    main()
