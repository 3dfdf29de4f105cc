#!/usr/bin/env bash
# Which mujoco releases do MetaWorld 3.1.1's envs accept?  For each version: its wheel alone (pip --target, no
# deps; mujoco >= 4 with its mujoco-core/mujoco-studio) shadows the venv's mujoco on PYTHONPATH, then
# experiments/metaworld_mujoco_check.py builds every v3 env through MetaWorld's own API, rolls out its scripted
# expert for STEPS env steps and renders a 64 px frame; errors are recorded per task (tracebacks in check_V.err).
# Compare each version's successes with the venv's own mujoco (the first row): the same pattern = accepted.
# Usage (repo root, venv active): OUT_DIR=/tmp/mjv bash experiments/metaworld_mujoco_versions.sh 3.6.0 3.7.0 4.0.1
set -uo pipefail
OUT_DIR=${OUT_DIR:-/tmp/mujoco_versions} STEPS=${STEPS:-500}
mkdir -p "$OUT_DIR"
for version in "$@"; do
  site="$OUT_DIR/site_$version"
  if [ ! -f "$site/.installed" ]; then  # mujoco >= 4.0 ships its bindings in mujoco-core (and a mujoco-studio package)
    family="mujoco==$version"; [ "${version%%.*}" -ge 4 ] && family="$family mujoco-core==$version mujoco-studio==$version"
    pip install -q --no-deps --target "$site" $family > "$OUT_DIR/pip_$version.log" 2>&1 && touch "$site/.installed"
  fi
  start=$(date +%s)
  PYTHONPATH="$site" python experiments/metaworld_mujoco_check.py --steps "$STEPS" --out "$OUT_DIR/check_$version.json" \
    > "$OUT_DIR/check_$version.out" 2> "$OUT_DIR/check_$version.err"
  rc=$?
  echo "{\"mujoco_asked\": \"$version\", \"rc\": $rc, \"seconds\": $(( $(date +%s) - start )), \"summary\": $(tail -n 1 "$OUT_DIR/check_$version.out" 2>/dev/null || echo null)}"
done
