#!/usr/bin/env bash
# Session 2's one GPU call when little device time is left: issue 4's oracle learning check (session_f.sh,
# both tasks side by side) and, beside it on the same machine, the default-encoder pipeline
# (train_default_encoder.sh: corpus on the CPU cores, pretraining on the GPU with a time limit, evaluation).
# The two share the GPU, so neither's timings are clean throughput figures; the learning curves and the
# encoder's metrics are what this call is for.  Returns <= 8 files: log.txt, encoder.log, default.tgz,
# eval_*.csv, train_*.csv.
# Usage (repo root, GPU machine): OUT=/path bash experiments/gpu/session_g.sh
set -uo pipefail
source experiments/gpu/setup.sh
OUT=${OUT:-/tmp/session_g}; mkdir -p "$OUT" /tmp/enc_out
python3 -c "import mujoco; r = mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>')); print('EGL renderer ok')" >> "$OUT/log.txt" 2>&1
( OUT=/tmp/enc_out WORKERS=${WORKERS:-10} EPISODES=${EPISODES:-4} STEPS=${STEPS:-8000} \
  CORPUS_LIMIT=${CORPUS_LIMIT:-150} PRETRAIN_LIMIT=${PRETRAIN_LIMIT:-200} EVAL_LIMIT=${EVAL_LIMIT:-100} \
  bash experiments/gpu/train_default_encoder.sh > /tmp/enc_stdout.log 2>&1
  cp /tmp/enc_out/log.txt "$OUT/encoder.log"; cp /tmp/enc_out/default.tgz "$OUT/" 2>/dev/null ) &
OUT=$OUT SKIP_ENV=1 SKIP_TRAIN_BENCH=1 LEARN_LIMIT=${LEARN_LIMIT:-330} bash experiments/gpu/session_f.sh
wait
echo "[$(date +%T)] session_g done" >> "$OUT/log.txt"
