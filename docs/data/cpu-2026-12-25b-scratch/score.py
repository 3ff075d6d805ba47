"""PLAN.md's rule, applied. Per candidate: the CPU validation mean over all cells (val_ratio) and worst cell at
N >= 10 (val_score) from validation_cells.txt; S_run and the mean cost gap per N on the seed-1 accuracy states
(accuracy-seed1/, and the last study's file for the incumbent); then the eligibility gates, the replacement and
the two factor readings.
    python docs/data/cpu-2026-12-25b-scratch/score.py        (output: score.txt)
"""
import json
import re
from pathlib import Path

HERE = Path(__file__).parent
INCUMBENT = "vehicle-transmpc-paper"
MARGIN = 0.002


def accuracy_cells(folder: Path) -> dict:
    """The accuracy cells per controller of an ``eval accuracy`` output folder."""
    return json.load(open(folder / "accuracy.json"))["controllers"]


def validation_scores(file: Path) -> dict:
    """(val_score, val_ratio) per run name of a validation_cells.py output."""
    return {m.group(1): (float(m.group(2)), float(m.group(3))) for m in re.finditer(
        r"^(\S+) \(cpu\): val_score ([0-9.]+), val_ratio ([0-9.]+)", file.read_text(), re.M)}


def judge(name: str, cells: dict, val_score: float, val_ratio: float) -> dict:
    """One run's line: S_run (worst mean first-action error over N and both inputs), the cost gap per N, the gates."""
    s_run = max(cells[n]["first_action"][u]["mean"] for n in cells for u in ("ax", "delta"))
    gaps = [cells[n]["cost_gap"]["mean"] for n in cells]
    eligible = max(gaps) <= 0.005 and val_score <= 1.02
    print(f"{name}: val_ratio {val_ratio:.4f}, val_score {val_score:.4f}, S_run {100 * s_run:.3f}%, cost gap "
          + " / ".join(f"{100 * g:.3f}" for g in gaps) + f" % (N = {', '.join(cells)}), eligible {eligible}")
    return {"val_ratio": val_ratio, "s_run": s_run, "eligible": eligible}


if __name__ == "__main__":
    accuracy = {**accuracy_cells(HERE / "accuracy-seed1"),
                INCUMBENT: accuracy_cells(HERE.parent / "cpu-2026-12-25-reach-noise/accuracy-seed1")["wide-big-s2"]}
    validation = validation_scores(HERE / "validation_cells.txt")
    runs = ["r05-s1", "r05-s2", "r10-s1", "r10-s2"]
    rows = {name: judge(name, accuracy[name], *validation[name]) for name in [INCUMBENT] + runs}
    mean = lambda group, key: (rows[f"{group}-s1"][key] + rows[f"{group}-s2"][key]) / 2
    ratio = mean("r10", "s_run") / mean("r05", "s_run")
    print(f"\nfirst action: S_run r10 {100 * mean('r10', 's_run'):.3f}% against r05 {100 * mean('r05', 's_run'):.3f}% = "
          f"{ratio:.2f}x: " + ("reset 1.0 helps from scratch (<= 0.9x)" if ratio <= 0.9 else "no help (> 0.9x)"))
    gap = mean("r10", "val_ratio") - mean("r05", "val_ratio")
    print(f"closed loop: val_ratio r10 {mean('r10', 'val_ratio'):.4f} against r05 {mean('r05', 'val_ratio'):.4f} "
          f"({gap:+.4f}): " + ("the spread matters (> 0.002)" if abs(gap) > MARGIN else "no difference (<= 0.002)"))
    bar = rows[INCUMBENT]["val_ratio"] - MARGIN
    eligible = sorted((row["val_ratio"], name) for name, row in rows.items() if row["eligible"] and name != INCUMBENT)
    if eligible and eligible[0][0] <= bar:
        print(f"\nreplacement: {eligible[0][1]} (val_ratio {eligible[0][0]:.4f} <= {bar:.4f}) replaces checkpoints/{INCUMBENT}")
    else:
        print(f"\nreplacement: no eligible run has val_ratio <= {bar:.4f}; nothing is replaced")
