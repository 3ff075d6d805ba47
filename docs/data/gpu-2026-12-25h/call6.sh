#!/usr/bin/env bash
# Sixth GPU call (PLAN.md): forward+all against forward+all with the gathers and scatter-adds of
# constant indices written out (product_forms.py --indexing), on the vehicle (profiled, the new
# program's HLO written) and on the robot; one process per program under one lock. Logs and HLO
# come back in one archive ($OUT returns at most 8 files). Run at commit ef0d0e4; since linalg="all"
# includes the indexing, product_forms.py has no --indexing and this script is its record only.
source docs/data/gpu-2026-12-25h/setup.sh
mkdir -p /tmp/logs; L=$OUT/gpu.lock
COMMON="--preset paper --chunk 10 --chunks 3 --lock $L --variants forward+all"
python3 benchmarks/mjx_step.py $COMMON --profile /tmp/prof_base --out "$OUT/vehicle_all.json" > /tmp/logs/vehicle_all.log 2>&1 &
python3 docs/data/gpu-2026-12-25h/product_forms.py --indexing $COMMON --profile /tmp/prof_idx --hlo /tmp/logs/hlo_indexing \
  --out "$OUT/vehicle_all_indexing.json" > /tmp/logs/vehicle_all_indexing.log 2>&1 &
python3 benchmarks/mjx_step.py $COMMON --plant diffdrive-smooth --out "$OUT/robot_all.json" > /tmp/logs/robot_all.log 2>&1 &
python3 docs/data/gpu-2026-12-25h/product_forms.py --indexing $COMMON --plant diffdrive-smooth \
  --out "$OUT/robot_all_indexing.json" > /tmp/logs/robot_all_indexing.log 2>&1 &
wait
rm -f "$L"
tar czf "$OUT/logs.tar.gz" -C /tmp logs
grep -h -A3 "^device" /tmp/logs/*.log
python3 docs/data/gpu-2026-12-25h/summary.py "$OUT"/*.json
