"""``load_controller(path, backend="onnxruntime")``: a learned controller run by ONNX Runtime.

``path`` is an exported ``.onnx`` file or a folder of them (written by
``python -m eval export --format onnx``), or a training run folder, which is exported in memory.
The controller is the standalone :class:`.transmpc_onnx.OnnxController` with the package's own
input checks (:class:`transmpc_mjx.controller.InputCheck`) and the plant
object attached, so the evaluation studies can drive it like any controller.
"""
from __future__ import annotations

from pathlib import Path

from transmpc_mjx.controller import InputCheck
from transmpc_mjx.deploy import transmpc_onnx
from transmpc_mjx.plants import get_plant


def package_checks(plant):
    """The input checks of :class:`transmpc_mjx.Controller` for an ONNX controller of ``plant``."""
    checks = {}

    def check(state, reference, meta: dict, fixed_horizon: int | None = None):
        key = (meta["n_max"], fixed_horizon)
        if key not in checks:
            checks[key] = InputCheck(plant, *key)
        return checks[key](state, reference)
    return check


def is_run_folder(path: Path) -> bool:
    from transmpc_mjx.training.horizon_set import MANIFEST

    return path.is_dir() and ((path / "config.json").is_file() or (path / MANIFEST).is_file())


def load_onnx_controller(path, threads: int = 1, spin: bool = False, per_horizon: bool = False,
                         attention: str = "fused", quantize: str | None = None) -> transmpc_onnx.OnnxController:
    """The ONNX Runtime controller of ``path`` (module docstring); ``threads``: intra-op threads,
    ``spin``: busy-waiting workers (:func:`.transmpc_onnx.session_options`). For a run folder,
    ``per_horizon``, ``attention`` and ``quantize`` choose the graphs exported
    (:func:`.onnx_export.graphs_of`); exported graphs are run as they were written."""
    path = Path(path)
    if is_run_folder(path):
        from transmpc_mjx.controller import load_controller

        return onnx_controller(load_controller(path), threads, spin, per_horizon, attention, quantize)
    if quantize is not None:
        raise ValueError(f"{path} holds exported graphs, which run as they were written: quantize when exporting "
                         "(python -m eval export --format onnx --quantize int8) or load the run folder")
    ctrl = transmpc_onnx.load(path, threads=threads, spin=spin)
    ctrl.plant = get_plant(ctrl.meta["plant"], ctrl.meta["dynamics"])
    ctrl.check = package_checks(ctrl.plant)
    return ctrl


def onnx_controller(controller, threads: int = 1, spin: bool = False, per_horizon: bool = False,
                    attention: str = "fused", quantize: str | None = None) -> transmpc_onnx.OnnxController:
    """An in-process Controller or HorizonSet exported in memory and run by ONNX Runtime."""
    from transmpc_mjx.deploy.onnx_export import graphs_of

    options = transmpc_onnx.session_options(threads, spin=spin)
    graphs = [transmpc_onnx.Graph(model, meta, options)
              for _, model, meta in graphs_of(controller, per_horizon, attention, quantize=quantize)]
    return transmpc_onnx.assemble(graphs, check=package_checks(controller.plant), plant=controller.plant)
