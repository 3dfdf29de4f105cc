#!/usr/bin/env bash
# Issue 10 on a GPU machine: render backends side by side + MJX-Warp physics; results under $OUT.
# Needs the carried wheels incl. warp-lang 1.11.1 (reassembled into wheels/), see experiments/gpu/setup.sh.
# Usage (repo root):  OUT=/path bash experiments/gpu/render_bench.sh [STAGE ...]   (default: all, ~9 min)
#   frames   $OUT/render_frames.jsonl   warp + multiprocess, batch 1024/4096, 84/224: frames/s, same-run
#                                       mujoco.Renderer baseline, ratio (warp: also on-device), MAD vs renderer
#   rollout  $OUT/render_rollout.jsonl  env steps/s rendering every 8 steps (warp: fused into the jitted rollout)
#   knobs    $OUT/render_knobs.jsonl    multiprocess with shadows+reflections off: speed + MAD vs the full look
#   physics  $OUT/physics_warp.txt      MetaWorld drawer scene, unmodified, on MJX-Warp at 4,096 worlds
#   tests    $OUT/slow_tests.txt        pytest -m slow for the render backends and the warp physics backend
set -uo pipefail
cd "$(dirname "$0")/../.."
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/render_out}
mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_PREALLOCATE=false  # warp allocates its own GPU buffers next to JAX's
export WARP_CACHE_PATH=/tmp/warp_cache
STAGES=${*:-frames rollout knobs physics tests}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > "$OUT/gpu.txt" 2>&1
python -c "import warp, jax, mujoco; print('warp', warp.__version__, 'jax', jax.__version__, jax.devices(), 'mujoco', mujoco.__version__)" \
  > "$OUT/versions.txt" 2>&1
BENCH="python -m robocot_jax.bench render --json --task drawer-open-v3 --camera corner2 --repeats 3 --baseline-frames 64 --workers 16"
stage() {  # name timeout_s command...
  local name=$1 limit=$2; shift 2
  local start=$SECONDS
  timeout "$limit" "$@"
  local rc=$?
  echo "$name rc=$rc $((SECONDS - start))s" >> "$OUT/status.txt"
}
for s in $STAGES; do
  case $s in
    frames) stage frames 240 $BENCH --backend warp multiprocess --batch 1024 4096 --size 84 224 --fidelity \
              > "$OUT/render_frames.jsonl" 2> "$OUT/render_frames.err" ;;
    rollout) stage rollout 150 $BENCH --backend warp multiprocess --batch 4096 --size 84 --every 8 --steps 32 \
              > "$OUT/render_rollout.jsonl" 2> "$OUT/render_rollout.err" ;;
    knobs) stage knobs 60 $BENCH --backend multiprocess --batch 4096 --size 84 224 --no-shadows --no-reflections \
              --fidelity > "$OUT/render_knobs.jsonl" 2> "$OUT/render_knobs.err" ;;
    physics) stage physics 45 python -m robocot_jax.envs.physics_warp drawer-open-v3 4096 100 \
              > "$OUT/physics_warp.txt" 2>&1 ;;
    tests) stage tests 90 python -m pytest -q -m slow -p no:cacheprovider tests/envs/test_render_backends.py \
              tests/envs/test_physics_warp.py > "$OUT/slow_tests.txt" 2>&1 ;;
    *) echo "unknown stage $s (frames rollout knobs physics tests)" >&2; exit 2 ;;
  esac
done
cat "$OUT/status.txt"
