"""Reduced precision and a second thread for a large policy on the CPU: speed and what they cost.

The paper-size TransMPC (1.26 M parameters) runs its float32 graph at about 4x IPOPT's time on
the 2-core CPU, and its arithmetic (5.4e7 FLOP at N = 20) is already near what one core's float32
GEMMs give. What is left: integer GEMMs (ONNX Runtime's dynamic quantisation: per-channel int8
weights, activations quantised per call), bfloat16 on the CPU's matrix units (AMX; OpenVINO's CPU
plugin runs an ONNX graph in bf16 when asked, ONNX Runtime's CPU kernels have no bf16 GEMM), and a
second intra-op thread (the pool's workers spinning between ops, or sleeping). Variants of the
per-N graph:

    fp32          the export as shipped (ONNX Runtime)
    int8-all      every MatMul quantised (the attention's projections among them; the
                  attention operator itself has no int8 form for its ONNX attributes)
    int8-body     only the wide products (both weight dimensions >= 64), the package's
                  ``quantize="int8"`` (transmpc_mjx.deploy.quantize): the feature embedding and
                  the action head's output, where the inputs' and outputs' range is, stay float32
    ov-f32, ov-bf16   the same float32 graph run by OpenVINO's CPU plugin at that inference
                  precision (needs ``pip install openvino``; not a package dependency)

Each variant is timed at batch 1 beside IPOPT warm-started in the same run (``run_timing``),
its actions are compared with the float32 graph's on seeded problems, and it drives the
benchmark closed loop (J on ``sine`` and ``dlc``), so speed and accuracy sit side by side.

    python benchmarks/reduced_precision_latency.py checkpoints/vehicle-transmpc-paper --horizons 10 20 --out DIR
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import _common as c
import numpy as np
import onnx

from transmpc_mjx.controller import load_controller
from transmpc_mjx.deploy import transmpc_onnx
from transmpc_mjx.deploy.onnx_export import policy_model, sidecar
from transmpc_mjx.deploy.quantize import MIN_WIDTH, quantize_int8
from transmpc_mjx.deploy.runtime import package_checks
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
from transmpc_mjx.evaluation.timing import run_timing
from transmpc_mjx.export import sample_problems

def quantised(model: onnx.ModelProto, variant: str) -> bytes:
    """The model with the variant's products in int8 (the library's dynamic quantisation), serialised."""
    if variant == "fp32":
        return model.SerializeToString()
    return quantize_int8(model, min_width=1 if variant == "int8-all" else MIN_WIDTH)[0]


class OpenVinoGraph:
    """A graph run by OpenVINO's CPU plugin, called like :class:`transmpc_onnx.Graph`."""

    def __init__(self, model: bytes, meta: dict, precision: str, threads: int):
        import openvino as ov

        core = ov.Core()
        compiled = core.compile_model(core.read_model(model, b""), "CPU", {
            "INFERENCE_PRECISION_HINT": precision, "INFERENCE_NUM_THREADS": str(threads),
            "PERFORMANCE_HINT": "LATENCY", "NUM_STREAMS": "1"})
        self.meta, self.request = meta, compiled.create_infer_request()

    def __call__(self, state: np.ndarray, reference: np.ndarray) -> np.ndarray:
        self.request.infer({"state": state.astype(np.float32), "reference": reference.astype(np.float32)})
        return self.request.get_output_tensor(0).data.astype(float)


def openvino_precision(variant: str) -> str | None:
    """The inference precision of an OpenVINO variant (``ov-bf16``: ``bf16``); None for ONNX Runtime's."""
    return variant[len("ov-"):] if variant.startswith("ov-") else None


def runtime_settings(variant: str, threads: list[int]) -> list[tuple[int, bool]]:
    """``(threads, spinning)`` pairs a variant is timed with: each thread count, and with more
    than one thread ONNX Runtime's pool both sleeping and spinning (OpenVINO has no such switch)."""
    can_spin = openvino_precision(variant) is None
    return [(count, spin) for count in threads for spin in ([False, True] if count > 1 and can_spin else [False])]


def graph_runner(controller, variant: str, count: int, spin: bool, n: int, data: bytes):
    """One serialised per-N graph as a callable of (state, reference), on the variant's runtime."""
    meta = sidecar(controller, data, [n], True, "fused", None, controller.name)
    precision = openvino_precision(variant)
    if precision is not None:
        return OpenVinoGraph(data, meta, precision, count)
    return transmpc_onnx.Graph(data, meta, transmpc_onnx.session_options(count, spin=spin))


def controllers(controller, horizons, variants, threads):
    """``{"<variant> <threads>t[ spin]": OnnxController}``, one fixed-shape graph per horizon."""
    models = {n: policy_model(controller.policy, controller.params, horizon=n) for n in horizons}
    built = {}
    for variant in variants:
        # OpenVINO takes the float32 graph and lowers its precision itself
        graphs = {n: quantised(model, "fp32" if openvino_precision(variant) else variant) for n, model in models.items()}
        for count, spin in runtime_settings(variant, threads):
            runners = [graph_runner(controller, variant, count, spin, n, data) for n, data in graphs.items()]
            built[f"{variant} {count}t{' spin' if spin else ''}"] = transmpc_onnx.assemble(
                runners, check=package_checks(controller.plant), plant=controller.plant)
    return built


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--horizons", type=int, nargs="+", default=[10, 20])
    parser.add_argument("--variants", nargs="+", default=["fp32", "int8-all", "int8-body"])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--rounds", type=int, default=3, help="timing runs, each with IPOPT in it")
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--problems", type=int, default=200)
    parser.add_argument("--offsets", type=float, nargs="+", default=[0.0, 10.0, 50.0, 100.0],
                        help="metres the problems are moved along x for the position check")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    if 1 not in args.threads or "fp32" not in args.variants:
        parser.error("--threads needs 1 and --variants fp32: the one-thread float32 graph is the accuracy reference")
    controller = load_controller(args.checkpoint)
    plant = controller.plant
    built = controllers(controller, args.horizons, args.variants, args.threads)
    one_thread = {name.split()[0]: ctrl for name, ctrl in built.items() if name.endswith(" 1t")}

    problems = sample_problems(plant, controller.n_max, args.horizons, count=args.problems, seed=0)
    # The sampled problems lie within a metre of the origin; a car is anywhere. The same problems
    # moved along x (state px and every reference row's x) show precision lost on raw positions.
    longest = max(args.horizons)
    checks = {**{n: problems[n] for n in args.horizons}, **{("x", d): moved(*problems[longest], d) for d in args.offsets}}
    float32 = {key: actions(one_thread["fp32"], *pair) for key, pair in checks.items()}
    errors = {name: {key: error(actions(ctrl, *checks[key]), float32[key], plant) for key in checks}
              for name, ctrl in one_thread.items()}
    action_error = {name: {n: e[n] for n in args.horizons} for name, e in errors.items()}
    at_offsets = {name: {d: e[("x", d)]["mean_rel_half_range"] for d in args.offsets} for name, e in errors.items()}
    metrics, _ = run_closed_loop(plant, one_thread, ["sine", "dlc"], args.horizons, progress=False)
    closed = {name: {path: {n: m["J"] for n, m in runs.items()} for path, runs in by_path.items()}
              for name, by_path in metrics.items()}
    rounds = [run_timing(plant, built, args.horizons, n_calls=args.calls, batch_sizes=(), progress=False)
              for _ in range(args.rounds)]
    results = {"wide": MIN_WIDTH, "action_error_vs_fp32": action_error, "action_error_at_offsets": at_offsets,
               "offsets_at_horizon": longest, "closed_loop_J": closed,
               "timing": [{key: r[key] for key in ("machine", "ipopt", "controllers", "ratio")} for r in rounds]}
    c.write_json(args.out / "reduced_precision_latency.json", args, results)
    text = report(results, args.horizons)
    (args.out / "reduced_precision_latency.md").write_text(text + "\n")
    print(text)


def actions(ctrl, states, references) -> np.ndarray:
    return np.stack([ctrl(s, r) for s, r in zip(states, references)])


def error(got: np.ndarray, want: np.ndarray, plant) -> dict:
    """Largest and mean |action difference| (the mean in units of each input's half range)."""
    scale = (np.asarray(plant.u_high) - np.asarray(plant.u_low)) / 2
    return {"max_abs": float(np.abs(got - want).max()), "mean_rel_half_range": float((np.abs(got - want) / scale).mean())}


def moved(states, references, offset: float):
    """The problems with the car and its reference ``offset`` metres further along x."""
    states, references = states.copy(), references.copy()
    states[:, 0] += offset
    references[..., 0] += offset
    return states, references


def report(results: dict, horizons) -> str:
    """A Markdown table: per variant and thread setting, the range over the rounds of the median
    time, the largest p99, the ratio to IPOPT, J against the float32 graph's, the action error."""
    timing, fp32 = results["timing"], results["closed_loop_J"]["fp32"]
    lines = ["| variant | " + " | ".join(f"N = {n}: µs median (worst p99), x IPOPT" for n in horizons)
             + " | J / J fp32 (sine, dlc; each N) | mean action error, % of half range (each N) |",
             "| --- |" + " --- |" * (len(horizons) + 2)]
    for name in timing[0]["controllers"]:
        variant = name.split()[0]
        cells = []
        for n in horizons:
            times = [1e6 * r["controllers"][name][n]["wall"] for r in timing]
            p99 = max(1e6 * r["controllers"][name][n]["wall_p99"] for r in timing)
            ratios = [r["ratio"][name][n]["wall"] for r in timing]
            cells.append(f"{min(times):.0f}-{max(times):.0f} ({p99:.0f}), {min(ratios):.1f}-{max(ratios):.1f}x")
        J = results["closed_loop_J"][variant]
        rel = ", ".join(f"{J[path][n] / fp32[path][n]:.4f}" for path in J for n in J[path])
        err = ", ".join(f"{100 * e['mean_rel_half_range']:.2f}" for e in results["action_error_vs_fp32"][variant].values())
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {rel} | {err} |")
    ipopt = "; ".join(f"N = {n}: {min(r['ipopt'][n]['wall'] for r in timing) * 1e3:.2f}-"
                      f"{max(r['ipopt'][n]['wall'] for r in timing) * 1e3:.2f} ms" for n in horizons)
    offsets = next(iter(results["action_error_at_offsets"].values()))
    lines += ["", f"IPOPT, warm-started, in the same runs: {ipopt}. {timing[0]['machine']}. The J and action-error "
              "cells of a 2-thread row are its 1-thread graph's (the same graph).", "",
              f"Mean action error (% of half range, N = {results['offsets_at_horizon']}) with the problems moved along x:", "",
              "| variant | " + " | ".join(f"{d:g} m" for d in offsets) + " |", "| --- |" + " --- |" * len(offsets)]
    lines += [f"| {name} | " + " | ".join(f"{100 * e:.2f}" for e in by_offset.values()) + " |"
              for name, by_offset in results["action_error_at_offsets"].items()]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
