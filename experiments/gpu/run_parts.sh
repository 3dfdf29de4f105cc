#!/usr/bin/env bash
# Runs named GPU jobs one after another in one device call, each under its own time limit, and keeps what each
# printed even when a limit or the call's end cuts it short.
#
#   OUT=DIR [CALL_S=560] bash experiments/gpu/run_parts.sh [+]JOB[@LIMIT] [KEY=VALUE ...] [[+]JOB[@LIMIT] ...] [wait]
#
# JOB names experiments/gpu/JOB.sh (bench_env, bench_train, bench_sweep, bench_render, bench_corpus, check_tasks,
# learning_check, python; each file's header lists its knobs).  KEY=VALUE words after a job set that job's environment
# only; two keys belong to this script: PART=NAME names the job's output (default: the job's name) and EXT=txt stores
# a job whose stdout is not JSON lines.  The job's stdout goes to $OUT/PART.jsonl (appended, so a job named twice
# shares one file), the last PART_TAIL lines of its stderr to $OUT/log.txt beside start/end lines with the exit code
# (124: cut by its limit).  LIMIT is in seconds; without it the job gets what is left of CALL_S less MARGIN_S (default
# 30 s, for returning the files).  +JOB starts the job in the background, beside the jobs after it (they share the
# machine, so no timing of either is an alone figure); `wait` waits for the background jobs, and all are waited for at
# the end.  NEEDS="PATH ..." stops the call (exit 3) unless every PATH exists, e.g. NEEDS=wheels for a call that must
# find the warm machine of the call before.  experiments/gpu/setup.sh is sourced first (SETUP_INSTALL=0 skips its
# installs).
#
# Example (the single-GPU seed-scaling table, then pixel observations with the rest of the call):
#   OUT=$OUT bash experiments/gpu/run_parts.sh bench_sweep@300 SEEDS="1 8 32 128" \
#     bench_train OBS=pixels SEEDS=1,8,32
set -uo pipefail
cd "$(dirname "$0")/../.."
T0=$(date +%s)
OUT=${OUT:?set OUT to the folder of results that comes back}; mkdir -p "$OUT"
for path in ${NEEDS:-}; do
  [ -e "$path" ] || { echo "$path missing: a fresh machine, not the warm one of the previous call; stopping"; exit 3; }
done
source experiments/gpu/setup.sh
export OUT XLA_PYTHON_CLIENT_PREALLOCATE=${XLA_PYTHON_CLIENT_PREALLOCATE:-false}
log_machine

left() { echo $(( ${CALL_S:-560} - ($(date +%s) - T0) - ${MARGIN_S:-30} )); }

launch() {  # launch SPEC KEY=VALUE...: one job, in the foreground or (SPEC +JOB) the background
  local spec=$1 bg=0; shift
  [ "${spec#+}" != "$spec" ] && { bg=1; spec=${spec#+}; }
  local job=${spec%%@*} limit name ext=jsonl envs=()
  [ "$job" != "$spec" ] && limit=${spec#*@} || limit=$(left)
  name=$job
  for kv in "$@"; do
    case $kv in PART=*) name=${kv#PART=} ;; EXT=*) ext=${kv#EXT=} ;; *) envs+=("$kv") ;; esac
  done
  [ -f "experiments/gpu/$job.sh" ] || { log "no job $job: experiments/gpu/$job.sh does not exist"; return 2; }
  [ "$limit" -ge 1 ] 2>/dev/null || { log "skip $name: no time left (limit $limit)"; return 0; }
  if [ "$bg" = 1 ]; then
    PART_EXT=$ext part "$name" "$limit" env "${envs[@]}" bash "experiments/gpu/$job.sh" &
  else
    PART_EXT=$ext part "$name" "$limit" env "${envs[@]}" bash "experiments/gpu/$job.sh"
  fi
}

spec="" kvs=()
for word in "$@" ""; do
  if [[ -n $spec && $word =~ ^[A-Za-z_][A-Za-z0-9_]*= ]]; then kvs+=("$word"); continue; fi
  [ -n "$spec" ] && launch "$spec" "${kvs[@]}"
  spec="" kvs=()
  case $word in
    "") ;;
    wait) log "wait for the background jobs"; wait ;;
    *) spec=$word ;;
  esac
done
wait
log "run_parts done ($(( $(date +%s) - T0 )) s)"
