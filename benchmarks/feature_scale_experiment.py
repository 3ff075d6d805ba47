"""Experiment: does a fine-scale copy of the vehicle's error features close the closed-loop gap?

The default features scale errors for the large recoveries of the training resets (1 unit ~ 2 m
lateral), so the 1-3 cm errors of closed-loop tracking are ~1% of an input unit. This trains the
`default` preset with three extra saturating channels (tanh of lateral error / 0.2 m, heading
error / 0.05 rad, speed error / 0.2 m/s) on every reference token, registered as the plant
`vehicle-fine`, and prints the closed-loop summary against the same seed's baseline.
Usage: python benchmarks/feature_scale_experiment.py OUT_DIR [--steps N]
"""
from __future__ import annotations

import argparse
import dataclasses

import jax.numpy as jnp

from transmpc_mjx.evaluation.summary import closed_loop_summary
from transmpc_mjx.plants import register_plant, vehicle
from transmpc_mjx.training import preset_config, train


def fine_features(x, reference):
    state_features, reference_features = vehicle.features(x, reference)
    px, py, phi, vx = x[0], x[1], x[2], x[3]
    left = -jnp.sin(phi) * (reference[:, 0] - px) + jnp.cos(phi) * (reference[:, 1] - py)
    fine = jnp.stack([jnp.tanh(left / 0.2), jnp.tanh((reference[:, 2] - phi) / 0.05),
                      jnp.tanh((reference[:, 3] - vx) / 0.2)], axis=1)
    return state_features, jnp.concatenate([reference_features, fine], axis=1)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("out")
    parser.add_argument("--steps", type=int, default=6000)
    args = parser.parse_args()
    register_plant("vehicle-fine", "analytic",
                   lambda: dataclasses.replace(vehicle.make_vehicle(), name="vehicle-fine", features=fine_features))
    result = train(preset_config("default", plant="vehicle-fine", steps=args.steps), args.out)
    print("\n".join(closed_loop_summary(result.policy, result.params)))


if __name__ == "__main__":
    main()
