#!/usr/bin/env bash
# After the GPU session: unpack the runs of scripts/gpu_jobs.txt into checkpoints/ and run every
# evaluation on this CPU (IPOPT needs casadi, which the GPU machine lacks).
#   bash scripts/eval_gpu_runs.sh RUNS_TGZ [MORE_TGZ ...]   (the runs-<i>.tgz of scripts/gpu_session.sh)
set -eu
TMP=$(mktemp -d)
for tgz in "$@"; do tar xzf "$tgz" -C "$TMP"; done
BUDGET_TAG=${BUDGET_TAG:-3k}  # 1k for docs/data/gpu-job-lists/gpu_jobs_short.txt
B=checkpoints/vehicle-paper-$BUDGET_TAG; P=checkpoints/vehicle-pareto
mkdir -p $B $P
take() {  # take RUN DESTINATION: a run that exists in the archive replaces DESTINATION
  [ -d "$TMP/$1" ] || return 0
  rm -rf "$2"; cp -r "$TMP/$1" "$2"; cp "$TMP/$1.txt" "$2/train.txt" 2>/dev/null || true
}
take vehicle-transmpc-paper-$BUDGET_TAG $B/transmpc
take vehicle-mamba-paper $B/mamba
take vehicle-bigru-paper $B/bigru
take vehicle-ttt-paper $B/ttt
take vehicle-mlp-paper $B/mlp
take vehicle-transmpc-d32 $P/d32
take vehicle-transmpc-d64 $P/d64
take vehicle-transmpc-d128 $P/d128
take diffdrive-smooth-transmpc-paper checkpoints/diffdrive-smooth-transmpc-paper
take diffdrive-smooth-mjx-transmpc-paper checkpoints/diffdrive-smooth-mjx-transmpc-paper
ls -d $B/* $P/* checkpoints/diffdrive-* 2>/dev/null
