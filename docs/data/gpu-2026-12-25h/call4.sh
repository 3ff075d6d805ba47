#!/usr/bin/env bash
# Fourth GPU call (PLAN.md): forward+solves and forward+all profiled kernel by kernel with their
# optimised HLO, beside forward+all with only the contractions over at most 3 or 4 elements written
# out (product_forms.py --max-product), each profiled with its HLO; one process per program,
# compiling side by side and timing in turn under one lock.
set -u
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site .whl/*.whl || exit 1
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
mkdir -p "$OUT"; L=$OUT/gpu.lock
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv > "$OUT/gpu.txt"
COMMON="--preset paper --chunk 10 --chunks 3 --lock $L"
python3 benchmarks/mjx_step.py $COMMON --variants forward+solves forward+all --profile /tmp/prof \
  --hlo "$OUT/hlo" --out "$OUT/mjx_step_kernels.json" > "$OUT/mjx_step_kernels.log" 2>&1 &
for k in ${MAX_PRODUCTS:-3 4}; do
  python3 docs/data/gpu-2026-12-25h/product_forms.py --max-product $k $COMMON --variants forward+all \
    --profile /tmp/prof$k --hlo "$OUT/hlo_max$k" --out "$OUT/max_product_$k.json" > "$OUT/max_product_$k.log" 2>&1 &
done
wait
grep -h -A6 "^device" "$OUT"/*.log
python3 - "$OUT"/*.json <<'PY'
import json, sys
for path in sys.argv[1:]:
    for v in json.load(open(path))["results"]["variants"]:
        print(path.rsplit("/", 1)[-1], v["variant"], round(v["steps_per_s"], 2), v.get("op_events"))
        for o in v.get("top_instances", [])[:8]:
            print("   %-60s %8.2f ms %6d" % (o["op"][:60], o["ms"], o["count"]))
PY
