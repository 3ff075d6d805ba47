"""How much V does a first-action error cost, once the rest of the sequence re-optimises?

At IPOPT's optima of the open-loop accuracy states (cached by ``python -m eval accuracy``), the
reduced curvature of V in each first-action input (the Schur complement of the JAX Hessian in
float64) gives the relative increase of V for an error of 1% of the input range. The Hessian's
eigenvalue range (its condition number) says whether V is ill-conditioned in the actions, i.e.
whether a second-order (Newton-preconditioned) objective could speed up learning the optimum,
in the inputs' own units and with each input in units of half its range (the policy's output scale).

    python scripts/first_action_flatness.py --horizons 1 5 20
"""
from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from transmpc_mjx.cost import rollout_cost  # noqa: E402
from transmpc_mjx.evaluation.accuracy import accuracy_set, ipopt_optima  # noqa: E402
from transmpc_mjx.mpc import IpoptOptions  # noqa: E402
from transmpc_mjx.plants import get_plant  # noqa: E402


def reduced_curvature(hessian: np.ndarray, index: int) -> float:
    """d^2 V / d u_index^2 with every other action at its optimum for that u_index."""
    rest = [k for k in range(len(hessian)) if k != index]
    coupling = hessian[index, rest]
    return float(hessian[index, index] - coupling @ np.linalg.solve(hessian[np.ix_(rest, rest)], coupling))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizons", type=int, nargs="+", default=[1, 5, 20])
    parser.add_argument("--every", type=int, default=10, help="use every k-th of the 200 states")
    args = parser.parse_args()
    plant = get_plant("vehicle", "analytic")
    states, references = accuracy_set(plant, 200, 0, 20)
    span = np.asarray(plant.u_high) - np.asarray(plant.u_low)
    for horizon in args.horizons:
        optima = ipopt_optima(plant, states, references, horizon, IpoptOptions.tight(), progress=False)
        increases, eigenvalues, scaled_conditions = [], [], []
        half = np.tile(0.5 * span, horizon)  # each input in units of half its range: the policy's tanh scale
        for i in range(0, len(states), args.every):
            first = optima["U"][i, 0]
            if np.any(np.abs(first) > np.asarray(plant.u_high) - 1e-3):
                continue  # a first action on the box: the curvature is not the local cost of an error
            cost = lambda u, i=i: rollout_cost(plant, jnp.asarray(states[i]), u.reshape(horizon, -1),  # noqa: E731
                                               jnp.asarray(references[i, :horizon]), horizon)[0]
            u = jnp.asarray(optima["U"][i].reshape(-1))
            hessian, value = np.asarray(jax.hessian(cost)(u)), float(cost(u))
            eigenvalues.append(np.linalg.eigvalsh(hessian)[[0, -1]])
            scaled = np.linalg.eigvalsh(half[:, None] * hessian * half)
            scaled_conditions.append(scaled[-1] / scaled[0])
            increases.append([0.5 * reduced_curvature(hessian, j) * (0.01 * span[j]) ** 2 / value
                              for j in range(plant.n_u)])
        median = np.median(increases, axis=0)
        print(f"N={horizon}: relative V increase from a 1% first-action error, median over {len(increases)} "
              "states: " + ", ".join(f"{name} {m:.2e}" for name, m in zip(plant.input_names, median)))
        low, high = np.median(eigenvalues, axis=0)
        condition = [hi / lo for lo, hi in eigenvalues]
        print(f"      Hessian eigenvalues (median): smallest {low:.3g}, largest {high:.3g}; condition number "
              f"median {np.median(condition):.0f}, largest {np.max(condition):.0f}; with inputs in half-ranges "
              f"median {np.median(scaled_conditions):.0f}, largest {np.max(scaled_conditions):.0f}")


if __name__ == "__main__":
    main()
