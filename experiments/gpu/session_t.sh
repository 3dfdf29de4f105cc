#!/usr/bin/env bash
# Session 27, GPU call 3 of 3 (<= CALL_S, default 390 s), on the machine still warm from session_s.sh: issues 4 and
# 8: the training-iteration sweep at 32 and 128 vmapped seeds (state obs; 1 and 8 are in results/gpu_session6),
# compile excluded by bench's warm-up iteration; issue 2: raw mjx.step of the drawer scene at 4,096 envs with its
# boxes as committed / pads only / all fingers / absent (experiments/drawer_box_cost.py); issue 4: pixel
# observations at 8 and 32 seeds (host mujoco.Renderer) with what is left.
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_t.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_t}; mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_PREALLOCATE=false
log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader), $(nproc) cores"
part sweep "${SWEEP_LIMIT:-190}" python3 -m robocot_jax.bench sweep --seeds 32 128 --iters 2 --json
part box_cost "${BOX_LIMIT:-90}" python3 experiments/drawer_box_cost.py 4096
left=$(( ${CALL_S:-390} - SECONDS )); [ "$left" -lt 30 ] && left=30
part train_pixels "$left" python3 -m robocot_jax.bench train --obs pixels --seeds 8,32 --iters 2 --json
log "session_t done"
