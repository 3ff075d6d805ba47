"""The PLAN's rule on the validation paths: for each MJX fine-tune, J / J_source per cell on the contact twin and
in MJX (the source: the analytic checkpoint they were fine-tuned from), eligibility (worst MJX cell <= 1.02, worst
twin cell <= 1.05) and the choice (lowest mean twin ratio among the eligible).
    python docs/data/gpu-2026-12-25f/score.py VAL_CONTACT_DIR VAL_MJX_DIR      (output: score.txt)
"""
import json
import sys
from pathlib import Path

SOURCE = "vehicle-transmpc-paper"
COMMITTED = "vehicle-mjx-transmpc-paper-finetune"
BOUNDS = {"twin": 1.05, "MJX": 1.02}

tables = {plant: json.loads((Path(folder) / "closed_loop.json").read_text())
          for plant, folder in zip(("twin", "MJX"), sys.argv[1:3])}
candidates = [name for name in tables["twin"] if name not in (SOURCE, "ipopt")]
scores = {}
for name in candidates:
    row = {}
    for plant, table in tables.items():
        ratios = {f"{path}/N{n}": cell["J"] / table[SOURCE][path][n]["J"]
                  for path, cells in table[name].items() for n, cell in cells.items()}
        row[plant] = ratios
    scores[name] = row
    twin, mjx = row["twin"].values(), row["MJX"].values()
    eligible = max(mjx) <= BOUNDS["MJX"] and max(twin) <= BOUNDS["twin"]
    worst = {plant: max(row[plant], key=row[plant].get) for plant in row}
    print(f"{name:38s} twin mean {sum(twin) / len(twin):.4f} worst {max(twin):.4f} ({worst['twin']}) | "
          f"MJX mean {sum(mjx) / len(mjx):.4f} worst {max(mjx):.4f} ({worst['MJX']}) | "
          f"{'eligible' if eligible else 'not eligible'}")
    row["eligible"], row["twin_mean"] = eligible, sum(twin) / len(twin)
new = [n for n in candidates if n != COMMITTED and scores[n]["eligible"]]
chosen = min(new, key=lambda n: scores[n]["twin_mean"]) if new else None
committed = scores.get(COMMITTED)
if chosen is None:
    print("rule: no new candidate is eligible; nothing replaces the committed MJX fine-tune")
elif committed and committed["eligible"] and committed["twin_mean"] <= scores[chosen]["twin_mean"]:
    print(f"rule: {chosen} is the best eligible new candidate but the committed fine-tune is eligible and lower: kept")
else:
    print(f"rule: {chosen} replaces the committed MJX fine-tune")
print("\nper cell (twin | MJX):")
for name in candidates:
    print(name)
    for cell in scores[name]["twin"]:
        print(f"  {cell:22s} {scores[name]['twin'][cell]:.4f} | {scores[name]['MJX'][cell]:.4f}")
