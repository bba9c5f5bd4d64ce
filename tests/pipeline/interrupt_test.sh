#!/usr/bin/env bash
# Ctrl-C and kill: `run`, `render --movie` and `preview --movie` stopped by SIGINT or SIGTERM say
# "interrupted", leave neither a temporary file nor the run's claim behind, and exit 130 / 143;
# run again, `run` finishes with the outputs of an uninterrupted run. A temporary that a process
# of this host left when it died is removed by the next command writing the same folder.
# usage: interrupt_test.sh TORNADOVDB TREE_COMPARE
set -uo pipefail
abs() { echo "$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"; }
exe=$(abs "${1:?tornadovdb executable}")
compare=$(abs "${2:?tornado_tree_compare executable}")
T=$(mktemp -d "${TMPDIR:-/tmp}/tornadovdb_int.XXXXXX")
cleanup() { [ "${KEEP:-0}" = 1 ] && echo "kept $T" || rm -rf "$T"; }
trap cleanup EXIT
fail() { echo "FAIL: $*"; exit 1; }
temporaries() { find "$1" -name '.*.tmp*@*' 2>/dev/null; }
claims() { find "$1" -maxdepth 1 -name '.tornadovdb-run.*.json' 2>/dev/null; }
host=$(hostname | cut -d. -f1 | sed 's/[^A-Za-z0-9_-]/_/g')

# A scene whose render takes long enough a frame to be stopped in the middle of the stage.
cat >"$T/scene.json" <<'JSON'
{"version": 1, "name": "int",
 "footage": {"synthetic": {"width": 160, "height": 120, "frames": 8, "seed": 5}},
 "cache": {"voxel_size_m": 4},
 "render": {"width": 320, "height": 240, "samples": 6, "debris": {"count": 0}, "aovs": {"png": true, "movie": true}},
 "preview": {"width": 320, "height": 240, "aovs": {"movie": true}},
 "compare": {"frames": "1,8"}}
JSON

mkdir -p "$T/ref" "$T/a" "$T/b"
(cd "$T/ref" && "$exe" --quiet run ../scene.json --out out >log 2>&1) || { cat "$T/ref/log"; fail "the uninterrupted run failed"; }

# interrupt SIGNAL CODE WHEN DIR CMD...: in $T/DIR, starts CMD (its outputs under $T/DIR) in a
# process group of its own, sends SIGNAL (to the process, or with a leading '-' to its group, as
# Ctrl-C does) once the shell test WHEN (run in $T/DIR) holds, and checks the exit code, the
# message and that nothing of the process is left in $T/DIR.
interrupt() {
  local sig=$1 code=$2 when=$3 dir=$T/$4; shift 4
  mkdir -p "$dir"
  (cd "$dir" && exec setsid "$@" >log 2>&1) &
  local pid=$! hit=0
  for _ in $(seq 3000); do
    if (cd "$dir" && eval "$when"); then hit=1; break; fi
    kill -0 $pid 2>/dev/null || break
    sleep 0.01
  done
  [ $hit = 1 ] || { cat "$dir/log"; fail "$*: never reached the point to stop it at ($when)"; }
  case $sig in
    -*) kill "-${sig#-}" -- "-$pid" ;;
    *) kill "-$sig" "$pid" ;;
  esac
  wait $pid
  local rc=$?
  [ $rc = "$code" ] || { cat "$dir/log"; fail "$* stopped by SIG${sig#-} exited $rc (expected $code)"; }
  grep -q "interrupted by SIG${sig#-}: stopped" "$dir/log" || { cat "$dir/log"; fail "$* did not say it was interrupted"; }
  [ -z "$(temporaries "$dir")" ] || fail "$* stopped by SIG${sig#-} left temporaries: $(temporaries "$dir")"
  [ -z "$(claims "$dir/out")" ] || fail "$* stopped by SIG${sig#-} left its claim: $(claims "$dir/out")"
  echo "$(basename "$1") $2 stopped by SIG${sig#-}: exit $rc, said so, nothing left behind"
}

# `run`, SIGINT to the process alone during the render, then SIGTERM to its group (ffmpeg with it)
# during the cache of a fresh folder; then both finish and equal the uninterrupted run.
interrupt INT 130 '[ -e out/render/tornado.0002.exr ]' a "$exe" run ../scene.json --out out
interrupt -TERM 143 '[ -e out/cache/tornado.0001.vdb ]' b "$exe" run ../scene.json --out out
# The movies: drawn from memory by the uninterrupted run, encoded from the EXRs by a resumed one.
for d in a b; do
  (cd "$T/$d" && "$exe" --quiet run ../scene.json --out out >>log 2>&1) || { cat "$T/$d/log"; fail "the run after the interrupted one ($d) failed"; }
  "$compare" "$T/ref/out" "$T/$d/out" --exclude render/tornado.mp4 --exclude preview/tornado.mp4 ||
    fail "the interrupted and resumed run ($d) differs from the uninterrupted one"
  for m in render/tornado.mp4 preview/tornado.mp4; do [ -s "$T/$d/out/$m" ] || fail "the resumed run ($d) has no $m"; done
done
echo "interrupted runs resumed: outputs equal the uninterrupted run's"

# `render --movie` and `preview --movie`, Ctrl-C (the group: the encoder dies too) while the movie
# is being encoded; the temporary of a dead process in that folder goes with the next render.
movieTemp='[ -n "$(find out -name ".*.tmp*@*.mp4" 2>/dev/null)" ]'
interrupt -INT 130 "$movieTemp" r "$exe" render --vdb '../ref/out/cache/tornado.####.vdb' --out out/tornado.####.exr \
  --movie --spp 6 --res 320x240
interrupt -INT 130 "$movieTemp" p "$exe" preview --fit ../ref/out/fit/fit.json --out out/tornado.####.exr --movie \
  --res 320x240
touch "$T/r/out/.tornado.tmp999999999@$host.mp4" "$T/r/out/.tornado.0001.tmp999999999@$host.exr"
(cd "$T/r" && "$exe" --quiet render --vdb '../ref/out/cache/tornado.####.vdb' --frames 1-2 --out out/tornado.####.exr \
  --movie >>log 2>&1) || { cat "$T/r/log"; fail "render into a folder with a dead process's temporaries failed"; }
[ -z "$(temporaries "$T/r")" ] || fail "a dead process's temporaries were left: $(temporaries "$T/r")"
echo "PASS: run, render --movie and preview --movie interrupted cleanly; stale temporaries swept"
