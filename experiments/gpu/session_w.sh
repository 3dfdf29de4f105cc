#!/usr/bin/env bash
# Session 38, GPU call 2 of 3, on the machine still warm from session_v.sh (which left wheels/ and the first warp
# part there); this call carries the second part, and setup.sh unpacks warp-lang once both parts' checksums pass.
# Issue 10: the warp batch renderer at 4,096 envs, 84 and 224 px, against the same-run mujoco.Renderer, with
# fidelity (pixels and the default encoder's cosine) and a jitted rollout rendering every 8 env steps.  The first
# kernel compiles of a fresh machine happen here (minutes); /tmp/warp_cache keeps them for session_x.sh.
# Usage (repo root, GPU machine): OUT=/path WARP_DIR=wheels_warp112 bash experiments/gpu/session_w.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_w}; mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_PREALLOCATE=false WARP_CACHE_PATH=/tmp/warp_cache PART_TAIL=${PART_TAIL:-20}
log "$(nvidia-smi --query-gpu=name,memory.total --format=csv,noheader); $(python3 -c 'import warp; print("warp", warp.__version__)' 2>&1 | tail -1)"
part render_warp "${RENDER_LIMIT:-560}" python3 -m robocot_jax.bench render --json --task drawer-open-v3 \
  --camera corner2 --repeats 2 --baseline-frames 64 --backend warp --batch 4096 --size 84 224 --every 8 \
  --fidelity --encoder default --encoder-checkpoint assets/encoders/default
du -sh /tmp/warp_cache 2>&1 | tee -a "$OUT/log.txt"
log "session_w done"
