#!/usr/bin/env bash
# Session 4, the one GPU call its ~400 s of device time allows: issue 2's env bench of drawer-open-v3 (jax
# backend, session-2 drawer colliders) at 4,096/8,192 envs, then issue 10's multiprocess EGL renderer against
# the same-run mujoco.Renderer baseline (no warp: its wheel needs three calls to travel).
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_j.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_j}; mkdir -p "$OUT"
log() { echo "[$(date +%T)] $*" | tee -a "$OUT/log.txt"; }
log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader), $(nproc) cores"
log "start env (limit ${ENV_LIMIT:-140}s)"
timeout "${ENV_LIMIT:-140}" python3 -m robocot_jax.bench env --tasks drawer-open-v3 \
  --batch 4096 8192 --steps 100 --repeats 2 --metaworld-steps 500 --json > "$OUT/env.jsonl" 2> "$OUT/env.err"
log "end env rc=$?"
log "start render (limit ${RENDER_LIMIT:-80}s)"
timeout "${RENDER_LIMIT:-80}" python3 -m robocot_jax.bench render --json --task drawer-open-v3 --camera corner2 \
  --repeats 2 --baseline-frames 64 --workers 16 --backend multiprocess --batch 1024 --size 84 --fidelity \
  > "$OUT/render.jsonl" 2> "$OUT/render.err"
log "end render rc=$?"
log "session_j done"
