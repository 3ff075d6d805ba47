"""PLAN.md's rule, applied. Per run: S_run (worst mean first-action error over N and inputs on the seed-1
accuracy states), the mean cost gap per N, the worst validation J / J_IPOPT at N >= 10 on the CPU
(validation_on_cpu.txt) and the GPU log's last chunk; per variant the mean S_run against the control's.
    python docs/data/cpu-2026-12-25-reach-noise/score.py        (output: score.txt)
"""
import json
from pathlib import Path

from scoring import cpu_val_scores, judge

HERE = Path(__file__).parent
LAST = HERE.parent / "cpu-2026-12-24f-first-action-gpu"
accuracy = {**json.load(open(LAST / "accuracy-seed1/accuracy.json"))["controllers"],
            **json.load(open(HERE / "accuracy-seed1/accuracy.json"))["controllers"]}
cpu_val = cpu_val_scores(LAST / "validation_on_cpu.txt", HERE / "validation_on_cpu.txt")
GPU_LOGS = {"vehicle-transmpc-paper": None, "fa-w0-s1": HERE.parent / "gpu-2026-12-24f", "fa-w0-s2": HERE.parent / "gpu-2026-12-24f"}


def gpu_val_score(name: str) -> str:
    """The training log's last val_score (GPU), reported beside the CPU value, not used by the rule."""
    folder = GPU_LOGS.get(name, HERE.parent / "gpu-2026-12-25")
    if folder is None:
        return "1.021 (the run's last chunk)"
    last = (folder / name / "log.jsonl").read_text().splitlines()[-1]
    return f"{json.loads(last)['val_score']:.4f}"


candidates = ["vehicle-transmpc-paper", "fa-w0-s1", "fa-w0-s2", "wide-s1", "wide-s2", "big-s1", "big-s2",
              "wide-big-s1", "wide-big-s2"]
rows = {name: judge(name, accuracy[name], cpu_val[name], gpu_val_score(name)) for name in candidates}
control = (rows["fa-w0-s1"][0] + rows["fa-w0-s2"][0]) / 2
print(f"\ncontrol (fa-w0) score {100 * control:.3f}%")
for variant in ("wide", "big", "wide-big"):
    score = (rows[f"{variant}-s1"][0] + rows[f"{variant}-s2"][0]) / 2
    print(f"{variant}: score {100 * score:.3f}% = {score / control:.2f}x the control: "
          + ("helps (<= 0.9x)" if score <= 0.9 * control else "does not help (> 0.9x)"))
eligible = [(s, name) for name, (s, ok) in rows.items() if ok]
if eligible:
    s, name = min(eligible)
    print(f"\nreplacement: {name} (S_run {100 * s:.3f}%) replaces checkpoints/vehicle-transmpc-paper")
else:
    print("\nreplacement: no candidate is eligible; nothing is replaced")
