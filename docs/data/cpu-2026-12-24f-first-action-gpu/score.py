"""The PLAN's rule, applied: per run S_run (worst mean first-action error over N and inputs, seed-1
accuracy states), the mean cost gap per N, the last chunk's val_score; per variant the mean of S_run.
    python docs/data/cpu-2026-12-24f-first-action-gpu/score.py ACCURACY_JSON RUNS_DIR
(here: accuracy-seed1/accuracy.json and docs/data/gpu-2026-12-24f; output in score.txt)
"""
import json
import sys
from pathlib import Path

COMMITTED_S = 0.01707  # checkpoints/vehicle-transmpc-paper on seed 1 (delta, N = 5)
accuracy = json.load(open(sys.argv[1]))["controllers"]
runs = Path(sys.argv[2])
rows = {}
for name, cells in sorted(accuracy.items()):
    s_run = max(cells[n]["first_action"][u]["mean"] for n in cells for u in ("ax", "delta"))
    gaps = {n: cells[n]["cost_gap"]["mean"] for n in cells}
    val = [json.loads(line) for line in open(runs / name / "log.jsonl")][-1]
    eligible = max(gaps.values()) <= 0.005 and val["val_score"] <= 1.024
    rows[name] = (s_run, eligible)
    print(f"{name}: iteration {val['step']}, S_run {100 * s_run:.3f}%, cost gap " +
          " / ".join(f"{100 * g:.3f}" for g in gaps.values()) + f" %, val_score {val['val_score']:.4f}, "
          f"eligible {eligible}")
variants = {}
for name, (s_run, eligible) in rows.items():
    variants.setdefault(name.rsplit("-s", 1)[0], []).append((s_run, eligible, name))
control = sum(s for s, _, _ in variants["fa-w0"]) / len(variants["fa-w0"])
print(f"control score {100 * control:.3f}%")
best = None
for variant, members in variants.items():
    score = sum(s for s, _, _ in members) / len(members)
    both_eligible = all(e for _, e, _ in members) and len(members) == 2
    print(f"{variant}: score {100 * score:.3f}% ({score / control:.2f}x control), both eligible {both_eligible}"
          + (" (the control)" if variant == "fa-w0" else ""))
    ok = variant != "fa-w0" and both_eligible
    if ok and score <= 0.67 * control and (best is None or score < best[0]):
        best = (score, variant, min(members))
if best is None:
    print("rule: no variant wins; nothing is replaced")
else:
    s_run, _, name = best[2]
    print(f"rule: {best[1]} wins; its run {name} (S_run {100 * s_run:.3f}%) "
          + ("replaces the paper checkpoint" if s_run < COMMITTED_S else "is not below the committed 1.707%: nothing replaced"))
