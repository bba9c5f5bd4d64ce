#!/usr/bin/env bash
# Long sequences: memory must not grow with the frame count. Extends one small fit to 100 and to
# 1,000 frames (video-texture loops), caches and renders every frame of both through the scene
# pipeline (`tornadovdb cache SCENE`, `tornadovdb render SCENE`), and prints the peak RSS of the
# cache and the render process (GNU time's %M) at 100 and 1,000 frames side by side, with the
# ratio. Small frames and coarse voxels keep 1,000 frames to a few minutes on 2 cores.
# usage: tools/bench/long_sequence_rss.sh [BUILD_DIR] [WORK_DIR]   (default: build, a temp folder)
# STRIDE=N caches and renders every Nth frame only (the sequence stays 1,000 frames long).
set -euo pipefail
cd "$(dirname "$0")/../.."
build=${1:-build}
exe="$PWD/$build/tornadovdb"
[ -x "$exe" ] || { echo "long_sequence_rss: build first ($exe missing)" >&2; exit 2; }
[ -x /usr/bin/time ] || { echo "long_sequence_rss: needs GNU time (/usr/bin/time: apt-get install time)" >&2; exit 2; }
work=${2:-$(mktemp -d "${TMPDIR:-/tmp}/tornadovdb_long.XXXXXX")}
mkdir -p "$work"
stride=${STRIDE:-1}
echo "long_sequence_rss: work folder $work" >&2

scene() {  # $1 = frames
  cat <<EOF
{"version": 1, "name": "long$1",
 "footage": {"synthetic": {"width": 160, "height": 120, "frames": 12, "seed": 4}},
 "extend": {"frames": $1, "seed": 1},
 "cache": {"voxel_size_m": 6},
 "camera": {"match_footage": true},
 "render": {"samples": 1, "debris": {"count": 100}},
 "preview": {"enabled": false},
 "compare": {"enabled": false}}
EOF
}

declare -A rss secs
for n in 100 1000; do
  scene "$n" >"$work/long$n.json"
  out="$work/long$n"
  # Footage, segment, fit and the extension first (not measured).
  "$exe" --quiet run "$work/long$n.json" --out "$out" --prepare >/dev/null
  frames="1-${n}x$stride"
  for stage in cache render; do
    t0=$(date +%s.%N)
    /usr/bin/time -f %M -o "$work/$stage$n.rss" \
      "$exe" --quiet "$stage" "$work/long$n.json" --out "$out" --frames "$frames" >/dev/null
    t1=$(date +%s.%N)
    rss[$stage$n]=$(tail -n1 "$work/$stage$n.rss")
    secs[$stage$n]=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
    got=$(ls "$out/$stage" | grep -c "^tornado\.[0-9]*\.\(vdb\|exr\)$" || true)
    echo "$stage $n frames: $got files, ${secs[$stage$n]} s, peak RSS ${rss[$stage$n]} KB" >&2
  done
done
echo
echo "peak RSS (GNU time %M), every ${stride} frame(s) of the sequence cached and rendered"
printf '%-8s %14s %14s %8s %18s\n' stage "100 frames" "1000 frames" ratio "time 100 / 1000"
for stage in cache render; do
  a=${rss[${stage}100]} b=${rss[${stage}1000]}
  printf '%-8s %11s KB %11s KB %8s %18s\n' "$stage" "$a" "$b" "$(awk -v a="$a" -v b="$b" 'BEGIN { printf "%.2f", b / a }')" \
    "${secs[${stage}100]} / ${secs[${stage}1000]} s"
done
