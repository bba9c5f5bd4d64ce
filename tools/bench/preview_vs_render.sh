#!/usr/bin/env bash
# Sprite preview vs volume render on the same scene, camera and resolution.
#  1. in-process seconds per frame (tornado:renderSeconds in each EXR header, as `compare`
#     reports them) for frames 1, 12, 24, and their ratio;
#  2. whole-process wall seconds of one frame each (median of RUNS after a warm-up) and the ratio;
#  3. preview frames per second over a 24-frame sequence at 640x360 (rendering time only, and
#     whole process including the EXR writes).
#
# usage: tools/bench/preview_vs_render.sh [BUILD_DIR=build-preview] [RES=640x360] [RUNS=3]
# needs: the tornadovdb and make_bench_fit targets built in BUILD_DIR.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BUILD="${1:-$ROOT/build-preview}"
RES="${2:-640x360}"
RUNS="${3:-3}"
OUT="${BENCH_DIR:-/tmp/tornado_preview_bench}"
mkdir -p "$OUT"
TV="$BUILD/tornadovdb"
cd "$OUT"
[ -f fit.json ] || "$BUILD/make_bench_fit" fit.json 24
[ -f cache/tornado.0024.vdb ] || "$TV" -q cache --fit fit.json --out cache --frames 1,12,24 >/dev/null

# One explicit camera for both (auto-framing would use slightly different bounds).
VIEW=(--position 0,200,1100 --look-at 0,200,0 --res "$RES")
"$TV" -q render --vdb 'cache/tornado.####.vdb' --frames 1,12,24 --out 'render/tornado.####.exr' "${VIEW[@]}" >/dev/null
"$TV" -q preview --fit fit.json --frames 1-24 --out 'preview/tornado.####.exr' "${VIEW[@]}" >/dev/null
echo "== in-process seconds per frame ($RES; from the EXR headers) =="
"$TV" -q compare --preview 'preview/tornado.####.exr' --render 'render/tornado.####.exr' --frames 1,12,24 \
    --out compare --fit fit.json | grep '^|'

median() { sort -g | awk '{a[NR]=$1} END{print (NR%2)? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
timeit() {  # wall seconds of a whole process, median of RUNS after one warm-up
    "$@" >/dev/null 2>&1
    for _ in $(seq "$RUNS"); do /usr/bin/time -f %e "$@" 2>&1 >/dev/null | tail -1; done | median
}
t_render=$(timeit "$TV" -q render --vdb cache/tornado.0012.vdb --out one/render.exr "${VIEW[@]}")
t_preview=$(timeit "$TV" -q preview --fit fit.json --frames 12 --out one/preview.exr "${VIEW[@]}")
t_seq=$(timeit "$TV" -q preview --fit fit.json --frames 1-24 --out 'seq/tornado.####.exr' "${VIEW[@]}")
echo
printf '%-52s %10s\n' "whole process, one frame ($RES)" "seconds"
printf '%-52s %10.3f\n' "render (VDB load + march + EXR)" "$t_render"
printf '%-52s %10.3f\n' "preview (fit read + atlas + 12 frames of particles)" "$t_preview"
printf '%-52s %9.1fx\n' "ratio render / preview" "$(awk "BEGIN{print $t_render/$t_preview}")"
per=$("$TV" preview --fit fit.json --frames 1-24 --out 'seq/tornado.####.exr' "${VIEW[@]}" 2>/dev/null | tail -1)
echo
echo "preview sequence, 24 frames: $per"
printf 'whole process incl. EXR writes: %.3f s = %.1f fps\n' "$t_seq" "$(awk "BEGIN{print 24/$t_seq}")"
