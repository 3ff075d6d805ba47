"""Each variant of benchmarks/mjx_step.py's JSON files: iterations/s, GPU ops and the kernels with
the most time (when profiled by instance).

    python3 docs/data/gpu-2026-12-25h/summary.py RESULTS.json ...
"""
import json
import sys

for path in sys.argv[1:]:
    for v in json.load(open(path))["results"]["variants"]:
        print(path.rsplit("/", 1)[-1], v["variant"], round(v["steps_per_s"], 2), v.get("op_events"))
        for o in v.get("top_instances", [])[:8]:
            print("   %-60s %8.2f ms %6d" % (o["op"][:60], o["ms"], o["count"]))
