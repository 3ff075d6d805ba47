#!/usr/bin/env bash
# Third GPU call (PLAN.md): forward+all profiled kernel by kernel with its optimised HLO, and
# forward+all with the products summed another way (product_forms.py; FORMS="reduce leading" for
# both), the processes compiling side by side and timing in turn under one lock.
source docs/data/gpu-2026-12-25h/setup.sh
L=$OUT/gpu.lock
COMMON="--preset paper --chunk 10 --chunks 3 --lock $L"
python3 benchmarks/mjx_step.py $COMMON --variants forward+all --profile /tmp/prof --hlo "$OUT/hlo" \
  --out "$OUT/mjx_step_kernels.json" > "$OUT/mjx_step_kernels.log" 2>&1 &
for form in ${FORMS:-reduce}; do
  python3 docs/data/gpu-2026-12-25h/product_forms.py --form $form $COMMON --variants forward+all \
    --out "$OUT/form_$form.json" > "$OUT/form_$form.log" 2>&1 &
done
wait
grep -h -A6 "^device" "$OUT"/*.log
python3 docs/data/gpu-2026-12-25h/summary.py "$OUT/mjx_step_kernels.json"
