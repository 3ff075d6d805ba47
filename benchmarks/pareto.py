"""Size/accuracy Pareto front: CPU batch-1 latency at one horizon against closed-loop J / J_IPOPT,
one point per run folder (TransMPC at several sizes, baselines), IPOPT in the same run.

For the horizon N (default 20): IPOPT drives the plant along the sine path, warm-started as in
deployment, and its calls are timed; each learned controller is timed (the user's call, median
and 99th percentile) on exactly those inputs, in process (JAX) and exported to ONNX Runtime. Closed-loop J on each path (default sine and dlc) comes from
``transmpc_mjx.evaluation.closed_loop_study.run_closed_loop`` with every controller and IPOPT in
one study. The front is the set of runs no other run beats in both latency (the faster of the two
backends) and mean J / J_IPOPT.

    python benchmarks/pareto.py RUN [RUN ...] [--png docs/img/pareto.png]
"""
from __future__ import annotations

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import json  # noqa: E402
from pathlib import Path  # noqa: E402

import _common as c  # noqa: E402
import numpy as np  # noqa: E402
from cpu_latency import ipopt_warm, timed  # noqa: E402


def describe(path: Path, controller) -> dict:
    """Policy name, sizes and parameter count of a run folder."""
    from transmpc_mjx.policies import count_parameters

    member = controller.at(max(controller.horizons)) if hasattr(controller, "horizons") else controller
    config = json.loads((path / "config.json").read_text()) if (path / "config.json").is_file() else {}
    return {"policy": member.policy.name, "model": config.get("model"), "dynamics": config.get("dynamics"),
            "parameters": count_parameters(member.params)}


def front(points: list[dict]) -> list[str]:
    """Names of the points not dominated in (latency, J ratio): lower is better in both."""
    names = []
    for p in points:
        if not any(q is not p and q["latency_us"] <= p["latency_us"] and q["J_ratio"] <= p["J_ratio"]
                   and (q["latency_us"] < p["latency_us"] or q["J_ratio"] < p["J_ratio"]) for q in points):
            names.append(p["name"])
    return names


def plot(points: list[dict], ipopt: dict, horizon: int, out: Path, title: str) -> None:
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from transmpc_mjx.evaluation.plots import save_figure

    fig, ax = plt.subplots(figsize=(7, 4.5))
    on_front = set(front(points))
    for p in points:
        ax.scatter(p["jax_us"], p["J_ratio"], s=40, color="C0" if p["name"] in on_front else "C7", zorder=3)
        ax.scatter(p["onnx_us"], p["J_ratio"], s=40, marker="D", facecolors="none",
                   edgecolors="C0" if p["name"] in on_front else "C7", zorder=3)
        ax.plot([p["jax_us"], p["onnx_us"]], [p["J_ratio"]] * 2, color="C7", lw=0.8, zorder=2)
        ax.annotate(f"{p['name']}\n({p['parameters']:,} params)", (p["latency_us"], p["J_ratio"]), fontsize=7,
                    xytext=(4, 4), textcoords="offset points")
    ax.scatter(ipopt["latency_us"], 1.0, marker="*", s=120, color="C3", zorder=3)
    ax.annotate("IPOPT", (ipopt["latency_us"], 1.0), fontsize=8, xytext=(4, -10), textcoords="offset points")
    ax.axvline(ipopt["latency_us"] / 30, color="C2", ls="--", lw=1, label="30x faster than IPOPT")
    ax.axhline(1.02, color="C1", ls=":", lw=1, label="J within 2% of IPOPT")
    ax.scatter([], [], s=40, color="C7", label="JAX (in process)")
    ax.scatter([], [], s=40, marker="D", facecolors="none", edgecolors="C7", label="ONNX Runtime")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.yaxis.set_minor_formatter(matplotlib.ticker.ScalarFormatter())
    ax.margins(x=0.2, y=0.15)
    ax.set_xlabel(f"CPU latency per control sequence at batch 1, N = {horizon} (us)")
    ax.set_ylabel("closed-loop J / J_IPOPT (mean over paths)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="best")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, out, dpi=130)
    plt.close(fig)
    print(f"wrote {out}")


def main() -> None:
    p = c.parser("pareto", __doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path, help="run folders of learned controllers")
    p.add_argument("--horizon", type=int, default=20)
    p.add_argument("--paths", nargs="+", default=["sine", "dlc"])
    p.add_argument("--steps", type=int, default=170, help="closed-loop steps (default: 170, docs/problem.md#metrics)")
    p.add_argument("--repeats", type=int, default=300, help="timed calls per learned controller")
    p.add_argument("--ipopt-calls", type=int, default=60, help="timed IPOPT calls (closed loop on sine)")
    p.add_argument("--png", type=Path, help="write the plot here (e.g. docs/img/pareto.png)")
    c.add_cpu_options(p)
    args = c.parse(p, {"steps": 40, "repeats": 30, "ipopt_calls": 8})
    c.apply_cpu_options(args)
    from transmpc_mjx import load_controller
    from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
    from transmpc_mjx.mpc import IpoptMPC

    controllers, info = {}, {}
    for path in args.runs:
        controller = load_controller(path)
        if not controller.serves(args.horizon):
            raise SystemExit(f"{path}: does not serve N = {args.horizon}")
        if controller.name in controllers:
            raise SystemExit(f"two runs are named {controller.name!r}: rename one folder")
        controllers[controller.name], info[controller.name] = controller, {"run": str(path), **describe(path, controller)}
    plant = next(iter(controllers.values())).plant
    load = os.getloadavg()
    stats, inputs, failures = ipopt_warm(plant, args.horizon, args.ipopt_calls)
    ipopt = {"latency_us": stats["median_us"], "p99_us": stats["p99_us"], "timing_failures": failures}
    from transmpc_mjx.deploy.runtime import onnx_controller

    for name, controller in controllers.items():
        for backend, ctrl in (("jax", controller), ("onnx", onnx_controller(controller))):
            backend_stats = timed(ctrl, inputs, args.repeats)
            info[name][f"{backend}_us"], info[name][f"{backend}_p99_us"] = backend_stats["median_us"], backend_stats["p99_us"]
        info[name]["latency_us"] = min(info[name]["jax_us"], info[name]["onnx_us"])
        print(f"{name}: JAX {info[name]['jax_us']:.0f} us, ONNX Runtime {info[name]['onnx_us']:.0f} us "
              f"(IPOPT {ipopt['latency_us']:.0f} us)", flush=True)
    metrics, _ = run_closed_loop(plant, {**controllers, "ipopt": IpoptMPC(plant, args.horizon)}, args.paths,
                                 [args.horizon], n_steps=args.steps)
    ipopt["J"] = {path: metrics["ipopt"][path][args.horizon]["J"] for path in metrics["ipopt"]}
    ipopt["solver_failures"] = {path: metrics["ipopt"][path][args.horizon].get("solver_failures")
                                for path in metrics["ipopt"]}
    points = []
    for name in controllers:
        m = {path: metrics[name][path][args.horizon] for path in metrics[name]}
        row = info[name]
        row.update(name=name, J={k: v["J"] for k, v in m.items()}, dy={k: v["dy"] for k, v in m.items()},
                   J_ratio_per_path={k: v["J"] / ipopt["J"][k] for k, v in m.items()},
                   speedup_vs_ipopt=ipopt["latency_us"] / row["latency_us"],
                   onnx_speedup_vs_ipopt=ipopt["latency_us"] / row["onnx_us"])
        row["J_ratio"] = float(np.mean(list(row["J_ratio_per_path"].values())))
        points.append(row)
    on_front = front(points)
    for row in points:
        row["on_front"] = row["name"] in on_front
    c.print_table(points, ["name", "policy", "parameters", "jax_us", "onnx_us", "onnx_p99_us", "onnx_speedup_vs_ipopt",
                           "J_ratio", "on_front"])
    print(f"IPOPT: {ipopt['latency_us']:.0f} us, J {ipopt['J']}; load average at start {load}")
    if args.png:
        env = c.environment()
        mode = ", ".join(m for m, on in (("sync dispatch", args.sync_dispatch), ("one thread", args.one_thread)) if on)
        plot(points, ipopt, args.horizon, args.png,
             f"{env['cpu']} ({env['cpu_count']} cores), jax {env['jax_version']}{', ' + mode if mode else ''}, "
             f"{env['date_utc'][:10]}; paths {', '.join(args.paths)}, {args.steps} steps")
    c.write_json(args.out, args, {"horizon": args.horizon, "paths": args.paths, "steps": args.steps,
                                  "load_average_at_start": load, "ipopt": ipopt, "runs": points})


if __name__ == "__main__":
    main()
