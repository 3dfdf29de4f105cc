#!/usr/bin/env bash
# Session 27, GPU call 3 of 3: issue 4's learning check on both tasks it names at once, sharing the GPU
# (drawer-close-v3 and button-press-topdown-v3; oracle reward, state obs, seeds 0-2 x 16 envs, 200k frames,
# DrQ-v2's decaying std), each run's CSVs copied into $OUT every 10 s so a call cut short returns the curves so far.
# Carries nothing (setup.sh reinstalls from the wheels/ left by session_r.sh; a fresh machine needs wheels and .gl).
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_t.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_t}; mkdir -p "$OUT"
log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader), $(nproc) cores"
for task in ${TASKS:-drawer-close-v3 button-press-topdown-v3}; do
  learn_check_start "$task" "${STD:-linear(1.0,0.1,100000)}" "${LEARN_LIMIT:-500}" 0.45
done
learn_check_finish
log "session_t done"
