#!/usr/bin/env bash
# Session 27, GPU call 1 of 3 (<= ~450 s; carries wheels/, .gl and wheels_warp/a, the first half of warp-lang, which
# session_s.sh completes): issue 6's full-scale default encoder (experiments/gpu/train_default_encoder.sh: corpus of
# the 40 training tasks on WORKERS CPU processes with EGL, heldout pretraining; the reward report
# is made on the CPU here from the cached paper10 rollouts)
# and, beside it on the same GPU, issue 4's learning check on both tasks it names (drawer-close-v3 and
# button-press-topdown-v3; oracle reward, state obs, seeds 0-2 x 16 envs, 200k frames, DrQ-v2's decaying std).
# Both share the machine, so neither wall time is an alone figure.  The corpus stays in /tmp for later calls.
# SKIP_ENCODER=1: the learning checks alone.
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_r.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_r}; mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_PREALLOCATE=false
log_machine
for task in drawer-close-v3 button-press-topdown-v3; do
  learn_check_start "$task" "linear(1.0,0.1,100000)" "${LEARN_LIMIT:-420}" 0.2
done
[ "${SKIP_ENCODER:-0}" = 1 ] || OUT=$OUT WORKERS=${WORKERS:-12} CORPUS_LIMIT=${CORPUS_LIMIT:-150} PRETRAIN_LIMIT=${PRETRAIN_LIMIT:-250} \
  SKIP_EVAL=${SKIP_EVAL:-1} bash experiments/gpu/train_default_encoder.sh
learn_check_finish
log "session_r done"
