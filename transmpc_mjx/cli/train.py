"""transmpc-train (python -m train in a checkout): train an explicit MPC policy and write a run folder.

The library does the work (transmpc_mjx.training.train); this file parses, draws the progress
bar and prints a closed-loop summary.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

DYNAMICS = ("analytic", "mjx")


def parse_args(argv=None, prog: str = "transmpc-train") -> argparse.Namespace:
    from transmpc_mjx.training import PRESETS

    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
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
    parser.add_argument("--horizons", type=int, nargs="+", metavar="N",
                        help="fixed-horizon policies (mlp): train one network per N into OUT/N<n>/")
    parser.add_argument("--no-summary", action="store_true", help="skip the closed-loop summary at the end")
    return parser.parse_args(argv)


def make_config(args):
    from transmpc_mjx.training import parse_overrides, preset_config

    overrides = {"plant": args.plant, "policy": args.policy, "dynamics": args.dynamics,
                 "steps": args.steps, "seed": args.seed, **parse_overrides(args.set)}
    base = preset_config(args.preset)
    steps = overrides["steps"] or base.steps
    chunk = overrides.get("chunk", base.chunk)
    if steps % chunk and "chunk" not in overrides:  # --steps alone: fit the chunk to it
        overrides["chunk"] = _largest_divisor(steps, chunk)
        overrides.setdefault("checkpoint_every", steps)
    return preset_config(args.preset, **overrides)


def _largest_divisor(n: int, at_most: int) -> int:
    return max(d for d in range(1, at_most + 1) if n % d == 0)


def progress_bar(config, label: str):
    """A tqdm bar fed by the training callback (closes itself at the run's last chunk)."""
    from tqdm import tqdm

    bar = tqdm(total=config.steps, desc=label, unit="it")

    def update(record):
        bar.n = record["step"]
        bar.set_postfix(cost=f"{record['loss']:.4g}", eval_cost_per_step=f"{record['eval_cost_per_step']:.4g}",
                        skipped=int(record["skipped"]))
        bar.refresh()
        if record["step"] >= config.steps or record.get("stopped_early"):
            bar.close()
    return update


def report(result, out: Path, summary: bool) -> None:
    """What a finished (or time-limited) run prints."""
    from transmpc_mjx.evaluation.summary import closed_loop_summary

    config = result.config
    if result.metrics and result.metrics[-1].get("stopped_early"):
        print(f"stopped early by --time-limit at iteration {result.metrics[-1]['step']} of {config.steps}; "
              f"--resume continues it")
    if len(result.metrics) > 1:
        first, last = result.metrics[0], result.metrics[-1]
        print(f"held-out cost per step: {first['eval_cost_per_step']:.4f} -> {last['eval_cost_per_step']:.4f}; "
              f"training cost (mean V, last chunk): {last['loss']:.4f}")
    if summary:
        for line in closed_loop_summary(result.policy, result.params):
            print(line)
    print(f"checkpoint: {out}  (load with transmpc_mjx.load_controller({str(out)!r}))")


def main(argv=None, prog: str = "transmpc-train") -> int:
    args = parse_args(argv, prog)
    try:
        import jax

        from transmpc_mjx import plants, policies
        from transmpc_mjx.training import train
        from transmpc_mjx.training.horizon_set import member_config, member_folder, train_horizon_set

        config = make_config(args)
        plant = plants.get_plant(config.plant, config.dynamics)
        policy = policies.make_policy(config.policy, plant, config.n_max, **config.model)
        if args.horizons and policy.fixed_horizon is None:
            raise ValueError(f"--horizons is for fixed-horizon policies (mlp); {config.policy!r} serves every "
                             f"N in 1..{config.n_max} with one network")
        plant_name = Path(config.plant).stem
        backend = "-mjx" if config.dynamics == "mjx" else ""
        out = args.out or Path("runs") / f"{plant_name}{backend}-{config.policy}-{config.preset}"
        label = f"training {plant_name} ({config.dynamics})"
        def parameters(name, model):
            module = policies.make_policy(name, plant, config.n_max, **model)
            return policies.count_parameters(jax.eval_shape(module.init, jax.random.PRNGKey(0)))

        reference_size = parameters("transmpc", config.model)
        for n in args.horizons or [None]:
            member = config if n is None else member_config(config, n)
            size = parameters(member.policy, member.model)
            print(f"{member.policy}{'' if n is None else f' (N = {n})'}: {size:,} parameters "
                  f"({size / reference_size:.2f} x TransMPC's {reference_size:,} at these sizes)")
        common = dict(resume=args.resume, time_limit=args.time_limit)
        if args.horizons:
            results = train_horizon_set(config, args.horizons, out, **common,
                                        make_callback=lambda n, c: progress_bar(c, f"{label}, N = {n}"))
            runs = [(result, member_folder(out, n)) for n, result in results.items()]
        else:
            runs = [(train(config, out, callback=progress_bar(config, label), **common), out)]
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for result, folder in runs:
        report(result, folder, summary=not args.no_summary and result is runs[-1][0])
    if args.horizons:
        print(f"horizon set: {out}  (load_controller serves N = {', '.join(map(str, sorted(args.horizons)))})")
    return 0


if __name__ == "__main__":
    sys.exit(main(prog="python -m transmpc_mjx.cli.train"))
