#!/usr/bin/env bash
# Session 11, one call (<= LEARN_LIMIT + ~30 s) when the device budget holds a single call: issue 4's learning
# check alone on the GPU, button-press-topdown-v3 with DrQ-v2's decaying std (oracle reward, state obs, seeds 0-2
# x 16 envs, 200k frames; its CSVs copied into $OUT every 10 s, so a run cut short still returns its curve).
# Carries wheels and .gl.  Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_q.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_q}; mkdir -p "$OUT"
log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader), $(nproc) cores"
learn_check_start button-press-topdown-v3 "${STD:-linear(1.0,0.1,100000)}" "${LEARN_LIMIT:-540}" 0.9
learn_check_finish
cp /tmp/learn_button-press-topdown-v3.log "$OUT/learn.log" 2>/dev/null
log "session_q done"
