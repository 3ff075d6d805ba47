"""transmpc-train (python -m train in a checkout): train an explicit MPC policy and write a run folder.

The library does the work (transmpc_mjx.training.train); this module parses, checks the run
folder before jax is imported, reports compiling and progress, and prints a closed-loop summary.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

from transmpc_mjx.cli import catalog, compile_times
from transmpc_mjx.plants import naming
from transmpc_mjx.training import run_folder
from transmpc_mjx.training.config import PRESETS, TrainConfig, parse_overrides, preset_config
from transmpc_mjx.training.horizon_set import member_config, member_folder

def parse_args(argv=None, prog: str = "transmpc-train") -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--plant", default="vehicle", help=catalog.plant_help(naming.TRAINABLE_KINDS) + "; the model is the one the MPC "
                        "cost is back-propagated through (default: %(default)s, the analytic vehicle)")
    parser.add_argument("--dynamics", choices=naming.TRAINABLE_KINDS,
                        help="deprecated spelling of the model: --plant vehicle --dynamics mjx is --plant vehicle:mjx")
    parser.add_argument("--policy", default="transmpc",
                        help=f"policy architecture: {', '.join(catalog.POLICIES)} (default: %(default)s)")
    parser.add_argument("--preset", default="default", choices=sorted(PRESETS),
                        help="default: the analytic vehicle on a 2-core CPU in about 8-9 min; paper: paper scale, for a GPU; tiny: smoke test (default: %(default)s)")
    parser.add_argument("--steps", type=int, help="learning iterations (default: the preset's)")
    parser.add_argument("--seed", type=int, help="random seed (default: the preset's)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=JSON",
                        help="override any config value, e.g. --set batch_size=512 --set 'model={\"d_embed\":128}'")
    parser.add_argument("--init-from", metavar="RUN", help="start from the trained policy of run folder RUN (same policy "
                                                           "and architecture) instead of a random one: fine-tuning")
    parser.add_argument("--out", type=Path, help="run folder (default: runs/<plant>[-mjx]-<policy>-<preset>, plus "
                                                 "the --steps/--seed/--init-from/--set changes, e.g. ...-default-steps50)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true",
                      help="continue the run in --out from its last checkpoint (one killed before its first "
                           "checkpoint starts over)")
    mode.add_argument("--overwrite", action="store_true", help="delete the run in --out and start over")
    parser.add_argument("--time-limit", type=float, metavar="SECONDS",
                        help="stop (checkpointed, resumable) after the chunk that ends past this time")
    parser.add_argument("--horizons", type=int, nargs="+", metavar="N",
                        help="fixed-horizon policies (mlp): train one network per N into OUT/N<n>/")
    parser.add_argument("--no-summary", action="store_true", help="skip the closed-loop summary at the end")
    return parser.parse_args(argv)


def make_config(args) -> TrainConfig:
    """The run's config; the plant name is stored as its task and model kind (``plant``, ``dynamics``)."""
    ref = naming.parse(args.plant, args.dynamics)
    if ref.kind not in naming.TRAINABLE_KINDS:
        raise ValueError(f"plant {args.plant!r}: a {ref.kind} model steps on the host and cannot be trained through; "
                         f"train on one of {', '.join(naming.TRAINABLE_KINDS)} (eval takes {ref.kind} models)")
    overrides = {"plant": ref.task, "policy": args.policy, "dynamics": ref.kind,
                 "steps": args.steps, "seed": args.seed, "init_from": args.init_from, **parse_overrides(args.set)}
    base = preset_config(args.preset)
    steps = overrides["steps"] or base.steps
    chunk = overrides.get("chunk", base.chunk)
    if steps % chunk and "chunk" not in overrides:  # --steps alone: fit the chunk to it
        overrides["chunk"] = _largest_divisor(steps, chunk)
        overrides.setdefault("checkpoint_every", steps)
    return preset_config(args.preset, **overrides)


def _largest_divisor(n: int, at_most: int) -> int:
    return max(d for d in range(1, at_most + 1) if n % d == 0)


def default_out(args, config: TrainConfig) -> Path:
    """``runs/<plant>[-mjx]-<policy>-<preset>``, plus one part per --steps/--seed/--init-from/--set
    value, so a shortened or changed run never lands in the folder of the preset's own run."""
    parts = [Path(config.plant).stem + ("-mjx" if config.dynamics == "mjx" else ""), config.policy, config.preset]
    changes = {"steps": args.steps, "seed": args.seed, "init_from": args.init_from, **parse_overrides(args.set)}
    for key, value in sorted((k, v) for k, v in changes.items() if v is not None):
        text = json.dumps(value, sort_keys=True)
        parts.append(key + (text if text.replace(".", "").replace("-", "").isalnum() and len(text) <= 12
                            else hashlib.sha1(text.encode()).hexdigest()[:6]))
    return Path("runs") / "-".join(parts)


class Progress:
    """The training callback: says "compiling" with an estimate, then draws a tqdm bar whose rate
    and time left count from the first chunk, so the compile does not distort them."""

    def __init__(self, config: TrainConfig, label: str):
        self.config, self.label, self.bar = config, label, None
        estimate = compile_times.estimate(config)
        print(f"{label}: compiling{f' ({estimate})' if estimate else ''} ...", file=sys.stderr, flush=True)

    def __call__(self, record: dict) -> None:
        from tqdm import tqdm

        if self.bar is None:
            seconds = record.get("compile_seconds", 0.0)
            print(f"{self.label}: compiled in {seconds:.0f} s", file=sys.stderr)
            compile_times.remember(self.config, seconds)
            start = record["step"] - self.config.chunk
            self.bar = tqdm(total=self.config.steps, initial=start, desc=self.label, unit="it")
            self.bar.start_t -= record["seconds"]  # the first chunk's own time: a rate at once
        self.bar.n = record["step"]
        postfix = {"cost": f"{record['loss']:.4g}", "eval_cost_per_step": f"{record['eval_cost_per_step']:.4g}"}
        if "val_ratio" in record:
            postfix["val_ratio"] = f"{record['val_ratio']:.3f}"
        self.bar.set_postfix(postfix, skipped=int(record["skipped"]))
        self.bar.refresh()
        if record["step"] >= self.config.steps or record.get("stopped_early"):
            self.bar.close()


def parameter_lines(plant, config: TrainConfig, horizons) -> list[str]:
    """Each trained network's parameter count, against TransMPC's at the same sizes."""
    import jax

    from transmpc_mjx import policies

    def count(name, model):
        module = policies.make_policy(name, plant, config.n_max, **model)
        return policies.count_parameters(jax.eval_shape(module.init, jax.random.PRNGKey(0)))

    reference = count("transmpc", config.model)
    lines = []
    for n in horizons or [None]:
        member = config if n is None else member_config(config, n)
        size = count(member.policy, member.model)
        against = "" if member.policy == "transmpc" else f" ({size / reference:.2f} x TransMPC's {reference:,} at these sizes)"
        lines.append(f"{member.policy}{'' if n is None else f' (N = {n})'}: {size:,} parameters{against}")
    return lines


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
    chosen = out / run_folder.BEST_DIR / run_folder.BEST_FILE
    if chosen.is_file():
        best = json.loads(chosen.read_text())
        print(f"best on the validation paths: iteration {best['step']} (val_score {best['val_score']:.3f}): "
              f"{chosen.parent}")


def main(argv=None, prog: str = "transmpc-train") -> int:
    args = parse_args(argv, prog)
    try:  # everything up to the run folder's check imports no jax: refusals come at once
        config = make_config(args)
        out = args.out or default_out(args, config)
        members = {n: member_config(config, n) for n in args.horizons or []}
        folders = {member_folder(out, n): c for n, c in members.items()} or {out: config}
        for folder, folder_config in folders.items():
            note = run_folder.plan_run(folder, folder_config, args.resume, args.overwrite).note
            if note:
                print(note, file=sys.stderr)
        if config.init_from and not args.resume and not (Path(config.init_from) / run_folder.POLICY_DIR).is_dir():
            raise ValueError(f"--init-from {config.init_from}: no trained policy there (no {run_folder.POLICY_DIR}/ folder)")
        from transmpc_mjx import plants, policies
        from transmpc_mjx.training import train
        from transmpc_mjx.training.horizon_set import train_horizon_set

        plant = plants.resolve(config.plant, config.dynamics, config.task, config.physics)  # bad options fail here
        policy = policies.make_policy(config.policy, plant, config.n_max, **config.model)
        if args.horizons and policy.fixed_horizon is None:
            raise ValueError(f"--horizons is for fixed-horizon policies (mlp); {config.policy!r} serves every "
                             f"N in 1..{config.n_max} with one network")
        for line in parameter_lines(plant, config, args.horizons):
            print(line)
        label = f"training {Path(config.plant).stem} ({config.dynamics})"
        common = dict(resume=args.resume, overwrite=args.overwrite, time_limit=args.time_limit)
        if args.horizons:
            results = train_horizon_set(config, args.horizons, out, **common,
                                        make_callback=lambda n, c: Progress(c, f"{label}, N = {n}"))
            runs = [(result, member_folder(out, n)) for n, result in results.items()]
        else:
            runs = [(train(config, out, callback=Progress(config, label), **common), out)]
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
