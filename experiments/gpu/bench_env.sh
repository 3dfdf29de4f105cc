#!/usr/bin/env bash
# Job: env steps/s of the physics backends (`robocot_jax.bench env`) at large batches, beside MetaWorld's own gym env
# on one thread of the same host; one JSON row per (task, backend, batch).  Run by run_parts.sh.
# Knobs: TASKS (drawer-open-v3; a list, paper10 or all), BACKEND ("jax"; e.g. "warp jax"), BATCH ("4096 8192"),
#   STEPS (200 per env in the timed scan), REPEATS (2; the best is reported), METAWORLD_STEPS (500), ARGS (more flags).
# Only the JSON rows reach stdout (also when the job is cut by its limit): a warp run over all 50 tasks once printed
# more than the 16 MiB a returned file may hold (H200, 2026-12-24); the count and the most frequent of the other
# lines go to stderr (run_parts.sh keeps its tail in log.txt).
set -uo pipefail
raw=/tmp/bench_env_stdout.$$
finish() {
  grep -h '^{' "$raw"
  local other; other=$(grep -vc '^{' "$raw")
  if [ "$other" -gt 0 ]; then
    echo "bench_env: $other stdout lines were not JSON rows; the most frequent:"
    grep -v '^{' "$raw" | cut -c1-160 | sort | uniq -c | sort -rn | head -n 4
  fi >&2
  rm -f "$raw"
}
trap 'kill $pid 2>/dev/null; wait $pid 2>/dev/null; finish; exit 124' TERM
"${PYTHON:-python3}" -m robocot_jax.bench env --json --tasks "${TASKS:-drawer-open-v3}" --backend ${BACKEND:-jax} \
  --batch ${BATCH:-4096 8192} --steps "${STEPS:-200}" --repeats "${REPEATS:-2}" \
  --metaworld-steps "${METAWORLD_STEPS:-500}" ${ARGS:-} > "$raw" &
pid=$!
wait $pid; rc=$?
finish
exit $rc
