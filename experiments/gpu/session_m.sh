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
task=button-press-topdown-v3; std=${STD:-linear(1.0,0.1,100000)}
learn_check_start "$task" "$std" "${LEARN_LIMIT:-540}" 0.4
OUT="$OUT" PRETRAIN_LIMIT=${PRETRAIN_LIMIT:-300} EVAL_LIMIT=${EVAL_LIMIT:-140} CORPUS_LIMIT=${CORPUS_LIMIT:-120} \
  bash experiments/gpu/train_default_encoder.sh
learn_check_finish
log "session_m done"
