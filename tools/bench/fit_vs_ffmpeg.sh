#!/usr/bin/env bash
# Footage to fit, whole processes: `tornadovdb fit CLIP --out DIR` with its default pictures
# against the ffmpeg tool decoding and scaling the same clip to the same working size (raw RGB
# to /dev/null), RUNS pairs interleaved in one run; medians and the median of the pair ratios,
# the fit's own split of its time (decode, resample, segment, fit, pictures) and peak RSS.
# With BASE (an older tornadovdb with its OIIO module beside it) that build's fit runs once too,
# side by side, and tornadovdb_fit_compare says whether silhouettes and fit.json are the same.
# With LONG=N a clip N times longer (the clip looped by the ffmpeg tool, stream copy) is fitted
# once more for its peak RSS (BASE_LONG=1: the old build too; slow).
#
# usage: tools/bench/fit_vs_ffmpeg.sh [BUILD=build] [CLIP=../shared/footage/cone_static_1080p.mp4] [RUNS=3]
# env:   WIDTH=480  BASE=/path/to/old/tornadovdb  LONG=10  BASE_LONG=0  WORK=folder (kept)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BUILD="${1:-$ROOT/build}"
CLIP="${2:-$ROOT/../shared/footage/cone_static_1080p.mp4}"
RUNS="${3:-3}"
WIDTH="${WIDTH:-480}"
TV="$BUILD/tornadovdb"
CMP="$BUILD/tornadovdb_fit_compare"
for f in "$TV" "$CMP"; do [ -x "$f" ] || { echo "fit_vs_ffmpeg: build tornadovdb and tornadovdb_fit_compare first ($f missing)" >&2; exit 2; }; done
[ -f "$CLIP" ] || { echo "fit_vs_ffmpeg: clip not found: $CLIP" >&2; exit 2; }
[ -x /usr/bin/time ] || { echo "fit_vs_ffmpeg: needs GNU time (/usr/bin/time)" >&2; exit 2; }
WORK="${WORK:-$(mktemp -d "${TMPDIR:-/tmp}/tornadovdb_fitbench.XXXXXX")}"
mkdir -p "$WORK"
echo "fit_vs_ffmpeg: $CLIP, width $WIDTH, $RUNS pairs, work folder $WORK; load average $(cut -d' ' -f1-3 /proc/loadavg)"

# Runs "$@" under GNU time; prints "wall_seconds peak_rss_kb cpu_seconds" (user + system, the
# children's included); the command's output goes to $LOG.
timed() {
  /usr/bin/time -f "%e %M %U %S" -o "$WORK/time.txt" "$@" >"$LOG" 2>&1
  awk '{printf "%s %s %.2f\n", $1, $2, $3 + $4}' "$WORK/time.txt"
}
median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }

ffmpeg_secs=() fit_secs=() ratios=()
for i in $(seq "$RUNS"); do
  LOG="$WORK/ffmpeg.log"
  read -r fs _ fc < <(timed ffmpeg -nostdin -loglevel error -i "$CLIP" -vf "scale=$WIDTH:-2" -f rawvideo -pix_fmt rgb24 -y /dev/null)
  rm -rf "$WORK/new"
  LOG="$WORK/fit.log"
  read -r ts rss tc < <(timed "$TV" fit "$CLIP" --width "$WIDTH" --out "$WORK/new")
  ffmpeg_secs+=("$fs") fit_secs+=("$ts") ratios+=("$(awk -v a="$ts" -v b="$fs" 'BEGIN {printf "%.2f", a / b}')")
  printf '  pair %d: ffmpeg %5.2f s (%5.2f CPU-s)   fit %5.2f s (%5.2f CPU-s)   ratio %s   fit peak RSS %d MB\n' \
    "$i" "$fs" "$fc" "$ts" "$tc" "${ratios[-1]}" $((rss / 1024))
done
fm=$(printf '%s\n' "${ffmpeg_secs[@]}" | median)
tm=$(printf '%s\n' "${fit_secs[@]}" | median)
rm_=$(printf '%s\n' "${ratios[@]}" | median)
echo "== whole process, medians of $RUNS =="
printf '  ffmpeg decode + scale to %s wide: %.2f s\n' "$WIDTH" "$fm"
printf '  tornadovdb fit (default pictures): %.2f s   ratio %.2fx (median of the pair ratios %sx)\n' "$tm" "$(awk -v a="$tm" -v b="$fm" 'BEGIN {print a / b}')" "$rm_"
echo "== the fit's split, last run (seconds of work; decoding runs beside the rest) =="
grep '^fit: decode' "$WORK/fit.log" | sed 's/^fit: /  /'
echo "  peak RSS $((rss / 1024)) MB"

if [ -n "${BASE:-}" ]; then
  [ -x "$BASE" ] || { echo "fit_vs_ffmpeg: BASE=$BASE is not executable" >&2; exit 2; }
  echo "== the old build, once: $BASE =="
  rm -rf "$WORK/base"
  LOG="$WORK/base.log"
  read -r bs brss _ < <(timed "$BASE" fit "$CLIP" --width "$WIDTH" --out "$WORK/base")
  printf '  old fit: %.2f s (%.1fx the new one, %.1fx ffmpeg), peak RSS %d MB\n' "$bs" \
    "$(awk -v a="$bs" -v b="$tm" 'BEGIN {print a / b}')" "$(awk -v a="$bs" -v b="$fm" 'BEGIN {print a / b}')" $((brss / 1024))
  if "$CMP" "$WORK/base" "$WORK/new" --min-iou 0.995 | sed 's/^/  /'; then echo "  outputs: every silhouette IoU >= 0.995"; else echo "  outputs: DIFFER (see above)"; fi
fi

if [ -n "${LONG:-}" ]; then
  long="$WORK/long${LONG}x.mp4"
  [ -f "$long" ] || ffmpeg -nostdin -loglevel error -y -stream_loop $((LONG - 1)) -i "$CLIP" -map 0:v:0 -c copy "$long"
  echo "== the clip looped ${LONG}x ($long) =="
  rm -rf "$WORK/long"
  LOG="$WORK/long.log"
  read -r ls lrss _ < <(timed "$TV" fit "$long" --width "$WIDTH" --out "$WORK/long")
  printf '  fit: %.2f s, peak RSS %d MB (%s)\n' "$ls" $((lrss / 1024)) "$(grep -o '([0-9]* frames' "$WORK/long.log" | tr -d '(')"
  if [ "${BASE_LONG:-0}" = 1 ] && [ -n "${BASE:-}" ]; then
    rm -rf "$WORK/longbase"
    LOG="$WORK/longbase.log"
    read -r lbs lbrss _ < <(timed "$BASE" fit "$long" --width "$WIDTH" --out "$WORK/longbase")
    printf '  old fit: %.2f s, peak RSS %d MB\n' "$lbs" $((lbrss / 1024))
  fi
fi
