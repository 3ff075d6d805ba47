#!/usr/bin/env bash
# Fourth GPU call (PLAN.md): forward+solves and forward+all profiled kernel by kernel with their
# optimised HLO, beside forward+all with only the contractions over at most 3 or 4 elements written
# out (product_forms.py --max-product), each profiled with its HLO; one process per program,
# compiling side by side and timing in turn under one lock.
source docs/data/gpu-2026-12-25h/setup.sh
L=$OUT/gpu.lock
COMMON="--preset paper --chunk 10 --chunks 3 --lock $L"
python3 benchmarks/mjx_step.py $COMMON --variants forward+solves forward+all --profile /tmp/prof \
  --hlo "$OUT/hlo" --out "$OUT/mjx_step_kernels.json" > "$OUT/mjx_step_kernels.log" 2>&1 &
for k in ${MAX_PRODUCTS:-3 4}; do
  python3 docs/data/gpu-2026-12-25h/product_forms.py --max-product $k $COMMON --variants forward+all \
    --profile /tmp/prof$k --hlo "$OUT/hlo_max$k" --out "$OUT/max_product_$k.json" > "$OUT/max_product_$k.log" 2>&1 &
done
wait
grep -h -A6 "^device" "$OUT"/*.log
python3 docs/data/gpu-2026-12-25h/summary.py "$OUT"/*.json
