#!/usr/bin/env bash
# Session 5, GPU call 2 (~560 s; the machine warm from session_k.sh, carrying wheels_warp/b for session_l.sh): issue 6's full-scale default encoder (train_default_encoder.sh: heldout caption
# corpus -> pretraining -> reward-quality report on the paper tasks) and, beside it, issue 4's
# button-press-topdown-v3 learning check with DrQ-v2's decaying std (oracle reward, state obs, 3 seeds x 16
# envs).  They share the GPU (both are slower than alone); the learn run's CSVs are copied into $OUT every 10 s.
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_m.sh
set -uo pipefail
[ -d wheels ] || { echo "wheels/ missing: a fresh machine, not the warm one of the previous call; stopping"; exit 3; }
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_m}; mkdir -p "$OUT"
log() { echo "[$(date +%T)] $*" | tee -a "$OUT/log.txt"; }
task=button-press-topdown-v3; std=${STD:-linear(1.0,0.1,100000)}
log "start learn $task std $std (limit ${LEARN_LIMIT:-540}s)"
( XLA_PYTHON_CLIENT_MEM_FRACTION=0.4 timeout "${LEARN_LIMIT:-540}" python3 -m robocot_jax.train --task $task --method oracle \
    --obs state --seeds 0,1,2 --envs_per_seed 16 --frames 200000 --video false --agent.stddev_schedule "$std" \
    --out /tmp/runs/check > /tmp/learn.log 2>&1
  echo "[$(date +%T)] end learn rc=$?" >> "$OUT/log.txt" ) &
( while sleep 10; do cp /tmp/runs/check/eval.csv "$OUT/eval_$task.csv" 2>/dev/null; cp /tmp/runs/check/train.csv "$OUT/train_$task.csv" 2>/dev/null; done ) &
copier=$!
OUT="$OUT" PRETRAIN_LIMIT=${PRETRAIN_LIMIT:-300} EVAL_LIMIT=${EVAL_LIMIT:-140} CORPUS_LIMIT=${CORPUS_LIMIT:-120} \
  bash experiments/gpu/train_default_encoder.sh
wait %1
kill $copier 2>/dev/null
tail -n 3 /tmp/learn.log | tr '\r' '\n' | tail -n 3 >> "$OUT/log.txt"
cp /tmp/runs/check/eval.csv "$OUT/eval_$task.csv"; cp /tmp/runs/check/train.csv "$OUT/train_$task.csv"
log "session_m done"
