#!/usr/bin/env bash
# The SLURM farm scripts end to end: starts a single-node SLURM of its own (munged, slurmctld and
# slurmd as this user, on free ports, every file in a temporary folder, all stopped at the end),
# submits a small scene with tools/slurm/submit.sh (fit job, array of frame chunks, compare job),
# and checks that the farm's outputs equal a local `tornadovdb run` of the same scene.
# Exits 77 (ctest: skipped) with the reason when slurm-wlm or munge is missing or cannot start.
# usage: slurm_farm_test.sh TORNADOVDB TREE_COMPARE SUBMIT_SH
set -uo pipefail
exe=${1:?tornadovdb executable}
compare=${2:?tornado_tree_compare executable}
submit=${3:?tools/slurm/submit.sh}
skip() { echo "SKIPPED: $*"; exit 77; }

# ---- submit.sh's own argument errors (no SLURM needed) -----------------------------------------
# An option without its value is named (not bash's "line 45: 2: parameter null or not set").
for case_ in "--out|--out" "--out --chunk 2|--out" "--out o --chunk|--chunk" "--out o --sbatch-arg|--sbatch-arg"; do
  args=${case_%|*} opt=${case_#*|}
  msg=$(bash "$submit" scene.json $args 2>&1) && { echo "FAIL: submit.sh $args succeeded"; exit 1; }
  case "$msg" in *"submit.sh: error: $opt needs a value"*) ;; *) echo "FAIL: submit.sh $args: $msg"; exit 1 ;; esac
done
for tool in munged mungekey slurmctld slurmd sbatch squeue scontrol sinfo; do
  command -v "$tool" >/dev/null ||
    skip "$tool not found: install slurm-wlm and munge (TORNADO_WITH_SLURM=1 tools/install_deps.sh)"
done

T=$(mktemp -d "${TMPDIR:-/tmp}/tornadovdb_slurm.XXXXXX")
chmod 755 "$T"
export SLURM_CONF="$T/slurm.conf"
teardown() {
  if [ -f "$T/slurm.conf" ]; then
    pids=""
    for pidfile in "$T/slurmd.pid" "$T/slurmctld.pid"; do
      pid=$(cat "$pidfile" 2>/dev/null) && [ -n "$pid" ] && pids="$pids $pid"
    done
    for pid in $pids; do kill "$pid" 2>/dev/null; done
    for _ in $(seq 50); do
      alive=0
      for pid in $pids; do kill -0 "$pid" 2>/dev/null && alive=1; done
      [ $alive = 0 ] && break
      sleep 0.1
    done
    for pid in $pids; do kill -9 "$pid" 2>/dev/null; done
  fi
  pid=$(cat "$T/munge/munged.pid" 2>/dev/null) && [ -n "$pid" ] && kill "$pid" 2>/dev/null
  if [ "${KEEP:-0}" = 1 ]; then echo "kept $T"; else rm -rf "$T"; fi
}
trap teardown EXIT
logs() { for f in "$T"/log/*.log "$T"/munge/munged.log; do [ -f "$f" ] && { echo "--- $f"; tail -n 15 "$f"; }; done; }
fail() { echo "FAIL: $*"; logs; for f in "$T"/farm/out/slurm/*.log; do [ -f "$f" ] && { echo "--- $f"; tail -n 20 "$f"; }; done; exit 1; }

# ---- munge: a key of our own, a socket in our folder ------------------------------------------
mkdir -p "$T/munge" "$T/munge/key" "$T/state" "$T/spool" "$T/log" "$T/local" "$T/farm"
chmod 755 "$T/munge"
chmod 700 "$T/munge/key"
mungekey --create --keyfile="$T/munge/key/munge.key" >/dev/null 2>&1 || skip "mungekey cannot create a key"
munged --socket="$T/munge/munge.socket" --key-file="$T/munge/key/munge.key" --log-file="$T/munge/munged.log" \
  --pid-file="$T/munge/munged.pid" --seed-file="$T/munge/munged.seed" >"$T/munge/start.log" 2>&1 ||
  { cat "$T/munge/start.log"; skip "munged cannot start (see above)"; }

# ---- slurm: this host as controller and only node, on free ports ------------------------------
host=$(hostname -s)
port_free() { ! (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
started=0
for attempt in 1 2 3; do
  ctl=$((20000 + RANDOM % 20000)); node=$((ctl + 1))
  port_free $ctl && port_free $node || continue
  cat >"$SLURM_CONF" <<EOF
ClusterName=tornadotest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctl
SlurmdPort=$node
AuthType=auth/munge
AuthInfo=socket=$T/munge/munge.socket
CredType=cred/munge
SlurmUser=$(id -un)
SlurmdUser=root
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/log/slurmctld.log
SlurmdLogFile=$T/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=tornado Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  slurmctld -c >>"$T/log/start.log" 2>&1 || continue
  slurmd -N "$host" >>"$T/log/start.log" 2>&1 || continue
  for _ in $(seq 100); do
    state=$(sinfo -h -n "$host" -o %t 2>/dev/null)
    case "$state" in idle*|mix*|alloc*) started=1; break ;; esac
    sleep 0.2
  done
  [ $started = 1 ] && break
done
[ $started = 1 ] || { logs; cat "$T/log/start.log" 2>/dev/null; skip "slurmctld/slurmd did not come up (logs above)"; }
echo "slurm up: controller port $ctl, node $host ($(nproc) CPUs)"

# ---- the scene, run on the farm and locally ----------------------------------------------------
# Both runs use the relative output folder "out" from folders of their own, so the paths written
# into the outputs (VDB metadata) are the same strings.
# The small scene of tests/pipeline/small_scene.sh (auto-framed camera, visible debris: the fit
# job bakes the first frame the camera frames and the debris starts at, so every chunk matches).
# The scene sits in a folder whose name has a comma: sbatch's --export "ALL,NAME=value" would
# split the scene's path there.
. "$(dirname "$0")/small_scene.sh"
mkdir -p "$T/scenes,a"
write_small_scene "$T/scenes,a/scene.json" farm 5 7 "1,5"
(cd "$T/farm" && bash "$submit" "../scenes,a/scene.json" --out out --chunk 2 --cpus 1 --exe "$exe" --wait >submit.log 2>&1) &
farm=$!
(cd "$T/local" && "$exe" --quiet run "../scenes,a/scene.json" --out out >log 2>&1) || { cat "$T/local/log"; fail "local run failed"; }
wait $farm
rc=$?
cat "$T/farm/submit.log"
[ $rc = 0 ] || fail "the farm run failed (submit.sh --wait exited $rc)"

# The work was split as planned: 3 array tasks for 5 frames in chunks of 2, each of which
# rendered its own chunk; the fit job rendered nothing (it baked frame 1 only), and the compare
# job found every frame up to date (so the array tasks, not it, made them).
logdir="$T/farm/out/slurm"
[ "$(cat "$logdir/chunks.txt" | tr '\n' ' ')" = "1-2 3-4 5 " ] || fail "chunks: $(cat "$logdir/chunks.txt")"
# --wait reported every job and array task, the cache array's included.
. "$logdir/jobs.env"
for task in "${CACHE_JOB}_1" "${CACHE_JOB}_2" "${CACHE_JOB}_3" "${FRAMES_JOB}_3" "$FIT_JOB" "$COMPARE_JOB"; do
  grep -q "^job $task COMPLETED" "$T/farm/submit.log" || fail "submit.sh --wait did not report job $task"
done
ntask=$(ls "$logdir"/frames.*.log 2>/dev/null | wc -l)
[ "$ntask" = 3 ] || fail "expected 3 array task logs, found $ntask"
ncache=$(ls "$logdir"/cache.*.log 2>/dev/null | wc -l)
[ "$ncache" = 3 ] || fail "expected 3 cache array task logs, found $ncache"
grep -q "stage render: done\|stage preview: done" "$logdir"/fit.*.log && fail "the fit job rendered frames"
grep -q "stage cache: done" "$logdir"/fit.*.log || fail "the fit job did not bake the first frame (the auto-framing anchor)"
for chunk in 1-2 3-4 5; do
  grep -l "frames $chunk\$" "$logdir"/frames.*.log >/dev/null || fail "no array task rendered chunk $chunk"
done
for stage in cache render preview; do
  grep -q "stage $stage: up to date" "$logdir"/compare.*.log || fail "the compare job redid $stage frames"
done
grep -q "stage compare: done" "$logdir"/compare.*.log || fail "the compare job did not compare"

cd "$T" && "$compare" local/out farm/out --exclude slurm >compare.log 2>&1
rc=$?
cat compare.log
[ $rc = 0 ] || fail "the farm's outputs differ from the local run's"
echo "PASS: farm outputs equal the local run's"
