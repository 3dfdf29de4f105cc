#!/usr/bin/env bash
# Session 27, GPU call 2 of 3, on the machine still warm from session_r.sh (which left wheels/ and the first warp
# part there); this call carries wheels_warp/b, and setup.sh unpacks warp-lang once both parts' checksums pass.
# Issue 2: MJX-Warp physics on MetaWorld's unmodified drawer scene, raw (physics_warp) and through the env API
# (bench env, jax beside it at the same batch); issue 10: render backends at 4,096 envs, 84 and 224 px, warp vs
# the multiprocess EGL renderer vs the same-run mujoco.Renderer, with fidelity (pixels and the default encoder's
# cosine) and a rollout rendering every 8 env steps; the training iteration with robocot's video reward rendered
# by warp (1 and 8 seeds) with what is left of CALL_S (default 500 s).  Order = priority.
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_s.sh
set -uo pipefail
[ -d wheels ] || { echo "wheels/ missing: a fresh machine, not the warm one of session_r.sh; stopping"; exit 3; }
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_s}; mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_PREALLOCATE=false WARP_CACHE_PATH=/tmp/warp_cache PART_TAIL=${PART_TAIL:-20}  # warp first runs here: keep more of each error
log "$(nvidia-smi --query-gpu=name,memory.total --format=csv,noheader); $(python3 -c 'import warp; print("warp", warp.__version__)' 2>&1 | tail -1)"
part physics_warp "${PHYSICS_LIMIT:-60}" python3 -m robocot_jax.envs.physics_warp drawer-open-v3 4096 100
part env_warp "${ENV_LIMIT:-130}" python3 -m robocot_jax.bench env --json --tasks drawer-open-v3 --backend warp jax \
  --batch 4096 --steps 100 --repeats 2 --metaworld-steps 300
part render "${RENDER_LIMIT:-170}" python3 -m robocot_jax.bench render --json --task drawer-open-v3 --camera corner2 \
  --repeats 2 --baseline-frames 64 --workers 16 --backend warp multiprocess --batch 4096 --size 84 224 --every 8 \
  --fidelity --encoder default --encoder-checkpoint assets/encoders/default
left=$(( ${CALL_S:-500} - SECONDS )); [ "$left" -lt 30 ] && left=30
part train_warp "$left" python3 -m robocot_jax.bench train --json --method robocot --render-backend warp \
  --seeds 1,8 --iters 2
log "session_s done"
