#!/usr/bin/env bash
# Session 32: the one short GPU call (<= CALL_S, default 540 s) to make when the budget allows only one, no warp
# (carry wheels and .gl only).  Issue 8: the single-GPU scaling table, `bench sweep` at 1 -> 8 -> 32 -> 128 vmapped
# seeds (state obs, oracle; the 1-seed baseline rerun on the same card in the same call; a row prints as each seed
# count finishes).  Issue 4: the pixel rows of its frames/s table (`bench train --obs pixels`, 1, 8 and 32 seeds,
# host mujoco.Renderer) with what is left.  Both alone on the GPU, one after the other, so each figure is alone.
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_u.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_u}; mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_PREALLOCATE=false
log_machine
part sweep "${SWEEP_LIMIT:-300}" python3 -m robocot_jax.bench sweep --seeds 1 8 32 128 --iters 2 --json
left=$(( ${CALL_S:-540} - SECONDS )); [ "$left" -lt 30 ] && left=30
part train_pixels "$left" python3 -m robocot_jax.bench train --obs pixels --seeds 1,8,32 --iters 2 --json
log "session_u done"
