#!/usr/bin/env bash
# Time-boxed slice of the main comparison on one GPU (run from the repo root on the GPU machine):
# 3 tasks x 4 methods x 3 seeds at the paper's settings (1.1M frames target, eval every 20k over 20
# episodes) except STATE observations (pixels need a 3 GB/seed replay and per-step renders; the paper used
# pixels).  Seeds are vmapped (one train process per task x method); JOBS processes share the GPU (the
# sweep splits its memory).  After LIMIT seconds the sweep stops the runs (each resumes from its last
# checkpoint, every 20k frames, when this script runs again) and writes the table; the report compares
# methods at the last frame every run reached.
# Usage: LIMIT=420 JOBS=12 OUT_DIR=$OUT bash experiments/gpu/main_comparison.sh   (TASKS=a,b METHODS=x,y pick a
# subset; roboclip needs S3D weights, clip/liv CLIP weights under assets/encoders/, or those runs fail at start)
set -uo pipefail
source experiments/gpu/setup.sh
SWEEP=${SWEEP:-runs/sweeps/main_gpu}
python3 -m experiments.sweep experiments/configs/main.json --out "$SWEEP" \
  --tasks "${TASKS:-drawer-open-v3,window-open-v3,door-open-v3}" --methods "${METHODS:-robocot,roboclip,clip,liv}" --jobs "${JOBS:-12}" --time-limit "${LIMIT:-420}" \
  --set obs=state --set video=false --set checkpoint_every_frames=20000 --set keep_checkpoints=1
python3 -m experiments.report "$SWEEP/results.csv" --out "$SWEEP/report" \
  --title "Main comparison slice on GPU (state obs, time-boxed; not the paper's full 1.1M-frame pixel runs)"
# copy the table, the report and each run's train.log tail to $OUT_DIR (the device tool's $OUT) when given
if [ -n "${OUT_DIR:-}" ]; then
  mkdir -p "$OUT_DIR/logs" && cp "$SWEEP/results.csv" "$OUT_DIR/" && cp -r "$SWEEP/report" "$OUT_DIR/report"
  for log in "$SWEEP"/*/*/*/train.log; do tail -n 30 "$log" > "$OUT_DIR/logs/$(echo "${log#"$SWEEP"/}" | tr / _)"; done
fi
