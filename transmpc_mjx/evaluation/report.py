"""Writing study results: JSON and CSV for machines, Markdown tables and PNG figures for people.

Each ``write_*`` function takes a study's result, writes its files into a folder and returns its
Markdown section; :func:`write_report` joins the sections of ``python -m eval all``.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

from transmpc_mjx.evaluation import plots

CLOSED_LOOP_METRICS = ("dy", "dist", "J", "C")
METRIC_LABELS = {"dy": "dy [m]", "dist": "dist [m]", "J": "J", "C": "C"}
CLOSED_LOOP_LEGEND = ("Over steps 1..n of each run: dy = mean |py - ry| at the same time index [m]; dist = mean "
                      "distance from (px, py) to the path curve [m]; J = sum of the stage cost l(x_k+1, r_k+1, u_k) "
                      "(the MPC objective, unitless); C = its control-effort part; J / J_ipopt < 1 is a lower "
                      "cost than IPOPT's; — the controller does not serve that N. Definitions: "
                      "docs/problem.md#metrics.")
RATIO_FLOOR = 1e-9  # below this J_ipopt is round-off (e.g. a straight stretch tracked exactly): no ratio


def write_json(data, file: Path) -> Path:
    file = Path(file)
    file.parent.mkdir(parents=True, exist_ok=True)
    file.write_text(json.dumps(data, separators=(",", ":")))  # for programs: the Markdown beside it is for reading
    return file


def _fmt(value) -> str:
    return "—" if value is None else f"{value:.4g}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


# ------------------------------------------------------------------------------------- accuracy
def accuracy_markdown(accuracy: dict) -> str:
    """Per controller: first-action and whole-sequence error per input, and the cost gap, per N."""
    used = sorted({row["tolerance"] for row in accuracy["ipopt"].values() if "tolerance" in row})
    raised = f" (tolerance used: {', '.join(f'{t:g}' for t in used)})" if used and used != [accuracy.get("tolerance")] else ""
    sections = [f"## Open-loop accuracy against IPOPT\n\n{accuracy['n_states']} states (seed {accuracy['seed']}), "
                f"IPOPT {accuracy['options']}{raised}. Relative error |u - u*| / (u_max - u_min), mean / median / p95; "
                f"cost gap (V(U) - V(U*)) / V(U*)."]
    for name, per_n in accuracy["controllers"].items():
        if not per_n:
            continue
        inputs = list(next(iter(per_n.values()))["first_action"])
        header = ["N", *[f"first {j}" for j in inputs], *[f"sequence {j}" for j in inputs], "cost gap", "IPOPT fails"]
        spread = lambda s: f"{s['mean']:.3%} / {s['median']:.3%} / {s['p95']:.3%}"
        rows = [[str(n), *[spread(r["first_action"][j]) for j in inputs], *[spread(r["sequence"][j]) for j in inputs],
                 spread(r["cost_gap"]), str(r["ipopt_failures"])] for n, r in sorted(per_n.items())]
        sections.append(f"### {name}\n\n" + _table(header, rows))
    return "\n\n".join(sections)


def write_accuracy(accuracy: dict, out: Path) -> str:
    out = Path(out)
    write_json(accuracy, out / "accuracy.json")
    figures = []
    largest = max((max(per_n) for per_n in accuracy["controllers"].values() if per_n), default=None)
    if largest is not None:
        figures = [plots.plot_accuracy_sequence(accuracy, largest, out / "accuracy_sequence.png"),
                   plots.plot_accuracy_first_action(accuracy, out / "accuracy_first_action.png")]
    text = accuracy_markdown(accuracy) + "".join(f"\n\n![{f.stem}]({f.name})" for f in figures)
    (out / "accuracy.md").write_text(text + "\n")
    return text


# ----------------------------------------------------------------------------------- closed loop
def closed_loop_rows(metrics: dict) -> list[dict]:
    """One flat row per (controller, path, N)."""
    return [{"controller": c, "path": p, "N": n, **m}
            for c, per_path in metrics.items() for p, per_n in per_path.items() for n, m in sorted(per_n.items())]


def closed_loop_markdown(metrics: dict, reference: str = "ipopt") -> str:
    """The paper's Tables II/III: per path, rows (N, metric), a column per controller; with
    ``J / J_ipopt`` rows when IPOPT was run."""
    controllers = list(metrics)
    paths = list(next(iter(metrics.values()))) if metrics else []
    horizons = sorted({n for per_path in metrics.values() for per_n in per_path.values() for n in per_n}, reverse=True)
    sections = ["## Closed loop\n\n" + CLOSED_LOOP_LEGEND]
    for path in paths:
        get = lambda c, n, k: metrics[c][path].get(n, {}).get(k)
        rows = []
        for n in horizons:
            rows += [[str(n), METRIC_LABELS[k], *[_fmt(get(c, n, k)) for c in controllers]] for k in CLOSED_LOOP_METRICS]
            if reference in metrics and (get(reference, n, "J") or 0.0) > RATIO_FLOOR:
                rows.append([str(n), f"J / J_{reference}",
                             *[_fmt(None if get(c, n, "J") is None else get(c, n, "J") / get(reference, n, "J"))
                               for c in controllers]])
            failures = [get(c, n, "solver_failures") for c in controllers]
            if any(f for f in failures):
                rows.append([str(n), "solver failures", *[_fmt(f) if f is not None else "" for f in failures]])
        sections.append(f"### Path `{path}`\n\n" + _table(["N", "metric", *controllers], rows))
    return "\n\n".join(sections)


def write_closed_loop(plant, metrics: dict, trajectories: dict, out: Path) -> str:
    out = Path(out)
    write_json(metrics, out / "closed_loop.json")
    rows = closed_loop_rows(metrics)
    with (out / "closed_loop.csv").open("w", newline="") as fh:
        fields = list(dict.fromkeys(k for row in rows for k in row))
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    paths = list(next(iter(trajectories.values()))) if trajectories else []
    figures = [plots.plot_closed_loop(plant, {c: trajectories[c][p] for c in trajectories}, p,
                                      out / f"closed_loop_{p}.png") for p in paths]
    text = closed_loop_markdown(metrics) + "".join(f"\n\n![{f.stem}]({f.name})" for f in figures)
    (out / "closed_loop.md").write_text(text + "\n")
    return text


# ---------------------------------------------------------------------------------------- timing
def _call_conditions(timing: dict) -> str:
    """What ran before each timed call: a cache flush, a sleep, or nothing (warm caches)."""
    flush, idle = timing.get("flush_mb"), timing.get("idle_ms")
    if not (flush or idle):
        return "every call with warm caches. "
    return ((f"before every timed call a {flush:g} MB buffer was read (cold caches). " if flush else "")
            + (f"Each timed call followed {idle:g} ms of sleep (an idle core, as between control steps). "
               if idle else ""))


def timing_markdown(timing: dict) -> str:
    """Median time per sequence per N (wall and CPU) for IPOPT and each controller, the ratios,
    and the batch throughput."""
    names = list(timing["controllers"])
    both = lambda t: f"{1e3 * t['wall']:.3f} / {1e3 * t['cpu']:.3f}" + (  # noqa: E731
        f" (p99 {1e3 * t['wall_p99']:.3f})" if "wall_p99" in t else "")
    header = ["N", "IPOPT [ms]", *[f"{c} [ms]" for c in names], *[f"IPOPT / {c}" for c in names]]
    rows = [[str(n), both(timing["ipopt"][n]),
             *[both(timing["controllers"][c][n]) if n in timing["controllers"][c] else "—" for c in names],
             *[f"{timing['ratio'][c][n]['wall']:.1f}x / {timing['ratio'][c][n]['cpu']:.1f}x"
               if n in timing["ratio"][c] else "—" for c in names]]
            for n in timing["horizons"]]
    batches = sorted({b for per_b in timing["throughput"].values() for b in per_b})
    throughput = _table(["controller", *[f"batch {b}" for b in batches]],
                        [[c, *[f"{per_b[b]:.4g}" for b in batches]] for c, per_b in timing["throughput"].items()])
    first = timing.get("ipopt_first_in_block", {})
    first_solves = ("\n\nIPOPT's first solve of each block (after other work, no warm-up; left out of its median "
                    "above where the block had more), median wall time [ms]: "
                    + ", ".join(f"N = {n}: {1e3 * t['wall']:.3f}" for n, t in first.items()) + "." if first else "")
    blocks = (f" timed in blocks of {timing['block']} calls back to back, each N's and controller's in turn (each "
              f"policy block opened by {timing['block_warmup']} untimed calls; IPOPT replays its loop)"
              if "block" in timing else "")
    return (f"## Run time\n\nMedians of {timing['n_calls']} calls after the first {timing['n_warmup']} "
            f"(IPOPT's without the solves that open a block), "
            f"inputs from IPOPT's closed loop on `{timing['path']}` (IPOPT warm-started),{blocks}. IPOPT and the policies "
            f"(batch 1) in the same run on the CPU: {timing['machine']}; "
            + _call_conditions(timing)
            + f"Each cell is wall / CPU time (and the "
            f"99th percentile of the wall time): "
            f"for a single-threaded call the process CPU time is what it takes on an idle machine, the wall time "
            f"also counts other processes' use of the cores (a call on an ONNX Runtime thread pool, `2t` in its "
            f"name, runs on several cores: read its wall time).\n\n"
            + _table(header, rows) + first_solves + f"\n\nPolicy batch throughput at N = N_max (sequences/s) on "
            f"{timing['throughput_device']}:\n\n" + throughput)


def write_timing(timing: dict, out: Path) -> str:
    out = Path(out)
    write_json(timing, out / "timing.json")
    figure = plots.plot_timing(timing, out / "timing.png")
    text = timing_markdown(timing) + f"\n\n![{figure.stem}]({figure.name})"
    (out / "timing.md").write_text(text + "\n")
    return text


def write_report(sections: list[str], command: str, out: Path) -> Path:
    """``report.md``: the command that produced it and every study's section."""
    text = "# TransMPC evaluation report\n\nProduced by\n\n```\n" + command + "\n```\n\n" + "\n\n".join(sections)
    file = Path(out) / "report.md"
    file.write_text(text + "\n")
    return file
