#!/usr/bin/env bash
# Submits a scene to a SLURM cluster as four dependent jobs:
#   1. fit      one job: footage, segment, fit, extend (everything before the per-frame stages)
#   2. cache    a job array, --dependency=afterok on 1: task N bakes the VDBs of chunk N
#   3. frames   a job array, --dependency=afterok on every task of 2: task N renders and previews
#               (those the scene enables) chunk N through `run --frames`. It waits for the whole
#               cache because debris is simulated from the sequence's first frame with every
#               earlier frame's wind, so chunk N reads the `vel` grids of the frames before it.
#   4. compare  one job, --dependency=afterok on every task of 3: the run's compare stage
#               (--no-compare leaves it out)
# A failed job cancels the jobs that depend on it. Jobs start in the current folder, so relative
# scene and output paths mean the same on the nodes; the output folder (and the executable) must
# be on a filesystem every node sees. Logs and the chunk list go to <out>/slurm/.
# Resubmitting after a failure redoes only what is missing: every stage and frame resumes.
set -euo pipefail

usage() {
  cat <<'EOF'
usage: tools/slurm/submit.sh SCENE.json [options]
  --out DIR         output folder, on a filesystem every node sees (required)
  --chunk N         frames per array task (default 10)
  --partition P     SLURM partition (default: the cluster's default partition)
  --cpus N          CPUs per job: sbatch --cpus-per-task and tornadovdb --threads (default 1)
  --max-parallel M  at most M array tasks at once (sbatch --array=...%M)
  --time T          time limit of each job (sbatch --time)
  --mem M           memory of each job (sbatch --mem)
  --sbatch-arg ARG  one more sbatch argument for every job (repeatable)
  --exe PATH        tornadovdb executable (default: the environment variable TORNADOVDB_EXE,
                    else build/tornadovdb of this checkout, else tornadovdb on PATH)
  --no-compare      do not submit the final compare job
  --wait            wait for every job to end, then print each job's (and array task's) state;
                    exit 0 only when all of them completed
Prints the job ids ("fit <id>", "cache <id> ...", "frames <id> ...", "compare <id>") and writes
them to <out>/slurm/jobs.env. Paths may hold any character (commas included).
Environment: TORNADOVDB_EXE (the default of --exe).
EOF
}

die() { echo "submit.sh: error: $*" >&2; exit 2; }
# value OPTION "$@": the option's value (the next argument), or a clear error when it is missing.
value() { [ $# -ge 2 ] && [ -n "$2" ] && [ "${2#--}" = "$2" ] || die "$1 needs a value (see --help)"; printf '%s' "$2"; }

here=$(cd "$(dirname "$0")" && pwd)
scene="" out="" chunk=10 partition="" cpus=1 maxpar="" timelimit="" mem="" compare=1 wait=0
exe=${TORNADOVDB_EXE:-}
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$(value "$@") || exit 2; shift 2 ;;
    --chunk) chunk=$(value "$@") || exit 2; shift 2 ;;
    --partition) partition=$(value "$@") || exit 2; shift 2 ;;
    --cpus) cpus=$(value "$@") || exit 2; shift 2 ;;
    --max-parallel) maxpar=$(value "$@") || exit 2; shift 2 ;;
    --time) timelimit=$(value "$@") || exit 2; shift 2 ;;
    --mem) mem=$(value "$@") || exit 2; shift 2 ;;
    --sbatch-arg) [ $# -ge 2 ] && [ -n "$2" ] || die "--sbatch-arg needs a value (see --help)"
                  extra+=("$2"); shift 2 ;;
    --sbatch-arg=*) extra+=("${1#--sbatch-arg=}"); shift ;;
    --exe) exe=$(value "$@") || exit 2; shift 2 ;;
    --no-compare) compare=0; shift ;;
    --wait) wait=1; shift ;;
    -h|--help) usage; exit 0 ;;
    -*) usage >&2; die "unknown option $1" ;;
    *) [ -z "$scene" ] || die "one scene file only (got $scene and $1)"; scene=$1; shift ;;
  esac
done
[ -n "$scene" ] || { usage >&2; die "no scene file"; }
[ -n "$out" ] || { usage >&2; die "no output folder (--out DIR)"; }
[ -f "$scene" ] || die "$scene: no such scene file"
[[ "$chunk" =~ ^[1-9][0-9]*$ ]] || die "--chunk $chunk: expected a positive whole number"
[[ "$cpus" =~ ^[1-9][0-9]*$ ]] || die "--cpus $cpus: expected a positive whole number"
[ -z "$maxpar" ] || [[ "$maxpar" =~ ^[1-9][0-9]*$ ]] || die "--max-parallel $maxpar: expected a positive whole number"
if [ -z "$exe" ]; then
  if [ -x "$here/../../build/tornadovdb" ]; then exe="$here/../../build/tornadovdb"
  else exe=$(command -v tornadovdb || true); fi
fi
[ -n "$exe" ] && [ -x "$exe" ] || die "no tornadovdb executable (build it, or give --exe PATH)"
exe=$(cd "$(dirname "$exe")" && pwd)/$(basename "$exe")
command -v sbatch >/dev/null || die "sbatch not found: is this a SLURM submit host?"

# The output frames, split into chunks: one frame spec per line, contiguous runs as a-b.
frames=$("$exe" --quiet run "$scene" --out "$out" --list-frames) || die "cannot list the frames of $scene"
[ -n "$frames" ] || die "$scene has no output frames"
logdir="$out/slurm"
mkdir -p "$logdir"
chunks="$logdir/chunks.txt"
echo "$frames" | awk -v n="$chunk" '
  function flush(   i, spec, a) {
    if (k == 0) return
    spec = ""; a = f[1]
    for (i = 2; i <= k + 1; i++)
      if (i > k || f[i] != f[i - 1] + 1) {
        spec = spec (spec == "" ? "" : ",") (a == f[i - 1] ? a : a "-" f[i - 1])
        if (i <= k) a = f[i]
      }
    print spec; k = 0
  }
  NF { f[++k] = $1; if (k == n) flush() }
  END { flush() }' >"$chunks.tmp"
mv "$chunks.tmp" "$chunks"
nframes=$(echo "$frames" | wc -l)
ntasks=$(wc -l <"$chunks")

# The jobs' settings travel in the environment, exported here and passed whole (--export ALL):
# sbatch's --export "ALL,NAME=value,..." splits values at commas, so a path with one broke.
export TORNADO_EXE="$exe" TORNADO_SCENE="$scene" TORNADO_OUT="$out" TORNADO_CHUNKS="$chunks"
common=(--parsable --chdir "$PWD" --cpus-per-task "$cpus" --kill-on-invalid-dep=yes --export ALL)
[ -n "$partition" ] && common+=(--partition "$partition")
[ -n "$timelimit" ] && common+=(--time "$timelimit")
[ -n "$mem" ] && common+=(--mem "$mem")
# (An empty "${extra[@]}" is an unbound variable under set -u in bash before 4.4.)
common+=(${extra[@]+"${extra[@]}"})
job="$here/tornado_job.sh"
sub() { local id; id=$(sbatch "$@") || die "sbatch failed: sbatch $*"; echo "${id%%;*}"; }

fitJob=$(sub "${common[@]}" --job-name tornado-fit --output "$logdir/fit.%j.log" "$job" fit)
array="1-$ntasks${maxpar:+%$maxpar}"
cacheJob=$(sub "${common[@]}" --job-name tornado-cache --dependency "afterok:$fitJob" --array "$array" \
               --output "$logdir/cache.%A_%a.log" "$job" cache)
framesJob=$(sub "${common[@]}" --job-name tornado-frames --dependency "afterok:$cacheJob" --array "$array" \
                --output "$logdir/frames.%A_%a.log" "$job" frames)
compareJob=""
if [ "$compare" = 1 ]; then
  compareJob=$(sub "${common[@]}" --job-name tornado-compare --dependency "afterok:$framesJob" \
                   --output "$logdir/compare.%j.log" "$job" compare)
fi
echo "fit $fitJob"
echo "cache $cacheJob (array $array)"
echo "frames $framesJob (array $array: $nframes frames, $chunk per task; chunks in $chunks)"
[ -n "$compareJob" ] && echo "compare $compareJob"
printf 'FIT_JOB=%s\nCACHE_JOB=%s\nFRAMES_JOB=%s\nCOMPARE_JOB=%s\n' "$fitJob" "$cacheJob" "$framesJob" "$compareJob" >"$logdir/jobs.env"
[ "$wait" = 1 ] || exit 0

# --wait: until none of the jobs is queued or running, then every job (each array task) must
# have COMPLETED.
ids="$fitJob,$cacheJob,$framesJob${compareJob:+,$compareJob}"
while true; do
  if left=$(squeue -h -j "$ids" -o %i 2>/dev/null); then
    [ -z "$left" ] && break
  fi
  sleep 1
done
bad=0
for id in $fitJob $cacheJob $framesJob $compareJob; do
  states=$(scontrol -o show job "$id" 2>/dev/null | sed -n 's/.*JobId=\([0-9]*\) .*ArrayTaskId=\([0-9]*\).*JobState=\([A-Z_]*\).*/\1_\2 \3/p;
                                                              t; s/.*JobId=\([0-9]*\) .*JobState=\([A-Z_]*\).*/\1 \2/p')
  [ -n "$states" ] || states=$(sacct -n -X -P -j "$id" -o JobID,State 2>/dev/null | tr '|' ' ')
  [ -n "$states" ] || { echo "submit.sh: job $id: state unknown" >&2; bad=1; continue; }
  while read -r jid state; do
    echo "job $jid $state"
    [ "$state" = COMPLETED ] || bad=1
  done <<<"$states"
done
[ "$bad" = 0 ] || { echo "submit.sh: some jobs did not complete; logs in $logdir" >&2; exit 1; }
echo "all jobs completed; outputs in $out"
