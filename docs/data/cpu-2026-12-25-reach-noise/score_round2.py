"""PLAN.md's second-round rule, applied (seed-1 accuracy states, CPU validation).
    python docs/data/cpu-2026-12-25-reach-noise/score_round2.py        (output: score_round2.txt)
"""
import json
from pathlib import Path

from scoring import cpu_val_scores, judge

HERE = Path(__file__).parent
CHECKPOINT_S = 0.01181  # the checkpoint (wide-big-s2 of the first round), score.txt
accuracy = json.load(open(HERE / "accuracy-seed1-round2/accuracy.json"))["controllers"]
cpu_val = cpu_val_scores(HERE / "validation_on_cpu-round2.txt")
gpu_val = {name: json.loads((HERE.parent / "gpu-2026-12-25b" / name / "log.jsonl").read_text().splitlines()[-1])["val_score"]
           for name in accuracy}  # reported beside the CPU value, not used by the rule
rows = {name: judge(name, cells, cpu_val[name], f"{gpu_val[name]:.4f}") for name, cells in accuracy.items()}
score = {v: (rows[f"{v}-s1"][0] + rows[f"{v}-s2"][0]) / 2 for v in ("more", "ep25")}
print(f"\nmore: score {100 * score['more']:.3f}% = {score['more'] / CHECKPOINT_S:.2f}x the checkpoint's S_run: "
      + ("further descent (<= 0.9x)" if score["more"] <= 0.9 * CHECKPOINT_S else "a plateau (> 0.9x)"))
print(f"ep25: score {100 * score['ep25']:.3f}% = {score['ep25'] / score['more']:.2f}x more's: "
      + ("helps (<= 0.9x)" if score["ep25"] <= 0.9 * score["more"] else "does not help (> 0.9x)"))
winners = sorted((s, n) for n, (s, ok) in rows.items() if ok and s <= 0.9 * CHECKPOINT_S)
print("\nreplacement: " + (f"{winners[0][1]} replaces the checkpoint" if winners
                           else "none eligible at <= 0.9x the checkpoint's S_run; nothing is replaced"))
