"""PLAN.md's second step, read as written: S_run of the 6-layer encoder against the 3-layer one (10 000 iterations,
reset spread 1.0, seed 1) on the seed-1 accuracy states, with their cost gaps and CPU validation beside them.
    python docs/data/cpu-2026-12-25b-scratch/score_depth.py        (output: score_depth.txt)
"""
from score import HERE, accuracy_cells, judge, validation_scores

accuracy = accuracy_cells(HERE / "accuracy-seed1-depth")
validation = validation_scores(HERE / "validation_cells-depth.txt")
rows = {name: judge(name, accuracy[name], *validation[name]) for name in ("d3-10k", "d6-10k")}
ratio = rows["d6-10k"]["s_run"] / rows["d3-10k"]["s_run"]
reading = ("the encoder's depth limits the first action" if ratio <= 0.8 else
           "depth does not limit it" if 0.9 <= ratio <= 1.1 else
           "undecided (between the reading's bands)" if ratio < 0.9 else "outside the reading's bands (depth hurts)")
print(f"\nS_run d6 / d3 = {ratio:.2f}x: {reading}")
