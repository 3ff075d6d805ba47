"""transmpc-eval (python -m eval in a checkout): judge learned explicit MPC controllers against IPOPT.

Sub-commands:
  accuracy     open-loop relative error and cost gap against IPOPT's optima
  closed-loop  dy, dist, J, C on sine / dlc / CSV paths for a list of horizons (Tables II/III)
  timing       time per control sequence, policy vs IPOPT, and policy batch throughput (Fig. 7)
  all          the three studies and a report folder (report.md, JSON, CSV, PNG)
  obstacles    differential-drive obstacle avoidance against IPOPT (Fig. 9)
  export       deployable artifacts of trained policies (StableHLO or ONNX), checked against the controller
  plants       every plant name: <task>[:<model>] (vehicle, vehicle:mjx, vehicle:contact, robot.toml, ...)

Definitions of every metric and scenario: docs/problem.md.

The library does the work (transmpc_mjx.evaluation); this file parses and picks controllers.
"""
from __future__ import annotations

import argparse
import functools
import os
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from transmpc_mjx.cli import catalog
from transmpc_mjx.deploy.quantize import QUANTIZATIONS

# IPOPT and MUMPS run on one thread; keep the BLAS under them on one too (set before casadi loads).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

IPOPT = "ipopt"
FLOAT32 = "none"  # --onnx-quantize's value for the float32 graph
BACKENDS = ("jax", "onnxruntime")
DEFAULT_PATHS = ("sine", "dlc")


@dataclass(frozen=True)
class Subcommand:
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, Path], str]  # writes into the folder, returns Markdown
    writes: bool = True  # whether it writes an output folder (and takes --checkpoint, --plant, --out)
    refines: bool = True  # whether it runs the controllers it loads (and takes --refine-steps)


def int_at_least(minimum: int):
    """An argparse type: an integer >= ``minimum``."""
    def parse(text: str) -> int:
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value
    return parse


positive_int = int_at_least(1)


def finite_at_least_zero(text: str) -> float:
    """An argparse type: a finite number >= 0 (refused when the command line is read, before any study)."""
    value = float(text)
    if not 0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


# ------------------------------------------------------------------------- controllers and plant
def load_learned(specs, backend: str = "jax", refine_steps=(0,), **runtime) -> dict:
    """Learned controllers by name from run folders (``ipopt`` entries are skipped), run by
    ``backend`` ("jax" or "onnxruntime"; ``runtime``: its ``threads``, ``spin`` and ``quantize``),
    each once per count of Gauss-Newton steps in ``refine_steps`` (``run``, ``run+gn1``, ...)."""
    from transmpc_mjx import load_controller

    controllers = {}
    for spec in specs:
        if spec == IPOPT:
            continue
        if not Path(spec).is_dir():
            raise ValueError(f"unknown controller {spec!r}: not a checkpoint folder and not {IPOPT!r}")
        for steps in dict.fromkeys(refine_steps):  # each count once
            controller = load_controller(spec, backend=backend, refine_steps=steps, **runtime)
            if controller.name in controllers:
                raise ValueError(f"two checkpoints are both named {controller.name!r}: rename one run folder")
            controllers[controller.name] = controller
    return controllers


@functools.cache
def named_plant(name: str):
    """The plant a name resolves to (``plants.resolve``), one object per name per invocation of
    :func:`main` (the cache is cleared around it)."""
    from transmpc_mjx.plants import resolve

    return resolve(name)


def resolve_plant(name: str | None, learned: dict, contact_ok: bool = False):
    """``(plant, planner)``: the plant the study simulates and the plant IPOPT plans on.

    ``name`` is a plant name (``plants.naming``: ``vehicle:mjx``, ``diffdrive-smooth:contact``,
    ``my_robot.toml``; the older ``vehicle-mjx`` / ``vehicle-contact`` are aliases); default: the
    checkpoints' plant. Contact twins step on the host: only the closed-loop and obstacles
    studies take them (``contact_ok``). Every checkpoint must control the plant's task.
    A name resolves to one plant object per invocation of :func:`main`, so studies run together
    (``eval all``) share it, and IPOPT on an MJX plant compiles its cost once.
    """
    from transmpc_mjx.plants import parse

    if name is not None:
        if parse(name).kind == "contact" and not contact_ok:
            raise ValueError(f"plant {name!r}: contact twins are supported by the closed-loop and obstacles studies only")
        plant = named_plant(name)
    elif learned:
        plant = next(iter(learned.values())).plant
    else:
        plant = named_plant("vehicle")
    for controller_name, controller in learned.items():
        if controller.plant.name != plant.name:
            raise ValueError(f"checkpoint {controller_name!r} controls plant {controller.plant.name!r}, "
                             f"not {plant.name!r}")
    return plant, planning_plant(plant)


def planning_plant(plant):
    """The plant IPOPT plans on: the task on its analytic model where it has one (CasADi
    differentiates it exactly), else ``plant`` itself."""
    from transmpc_mjx.plants import resolve
    from transmpc_mjx.plants.naming import kinds_of

    if plant.dynamics_kind != "analytic" and "analytic" in kinds_of(plant.name):
        return resolve(plant.name)
    return plant


def host_step(plant):
    """The host step function of a plant that steps outside JAX (a contact twin), else None."""
    return plant.step if plant.dynamics_kind == "contact" else None


def learned_on(backend: str, args, refine_steps) -> dict:
    """The --checkpoint controllers run by ``backend``; ONNX Runtime's with the --onnx-* settings,
    named ``RUN [onnxruntime<settings>]`` so that one report can hold both backends."""
    if backend == "jax":
        return load_learned(args.checkpoint, backend, refine_steps)
    pool = f" {args.onnx_threads}t{' spin' if args.onnx_spin else ''}" if args.onnx_threads > 1 else ""
    learned = {}
    for precision in args.onnx_quantize:  # each checkpoint once per precision: float32 and int8 side by side
        quantize = None if precision == FLOAT32 else precision
        runtime = dict(threads=args.onnx_threads, spin=args.onnx_spin, quantize=quantize)
        suffix = f" [{backend}{pool}{'' if quantize is None else ' ' + quantize}]"
        learned.update({name + suffix: c for name, c in
                        load_learned(args.checkpoint, backend, refine_steps, **runtime).items()})
    return learned


def _learned_or_fail(args) -> dict:
    learned = load_learned(args.checkpoint, refine_steps=args.refine_steps)
    if not learned:
        raise ValueError(f"{args.command} needs at least one --checkpoint run folder")
    return learned


def _sweep(args, learned) -> list[int]:
    """The accuracy and timing horizons: --horizons (checked against each N_max) or 1..N_max."""
    from transmpc_mjx.evaluation.closed_loop_study import check_horizons

    if args.sweep:
        check_horizons(learned, args.sweep)
    return args.sweep or list(range(1, max(c.n_max for c in learned.values()) + 1))


# ----------------------------------------------------------------------------------- the studies
def run_accuracy(args, out: Path) -> str:
    from transmpc_mjx.evaluation.accuracy import run_accuracy as study
    from transmpc_mjx.evaluation.report import write_accuracy
    from transmpc_mjx.mpc import IpoptOptions

    learned = _learned_or_fail(args)
    plant, _ = resolve_plant(args.plant, learned)
    result = study(plant, learned, _sweep(args, learned), n_states=args.states, seed=args.seed,
                   options=IpoptOptions.tight(args.starts), cache_dir=None if args.no_cache else args.cache)
    return write_accuracy(result, out)


def run_closed_loop(args, out: Path) -> str:
    from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop as study
    from transmpc_mjx.evaluation.report import write_closed_loop
    from transmpc_mjx.mpc import ipopt_for

    learned = learned_on(args.backend, args, args.refine_steps)
    plant, planner = resolve_plant(args.plant, learned, contact_ok=True)
    controllers = dict(learned)
    if args.ipopt or IPOPT in args.checkpoint:
        controllers[IPOPT] = ipopt_for(planner, max(args.horizons))
    if not controllers:
        raise ValueError("no controller to evaluate: give --checkpoint run folders and/or --ipopt")
    paths = args.paths if args.paths is not None else (DEFAULT_PATHS if plant.task.tracks_paths else [])
    metrics, trajectories = study(plant, controllers, paths, args.horizons, n_steps=args.steps,
                                  step_fn=host_step(plant), draws=args.draws, seed=args.draw_seed)
    return write_closed_loop(plant, metrics, trajectories, out)


def run_timing(args, out: Path) -> str:
    from transmpc_mjx.evaluation.report import write_timing
    from transmpc_mjx.evaluation.timing import run_timing as study

    learned = {}
    for backend in args.backends:  # each checkpoint once per backend, in the same run as IPOPT
        learned.update(learned_on(backend, args, args.refine_steps if backend == "jax" else [0]))  # refinement: JAX
    if not learned:
        raise ValueError(f"{args.command} needs at least one --checkpoint run folder")
    plant, _ = resolve_plant(args.plant, learned)
    result = study(plant, learned, _sweep(args, learned), n_calls=args.calls, n_warmup=args.warmup,
                   batch_sizes=args.batch_sizes, flush_mb=args.flush_cache_mb, idle_ms=args.idle_ms)
    return write_timing(result, out)


def run_all(args, out: Path) -> str:
    from transmpc_mjx.evaluation.report import write_report

    args.ipopt = True
    sections = [run(args, out) for run in (run_accuracy, run_closed_loop, run_timing)]
    write_report(sections, args.command_line, out)
    return "\n\n".join(sections)


# ------------------------------------------------------------------------------------- arguments
def _accuracy_arguments(p):
    p.add_argument("--states", type=positive_int, default=200, help="size of the accuracy state set (default: %(default)s, docs/problem.md#metrics)")
    p.add_argument("--seed", type=int, default=0, help="seed of the state set")
    p.add_argument("--starts", type=positive_int, default=4, help="IPOPT initial guesses per problem (best kept)")
    p.add_argument("--cache", type=Path, default=Path(".cache/ipopt"), help="folder of cached IPOPT optima")
    p.add_argument("--no-cache", action="store_true", help="always re-solve")


def _closed_loop_arguments(p):
    p.add_argument("--ipopt", action="store_true", help="also run IPOPT MPC (or list 'ipopt' in --checkpoint)")
    p.add_argument("--paths", nargs="+",
                   help=catalog.paths_help() + f" (default: {' '.join(DEFAULT_PATHS)}); a set-point task has no "
                   "paths: it runs --draws references drawn from its task")
    p.add_argument("--draws", type=positive_int, default=2,
                   help="set-point tasks: references drawn from the task's sampler (default: %(default)s)")
    p.add_argument("--draw-seed", type=int, default=0, help="set-point tasks: seed of the drawn references")
    p.add_argument("--horizons", dest="horizons", type=positive_int, nargs="+", default=[5, 10, 15, 20],
                   help="closed-loop horizons N (default: %(default)s)")
    p.add_argument("--steps", type=positive_int, default=170, help="closed-loop steps (default: %(default)s, docs/problem.md#metrics)")
    p.add_argument("--backend", choices=BACKENDS, default="jax",
                   help="run the learned controllers with JAX or ONNX Runtime (exported in memory)")


def _timing_arguments(p):
    p.add_argument("--calls", type=positive_int, default=100, help="timed calls per N after the warm-up")
    p.add_argument("--warmup", type=int_at_least(0), default=10, help="calls per N left out of the median")
    p.add_argument("--batch-sizes", type=positive_int, nargs="+", default=[1, 64, 1024],
                   help="batch sizes of the throughput measurement")
    p.add_argument("--flush-cache-mb", type=finite_at_least_zero, default=0.0, metavar="MB",
                   help="read a buffer of MB megabytes before every timed call, IPOPT's and the policies' "
                        "(cold caches, as between control steps; default 0: warm caches)")
    p.add_argument("--idle-ms", type=finite_at_least_zero, default=0.0, metavar="MS",
                   help="sleep MS milliseconds before every timed call, IPOPT's and the policies' (an idle core, "
                        "as between control steps: 50 at 20 Hz; default 0: calls back to back)")
    p.add_argument("--backends", choices=BACKENDS, nargs="+", default=["jax"],
                   help="time each checkpoint under these backends (e.g. jax onnxruntime)")


def _onnx_arguments(p):
    p.add_argument("--onnx-threads", type=positive_int, default=1,
                   help="ONNX Runtime's intra-op threads (default: %(default)s, no worker pool)")
    p.add_argument("--onnx-spin", action="store_true",
                   help="ONNX Runtime's workers busy-wait instead of sleeping (needs --onnx-threads >= 2; "
                        "faster for the paper-size model on a 2-core AVX-512 CPU, slower for small ones; "
                        "keeps a core busy during and shortly after each call)")
    p.add_argument("--onnx-quantize", choices=(FLOAT32, *QUANTIZATIONS), nargs="+", default=[FLOAT32],
                   help="ONNX Runtime's graphs in float32 and/or with their wide products in int8 (the paper-size "
                        "model's fastest one-thread form; docs/benchmarks.md); several values run each checkpoint "
                        "once per value (default: %(default)s)")


def _refine_argument(p):
    p.add_argument("--refine-steps", type=int_at_least(0), nargs="+", default=[0], metavar="K",
                   help="Gauss-Newton steps on the MPC problem after each learned controller's network "
                        "(JAX only: timing's onnxruntime rows stay the network alone); several values "
                        "evaluate each checkpoint once per value, named RUN+gnK (default: 0)")


def _sweep_argument(p, flag="--horizons"):
    p.add_argument(flag, dest="sweep", type=positive_int, nargs="+",
                   help="horizons N of the accuracy and timing studies (default 1..N_max)")


# ------------------------------------------------------------------------------------- obstacles
def run_obstacles(args, out: Path) -> str:
    from transmpc_mjx.evaluation import obstacles as study
    from transmpc_mjx.mpc import IpoptOptions, ipopt_for

    name = simulator = None  # a twin moves the robot; costs, metrics and IPOPT stay analytic
    if args.plant:  # the study itself checks the checkpoints against the plant
        simulator, _ = resolve_plant(args.plant, {}, contact_ok=True)
        name = simulator.name
    controllers = dict(load_learned(args.checkpoint, refine_steps=args.refine_steps))
    if len(args.paths) != len(args.obstacles):
        raise ValueError(f"--paths and --obstacles pair up: got {len(args.paths)} path and "
                         f"{len(args.obstacles)} obstacle file(s)")
    plant = study.study_plant(controllers, name)
    if args.ipopt or IPOPT in args.checkpoint:
        controllers[IPOPT] = ipopt_for(plant, args.horizon, IpoptOptions(n_starts=args.starts))
    if not controllers:
        raise ValueError("no controller to evaluate: give --checkpoint run folders and/or --ipopt")
    n_rows = args.steps + max([args.horizon, *(getattr(c, "n_max", 0) for c in controllers.values())]) + 1
    n_seeded = args.scenarios if args.scenarios is not None else (0 if args.paths else 100)
    max_offset = study.MAX_OFFSET if args.max_offset is None else args.max_offset
    scenarios = study.make_scenarios(n_seeded, args.seed, args.steps, n_rows, max_offset, plant.task) + [
        study.load_scenario(p, o, n_rows, plant.task) for p, o in zip(args.paths, args.obstacles)]
    if not scenarios:
        raise ValueError("no scenario: --scenarios 0 and no --paths/--obstacles")
    result = study.run_obstacle_study(controllers, seed=args.seed, out_dir=out, horizon=args.horizon,
                                      n_steps=args.steps, scenarios=scenarios, n_plots=args.plots, plant=plant,
                                      simulator=simulator)
    text = study.obstacle_markdown(result, args.command_line)
    (out / "obstacles.md").write_text(text + "\n")
    return text


def _obstacles_arguments(p):
    p.add_argument("--ipopt", action="store_true", help="also run IPOPT MPC on the same cost (or list 'ipopt' in --checkpoint)")
    p.add_argument("--scenarios", type=int_at_least(0), help="seeded scenarios (default 100, or 0 with --paths)")
    p.add_argument("--seed", type=int, default=0, help="seed of the scenarios")
    p.add_argument("--max-offset", type=float, metavar="M",
                   help="seeded obstacles lie within M m of the path (default 0.25; 0.01: near-symmetric stress set)")
    p.add_argument("--paths", nargs="+", default=[], metavar="CSV", help="user path files t,x,y[,phi][,v]")
    p.add_argument("--obstacles", nargs="+", default=[], metavar="CSV", help="one obstacle file x,y,r per --paths file")
    p.add_argument("--horizon", type=positive_int, default=20, help="horizon N (a learned N_max below it is used instead)")
    p.add_argument("--starts", type=positive_int, default=1,
                   help="IPOPT initial guesses per solve: the warm start, then random draws in the box (best kept)")
    p.add_argument("--steps", type=positive_int, default=250, help="closed-loop steps per scenario (25 s)")
    p.add_argument("--plots", type=int_at_least(0), default=4, help="scenarios drawn as Fig. 9-kind PNGs")


# One entry per sub-command: adding one here (help, its arguments, its run function) extends the CLI.
# ----------------------------------------------------------------------------------------- export
def run_export(args, out: Path) -> str:
    from transmpc_mjx.export import export_run
    from transmpc_mjx.training.horizon_set import MANIFEST

    if not args.checkpoint:
        raise ValueError("export needs at least one --checkpoint run folder")
    sections = []
    for run in args.checkpoint:
        if args.format == "onnx":
            from transmpc_mjx.deploy.onnx_export import export_onnx_run

            target = out / Path(run).name if len(args.checkpoint) > 1 else out
            sections.append(export_onnx_run(run, target, per_horizon=args.per_horizon, attention=args.attention,
                                            latency=not args.no_latency, quantize=args.quantize))
            continue
        if args.quantize:
            raise ValueError("--quantize applies to --format onnx (StableHLO artifacts stay float32)")
        if (Path(run) / MANIFEST).is_file():
            raise ValueError(f"{run}: a horizon set exports member by member (give its N<n> folders)")
        target = out / Path(run).name if len(args.checkpoint) > 1 else out
        platforms = {} if args.platforms is None else {"platforms": tuple(args.platforms.split(","))}
        sections.append(export_run(run, target, **platforms, latency=not args.no_latency))
    return "\n\n".join(sections)


def _export_arguments(p):
    p.add_argument("--format", choices=("stablehlo", "onnx"), default="stablehlo",
                   help="stablehlo: jax.export artifacts; onnx: ONNX graphs for ONNX Runtime (README, Deploy)")
    p.add_argument("--per-horizon", action="store_true", help="onnx: also one fixed-shape graph per N")
    p.add_argument("--attention", choices=("fused", "plain"), default="fused",
                   help="onnx: the Attention operator (opset 23) or MatMul/Softmax (older runtimes)")
    p.add_argument("--quantize", choices=QUANTIZATIONS,
                   help="onnx: the wide products (both weight dimensions >= 64) in int8, the rest float32; "
                        "the report gives the resulting action error (default: float32 throughout)")
    p.add_argument("--no-latency", action="store_true", help="skip the batch-1 latency of the artifacts")
    p.add_argument("--platforms", help="comma-separated backends, e.g. cpu,cuda (default: export.DEFAULT_PLATFORMS)")


# ------------------------------------------------------------------------------------------ plants
def run_plants(args, out: Path) -> str:
    """Every plant name with its task and model kind (nothing is built: names only)."""
    from transmpc_mjx.mjcf_files import example_specs
    from transmpc_mjx.plants.naming import list_names, parse

    lines = ["| plant | task | model |", "| --- | --- | --- |"]
    for name in list_names():
        ref = parse(name)
        spec = example_specs().get(ref.task)
        task = f"spec {spec.parent.name}/{spec.name}" if spec else ref.task
        lines.append(f"| `{name}` | {task} | {ref.kind} |")
    return "\n".join(lines + ["", "and any plant spec file: `--plant path/to/robot.toml` (model: mjx)"])


SUBCOMMANDS: dict[str, Subcommand] = {
    "accuracy": Subcommand("open-loop accuracy against IPOPT (Fig. 5)",
                           lambda p: (_sweep_argument(p), _accuracy_arguments(p)), run_accuracy),
    "closed-loop": Subcommand("closed-loop tracking on paths (Tables II/III, Fig. 6)",
                              lambda p: (_closed_loop_arguments(p), _onnx_arguments(p)), run_closed_loop),
    "timing": Subcommand("time per control sequence against IPOPT (Fig. 7)",
                         lambda p: (_sweep_argument(p), _timing_arguments(p), _onnx_arguments(p)), run_timing),
    "all": Subcommand("every study and a report folder",
                      lambda p: (_sweep_argument(p, "--sweep-horizons"), _accuracy_arguments(p),
                                 _closed_loop_arguments(p), _timing_arguments(p), _onnx_arguments(p)), run_all),
    "export": Subcommand("deployable StableHLO or ONNX artifacts of trained policies", _export_arguments, run_export,
                         refines=False),
    "obstacles": Subcommand("differential-drive obstacle avoidance against IPOPT (Fig. 9)",
                            _obstacles_arguments, run_obstacles),
    "plants": Subcommand("list every plant name (task and model)", lambda p: None, run_plants, writes=False),
}


def build_parser(prog: str = "transmpc-eval") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\nThe library")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    for name, command in SUBCOMMANDS.items():
        p = commands.add_parser(name, help=command.help, description=command.help)
        if not command.writes:
            continue
        p.add_argument("--checkpoint", nargs="+", default=[], metavar="RUN",
                       help="run folders of learned controllers (and/or 'ipopt')")
        p.add_argument("--plant", help=f"{catalog.plant_help()} (default: the checkpoints'); "
                                       "the older '<plant>-mjx' / '<plant>-contact' still work (deprecated)")
        p.add_argument("--out", type=Path, help=f"output folder (default runs/eval/{name})")
        if command.refines:
            _refine_argument(p)
        command.add_arguments(p)
    return parser


def check_onnx_settings(args) -> None:
    """Refuse ONNX Runtime settings that would not apply, before any study runs."""
    threads, spin = getattr(args, "onnx_threads", 1), getattr(args, "onnx_spin", False)
    quantize = getattr(args, "onnx_quantize", [FLOAT32]) != [FLOAT32]
    if spin and threads == 1:
        raise ValueError("--onnx-spin needs --onnx-threads 2 or more: one thread has no worker pool to spin")
    backends = {*getattr(args, "backends", []), getattr(args, "backend", None)}
    if ((threads, spin) != (1, False) or quantize) and "onnxruntime" not in backends:
        flags = "--backends onnxruntime" if hasattr(args, "backends") else "--backend onnxruntime"
        raise ValueError(f"--onnx-threads/--onnx-spin/--onnx-quantize set how ONNX Runtime runs: add {flags}")


def main(argv=None, prog: str = "transmpc-eval") -> int:
    """Run one sub-command; ``prog`` is how the user called it (reports record the command)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    args.command_line = shlex.join([*parser.prog.split(), *argv])
    out = getattr(args, "out", None) or Path("runs/eval") / args.command
    from transmpc_mjx.mpc import IpoptFailure

    named_plant.cache_clear()  # plants are shared within one invocation, not between calls in one process
    try:
        check_onnx_settings(args)
        text = SUBCOMMANDS[args.command].run(args, out)
    except (ValueError, IpoptFailure) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    finally:
        named_plant.cache_clear()  # and not kept alive after it
    print(text)
    if SUBCOMMANDS[args.command].writes:
        print(f"\nwritten to {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main(prog="python -m transmpc_mjx.cli.eval"))
