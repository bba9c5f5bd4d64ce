#!/usr/bin/env bash
# Kill anywhere, run again: `tornadovdb run` on a small scene is killed with SIGKILL (its whole
# process group, as Ctrl-C, scancel or a power cut would) at several points spread across the
# pipeline, half of them while a file is being written, and run again each time until it
# finishes. The outputs must equal an uninterrupted run's, with no temporary left behind. Then two
# runs of one folder at once: together, with --no-wait, and with the first killed mid-way.
# usage: kill_resume_test.sh TORNADOVDB TREE_COMPARE
set -uo pipefail
exe=${1:?tornadovdb executable}
compare=${2:?tornado_tree_compare executable}
T=$(mktemp -d "${TMPDIR:-/tmp}/tornadovdb_kill.XXXXXX")
cleanup() { [ "${KEEP:-0}" = 1 ] && echo "kept $T" || rm -rf "$T"; }
trap cleanup EXIT
fail() { echo "FAIL: $*"; [ -f "$T/kill/log" ] && tail -n 20 "$T/kill/log"; exit 1; }
now() { date +%s.%N; }

# Every stage of a small scene (tests/pipeline/small_scene.sh), with a video-texture extension.
. "$(dirname "$0")/small_scene.sh"
write_small_scene "$T/scene.json" kill 6 5 "1,8" '"extend": {"frames": 8, "seed": 2},'
visible() { find "$1" -type f ! -name '.*' 2>/dev/null | wc -l; }
temporaries() { find "$1" -name '.*.tmp*@*' 2>/dev/null | head -n1; }

mkdir -p "$T/ref" "$T/kill"
t0=$(now)
(cd "$T/ref" && "$exe" --quiet run ../scene.json --out out >log 2>&1) || { cat "$T/ref/log"; fail "reference run failed"; }
total=$(visible "$T/ref/out")
echo "reference run: $(awk -v a="$t0" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }') s, $total files"

# Kill targets: run k is killed once the folder holds target k files (visible, i.e. complete),
# spread evenly over the run (and at least one more than it started with); even k wait for a
# temporary to appear first (a write in flight).
K=6
kills=0 midwrite=0 runs=0 finished=0
cd "$T/kill"
while [ $finished = 0 ]; do
  runs=$((runs + 1))
  [ $runs -le 30 ] || fail "no finished run after 30 attempts"
  setsid "$exe" --quiet run ../scene.json --out out >>log 2>&1 &
  pid=$!
  k=$((kills + 1))
  target=$(( k <= K ? k * total / (K + 1) : total + 1 ))
  have=$(visible out)
  [ $target -gt $have ] || target=$((have + 1))  # every killed run makes some progress
  killed=0
  while kill -0 "$pid" 2>/dev/null; do
    if [ "$(visible out)" -ge "$target" ]; then
      if [ $((k % 2)) = 0 ]; then  # wait (up to 2 s) for a write in flight
        for _ in $(seq 200); do [ -n "$(temporaries out)" ] && { midwrite=$((midwrite + 1)); break; }; sleep 0.01; done
      fi
      kill -KILL -- "-$pid" 2>/dev/null || kill -KILL "$pid" 2>/dev/null
      killed=1
      break
    fi
    sleep 0.01
  done
  wait "$pid" 2>/dev/null
  rc=$?
  if [ $killed = 1 ] && [ $rc = 137 ]; then
    kills=$((kills + 1))
    note=""; [ -n "$(temporaries out)" ] && note=", a temporary left on disk"
    echo "run $runs: killed at $(visible out)/$total files$note"
  elif [ $rc = 0 ] && [ $kills -lt $K ]; then
    # The rest of the run went by between two polls (the last frames are quick): its outputs are
    # checked like any other run's, then the remaining kills happen on a fresh start.
    "$compare" "$T/ref/out" out >/dev/null || { "$compare" "$T/ref/out" out; fail "run $runs finished with outputs that differ from the uninterrupted run's"; }
    echo "run $runs: finished before kill $((kills + 1)) (target $target files); outputs equal, starting over"
    rm -rf out
  elif [ $rc = 0 ]; then
    finished=1
    echo "run $runs: finished"
  else
    fail "run $runs exited with $rc"
  fi
done
cd "$T"
[ $kills -ge $K ] || fail "only $kills kills happened (expected $K): the run finished too early to test resume"
[ $midwrite -ge 1 ] || fail "no kill landed while a file was being written"
"$compare" ref/out kill/out || fail "the resumed outputs differ from the uninterrupted run's"

# A kill between a frame's EXR and the PNG written after it: the frame counts as missing.
rm kill/out/render/tornado.0005.png kill/out/preview/tornado.0006.png
(cd kill && "$exe" --quiet run ../scene.json --out out >>log 2>&1) || fail "the run after a lost PNG failed"
"$compare" ref/out kill/out >/dev/null || { "$compare" ref/out kill/out; fail "a frame whose PNG was lost was not redone"; }

# ---- two runs of one output folder at once (a user pressing enter twice, a cron job) -------------
# Started together on a fresh folder: one waits for the other (saying so), then finds every stage
# done; both exit 0 and the outputs are the uninterrupted run's (the footage stage never marked
# done with a short clip: the clip's bytes are compared too).
# started_run DIR LOG [ARGS...]: a run of the scene in DIR, in a process group of its own; $! is it.
started_run() { local d=$1 log=$2; shift 2; (cd "$d" && exec setsid "$exe" --quiet run ../scene.json --out out "$@" >"$log" 2>&1) & }
claimed() { ls "$1"/out/.tornadovdb-run.*.json >/dev/null 2>&1; }
mkdir -p "$T/two"
started_run "$T/two" a.log; a=$!
started_run "$T/two" b.log; b=$!
wait $a; ra=$?
wait $b; rb=$?
[ $ra = 0 ] && [ $rb = 0 ] || { cat "$T/two/a.log" "$T/two/b.log"; fail "two concurrent runs exited $ra and $rb"; }
grep -h "waiting for another run of this output folder" "$T/two/a.log" "$T/two/b.log" | head -n1 |
  grep -q "This run goes on when it ends" || { cat "$T/two/a.log" "$T/two/b.log"; fail "neither concurrent run said it waited"; }
"$compare" ref/out two/out || fail "two concurrent runs left outputs that differ from the uninterrupted run's"
echo "two concurrent runs: both exit 0, one waited, outputs equal"

# --no-wait: the second run refuses at once (exit 6, naming the folder and the first run's pid);
# the first goes on undisturbed.
mkdir -p "$T/nowait"
started_run "$T/nowait" a.log; a=$!
for _ in $(seq 500); do claimed "$T/nowait" && break; sleep 0.01; done
(cd "$T/nowait" && "$exe" --quiet run ../scene.json --out out --no-wait >b.log 2>&1); rb=$?
wait $a; ra=$?
[ $rb = 6 ] || { cat "$T/nowait/b.log"; fail "run --no-wait beside a running run exited $rb (expected 6)"; }
grep -q "tornadovdb run: error: output folder out is in use by another run: pid $a on host " "$T/nowait/b.log" ||
  { cat "$T/nowait/b.log"; fail "run --no-wait did not name the folder and the other run"; }
[ $ra = 0 ] || { cat "$T/nowait/a.log"; fail "the first run exited $ra beside a refused --no-wait run"; }
"$compare" ref/out nowait/out || fail "a run beside a refused --no-wait run left outputs that differ"
echo "run --no-wait beside a running run: exit 6, the other run's outputs equal"

# The first run killed (kill -9, its whole group) while the second waits for it: the second takes
# its claim over and ends with the uninterrupted run's outputs.
mkdir -p "$T/dead"
started_run "$T/dead" a.log; a=$!
for _ in $(seq 3000); do [ "$(visible "$T/dead/out")" -ge $((total / 3)) ] && break; sleep 0.01; done
started_run "$T/dead" b.log; b=$!
for _ in $(seq 1000); do grep -q "waiting for another run" "$T/dead/b.log" 2>/dev/null && break; sleep 0.01; done
kill -KILL -- "-$a" 2>/dev/null
wait $a
wait $b; rb=$?
[ $rb = 0 ] || { cat "$T/dead/b.log"; fail "the run waiting for a killed run exited $rb"; }
grep -q "taking over from the run pid $a on host .*: no process $a is running on this host (it was killed or crashed)" \
  "$T/dead/b.log" || { cat "$T/dead/b.log"; fail "the waiting run did not say it took over from the killed one"; }
"$compare" ref/out dead/out || fail "the run that took over from a killed run left outputs that differ"
echo "a run killed while another waits for it: taken over, outputs equal"

# The comparison itself must catch a wrong frame and a leftover temporary.
cp -a kill/out bad
cp bad/render/tornado.0003.exr bad/render/tornado.0002.exr
"$compare" ref/out bad >/dev/null && fail "tree_compare missed a wrong EXR frame"
cp kill/out/render/tornado.0002.exr bad/render/tornado.0002.exr
cp bad/cache/tornado.0003.vdb bad/cache/tornado.0002.vdb
"$compare" ref/out bad >/dev/null && fail "tree_compare missed a wrong VDB frame"
cp kill/out/cache/tornado.0002.vdb bad/cache/tornado.0002.vdb
touch bad/cache/.tornado.0004.tmp1@host.vdb
"$compare" ref/out bad >/dev/null && fail "tree_compare missed a leftover temporary"
echo "PASS: $kills kills ($midwrite mid-write), $runs runs, and two concurrent runs three ways: outputs equal the uninterrupted run's"
