"""How much slower a deployed controller's call is when its caches are cold.

A controller in a robot runs once per control period among other software; back-to-back calls
(the warm case every other latency table measures) keep its weights and the runtime's code in
the core's caches. This times one call at N = N_max (medians of 280 calls) back to back, after
reading buffers of 0.25-64 MB, after 2 ms of Python work, after a 2 ms sleep, after a jitted
vehicle step and after a warm-started IPOPT solve of the same problem; with ONNX Runtime, an
empty session (one Identity node) beside it under the same cases, the runtime's own share.

    python benchmarks/cold_cache_latency.py runs/export-d48x2 [--backend onnxruntime]
"""
from __future__ import annotations

import argparse
import time

import _common as c
import jax
import numpy as np

from transmpc_mjx.controller import load_controller
from transmpc_mjx.evaluation.timing import before_each_call, stats, timed_call
from transmpc_mjx.mpc import IpoptMPC
from transmpc_mjx.plants.vehicle import make_vehicle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("controller", help="an export or run folder of the vehicle")
    parser.add_argument("--backend", default="onnxruntime")
    args = parser.parse_args()
    controller = load_controller(args.controller, backend=args.backend)
    n = controller.n_max
    state = np.array([0.0, 0.0, 0.0, 5.0, 0.0, 0.0])
    reference = np.stack([0.5 * np.arange(1, n + 1), np.zeros(n), np.zeros(n), np.full(n, 5.0)], axis=1)
    plant = make_vehicle()
    step, s0, u = jax.jit(plant.step), plant.embed(state), np.zeros(2)
    mpc = IpoptMPC(plant, n)
    cases = {"back to back": None}
    cases.update({f"after reading {mb} MB": before_each_call(mb) for mb in (0.25, 1, 4, 16, 64)})
    cases["after 2 ms of Python"] = lambda: sum(range(40000))
    cases["after a 2 ms sleep"] = lambda: time.sleep(0.002)
    cases["after a jitted vehicle step"] = lambda: np.asarray(step(s0, u))
    cases["after an IPOPT solve"] = lambda: mpc(state, reference)
    runtime_alone = empty_session() if args.backend == "onnxruntime" else None
    print(f"{controller.name}, N = {n}, median µs per call"
          + ("; beside it an empty ONNX Runtime session (one Identity node): the runtime's own share" if runtime_alone else ""))
    for name, between in cases.items():
        calls = 120 if "IPOPT" in name else 300
        times = [timed_call(controller, state, reference, between)[1] for _ in range(calls)]
        row = f"  {name:30s} {stats(times[20:])['wall'] * 1e6:7.1f}"
        if runtime_alone is not None:
            empty = [timed_call(runtime_alone, state, None, between)[1] for _ in range(calls)]
            row += f"   empty session {stats(empty[20:])['wall'] * 1e6:7.1f}"
        print(row)


def empty_session():
    """A callable like a controller that runs a one-node ONNX Runtime session on the state."""
    from transmpc_mjx.deploy.transmpc_onnx import session_options

    session = c.identity_session([6], session_options(1))
    return lambda state, reference: session.run(["y"], {"x": np.asarray(state, np.float32)})


if __name__ == "__main__":
    main()
