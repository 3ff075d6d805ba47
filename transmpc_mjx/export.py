"""Deployable export: a trained policy as a serialized StableHLO artifact (``jax.export``).

``export_policy(run_dir, "policy.jaxexport")`` bakes the parameters in as constants and writes two
files: the artifact (inputs state (n_x,) float32, padded reference (n_max, n_ref) float32, horizon
int32 scalar; output actions (n_max, n_u) float32) and a JSON sidecar ``<artifact>.json`` with the
sizes, names, bounds and versions. With ``batch=True`` every input and the output get a leading
symbolic batch dimension ``b`` (horizon then has shape (b,)).

``load_exported(path)`` needs only jax and numpy: it deserializes the artifact and returns a
controller with the same input checks and padding as :class:`transmpc_mjx.Controller`. Run as
``python -m transmpc_mjx.export RUN_DIR OUT [--batch]``.
"""
from __future__ import annotations

import argparse
import json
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
    policy, plant, n_max = controller.policy, controller.plant, controller.n_max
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
