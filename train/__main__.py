"""python -m train: train an explicit MPC policy and write a run folder.

The library does the work (transmpc_mjx.training.train); this file parses, draws the progress
bar and prints a closed-loop summary.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DYNAMICS = ("analytic", "mjx")


def parse_args(argv=None) -> argparse.Namespace:
    from transmpc_mjx.training import PRESETS

    parser = argparse.ArgumentParser(prog="python -m train", description=__doc__.splitlines()[0])
    parser.add_argument("--dynamics", choices=DYNAMICS, default="analytic",
                        help="model to back-propagate the MPC cost through")
    parser.add_argument("--plant", default="vehicle", help="registered plant name, or a plant spec .toml")
    parser.add_argument("--policy", default="transmpc", help="policy architecture")
    parser.add_argument("--preset", default="default", choices=sorted(PRESETS),
                        help="default: 2-core CPU in about 6 min; paper: paper scale for a GPU; tiny: smoke test")
    parser.add_argument("--steps", type=int, help="learning iterations (overrides the preset)")
    parser.add_argument("--seed", type=int, help="random seed (overrides the preset)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=JSON",
                        help="override any config value, e.g. --set batch_size=512 --set 'model={\"d_embed\":128}'")
    parser.add_argument("--out", type=Path, help="run folder (default runs/<plant>-<policy>-<preset>)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    parser.add_argument("--time-limit", type=float, metavar="SECONDS",
                        help="stop (checkpointed, resumable) after the chunk that ends past this time")
    parser.add_argument("--no-summary", action="store_true", help="skip the closed-loop summary at the end")
    return parser.parse_args(argv)


def make_config(args):
    from transmpc_mjx.training import preset_config

    overrides = {"plant": args.plant, "policy": args.policy, "dynamics": args.dynamics,
                 "steps": args.steps, "seed": args.seed}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            overrides[key] = json.loads(value)
        except json.JSONDecodeError:
            overrides[key] = value
    base = preset_config(args.preset)
    steps = overrides["steps"] or base.steps
    chunk = overrides.get("chunk", base.chunk)
    if steps % chunk and "chunk" not in overrides:  # --steps alone: fit the chunk to it
        overrides["chunk"] = _largest_divisor(steps, chunk)
        overrides.setdefault("checkpoint_every", steps)
    return preset_config(args.preset, **overrides)


def _largest_divisor(n: int, at_most: int) -> int:
    return max(d for d in range(1, at_most + 1) if n % d == 0)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        from tqdm import tqdm

        from transmpc_mjx import plants, policies
        from transmpc_mjx.evaluation.summary import closed_loop_summary
        from transmpc_mjx.training import train

        config = make_config(args)
        policies.make_policy(config.policy, plants.get_plant(config.plant, config.dynamics), config.n_max,
                             **config.model)
        plant_name = Path(config.plant).stem
        backend = "-mjx" if config.dynamics == "mjx" else ""
        out = args.out or Path("runs") / f"{plant_name}{backend}-{config.policy}-{config.preset}"
        with tqdm(total=config.steps, desc=f"training {plant_name} ({config.dynamics})", unit="it") as bar:
            def progress(record):
                bar.n = record["step"]
                bar.set_postfix(cost=f"{record['loss']:.4g}", eval_cost_per_step=f"{record['eval_cost_per_step']:.4g}",
                                skipped=int(record["skipped"]))
                bar.refresh()
            result = train(config, out, resume=args.resume, callback=progress, time_limit=args.time_limit)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"checkpoint: {out}  (load with transmpc_mjx.load_controller({str(out)!r}))")
    if result.metrics and result.metrics[-1].get("stopped_early"):
        print(f"stopped early by --time-limit at iteration {result.metrics[-1]['step']} of {config.steps}; "
              f"--resume continues it")
    if len(result.metrics) > 1:
        first, last = result.metrics[0], result.metrics[-1]
        print(f"held-out cost per step: {first['eval_cost_per_step']:.4f} -> {last['eval_cost_per_step']:.4f}; "
              f"training cost (mean V, last chunk): {last['loss']:.4f}")
    if not args.no_summary:
        for line in closed_loop_summary(result.policy, result.params):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
