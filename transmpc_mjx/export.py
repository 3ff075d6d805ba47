"""Deployable export: a trained policy as a serialized StableHLO artifact (``jax.export``).

(It still needs JAX to run; an ONNX graph for ONNX Runtime, without JAX, is in
:mod:`transmpc_mjx.deploy`.)

``export_policy(run_dir, "policy.jaxexport")`` bakes the parameters in as constants and writes two
files: the artifact (inputs state (n_x,) float32, padded reference (n_max, n_ref) float32, horizon
int32 scalar; output actions (n_max, n_u) float32) and a JSON sidecar ``<artifact>.json`` with the
sizes, names, bounds and versions. With ``batch=True`` every input and the output get a leading
symbolic batch dimension ``b`` (horizon then has shape (b,)).

``load_exported(path)`` needs only jax and numpy: it deserializes the artifact and returns a
controller with the same input checks and padding as :class:`transmpc_mjx.Controller`. Run as
``python -m transmpc_mjx.export RUN_DIR OUT [--batch]``.

``export_run(run_dir, out_dir)`` is the whole deployment check behind ``python -m eval export``:
both artifacts, their agreement with the in-process controller, and the batch-1 latency for
N = 1..N_max of the controller, of the artifact in this process and of the artifact in a fresh
interpreter that imports only jax, numpy and this loader (:func:`runtime_latency`).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.controller import check_inputs

DEFAULT_PLATFORMS = ("cpu", "cuda")


def sidecar_path(out_file: str | Path) -> Path:
    return Path(f"{out_file}.json")


def export_policy(source, out_file: str | Path, batch: bool = False,
                  platforms: tuple[str, ...] = DEFAULT_PLATFORMS) -> Path:
    """Write the policy of ``source`` (a run folder or a Controller) to ``out_file`` and its sidecar.

    Args:
      source: run folder path, or a :class:`transmpc_mjx.Controller`.
      out_file: artifact path; the sidecar is ``<out_file>.json``.
      batch: export the batch-polymorphic variant (leading dimension ``b`` on every input).
      platforms: backends the artifact is lowered for (it runs on any of them).
    Returns:
      the artifact path.
    """
    from transmpc_mjx.controller import Controller, load_controller

    controller = source if isinstance(source, Controller) else load_controller(source)
    if not isinstance(controller, Controller):
        raise ValueError(f"{controller.name}: only a single-network controller can be exported "
                         f"(got {type(controller).__name__}; export one member's run folder)")
    policy, plant, n_max = controller.policy, controller.plant, controller.n_max
    policy.require_network_only("the StableHLO export")
    params = jax.tree.map(jnp.asarray, controller.params)

    def actions(x, reference, horizon):
        return policy.apply(params, x, reference, horizon)

    shapes = [((plant.n_x,), jnp.float32), ((n_max, plant.n_ref), jnp.float32), ((), jnp.int32)]
    if batch:
        (b,) = jax.export.symbolic_shape("b")
        actions = jax.vmap(actions)
        shapes = [((b, *shape), dtype) for shape, dtype in shapes]
    exported = jax.export.export(jax.jit(actions), platforms=platforms)(
        *(jax.ShapeDtypeStruct(shape, dtype) for shape, dtype in shapes))
    out_file = Path(out_file)
    out_file.parent.mkdir(parents=True, exist_ok=True)
    out_file.write_bytes(exported.serialize())
    meta = {"name": controller.name, "policy": policy.name, "plant": plant.name, "batch": batch,
            "n_x": plant.n_x, "n_ref": plant.n_ref, "n_u": plant.n_u, "n_max": n_max,
            "fixed_horizon": policy.fixed_horizon, "state_names": list(plant.state_names),
            "reference_names": list(plant.reference_names), "input_names": list(plant.input_names),
            "u_low": list(plant.u_low), "u_high": list(plant.u_high), "platforms": list(platforms),
            "jax_version": jax.__version__, "dtype": "float32"}
    sidecar_path(out_file).write_text(json.dumps(meta, indent=2))
    return out_file


class ExportedController:
    """A deserialized artifact: ``ctrl(state, reference) -> (N, n_u)`` like the in-process Controller.

    For a batch artifact, ``ctrl(states (b, n_x), references (b, N, n_ref)) -> (b, N, n_u)``.
    ``raw(x, padded_reference, horizon)`` calls the artifact directly (no checks, no padding).
    """

    def __init__(self, exported: jax.export.Exported, meta: dict):
        self.exported, self.meta = exported, meta
        self.n_max, self.batch = meta["n_max"], meta["batch"]
        self.raw = jax.jit(exported.call)

    def _padded(self, state, reference):
        state, reference = check_inputs(state, reference, self.meta["n_x"], self.meta["n_ref"], self.n_max,
                                        self.meta["fixed_horizon"])
        tail = np.repeat(reference[-1:], self.n_max - reference.shape[0], axis=0)
        return state, np.concatenate([reference, tail], axis=0)

    def __call__(self, state, reference) -> np.ndarray:
        if not self.batch:
            state, padded = self._padded(state, reference)
            horizon = np.int32(np.shape(reference)[0])
        else:
            if np.ndim(state) != 2 or np.ndim(reference) != 3 or len(state) != len(reference):
                raise ValueError(f"a batch controller takes states (b, n_x) and references (b, N, n_ref), "
                                 f"got {np.shape(state)} and {np.shape(reference)}")
            state, padded = (np.stack(parts) for parts in zip(*map(self._padded, state, reference)))
            horizon = np.full(len(state), np.shape(reference)[1], np.int32)
        actions = self.raw(state.astype(np.float32), padded.astype(np.float32), horizon)
        return np.asarray(actions)[..., :np.shape(reference)[-2], :].astype(float)


def load_exported(out_file: str | Path) -> ExportedController:
    """The controller serialized in ``out_file`` (with its ``<out_file>.json`` sidecar)."""
    out_file = Path(out_file)
    if not out_file.is_file() or not sidecar_path(out_file).is_file():
        raise ValueError(f"{out_file} is not an exported policy (needs the file and {sidecar_path(out_file).name})")
    meta = json.loads(sidecar_path(out_file).read_text())
    return ExportedController(jax.export.deserialize(bytearray(out_file.read_bytes())), meta)


# ------------------------------------------------------------------------------- latency
# Modules a deployed runtime must not need (checked in the fresh interpreter of runtime_latency).
TRAINING_MODULES = ("flax", "optax", "orbax", "mujoco", "casadi", "transmpc_mjx.training",
                    "transmpc_mjx.policies.transmpc", "transmpc_mjx.plants.vehicle")


def sample_problems(plant, n_max: int, horizons, count: int = 16, seed: int = 0) -> dict:
    """``{N: (states (count, n_x), references (count, N, n_ref))}`` numpy float64 problems from the
    plant's training distribution (seeded), the same for every timed controller."""
    def one(key):
        k_ref, k_state = jax.random.split(key)
        table = plant.sample_training_reference(k_ref, n_max + 1)
        return plant.sample_initial_state(k_state, table), table[1:]
    problems, draw = {}, jax.jit(jax.vmap(one))  # one compilation for every horizon
    for horizon in horizons:
        keys = jax.random.split(jax.random.fold_in(jax.random.PRNGKey(seed), horizon), count)
        states, references = draw(keys)
        problems[int(horizon)] = (np.asarray(states, float), np.asarray(references, float)[:, :horizon])
    return problems


def wall_time_us(fn, arg_sets, repeats: int, warmup: int = 5) -> dict:
    """``{"median_us", "p99_us"}``: wall time of ``fn(*args)`` in microseconds, cycling through
    ``arg_sets``, each result ready before the clock stops."""
    for i in range(warmup):
        jax.block_until_ready(fn(*arg_sets[i % len(arg_sets)]))
    times = []
    for i in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*arg_sets[i % len(arg_sets)]))
        times.append(time.perf_counter() - start)
    return {"median_us": 1e6 * float(np.median(times)), "p99_us": 1e6 * float(np.percentile(times, 99))}


def median_us(fn, arg_sets, repeats: int, warmup: int = 5) -> float:
    """Median of :func:`wall_time_us`."""
    return wall_time_us(fn, arg_sets, repeats, warmup)["median_us"]


def measure_latency(ctrl, problems: dict, repeats: int = 200, warmup: int = 5) -> dict:
    """Batch-1 latency of a controller per horizon: ``{N: {"call_us", "raw_us"?}}``.

    ``call_us`` times the user's call (checks, padding, device call, copy back); for an
    :class:`ExportedController`, ``raw_us`` times the artifact alone on device arrays.
    """
    result = {}
    for horizon, (states, references) in problems.items():
        pairs = list(zip(states, references))
        row = {"call_us": median_us(ctrl, pairs, repeats, warmup)}
        if isinstance(ctrl, ExportedController):
            device = [tuple(jnp.asarray(a) for a in ctrl._padded(s, r)) for s, r in pairs]
            device = [(x.astype(jnp.float32), r.astype(jnp.float32), jnp.int32(horizon)) for x, r in device]
            row["raw_us"] = median_us(ctrl.raw, device, repeats, warmup)
        result[int(horizon)] = row
    return result


def _runtime_main(artifact: str, problems_file: str, repeats: int, warmup: int, jax_config=None) -> None:
    """Body of the fresh interpreter of :func:`runtime_latency`: prints one JSON line."""
    for name, value in (jax_config or {}).items():
        jax.config.update(name, value)
    data = np.load(problems_file)
    horizons = sorted({int(k.split("_")[1]) for k in data.files})
    problems = {n: (data[f"states_{n}"], data[f"references_{n}"]) for n in horizons}
    latency = measure_latency(load_exported(artifact), problems, repeats, warmup)
    print(json.dumps({"latency": latency, "loaded": [m for m in TRAINING_MODULES if m in sys.modules],
                      "jax_version": jax.__version__, "backend": jax.default_backend()}))


def runtime_latency(artifact: str | Path, problems: dict, repeats: int = 200, warmup: int = 5,
                    timeout: float = 1800.0, jax_config: dict | None = None) -> dict:
    """:func:`measure_latency` of the artifact in a fresh CPU interpreter that imports only jax,
    numpy and this loader: ``{"latency": {N: {"call_us", "raw_us"}}, "loaded": [training modules
    that were imported (should be none)], ...}``. ``jax_config`` options (e.g.
    ``{"jax_cpu_enable_async_dispatch": False}``) are set there first; XLA_FLAGS is inherited."""
    with tempfile.TemporaryDirectory() as folder:
        problems_file = Path(folder) / "problems.npz"
        np.savez(problems_file, **{f"{kind}_{n}": arrays[i] for n, arrays in problems.items()
                                   for i, kind in enumerate(("states", "references"))})
        artifact = Path(artifact).resolve()  # the interpreter runs in the temporary folder
        script = (f"from transmpc_mjx.export import _runtime_main; "
                  f"_runtime_main({str(artifact)!r}, {str(problems_file)!r}, {int(repeats)}, {int(warmup)}, "
                  f"{dict(jax_config or {})!r})")
        root = str(Path(__file__).resolve().parents[1])
        env = {**os.environ, "JAX_PLATFORMS": "cpu",
               "PYTHONPATH": os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])])}
        done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                              cwd=folder, timeout=timeout)
    if done.returncode != 0:
        raise RuntimeError(f"the runtime latency interpreter failed:\n{done.stderr[-3000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["latency"] = {int(n): row for n, row in result["latency"].items()}
    return result


# ------------------------------------------------------------------------------- export_run
def export_run(run_dir: str | Path, out_dir: str | Path, platforms: tuple[str, ...] = DEFAULT_PLATFORMS,
               horizons=None, repeats: int = 200, latency: bool = True, seed: int = 0) -> str:
    """Export a run and check the artifacts; returns a Markdown report (also ``out_dir/export.md``).

    Writes ``policy.jaxexport`` (batch 1) and ``policy_batch.jaxexport`` (leading batch dimension)
    with their sidecars, and ``export.json``: the largest action difference of each artifact
    against the in-process controller on seeded problems (0 for the batch-1 artifact: the same
    XLA program), and, with ``latency``, the batch-1 latency per horizon (default 1..N_max) of the
    controller, of the artifact in this process and in a fresh interpreter (CPU).
    """
    from transmpc_mjx.controller import load_controller

    out_dir = Path(out_dir)
    controller = load_controller(run_dir)
    single = export_policy(controller, out_dir / "policy.jaxexport", platforms=platforms)
    batch = export_policy(controller, out_dir / "policy_batch.jaxexport", batch=True, platforms=platforms)
    horizons = sorted(horizons or range(1, controller.n_max + 1))
    if controller.policy.fixed_horizon is not None:
        horizons = [controller.policy.fixed_horizon]
    problems = sample_problems(controller.plant, controller.n_max, horizons, seed=seed)
    exported, exported_batch = load_exported(single), load_exported(batch)
    single_diff = batch_diff = 0.0
    for states, references in problems.values():
        expected = np.stack([controller(s, r) for s, r in zip(states, references)])
        single_diff = max(single_diff, float(np.abs(np.stack([exported(s, r) for s, r in zip(states, references)])
                                                    - expected).max()))
        batch_diff = max(batch_diff, float(np.abs(exported_batch(states, references) - expected).max()))
    result = {"run_dir": str(run_dir), "controller": controller.name, "n_max": controller.n_max,
              "platforms": list(platforms), "jax_version": jax.__version__,
              "files": {p.name: p.stat().st_size for p in (single, batch, sidecar_path(single), sidecar_path(batch))},
              "max_abs_diff": {"policy.jaxexport": single_diff, "policy_batch.jaxexport": batch_diff},
              "problems_per_horizon": len(next(iter(problems.values()))[0]), "seed": seed}
    lines = [f"## Export of `{controller.name}`", "",
             f"Artifacts in `{out_dir}` for {', '.join(platforms)} (jax {jax.__version__}): "
             + ", ".join(f"`{name}` {size / 1e3:.1f} kB" for name, size in result["files"].items()) + ".", "",
             f"Largest |action difference| against the in-process controller over {len(horizons)} horizons x "
             f"{result['problems_per_horizon']} seeded problems: batch-1 artifact {single_diff:.3g}, "
             f"batch artifact {batch_diff:.3g}."]
    if latency:
        with jax.default_device(jax.devices("cpu")[0]):
            cpu_controller = type(controller)(controller.policy, jax.device_put(controller.params, jax.devices("cpu")[0]),
                                              controller.name)
            in_process = measure_latency(cpu_controller, problems, repeats)
            artifact = measure_latency(exported, problems, repeats)
        runtime = runtime_latency(single, problems, repeats)
        result["latency_us"] = {n: {"controller": in_process[n]["call_us"], "artifact": artifact[n]["call_us"],
                                    "artifact_raw": artifact[n]["raw_us"], "runtime": runtime["latency"][n]["call_us"],
                                    "runtime_raw": runtime["latency"][n]["raw_us"]} for n in horizons}
        result["runtime_loaded_training_modules"] = runtime["loaded"]
        result["repeats"] = repeats
        lines += ["", f"Batch-1 latency on the CPU ({os.cpu_count()} cores), median of {repeats} calls, microseconds. "
                  "*runtime*: a fresh interpreter importing only jax, numpy and the loader "
                  f"(training modules it imported: {runtime['loaded'] or 'none'}); *raw*: the artifact alone on "
                  "device arrays.", "",
                  "| N | controller | artifact | artifact, raw | runtime | runtime, raw |",
                  "| --- | --- | --- | --- | --- | --- |"]
        lines += [f"| {n} | " + " | ".join(f"{v:.0f}" for v in row.values()) + " |"
                  for n, row in result["latency_us"].items()]
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "export.json").write_text(json.dumps(result, indent=2))
    text = "\n".join(lines)
    (out_dir / "export.md").write_text(text + "\n")
    return text


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m transmpc_mjx.export", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="trained run folder (config.json + policy/)")
    parser.add_argument("out", type=Path, help="artifact path (the sidecar is OUT.json)")
    parser.add_argument("--batch", action="store_true", help="batch-polymorphic variant (leading dimension b)")
    parser.add_argument("--platforms", default=",".join(DEFAULT_PLATFORMS), help="comma-separated backends")
    args = parser.parse_args(argv)
    path = export_policy(args.run_dir, args.out, batch=args.batch, platforms=tuple(args.platforms.split(",")))
    print(f"wrote {path} ({path.stat().st_size} bytes) and {sidecar_path(path).name}")


if __name__ == "__main__":
    main()
