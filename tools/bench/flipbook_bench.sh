#!/usr/bin/env bash
# The preview as a flipbook (issue 14): whole-process seconds of `render` and `preview` on the
# default scene's 48 frames at 960x540 (the same auto-framed camera, EXRs with every layer each),
# their ratio, and the H.264 flipbook's frames per second end to end (`preview --out X.mp4`).
#
#  1. `run scenes/default.json --only cache` makes the scene's footage, fit and VDB cache (once;
#     skipped when up to date);
#  2. RUNS rounds of: render (--vdb, the funnel; its defaults: 4 spp, no debris), preview into
#     EXRs, preview into a movie. Whole processes (/usr/bin/time), so start-up, reading and every
#     file write count. Rounds are paired: the ratio is render / preview round by round, and the
#     medians are printed.
#
# usage: tools/bench/flipbook_bench.sh [BUILD_DIR=build] [RUNS=3] [RES=960x540]
# env:   BENCH_DIR (default /tmp/tornado_flipbook_bench), PREVIEW_ARGS (extra preview flags,
#        e.g. "--compression zip --zip-level 4"), RENDER_ARGS (extra render flags).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BUILD="${1:-$ROOT/build}"
RUNS="${2:-3}"
RES="${3:-960x540}"
OUT="${BENCH_DIR:-/tmp/tornado_flipbook_bench}"
TV="$BUILD/tornadovdb"
mkdir -p "$OUT"
SCENE="$OUT/default"
"$TV" -q run "$ROOT/scenes/default.json" --out "$SCENE" --only cache >/dev/null
CACHE="$SCENE/cache/tornado.####.vdb"
FIT="$SCENE/fit/fit.json"
FRAMES=$(ls "$SCENE"/cache/tornado.*.vdb | wc -l)

# shellcheck disable=SC2086
RENDER=("$TV" -q render --vdb "$CACHE" --res "$RES" --out "$OUT/render/tornado.####.exr" ${RENDER_ARGS:-})
# shellcheck disable=SC2086
PREVIEW=("$TV" -q preview --fit "$FIT" --res "$RES" --out "$OUT/preview/tornado.####.exr" ${PREVIEW_ARGS:-})
FLIPBOOK=("$TV" -q preview --fit "$FIT" --res "$RES" --out "$OUT/flipbook/preview.mp4")

median() { sort -g | awk '{a[NR]=$1} END{print (NR%2)? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
wall() { /usr/bin/time -f %e "$@" 2>&1 >/dev/null | tail -1; }

"${PREVIEW[@]}" >/dev/null  # warm-up: the page cache holds the binary, the fit and the libraries
"${FLIPBOOK[@]}" >/dev/null
t_render=(); t_preview=(); t_flip=(); ratio=()
for i in $(seq "$RUNS"); do
    r=$(wall "${RENDER[@]}")
    p=$(wall "${PREVIEW[@]}")
    m=$(wall "${FLIPBOOK[@]}")
    t_render+=("$r"); t_preview+=("$p"); t_flip+=("$m")
    ratio+=("$(awk "BEGIN{print $r/$p}")")
    printf 'round %d: render %.2f s, preview %.2f s (%.1fx), flipbook %.2f s (load %s)\n' "$i" "$r" "$p" \
        "$(awk "BEGIN{print $r/$p}")" "$m" "$(cut -d' ' -f1 /proc/loadavg)" >&2
done
R=$(printf '%s\n' "${t_render[@]}" | median)
P=$(printf '%s\n' "${t_preview[@]}" | median)
M=$(printf '%s\n' "${t_flip[@]}" | median)
X=$(printf '%s\n' "${ratio[@]}" | median)
exr_bytes=$(du -cb "$OUT"/preview/tornado.*.exr | tail -1 | cut -f1)
render_bytes=$(du -cb "$OUT"/render/tornado.*.exr | tail -1 | cut -f1)
frames=$(ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames,width,height \
         -of csv=p=0 "$OUT/flipbook/preview.mp4")

echo
printf '%-58s %10s\n' "default scene, $FRAMES frames at $RES, whole process" "seconds"
printf '%-58s %10.2f\n' "render --vdb (EXR, every layer; ${RENDER_ARGS:-defaults})" "$R"
printf '%-58s %10.2f\n' "preview --fit (EXR, every layer; ${PREVIEW_ARGS:-defaults})" "$P"
printf '%-58s %9.1fx\n' "ratio render / preview (median of paired rounds)" "$X"
printf '%-58s %10.2f\n' "preview --out preview.mp4 (the flipbook)" "$M"
printf '%-58s %9.1f fps\n' "flipbook end to end" "$(awk "BEGIN{print $FRAMES/$M}")"
printf '%-58s %10s\n' "flipbook (width,height,frames per ffprobe)" "$frames"
printf '%-58s %7.2f MB\n' "EXR bytes per frame: preview" "$(awk "BEGIN{print $exr_bytes/$FRAMES/1e6}")"
printf '%-58s %7.2f MB\n' "EXR bytes per frame: render" "$(awk "BEGIN{print $render_bytes/$FRAMES/1e6}")"
echo "rounds: render ${t_render[*]}; preview ${t_preview[*]}; flipbook ${t_flip[*]}; load $(cut -d' ' -f1-3 /proc/loadavg)"
