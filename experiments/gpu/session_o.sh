#!/usr/bin/env bash
# Session 8, a short last call (<= CALL_S, default 480 s) when the device budget cannot hold session_n.sh:
# issue 2 first (priority 1): raw mjx.step of the drawer scene at 4,096 envs with its boxes as committed / hitting
# the pads only / all fingers / absent (experiments/drawer_box_cost.py), then the env bench of the committed scene at
# 4,096 envs; issue 8's sweep at 32 seeds with what is left (no warm-up: its compile time is in the row).
# SWEEP=0 skips the sweep (a first call that only carries files for the next).  Carries wheels and .gl
# (and wheels_warp/a when session_l.sh follows).  Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_o.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_o}; mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_PREALLOCATE=false
log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader), $(nproc) cores"
part box_cost "${BOX_LIMIT:-150}" python3 experiments/drawer_box_cost.py 4096
part env "${ENV_LIMIT:-110}" python3 -m robocot_jax.bench env --tasks drawer-open-v3 --batch 4096 --steps 100 \
  --repeats 1 --metaworld-steps 200 --json
left=$(( ${CALL_S:-480} - SECONDS )); [ "$left" -lt 60 ] && left=60
[ "${SWEEP:-1}" = 1 ] && part sweep "$left" python3 -m robocot_jax.bench sweep --seeds ${SWEEP_SEEDS:-32} --iters 2 --json
log "session_o done"
