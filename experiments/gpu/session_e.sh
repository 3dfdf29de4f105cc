#!/usr/bin/env bash
# One GPU call for issue 4's learning check: oracle dense reward, state obs, 3 vmapped seeds, 200k frames,
# on drawer-close-v3 then button-press-topdown-v3.  Eval curves (eval.csv) and logs come back under $OUT.
# Usage (repo root, GPU machine): OUT=/path LIMIT=190 bash experiments/gpu/session_e.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_e}; mkdir -p "$OUT"
log() { echo "[$(date +%T)] $*" | tee -a "$OUT/log.txt"; }
for task in drawer-close-v3 button-press-topdown-v3; do
  log "start $task"
  timeout "${LIMIT:-190}" python3 -m robocot_jax.train --task "$task" --method oracle --obs state --seeds 0,1,2 \
    --frames 200000 --video false --out "/tmp/runs/check_$task" > "/tmp/$task.log" 2>&1
  log "end $task rc=$?"; tail -n 5 "/tmp/$task.log" >> "$OUT/log.txt"
  cp "/tmp/runs/check_$task/eval.csv" "$OUT/eval_$task.csv" 2>/dev/null || ls "/tmp/runs/check_$task" >> "$OUT/log.txt" 2>&1
done
log done
