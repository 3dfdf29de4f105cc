#!/usr/bin/env bash
# Session 27, GPU call 1 of 3 (<= CALL_S, default 430 s): what needs no warp, while the call carries wheels/, .gl
# and wheels_warp/a (the first half of warp-lang; session_s.sh brings the rest).
# (1) issues 4 and 8: the training-iteration sweep at 32 and 128 vmapped seeds (state obs; 1 and 8 are in
#     results/gpu_session6), compile excluded by bench's warm-up iteration;
# (2) issue 2: raw mjx.step of the drawer scene at 4,096 envs with its boxes as committed / pads only / all fingers /
#     absent (experiments/drawer_box_cost.py; the env bench of the jax backend runs beside warp in session_s.sh);
# (3) issue 4: pixel observations at 8 and 32 seeds (host mujoco.Renderer) with what is left.
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_r.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_r}; mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_PREALLOCATE=false
log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader), $(nproc) cores; $(python3 -c \
  'import jax, mujoco; print("jax", jax.__version__, "mujoco", mujoco.__version__)' 2>&1 | tail -1)"
part sweep "${SWEEP_LIMIT:-190}" python3 -m robocot_jax.bench sweep --seeds 32 128 --iters 2 --json
part box_cost "${BOX_LIMIT:-100}" python3 experiments/drawer_box_cost.py 4096
left=$(( ${CALL_S:-430} - SECONDS )); [ "$left" -lt 30 ] && left=30
part train_pixels "$left" python3 -m robocot_jax.bench train --obs pixels --seeds 8,32 --iters 2 --json
log "session_r done"
