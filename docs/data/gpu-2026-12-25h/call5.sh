#!/usr/bin/env bash
# Fifth GPU call (PLAN.md): the optimised HLO of forward+solves and forward+all, packed in one
# archive ($OUT returns at most 8 files), after one timed call of each.
source docs/data/gpu-2026-12-25h/setup.sh
python3 benchmarks/mjx_step.py --preset paper --chunk 10 --chunks 1 --variants forward+solves forward+all \
  --hlo /tmp/hlo --out "$OUT/mjx_step_hlo.json" > "$OUT/mjx_step_hlo.log" 2>&1
tar czf "$OUT/hlo.tar.gz" -C /tmp hlo && ls -la /tmp/hlo
tail -5 "$OUT/mjx_step_hlo.log"
