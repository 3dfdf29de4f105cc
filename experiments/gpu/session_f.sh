#!/usr/bin/env bash
# Session 2, GPU call 1 (issues 2 and 4): env steps/s of the JAX physics backend at 4,096/8,192 envs with
# MetaWorld's same-machine rate; train frames/s with 16 envs per seed (1 and 8 seeds); then issue 4's oracle
# learning check, drawer-close-v3 and button-press-topdown-v3 side by side (two processes share the GPU).
# Knobs: SKIP_ENV, SKIP_TRAIN_BENCH, LEARN_TASKS, LEARN_FRAMES, *_LIMIT (seconds).
# Usage (repo root, GPU machine): OUT=/path [SKIP_ENV=1] bash experiments/gpu/session_f.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_f}; mkdir -p "$OUT"
log() { echo "[$(date +%T)] $*" | tee -a "$OUT/log.txt"; }
part() {  # part NAME LIMIT CMD... : stdout -> $OUT/NAME.jsonl, stderr tail -> log
  local name=$1 limit=$2; shift 2
  log "start $name (limit ${limit}s): $*"
  timeout "$limit" "$@" >> "$OUT/$name.jsonl" 2> "/tmp/$name.err"; local rc=$?
  tail -n 4 "/tmp/$name.err" >> "$OUT/log.txt"; log "end $name rc=$rc"
}
log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader)"
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.85
[ "${SKIP_ENV:-0}" = 1 ] || part env "${ENV_LIMIT:-140}" python3 -m robocot_jax.bench env --tasks drawer-open-v3 --batch 4096 8192 --steps 200 \
  --repeats 2 --metaworld-steps 500 --json
[ "${SKIP_TRAIN_BENCH:-0}" = 1 ] || part train_bench "${BENCH_LIMIT:-90}" python3 -m robocot_jax.bench train --method oracle --obs state --seeds 1,8 \
  --envs-per-seed 16 --iters 2 --json
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.4
LEARN_LIMIT=${LEARN_LIMIT:-290}
LEARN_TASKS=${LEARN_TASKS:-drawer-close-v3 button-press-topdown-v3}
for task in $LEARN_TASKS; do
  log "start learn $task (limit ${LEARN_LIMIT}s)"
  ( timeout "$LEARN_LIMIT" python3 -m robocot_jax.train --task "$task" --method oracle --obs state --seeds 0,1,2 \
      --envs_per_seed 16 --frames ${LEARN_FRAMES:-200000} --video false --out "/tmp/runs/check_$task" > "/tmp/learn_$task.log" 2>&1
    echo "[$(date +%T)] end learn $task rc=$?" >> "$OUT/log.txt" ) &
done
wait
for task in $LEARN_TASKS; do
  tail -n 8 "/tmp/learn_$task.log" >> "$OUT/log.txt"
  cp "/tmp/runs/check_$task/eval.csv" "$OUT/eval_$task.csv" 2>/dev/null || ls "/tmp/runs/check_$task" >> "$OUT/log.txt" 2>&1
  cp "/tmp/runs/check_$task/train.csv" "$OUT/train_$task.csv" 2>/dev/null
done
log done
