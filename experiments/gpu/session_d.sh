#!/usr/bin/env bash
# One GPU call for issue 10 (after warp-lang has been carried in parts): render backends side by side with
# the same-run mujoco.Renderer baseline, and MJX-Warp physics on the unmodified drawer scene.
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_d.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_d}; mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_PREALLOCATE=false WARP_CACHE_PATH=/tmp/warp_cache
log "$(nvidia-smi --query-gpu=name,memory.total --format=csv,noheader) $(python3 -c 'import warp; print("warp", warp.__version__)' 2>&1 | tail -1)"
PART_TAIL=6
BENCH="python3 -m robocot_jax.bench render --json --task drawer-open-v3 --camera corner2 --repeats 3 --baseline-frames 64 --workers 16"
part render 300 $BENCH --backend warp multiprocess --batch 1024 4096 --size 84 224 --every 8 --fidelity
part physics_warp 80 python3 -m robocot_jax.envs.physics_warp drawer-open-v3 4096 100
part render_knobs 80 $BENCH --backend multiprocess --batch 4096 --size 84 --no-shadows --no-reflections --fidelity
log done
