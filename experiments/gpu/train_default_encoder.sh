#!/usr/bin/env bash
# Full-scale default encoder on the GPU machine (budget <= 8 min wall): caption corpus of the 40 non-paper
# MetaWorld tasks (EGL, many workers) -> heldout pretraining -> reward-quality report on the paper tasks.
# Writes the shippable folder (params.safetensors, config.json, vocab.txt, card.md, loss.png,
# train_info.json, reward_quality.json) to $OUT/default and the logs to $OUT/*.log.
# Usage (repo root, GPU machine): bash experiments/gpu/train_default_encoder.sh
# Knobs: EPISODES (per behaviour kind and task), STEPS, BATCH, WORKERS, GL (egl | osmesa).
set -euo pipefail
cd "$(dirname "$0")/../.."
source experiments/gpu/setup.sh
export MUJOCO_GL=${GL:-egl} PYOPENGL_PLATFORM=${GL:-egl} XLA_PYTHON_CLIENT_PREALLOCATE=false
OUT=${OUT:-/tmp/out}
CORPUS=${CORPUS:-/tmp/corpus_heldout64}
EPISODES=${EPISODES:-4}
STEPS=${STEPS:-6000}
BATCH=${BATCH:-256}
WORKERS=${WORKERS:-$(( $(nproc) - 2 ))}
mkdir -p "$OUT"
t0=$(date +%s)
python3 -m robocot_jax.encoders.corpus --tasks heldout --out "$CORPUS" --episodes "$EPISODES" --size 64 \
  --workers "$WORKERS" 2>&1 | tail -3 | tee "$OUT/corpus.log"
echo "corpus done in $(( $(date +%s) - t0 )) s" | tee -a "$OUT/corpus.log"
python3 -m robocot_jax.encoders.pretrain --corpus "$CORPUS" --out "$OUT/default" --split heldout \
  --steps "$STEPS" --batch "$BATCH" --work-dir /tmp/pretrain_work 2>&1 | tail -3 | tee "$OUT/pretrain.log"
echo "pretrain done at $(( $(date +%s) - t0 )) s" | tee -a "$OUT/pretrain.log"
python3 -m robocot_jax.encoders.evaluate --encoder "$OUT/default" --tasks paper10 --episodes 4 \
  --workers "$WORKERS" --write-card 2>&1 | tail -16 | tee "$OUT/evaluate.log"
echo "all done in $(( $(date +%s) - t0 )) s" | tee -a "$OUT/evaluate.log"
