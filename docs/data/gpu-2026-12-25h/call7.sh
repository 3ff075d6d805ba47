#!/usr/bin/env bash
# Seventh GPU call (PLAN.md): the library as changed after the sixth call (linalg="all" writes out
# constant-index gathers and scatter-adds too), against the library's linear algebra, vehicle and
# robot, each plant's two variants in one process (first losses compared), under one lock.
source docs/data/gpu-2026-12-25h/setup.sh
L=/tmp/gpu.lock
COMMON="--preset paper --chunk 10 --chunks 3 --lock $L --variants forward+library forward+all"
python3 benchmarks/mjx_step.py $COMMON --out "$OUT/vehicle.json" > "$OUT/vehicle.log" 2>&1 &
python3 benchmarks/mjx_step.py $COMMON --plant diffdrive-smooth --out "$OUT/robot.json" > "$OUT/robot.log" 2>&1 &
wait
grep -h -A4 "^device" "$OUT"/*.log
python3 docs/data/gpu-2026-12-25h/summary.py "$OUT"/*.json
