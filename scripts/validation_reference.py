"""IPOPT's closed-loop J on a plant's validation paths, the yardstick training logs against.

    python scripts/validation_reference.py --plant vehicle

Runs the benchmark protocol (start on the reference, 170 steps, IPOPT warm-started at every step
with the library's default options) on every validation path for N = 1..N_max and writes
``transmpc_mjx/data/validation_ipopt.json`` (other plants' entries are kept).
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform

os.environ.setdefault("OMP_NUM_THREADS", "1")

from transmpc_mjx.closed_loop import N_STEPS  # noqa: E402
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop  # noqa: E402
from transmpc_mjx.mpc import IpoptMPC, IpoptOptions  # noqa: E402
from transmpc_mjx.plants import get_plant  # noqa: E402
from transmpc_mjx.training.validation import IPOPT_FILE  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", default="vehicle")
    parser.add_argument("--n-max", type=int, default=20)
    args = parser.parse_args()
    plant = get_plant(args.plant)
    options = IpoptOptions()
    metrics, _ = run_closed_loop(plant, {"ipopt": IpoptMPC(plant, args.n_max, options)}, plant.validation_paths,
                                 list(range(1, args.n_max + 1)))
    runs = metrics["ipopt"]
    failures = sum(m["solver_failures"] for path in runs.values() for m in path.values())
    data = json.loads(IPOPT_FILE.read_text()) if IPOPT_FILE.is_file() else {}
    data[args.plant] = {
        "command": f"python scripts/validation_reference.py --plant {args.plant} --n-max {args.n_max}",
        "date": datetime.date.today().isoformat(), "machine": platform.processor() or platform.machine(),
        "n_steps": N_STEPS, "ipopt_options": options.__dict__, "solver_failures": failures,
        "J": {path: {str(n): m["J"] for n, m in by_n.items()} for path, by_n in runs.items()},
    }
    IPOPT_FILE.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {IPOPT_FILE} ({failures} solver failures)")
    for path, by_n in runs.items():
        print(path, " ".join(f"{n}:{m['J']:.3f}" for n, m in by_n.items()))


if __name__ == "__main__":
    main()
