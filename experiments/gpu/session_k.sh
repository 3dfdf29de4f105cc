#!/usr/bin/env bash
# Session 5, GPU call 1 (<= 585 s): issue 2's env bench of drawer-open-v3 (jax backend) at 4,096/8,192 envs,
# issue 8's single-GPU sweep (1 -> 8 -> 32 -> 128 vmapped seeds, oracle reward, state obs, paper DrQ-v2 sizes)
# and issue 4's pixels rows (bench train --obs pixels, 1/8/32 seeds, with the rest of the call).
# The sweep's four programs take ~170 s each to compile (CPU-bound), so four warm-up processes compile them in
# parallel into the persistent compilation cache while the env bench runs (their GPU work starts only after
# compiling; the log's timestamps show the env bench ended first); then one clean `bench sweep` process measures
# the seed counts one after another, loading the compiled programs from the cache.  The warm-up rows ran
# concurrently: they are kept apart in $OUT/warm/, not reported as measurements.
# Carries wheels, .gl and wheels_warp/a (issue 10's warp, part 1 of 2).
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_k.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_k}; mkdir -p "$OUT"
log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader), $(nproc) cores"
SEEDS=${SEEDS:-1 8 32 128}
for n in $SEEDS; do
  ( XLA_PYTHON_CLIENT_PREALLOCATE=false timeout "${WARM_LIMIT:-330}" python3 -m robocot_jax.bench sweep --seeds $n \
      --iters 1 --json > /tmp/warm_$n.jsonl 2> /tmp/warm_$n.err; echo "[$(date +%T)] warm-up $n seeds rc=$?" >> "$OUT/log.txt" ) &
done
PIXEL_SEEDS=${PIXEL_SEEDS-1 8 32}  # issue 4's pixels rows (bench train, host mujoco.Renderer frames at 84 px), run last
# No pixels warm-up: JAX keeps no persistent-cache entry for a program with a host callback (the pixel frames come
# through one; checked with jax 0.6.2 here: a jitted pure_callback program left no cache file), so the clean
# pixels process compiles anyway.  It gets what is left of the call (CALL_S, default 585 s) and prints one row per
# seed count as each finishes.
log "start env (limit ${ENV_LIMIT:-150}s)"
XLA_PYTHON_CLIENT_PREALLOCATE=false timeout "${ENV_LIMIT:-150}" python3 -m robocot_jax.bench env --tasks drawer-open-v3 \
  --batch 4096 8192 --steps 200 --repeats 2 --metaworld-steps 500 --json > "$OUT/env.jsonl" 2> /tmp/env.err
log "end env rc=$?"; tail -n 3 /tmp/env.err >> "$OUT/log.txt"
wait
mkdir -p "$OUT/warm"  # the warm-up rows ran concurrently: kept apart, labelled by their folder
for n in $SEEDS; do tail -n 2 /tmp/warm_$n.err >> "$OUT/log.txt"; cp /tmp/warm_$n.jsonl "$OUT/warm/" 2>/dev/null; done
log "start sweep (limit ${SWEEP_LIMIT:-200}s)"
XLA_PYTHON_CLIENT_PREALLOCATE=false timeout "${SWEEP_LIMIT:-200}" python3 -m robocot_jax.bench sweep --seeds $SEEDS \
  --iters 2 --json > "$OUT/sweep.jsonl" 2> /tmp/sweep.err
log "end sweep rc=$?"; tail -n 5 /tmp/sweep.err >> "$OUT/log.txt"
if [ -n "$PIXEL_SEEDS" ]; then
  left=$(( ${CALL_S:-585} - SECONDS )); [ "$left" -lt 60 ] && left=60
  log "start pixels (limit ${PIXELS_LIMIT:-$left}s)"
  XLA_PYTHON_CLIENT_PREALLOCATE=false timeout "${PIXELS_LIMIT:-$left}" python3 -m robocot_jax.bench train --obs pixels \
    --seeds "$(echo $PIXEL_SEEDS | tr ' ' ,)" --iters 2 --json > "$OUT/train_pixels.jsonl" 2> /tmp/pixels.err
  log "end pixels rc=$?"; tail -n 5 /tmp/pixels.err >> "$OUT/log.txt"
fi
log "session_k done"
