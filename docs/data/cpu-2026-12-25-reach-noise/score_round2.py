"""PLAN.md's second-round rule, applied (seed-1 accuracy states, CPU validation).
    python docs/data/cpu-2026-12-25-reach-noise/score_round2.py        (output: score_round2.txt)
"""
import json
import re
from pathlib import Path

HERE = Path(__file__).parent
CHECKPOINT_S = 0.01181  # the checkpoint (wide-big-s2 of the first round), score.txt
accuracy = json.load(open(HERE / "accuracy-seed1-round2/accuracy.json"))["controllers"]
cpu_val = {m.group(1): float(m.group(2)) for m in re.finditer(
    r"^(\S+) \(cpu\): val_score ([0-9.]+)", (HERE / "validation_on_cpu-round2.txt").read_text(), re.M)}
gpu_val = {name: json.loads((HERE.parent / "gpu-2026-12-25b" / name / "log.jsonl").read_text().splitlines()[-1])["val_score"]
           for name in accuracy}  # reported beside the CPU value, not used by the rule
rows = {}
for name, cells in accuracy.items():
    s_run = max(cells[n]["first_action"][u]["mean"] for n in cells for u in ("ax", "delta"))
    gaps = [cells[n]["cost_gap"]["mean"] for n in cells]
    rows[name] = (s_run, max(gaps) <= 0.005 and cpu_val[name] <= 1.02)
    print(f"{name}: S_run {100 * s_run:.3f}%, cost gap " + " / ".join(f"{100 * g:.3f}" for g in gaps)
          + f" % (N = {', '.join(cells)}), CPU val_score {cpu_val[name]:.4f} (GPU log {gpu_val[name]:.4f}), "
          f"eligible {rows[name][1]}")
score = {v: (rows[f"{v}-s1"][0] + rows[f"{v}-s2"][0]) / 2 for v in ("more", "ep25")}
print(f"\nmore: score {100 * score['more']:.3f}% = {score['more'] / CHECKPOINT_S:.2f}x the checkpoint's S_run: "
      + ("further descent (<= 0.9x)" if score["more"] <= 0.9 * CHECKPOINT_S else "a plateau (> 0.9x)"))
print(f"ep25: score {100 * score['ep25']:.3f}% = {score['ep25'] / score['more']:.2f}x more's: "
      + ("helps (<= 0.9x)" if score["ep25"] <= 0.9 * score["more"] else "does not help (> 0.9x)"))
winners = sorted((s, n) for n, (s, ok) in rows.items() if ok and s <= 0.9 * CHECKPOINT_S)
print("\nreplacement: " + (f"{winners[0][1]} replaces the checkpoint" if winners
                           else "none eligible at <= 0.9x the checkpoint's S_run; nothing is replaced"))
