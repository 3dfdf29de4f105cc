#!/usr/bin/env bash
# Job: MetaWorld's scripted expert in our env against MetaWorld's own (`robocot_jax.envs.metaworld.check`), the
# TASKS split round-robin over SHARDS processes side by side (MetaWorld's env is one CPU thread per process, so a
# single process leaves the host's other cores idle); each shard's JSON rows go to stdout when the shards end or
# the job is cut by its limit.  Run by run_parts.sh.
# Knobs: TASKS (mt50; a set or comma-separated names), PHYSICS (warp), EPISODES (20), STEPS (500), SHARDS (6),
#   ARGS (more check flags).
set -uo pipefail
PY=${PYTHON:-python3}
names=$("$PY" -c "from robocot_jax.envs import tasks; print(' '.join(tasks.resolve_tasks('${TASKS:-mt50}')))") || exit 2
read -ra names <<< "$names"
shards=${SHARDS:-6}
pids=()
finish() {  # only JSON rows to stdout (warp may print to it); the count of other lines and each shard's stderr tail
  kill "${pids[@]}" 2>/dev/null; wait 2>/dev/null
  for ((i = 0; i < shards; i++)); do grep -h '^{' "/tmp/check_shard_$i.jsonl" 2>/dev/null; done
  for ((i = 0; i < shards; i++)); do
    echo "shard $i: $(grep -vc '^{' "/tmp/check_shard_$i.jsonl" 2>/dev/null) other stdout lines"
    tail -n 3 "/tmp/check_shard_$i.err" 2>/dev/null
  done >&2
}
trap 'finish; exit 124' TERM
for ((i = 0; i < shards; i++)); do
  mine=()
  for ((j = i; j < ${#names[@]}; j += shards)); do mine+=("${names[j]}"); done
  [ ${#mine[@]} -gt 0 ] || continue
  list=$(IFS=,; echo "${mine[*]}")
  "$PY" -m robocot_jax.envs.metaworld.check --tasks "$list" --physics "${PHYSICS:-warp}" \
    --episodes "${EPISODES:-20}" --steps "${STEPS:-500}" --json ${ARGS:-} \
    > "/tmp/check_shard_$i.jsonl" 2> "/tmp/check_shard_$i.err" &
  pids+=($!)
done
rc=0
for pid in "${pids[@]}"; do wait "$pid" || rc=$?; done
finish
exit $rc
