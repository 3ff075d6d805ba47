"""Benchmark helpers that decide what a GPU session reports: the Pareto front, the profile's top ops,
and the cost-analysis facts the floors rely on (a few seconds, no training)."""
from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import _common  # noqa: E402
import pareto  # noqa: E402
import train_throughput  # noqa: E402


def test_pareto_front_keeps_only_undominated_points():
    points = [{"name": "fast", "latency_us": 50.0, "J_ratio": 1.3}, {"name": "good", "latency_us": 400.0, "J_ratio": 1.01},
              {"name": "worse", "latency_us": 500.0, "J_ratio": 1.2}, {"name": "tie", "latency_us": 50.0, "J_ratio": 1.4}]
    assert pareto.front(points) == ["fast", "good"]


def write_trace(folder: Path, events: list[dict]) -> None:
    folder.mkdir(parents=True)
    with gzip.open(folder / "host.trace.json.gz", "wt") as fh:
        json.dump({"traceEvents": events}, fh)


def test_top_ops_reads_the_device_op_line_only(tmp_path):
    """Time on the "XLA Ops" line counts; the nested "XLA Modules" line and host events do not."""
    meta = [{"ph": "M", "name": "process_name", "pid": 1, "args": {"name": "/device:GPU:0"}},
            {"ph": "M", "name": "thread_name", "pid": 1, "tid": 2, "args": {"name": "XLA Ops"}},
            {"ph": "M", "name": "thread_name", "pid": 1, "tid": 3, "args": {"name": "XLA Modules"}},
            {"ph": "M", "name": "thread_name", "pid": 9, "tid": 9, "args": {"name": "python"}}]
    ops = [{"ph": "X", "pid": 1, "tid": 2, "name": "fusion.1", "dur": 300.0},
           {"ph": "X", "pid": 1, "tid": 2, "name": "dot.2", "dur": 100.0},
           {"ph": "X", "pid": 1, "tid": 2, "name": "fusion.1", "dur": 200.0},
           {"ph": "X", "pid": 1, "tid": 3, "name": "jit_run_chunk", "dur": 600.0},
           {"ph": "X", "pid": 9, "tid": 9, "name": "$python_frame", "dur": 999.0}]
    write_trace(tmp_path / "plugins" / "profile" / "run", meta + ops)
    source, top = train_throughput.top_ops(str(tmp_path))
    assert source == "XLA Ops"
    assert [(op["op"], op["ms"]) for op in top] == [("fusion.1", 0.5), ("dot.2", 0.1)]
    assert top[0]["share"] == pytest.approx(5 / 6)


def test_cost_analysis_facts():
    """The loop-trip probe answers (XLA has counted a scan body once: why the floors also use the
    hand count), FLOPs of a plain product are exact, argument + output bytes come from the memory
    analysis."""
    import jax
    import jax.numpy as jnp

    assert isinstance(_common.cost_counts_loop_trips(), bool)
    _, cost = _common.compile_with_cost(jax.jit(lambda a: a @ a), jnp.ones((32, 32)))
    assert cost["flops"] == pytest.approx(2 * 32 ** 3, rel=0.01)
    assert cost["io_bytes"] == 2 * 32 * 32 * 4
