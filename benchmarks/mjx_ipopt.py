"""Online MPC on the MJX vehicle: IPOPT on the MJX model itself against the analytic IPOPT.

Three closed loops per path and horizon, each 170 steps (docs/problem.md#metrics):

* ``mjx-ipopt on mjx``: :class:`~transmpc_mjx.mpc.mjx_ipopt.MjxIpoptMPC` planning on the MJX
  vehicle and driving it (the online-MPC yardstick of a physics-only plant);
* ``ipopt on analytic``: the analytic :class:`~transmpc_mjx.mpc.IpoptMPC` planning on Ge's model
  and driving it (the yardstick of docs/results.md);
* ``ipopt plans on mjx``: the analytic IPOPT's plans applied to the MJX vehicle (its model error).

J is the closed-loop cost on the plant that was driven; solve times are per closed-loop step
(median, p99). Everything runs in float64 (the MJX plant is built under ``jax.enable_x64``), both
solvers with IPOPT's tolerance 1e-8 and the warm start of the previous plan. CPU only:

    python benchmarks/mjx_ipopt.py [--horizons 10 20] [--paths sine dlc] [--steps 170] [--out FILE.json]
"""
from __future__ import annotations

import time

import _common as c
import jax
import numpy as np

from transmpc_mjx.closed_loop import tracking_metrics
from transmpc_mjx.evaluation.closed_loop_study import run_one
from transmpc_mjx.mpc import IpoptMPC, IpoptOptions, ipopt_for
from transmpc_mjx.plants import get_plant
from transmpc_mjx.references import resolve_path

LOOPS = ("mjx-ipopt on mjx", "ipopt on analytic", "ipopt plans on mjx")


def closed_loops(paths, horizons, n_steps: int) -> list[dict]:
    """One row per loop, path and horizon: tracking metrics, solve times, failures, wall time."""
    mjx, analytic = get_plant("vehicle", "mjx"), get_plant("vehicle")
    options = IpoptOptions(strict=False)
    loops = {"mjx-ipopt on mjx": (mjx, ipopt_for(mjx, max(horizons), options)),
             "ipopt on analytic": (analytic, IpoptMPC(analytic, max(horizons), options)),
             "ipopt plans on mjx": (mjx, IpoptMPC(analytic, max(horizons), options))}
    n_rows = n_steps + max(horizons) + 1
    rows = []
    for spec in paths:
        path = resolve_path(spec, n_rows, analytic.dt)
        table = analytic.reference_from_path(path, n_rows)
        for horizon in horizons:
            for name in LOOPS:
                plant, controller = loops[name]
                start = time.perf_counter()
                trajectory, _ = run_one(plant, controller, table, horizon, n_steps)
                times = np.asarray(controller.solve_times)
                rows.append({"loop": name, "path": path.name, "N": horizon,
                             **tracking_metrics(plant, trajectory, path.curve),
                             "solve_median_ms": 1e3 * float(np.median(times)),
                             "solve_p99_ms": 1e3 * float(np.percentile(times, 99)),
                             "solver_failures": controller.n_failures, "wall_s": time.perf_counter() - start})
                c.print_table(rows[-1:], COLUMNS)
    return rows


COLUMNS = ["loop", "path", "N", "J", "dy", "dist", "C", "solve_median_ms", "solve_p99_ms", "solver_failures", "wall_s"]


def markdown(rows: list[dict], environment: dict) -> str:
    """The table of results with J relative to the analytic IPOPT on its own model."""
    reference = {(r["path"], r["N"]): r["J"] for r in rows if r["loop"] == "ipopt on analytic"}
    lines = [f"Closed loop of the vehicle, {environment['date_utc']}, {environment['cpu']} "
             f"({environment['cpu_count']} cores, load {', '.join(f'{x:.1f}' for x in environment['load_average'])} "
             f"at the end), commit {environment['git_commit']}: `{environment['command']}`", "",
             "| path | N | loop | J | J / J(ipopt on analytic) | dy | dist | C | solve median (ms) | solve p99 (ms) | failures |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['path']} | {r['N']} | {r['loop']} | {r['J']:.4g} | {r['J'] / reference[r['path'], r['N']]:.4f} "
                     f"| {r['dy']:.4g} | {r['dist']:.4g} | {r['C']:.4g} | {r['solve_median_ms']:.3g} "
                     f"| {r['solve_p99_ms']:.3g} | {r['solver_failures']} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    p = c.parser("mjx_ipopt", __doc__.splitlines()[0])
    p.add_argument("--horizons", type=int, nargs="+", default=[10, 20])
    p.add_argument("--paths", nargs="+", default=["sine", "dlc"])
    p.add_argument("--steps", type=int, default=170)
    args = c.parse(p, {"horizons": [5], "paths": ["sine"], "steps": 10})
    with jax.enable_x64(True):
        rows = closed_loops(args.paths, args.horizons, args.steps)
    c.write_json(args.out, args, rows)
    args.out.with_suffix(".md").write_text(markdown(rows, c.environment()))
    print(f"wrote {args.out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
