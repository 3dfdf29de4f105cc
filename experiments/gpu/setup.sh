#!/usr/bin/env bash
# Source on the GPU machine (no network): installs the carried wheels (wheels/, made with
# `pip download --python-version 3.12 ...`) and the carried GL loaders (.gl/), and sets rendering to EGL.
# Usage: source experiments/gpu/setup.sh
# Make the carried files here first (this machine, ignored by git):
#   pip download --no-deps --only-binary=:all: --python-version 3.12 --platform manylinux2014_x86_64 \
#     --platform manylinux_2_17_x86_64 --platform manylinux_2_28_x86_64 -d wheels \
#     mujoco==3.6.0 mujoco-mjx==3.6.0 metaworld==3.1.1 gymnasium farama-notifications trimesh glfw PyOpenGL
#   (PyOpenGL: the device image lacks it, and without it `mujoco.Renderer` is silently absent: session 3), then
#   python experiments/gpu/trim_metaworld_wheel.py wheels/metaworld-3.1.1-py3-none-any.whl (36.7 -> 12.5 MB: drops
#   the 21 textures no MetaWorld XML names; all 50 v3 envs still construct and render)
#   pip download ... --platform manylinux_2_28_x86_64 -d /tmp/warpdl warp-lang==1.11.1, then make
#   wheels_warp/a and wheels_warp/b as below
#   .gl/: the device README's apt-get download of libvulkan1 libegl1 libglvnd0 libopengl0 libgl1 libglx0 libgles2
for f in .gl/*.deb; do [ -f "$f" ] && dpkg -x "$f" /; done
ldconfig 2>/dev/null || true
# WHEELS_DIR (default wheels) names the carried wheel folder: wheels_mj37 is wheels/ with mujoco and mujoco-mjx 3.7.0
# (mjx 3.7.0 pins warp-lang 1.12.0: WARP_DIR=wheels_warp120) instead of 3.6.0, for warp's textures (session 39).
python3 -m pip install -q --no-deps --no-index "${WHEELS_DIR:-wheels}"/*.whl 2>&1 | tail -2
export MUJOCO_GL=egl PYOPENGL_PLATFORM=egl PYTHONUNBUFFERED=1 PYTHONPATH="$PWD:${PYTHONPATH:-}"
export XLA_FLAGS="${XLA_FLAGS:-} --xla_gpu_triton_gemm_any=true"
export ROBOCOT_JAX_CACHE=/tmp/robocot_cache
# warp-lang travels in two parts, one per call, gathered in /tmp while the machine stays warm:
# wheels_warp/a: warp_so_xz_00; wheels_warp/b: rest.tar.xz (the wheel's files but its two shared libraries),
# warp_so_xz_01 and warp_so.sha256 (together the two parts are the xz of warp/bin/warp.so).  Once the checksums of all
# parts pass, unpack (WARP_DIR below).  warp-clang.so (warp's CPU-kernel compiler, 66 MB) is left out: on the
# GPU machine warp compiles for CUDA only.
#   make them here: unzip the wheel; xz -9 warp/bin/warp.so (68.6 MB); tar cf - warp warp_lang-*.dist-info (both
#   .so excluded) | xz > rest.tar.xz (3.6 MB); split warp.so.xz at 24,000,000 bytes (`head -c` / `tail -c +N`)
#   and sha256sum the parts into warp_so.sha256.  Each call carries < 64 MiB = 67.1 MB with the tree (7.5 MB at
#   2026-12-21; call 1: wheels 31.6 MB, .gl 0.4, a 24.0 = 63.5 MB; call 2: b, 48.1 MB; used so in session 37).
#   Session 38 carried warp-lang 1.12.1 the same way as wheels_warp112/ (warp.so.xz 69.6 MB; b 49.3 MB).
# WARP_DIR (default wheels_warp) names the carried folder, so that two warp versions' parts (e.g. wheels_warp and
# wheels_warp112) never mix on one warm machine: each gathers in /tmp/<WARP_DIR>_parts, unpacks to /tmp/<WARP_DIR>_site.
WARP_DIR=${WARP_DIR:-wheels_warp}
WARP_PARTS=/tmp/${WARP_DIR}_parts WARP_SITE=/tmp/${WARP_DIR}_site
mkdir -p "$WARP_PARTS"
for p in "$WARP_DIR"/*/*; do [ -f "$p" ] && cp "$p" "$WARP_PARTS/"; done
if [ -f "$WARP_PARTS/warp_so.sha256" ] && [ ! -f "$WARP_SITE/warp/bin/warp.so" ] \
    && (cd "$WARP_PARTS" && sha256sum --quiet -c warp_so.sha256); then
  mkdir -p "$WARP_SITE" && tar xJf "$WARP_PARTS/rest.tar.xz" -C "$WARP_SITE" \
    && cat "$WARP_PARTS"/warp_so_xz_0* | xz -d > "$WARP_SITE/warp/bin/warp.so"
fi
[ -f "$WARP_SITE/warp/bin/warp.so" ] && export PYTHONPATH="$WARP_SITE:$PYTHONPATH"

# Helpers for the session scripts (they read $OUT when called, so set OUT after sourcing this file).
log() { echo "[$(date +%T)] $*" | tee -a "$OUT/log.txt"; }
log_machine() {  # the card, driver, core count and the jax/mujoco versions this call runs, first line of a log
  log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader), $(nproc) cores; $(python3 -c \
    'import jax, mujoco; print("jax", jax.__version__, "mujoco", mujoco.__version__)' 2>&1 | tail -1)"
}
part() {  # part NAME LIMIT CMD...: CMD's stdout -> $OUT/NAME.jsonl, the tail (PART_TAIL lines) of its stderr -> log
  local name=$1 limit=$2; shift 2
  log "start $name (limit ${limit}s): $*"
  timeout "$limit" "$@" >> "$OUT/$name.jsonl" 2> "/tmp/$name.err"; local rc=$?
  tail -n "${PART_TAIL:-8}" "/tmp/$name.err" >> "$OUT/log.txt"; log "end $name rc=$rc"
}
# Issue 4's learning check (oracle reward, state obs, seeds 0-2 x 16 envs, 200k frames) in the background, its
# CSVs copied into $OUT every 10 s (a call cut short by the device budget still returns the curve so far).  Several
# tasks may run at once (they share the GPU): each has its run folder /tmp/runs/TASK and log /tmp/learn_TASK.log.
declare -A LEARN_PIDS LEARN_COPIERS
learn_check_start() {  # learn_check_start TASK STDDEV_SCHEDULE LIMIT_S GPU_MEMORY_FRACTION
  local task=$1 run=/tmp/runs/$1
  log "start learn $1 std $2 (limit ${3}s)"
  ( XLA_PYTHON_CLIENT_MEM_FRACTION=$4 timeout "$3" python3 -m robocot_jax.train --task "$1" --method oracle \
      --obs state --seeds 0,1,2 --envs_per_seed 16 --frames 200000 --video false --agent.stddev_schedule "$2" \
      --out "$run" > "/tmp/learn_$task.log" 2>&1; local rc=$?
    echo "[$(date +%T)] end learn $task rc=$rc" >> "$OUT/log.txt" ) &
  LEARN_PIDS[$task]=$!
  ( while sleep 10; do cp "$run/eval.csv" "$OUT/eval_$task.csv" 2>/dev/null
      cp "$run/train.csv" "$OUT/train_$task.csv" 2>/dev/null; done ) &
  LEARN_COPIERS[$task]=$!
}
learn_check_finish() {  # waits for every started learn run, then each one's log tail and final CSVs
  local task
  for task in "${!LEARN_PIDS[@]}"; do
    wait "${LEARN_PIDS[$task]}"
    kill "${LEARN_COPIERS[$task]}" 2>/dev/null
    tail -n 3 "/tmp/learn_$task.log" | tr '\r' '\n' | tail -n 3 >> "$OUT/log.txt"
    cp "/tmp/runs/$task/eval.csv" "$OUT/eval_$task.csv"; cp "/tmp/runs/$task/train.csv" "$OUT/train_$task.csv"
  done
}
