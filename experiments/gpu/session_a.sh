#!/usr/bin/env bash
# One GPU call measuring issues 2-4: env steps/s, reward throughput, S3D vs torchvision, train frames/s,
# and the oracle learning check.  Each part has its own time limit; results are JSON lines under $OUT.
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_a.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_a}; mkdir -p "$OUT"
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.9
log() { echo "[$(date +%T)] $*" | tee -a "$OUT/log.txt"; }
log "$(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader)"
part() {  # part NAME LIMIT CMD... : run with a time limit, stdout -> $OUT/NAME.jsonl, stderr tail -> log
  local name=$1 limit=$2; shift 2
  log "start $name (limit ${limit}s): $*"
  timeout "$limit" "$@" >> "$OUT/$name.jsonl" 2> "/tmp/$name.err"; local rc=$?
  tail -n 4 "/tmp/$name.err" >> "$OUT/log.txt"; log "end $name rc=$rc"
}
part env 150 python3 -m robocot_jax.bench env --tasks drawer-open-v3 --batch 1024 4096 8192 --steps 100 --metaworld-steps 500 --json
part env 90 python3 -m robocot_jax.bench env --tasks button-press-topdown-v3,door-open-v3,soccer-v3 --batch 4096 --steps 100 --metaworld-steps 300 --json
part reward 50 python3 -m robocot_jax.bench reward --encoder default --dtype bf16 --json
part s3d_vs_torch 150 python3 experiments/gpu/s3d_vs_torchvision.py --batches 8 32 --iters 10 --merge on
part train_bench 120 python3 -m robocot_jax.bench train --method oracle --obs state --seeds 1,8,32 --iters 2 --json
log "done"
