"""Choose the training recipe of an ablation by the rule written into its job list before it ran.

    python scripts/select_recipe.py --runs /tmp/gpu_runs --jobs docs/data/gpu-job-lists/gpu_jobs_2026-12-16.txt --prefix abl-

Waits until every ablation run of the job list (names ``<prefix><variant>-s<seed>``) has finished
or was skipped, then scores each variant by the mean over its seeds of a score read from the last
line of its training log (an unfinished or non-finite run scores infinity): ``--score mean``,
``val_ratio`` (closed-loop J / IPOPT's J averaged over the validation paths and horizons);
``--score worst-long``, ``val_score``: the largest J / IPOPT's J over the validation paths at N >= 10
(short horizons left out: their closed loop moves by several percent under a 0.5% input
perturbation, docs/results.md). The lowest score wins, except that a
variant trained for more iterations than the cheapest variant wins only if it beats the best
cheapest-budget score by more than ``--budget-margin``. Writes ``recipe.json`` (scores, winner)
and ``recipe.args`` (the winner's ``--set FIELD=...`` arguments for each of ``--fields``) into ``--runs``.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import time
from pathlib import Path


def ablation_runs(jobs: Path, prefix: str) -> list[str]:
    names = [line.split()[1] for line in jobs.read_text().splitlines() if line.strip() and not line.startswith("#")]
    return [name for name in names if name.startswith(prefix)]


def finished(runs: Path, name: str) -> bool:
    return (runs / name / "train.txt").is_file() or (runs / f"{name}.skipped").is_file()


def run_score(run: Path, score: str = "mean") -> tuple[float, dict]:
    """``(score of the last log line, config)``; infinity if the run did not finish."""
    try:
        config = json.loads((run / "config.json").read_text())
        last = json.loads((run / "log.jsonl").read_text().splitlines()[-1])
    except (OSError, IndexError, ValueError):
        return math.inf, {}
    ratio = last.get("val_ratio" if score == "mean" else "val_score", math.inf)  # val_score: worst at N >= 10
    if last.get("stopped_early") or last.get("step") != config.get("steps") or not math.isfinite(ratio):
        return math.inf, config
    return ratio, config


def choose(scores: dict, steps: dict, margin: float) -> str:
    cheapest = min(steps.values())
    best_cheap = min((v for k, v in scores.items() if steps[k] == cheapest), default=math.inf)
    allowed = {k: v for k, v in scores.items() if steps[k] == cheapest or v < best_cheap - margin}
    return min(allowed, key=allowed.get)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, required=True)
    parser.add_argument("--jobs", type=Path, required=True)
    parser.add_argument("--prefix", default="abl-")
    parser.add_argument("--budget-margin", type=float, default=0.005)
    parser.add_argument("--timeout", type=float, default=1200.0, help="seconds to wait for the runs")
    parser.add_argument("--score", choices=("mean", "worst-long"), default="mean")
    parser.add_argument("--fields", default="task", help="comma-separated config fields the recipe carries")
    args = parser.parse_args()
    names = ablation_runs(args.jobs, args.prefix)
    started = time.time()
    while not all(finished(args.runs, n) for n in names) and time.time() - started < args.timeout:
        time.sleep(10)
    by_variant: dict[str, list] = {}
    for name in names:
        variant = re.sub(r"-s\d+$", "", name[len(args.prefix):])
        by_variant.setdefault(variant, []).append((name, *run_score(args.runs / name, args.score)))
    scores = {v: sum(r[1] for r in runs) / len(runs) for v, runs in by_variant.items()}
    steps = {v: max(r[2].get("steps", 0) for r in runs) for v, runs in by_variant.items()}
    winner = choose(scores, steps, args.budget_margin)
    config = next(r[2] for r in by_variant[winner] if r[2])
    recipe = {field: config[field] for field in args.fields.split(",")}
    report = {"score": args.score, "scores": scores, "steps": steps, "winner": winner, "recipe": recipe,
              "runs": {v: {r[0]: r[1] for r in runs} for v, runs in by_variant.items()}}
    (args.runs / "recipe.json").write_text(json.dumps(report, indent=1) + "\n")
    (args.runs / "recipe.args").write_text(
        " ".join(f"--set {k}={json.dumps(v, separators=(',', ':'))}" for k, v in recipe.items()) + "\n")
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
