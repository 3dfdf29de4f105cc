#!/usr/bin/env bash
# Issue 10 on a GPU machine: render backends side by side + MJX-Warp physics, JSON under $OUT.
# Needs the carried wheels (incl. warp-lang 1.11.1, reassembled into wheels/) — see experiments/gpu/setup.sh.
# Usage (repo root, ~10 min):  OUT=/path bash experiments/gpu/render_bench.sh
#   $OUT/render_bench.jsonl  one row per (backend, batch, size): frames/s, baseline mujoco.Renderer frames/s
#                            (same run), ratio, env steps/s rendering every 8 steps, fidelity (MAD vs renderer)
#   $OUT/render_knobs.jsonl  multiprocess with shadows+reflections off (speed + MAD vs the full look)
#   $OUT/physics_warp.txt    MetaWorld drawer scene (unmodified) on MJX-Warp, 4,096 worlds
#   $OUT/slow_tests.txt      pytest -m slow for the render backends and the warp physics backend
set -uo pipefail
cd "$(dirname "$0")/../.."
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/render_out}
mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_PREALLOCATE=false  # warp allocates its own GPU buffers next to JAX's
export WARP_CACHE_PATH=/tmp/warp_cache
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > "$OUT/gpu.txt" 2>&1
python -c "import warp, jax, mujoco; print('warp', warp.__version__, 'jax', jax.__version__, jax.devices(), 'mujoco', mujoco.__version__)" \
  > "$OUT/versions.txt" 2>&1
BENCH="python -m robocot_jax.bench render --json --task drawer-open-v3 --camera corner2 --repeats 3 --baseline-frames 64 --workers 16"
timeout 330 $BENCH --backend warp multiprocess --batch 1024 4096 --size 84 224 --every 8 --fidelity \
  > "$OUT/render_bench.jsonl" 2> "$OUT/render_bench.err"
echo "render_bench rc=$?" >> "$OUT/status.txt"
timeout 90 $BENCH --backend multiprocess --batch 4096 --size 84 224 --no-shadows --no-reflections --fidelity \
  > "$OUT/render_knobs.jsonl" 2> "$OUT/render_knobs.err"
echo "render_knobs rc=$?" >> "$OUT/status.txt"
timeout 60 python -m robocot_jax.envs.physics_warp drawer-open-v3 4096 100 > "$OUT/physics_warp.txt" 2>&1
echo "physics_warp rc=$?" >> "$OUT/status.txt"
timeout 100 python -m pytest -q -m slow -p no:cacheprovider tests/envs/test_render_backends.py tests/envs/test_physics_warp.py \
  > "$OUT/slow_tests.txt" 2>&1
echo "slow_tests rc=$?" >> "$OUT/status.txt"
cat "$OUT/status.txt"
