"""Experiments on what the vehicle policy sees: do other features close the closed-loop gap?

- ``fine``: the default features scale errors for the large recoveries of the training resets
  (1 unit ~ 2 m lateral), so the 1-3 cm errors of closed-loop tracking are ~1% of an input unit;
  this adds three saturating channels per reference token (tanh of lateral error / 0.2 m,
  heading error / 0.05 rad, speed error / 0.2 m/s).
- ``heading``: the vehicle's stage cost weighs x and y position errors differently (0.2 against 0.3),
  so it is not invariant to rotating the world, and the optimal action depends on the world
  heading, which the vehicle-frame features hide; this adds cos 2phi and sin 2phi (the weights'
  anisotropy has period pi) to the state token.
Each trains the ``default`` preset as the plant ``vehicle-<variant>`` and prints the closed-loop
summary. Usage: python benchmarks/feature_scale_experiment.py fine|heading OUT_DIR [--steps N]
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


def heading_features(x, reference):
    state_features, reference_features = vehicle.features(x, reference)
    orientation = jnp.stack([jnp.cos(2 * x[2]), jnp.sin(2 * x[2])])
    return jnp.concatenate([state_features, orientation]), reference_features


VARIANTS = {"fine": fine_features, "heading": heading_features}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("variant", choices=sorted(VARIANTS))
    parser.add_argument("out")
    parser.add_argument("--steps", type=int, default=6000)
    args = parser.parse_args()
    name = f"vehicle-{args.variant}"
    register_plant(name, "analytic",
                   lambda: dataclasses.replace(vehicle.make_vehicle(), name=name, features=VARIANTS[args.variant]))
    result = train(preset_config("default", plant=name, steps=args.steps), args.out)
    print("\n".join(closed_loop_summary(result.policy, result.params)))


if __name__ == "__main__":
    main()
