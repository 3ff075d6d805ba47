"""Print the key numbers of the JSON files that scripts/gpu_bench.sh wrote into one folder.

    python benchmarks/summarize.py $OUT
"""
from __future__ import annotations

import json
import sys
from pathlib import Path


def g(value, digits: int = 4) -> str:
    return "-" if value is None else f"{value:.{digits}g}" if isinstance(value, float) else str(value)


def summarize(folder: Path) -> None:
    for path in sorted(folder.glob("*.json")):
        record = json.loads(path.read_text())
        env, r = record.get("environment", {}), record.get("results")
        print(f"== {path.name}: {env.get('device_kind')} jax {env.get('jax_version')} {env.get('date_utc')}")
        if path.name.startswith("gpu_ceilings"):
            print("  " + ", ".join(f"{k} {g(v)}" for k, v in r["ceilings"].items()))
            print(f"  default f32 matmul behaves as {r['default_f32_behaves_as']} "
                  f"({', '.join(f'{k} {g(v, 3)}' for k, v in r['matmul_errors'].items())}); "
                  f"XLA counts loop trips: {r['xla_counts_loop_trips']}")
            for w in r["workloads"]:
                print(f"  {w['workload']} (batch {w['batch']}): xla {g(w['xla_flops'])} FLOP, hand {g(w['hand_matmul_flops'])}, "
                      f"least bytes {g(w['io_bytes'])}, xla bytes {g(w['xla_bytes'])}; floor {g(w['floor_flops_s'])} s "
                      f"(flops) / {g(w['floor_bytes_s'])} s (bytes); measured {g(w['measured_s'])} s = "
                      f"{g(w['over_floor'], 3)}x floor, {g(w['of_f32_default_rate'], 3)} of the f32 rate")
        elif path.name.startswith("train"):
            print(f"  {r['policy']} {r['dynamics']} unroll {r.get('rollout_unroll', 1)} {r.get('model', {}).get('dtype', 'float32')} "
                  f"{r['parameters']} params, batch {r['batch']}: "
                  f"{g(r['steps_per_s'])} steps/s, {g(r['samples_per_s'])} samples/s, {g(r['env_steps_per_s'])} env steps/s, "
                  f"step {g(r['step_ms'])} ms (sample {g(r.get('sample_ms'))}, learn {g(r.get('learn_ms'))}); "
                  f"compile {g(r.get('compile_s', r.get('first_chunk_s')), 3)} s")
            for op in r.get("top_ops", [])[:8]:
                print(f"    {g(op['share'], 2):>6}  {g(op['ms'])} ms  {op['op']}")
        elif path.name.startswith("batch_throughput"):
            for row in r["rows"]:
                print(f"  {row['dtype']:>8} batch {row['batch']:>8}: {g(row.get('seq_per_s'))} seq/s, "
                      f"{g(row.get('of_bf16_ceiling'), 3)} of bf16 matmul rate {row.get('skipped', '')}")
            for name in ("f32", "bf16"):
                a = r["accuracy"][name]
                print(f"  {name} vs f32 highest: rel {g(a['rel_error'], 3)}, max |du|/range "
                      f"{ {k: round(v, 5) for k, v in a['max_abs_over_range'].items()} }, |dV|/V mean "
                      f"{g(a['V_rel_diff_mean'], 3)} max {g(a['V_rel_diff_max'], 3)}, V ratio {g(a['V_mean_ratio'], 6)}")
        else:
            print("  " + json.dumps(r)[:300])


if __name__ == "__main__":
    summarize(Path(sys.argv[1] if len(sys.argv) > 1 else "."))
