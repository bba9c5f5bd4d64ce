#!/usr/bin/env bash
# One job of a tornadovdb render farm, submitted by tools/slurm/submit.sh (sbatch copies this
# script, so everything it needs comes in the environment):
#   TORNADO_EXE     the tornadovdb executable (absolute path)
#   TORNADO_SCENE   the scene file, TORNADO_OUT the output folder (as given to submit.sh; the job
#                   starts in the folder submit.sh ran in, so relative paths mean the same)
#   TORNADO_CHUNKS  file with one frame spec per array task (line N = task N)
# $1 is the job's part:
#   fit      footage, segment, fit, extend once, and ready the per-frame stage folders
#   cache    the VDB cache of this task's chunk of frames
#   frames   render and preview (those the scene enables) of this task's chunk (after every cache
#            task: debris reads the wind of all earlier frames)
#   compare  the whole run again: every stage is up to date by then, so this only compares
#            (and would redo any frame found missing)
set -euo pipefail
part=${1:?"usage: tornado_job.sh fit|cache|frames|compare"}
: "${TORNADO_EXE:?}" "${TORNADO_SCENE:?}" "${TORNADO_OUT:?}"
threads=${SLURM_CPUS_PER_TASK:-0}
echo "tornado_job: $part on $(hostname) job ${SLURM_JOB_ID:-?} task ${SLURM_ARRAY_TASK_ID:-none}, $threads thread(s)" >&2
case "$part" in
  fit)
    exec "$TORNADO_EXE" --threads "$threads" run "$TORNADO_SCENE" --out "$TORNADO_OUT" --prepare
    ;;
  cache|frames)
    : "${TORNADO_CHUNKS:?}" "${SLURM_ARRAY_TASK_ID:?"$part must run as an array task"}"
    chunk=$(sed -n "${SLURM_ARRAY_TASK_ID}p" "$TORNADO_CHUNKS")
    if [ -z "$chunk" ]; then
      echo "tornado_job: error: no chunk ${SLURM_ARRAY_TASK_ID} in $TORNADO_CHUNKS" >&2
      exit 3
    fi
    echo "tornado_job: frames $chunk" >&2
    only=cache
    [ "$part" = frames ] && only=cache,render,preview  # the cache is up to date by then
    exec "$TORNADO_EXE" --threads "$threads" run "$TORNADO_SCENE" --out "$TORNADO_OUT" \
      --frames "$chunk" --only "$only"
    ;;
  compare)
    exec "$TORNADO_EXE" --threads "$threads" run "$TORNADO_SCENE" --out "$TORNADO_OUT"
    ;;
  *)
    echo "tornado_job: error: unknown part '$part' (expected fit, cache, frames or compare)" >&2
    exit 2
    ;;
esac
