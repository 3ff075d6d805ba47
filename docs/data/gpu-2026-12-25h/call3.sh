#!/usr/bin/env bash
# Third GPU call (PLAN.md): forward+all profiled kernel by kernel with its optimised HLO, and
# forward+all with the products summed another way (product_forms.py; FORMS="reduce leading" for
# both), the processes compiling side by side and timing in turn under one lock.
set -u
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site .whl/*.whl || exit 1
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
mkdir -p "$OUT"; L=$OUT/gpu.lock
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv > "$OUT/gpu.txt"
COMMON="--preset paper --chunk 10 --chunks 3 --lock $L"
python3 benchmarks/mjx_step.py $COMMON --variants forward+all --profile /tmp/prof --hlo "$OUT/hlo" \
  --out "$OUT/mjx_step_kernels.json" > "$OUT/mjx_step_kernels.log" 2>&1 &
for form in ${FORMS:-reduce}; do
  python3 docs/data/gpu-2026-12-25h/product_forms.py --form $form $COMMON --variants forward+all \
    --out "$OUT/form_$form.json" > "$OUT/form_$form.log" 2>&1 &
done
wait
grep -h -A6 "^device" "$OUT"/*.log
python3 - "$OUT/mjx_step_kernels.json" <<'PY'
import json, sys
for v in json.load(open(sys.argv[1]))["results"]["variants"]:
    print(v["variant"], round(v["steps_per_s"], 2), v.get("op_events"))
    for o in v.get("top_instances", []):
        print("   %-60s %8.2f ms %6d" % (o["op"][:60], o["ms"], o["count"]))
PY
