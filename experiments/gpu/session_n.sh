#!/usr/bin/env bash
# Session 7, GPU call 1 (<= 585 s): what session 6's session_k.sh left unmeasured.
# (1) issue 8: the sweep at 1, 32 and 128 vmapped seeds: warm-up processes fill the persistent compilation cache
#     (their rows, measured concurrently, are kept apart in $OUT/warm/), then one clean `bench sweep` process;
# (2) issue 2: raw mjx.step of the drawer scene at 4,096 envs, its two boxes hitting the pads only / all fingers /
#     absent (experiments/drawer_box_cost.py), once the warm-ups are done so no other process shares the GPU;
# (3) issue 4: pixels rows at 8 and 32 seeds with what is left of the call.
# Carries wheels, .gl and wheels_warp/a (issue 10's warp, part 1 of 2).
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_n.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_n}; mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_PREALLOCATE=false
log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader), $(nproc) cores"
SEEDS=${SEEDS:-1 32 128}
mkdir -p "$OUT/warm"
for n in $SEEDS; do
  ( timeout "${WARM_LIMIT:-240}" python3 -m robocot_jax.bench sweep --seeds $n --iters 1 --json > /tmp/warm_$n.jsonl \
      2> /tmp/warm_$n.err; echo "[$(date +%T)] warm-up $n seeds rc=$?" >> "$OUT/log.txt"
    cp /tmp/warm_$n.jsonl "$OUT/warm/" 2>/dev/null ) &
done
wait
for n in $SEEDS; do tail -n 2 /tmp/warm_$n.err >> "$OUT/log.txt"; done
part box_cost "${BOX_LIMIT:-150}" python3 experiments/drawer_box_cost.py 4096
part sweep "${SWEEP_LIMIT:-150}" python3 -m robocot_jax.bench sweep --seeds $SEEDS --iters 2 --json
left=$(( ${CALL_S:-585} - SECONDS )); [ "$left" -lt 60 ] && left=60
part train_pixels "$left" python3 -m robocot_jax.bench train --obs pixels --seeds "${PIXEL_SEEDS:-8,32}" --iters 2 --json
log "session_n done"
