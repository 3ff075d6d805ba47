"""What both rounds' rules read per run (score.py, score_round2.py): S_run, the worst mean first-action error over
the scored N and both inputs on the seed-1 accuracy states; the mean cost gap per N; and the eligibility gates
(cost gap <= 0.5% at every N, CPU validation <= 1.02)."""
import re
from pathlib import Path


def cpu_val_scores(*files: Path) -> dict:
    """``val_score`` per run name from validation_on_cpu.py outputs."""
    return {Path(m.group(1)).name: float(m.group(2)) for text in files
            for m in re.finditer(r"^(\S+) \(cpu\): val_score ([0-9.]+)", text.read_text(), re.M)}


def judge(name: str, cells: dict, cpu_val: float, gpu_val: str) -> tuple[float, bool]:
    """(S_run, eligible) of one run's accuracy cells, printing its line of the score file."""
    s_run = max(cells[n]["first_action"][u]["mean"] for n in cells for u in ("ax", "delta"))
    gaps = [cells[n]["cost_gap"]["mean"] for n in cells]
    eligible = max(gaps) <= 0.005 and cpu_val <= 1.02
    print(f"{name}: S_run {100 * s_run:.3f}%, cost gap " + " / ".join(f"{100 * g:.3f}" for g in gaps)
          + f" % (N = {', '.join(cells)}), CPU val_score {cpu_val:.4f} (GPU log {gpu_val}), eligible {eligible}")
    return s_run, eligible
