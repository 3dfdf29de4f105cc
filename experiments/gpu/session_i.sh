#!/usr/bin/env bash
# Session 3, GPU call 3: issue 4's button-press-topdown-v3 learning check again with DrQ-v2's decaying std
# (linear(1.0,0.1,100000) agent steps) instead of RoboCoT's fixed 0.1, and, during that run's ~170 s compile
# (CPU-bound), issue 2's env bench of drawer-open-v3 (jax backend, session-2 drawer colliders) on the GPU.
# Returns log.txt, env.jsonl, eval/train CSVs.  Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_i.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_i}; mkdir -p "$OUT"
log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader), $(nproc) cores"
task=button-press-topdown-v3; std=${STD:-linear(1.0,0.1,100000)}
learn_check_start "$task" "$std" "${LEARN_LIMIT:-480}" 0.45
log "start env (limit ${ENV_LIMIT:-150}s)"
XLA_PYTHON_CLIENT_MEM_FRACTION=0.45 timeout "${ENV_LIMIT:-150}" python3 -m robocot_jax.bench env --tasks drawer-open-v3 \
  --batch 4096 8192 --steps 200 --repeats 2 --metaworld-steps 500 --json > "$OUT/env.jsonl" 2> /tmp/env.err
log "end env rc=$?"; tail -n 3 /tmp/env.err >> "$OUT/log.txt"
learn_check_finish
log "session_i done"
