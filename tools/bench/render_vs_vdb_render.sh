#!/usr/bin/env bash
# Renderer benchmark: tornadovdb render vs OpenVDB's vdb_render on the same grid, resolution,
# step and lighting model (one directional light, no ground, no sky, no multiple-scattering
# fake), plus the RMS error of both against a converged reference (tornadovdb --mode reference),
# and seconds per frame for a full scene (ground, debris, sky, AOVs) at 1280x720. Also: vdb_render at
# finer steps (what it takes to come near our error: the equal-error ratio) and each renderer's own
# phase timings from -v (read / ray-trace / write against read / prepare / light cache / march /
# write), which separate the rendering from what both processes pay to start and do I/O.
#
# usage: tools/bench/render_vs_vdb_render.sh [BUILD_DIR=build-render] [RES=640x360] [RUNS=3] [REF_SPP=128]
# needs: vdb_render (libopenvdb-tools), oiiotool (openimageio-tools), the make_bench_vdb and
# tornadovdb targets built in BUILD_DIR.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BUILD="${1:-$ROOT/build-render}"
RES="${2:-640x360}"
RUNS="${3:-3}"
REF_SPP="${4:-128}"
OUT="${BENCH_DIR:-/tmp/tornado_render_bench}"
mkdir -p "$OUT"
TV="$BUILD/tornadovdb"
VDB="$OUT/bench.vdb"
[ -f "$VDB" ] || "$BUILD/make_bench_vdb" "$VDB" 0.25 >&2

# One camera for both: 40 degrees horizontal, from the front.
CAM_POS="0,45,260"; CAM_AT="0,45,0"; FOV=40
# vdb_render's defaults in voxel units (absorb 0.1, scatter 1.5 per voxel, light 0.7 grey from
# 0.3,0.3,0); per metre that is sigma / voxel size. Its phase is 1 (not 1/4pi): our sun is 4pi*0.7.
VOX=0.25
SIG_S=$(awk "BEGIN{print 1.5/$VOX}"); SIG_A=$(awk "BEGIN{print 0.1/$VOX}")
SUN_I=$(awk "BEGIN{print 0.7*4*3.14159265358979}")

VR=(vdb_render "$VDB" "$OUT/vdb_render.exr" -res "$RES" -translate "$CAM_POS" -lookat "$CAM_AT" -fov "$FOV"
    -step 1 -shadowstep 3 -gain 0 -light 0.3,0.3,0,0.7,0.7,0.7 -absorb 0.1,0.1,0.1 -scatter 1.5,1.5,1.5)
OURS_COMMON=(--vdb "$VDB" --res "$RES" --position "$CAM_POS" --look-at "$CAM_AT" --fov "$FOV"
    --no-ground --no-sky --single-scatter --g 0 --sun-dir 0.3,0.3,0 --sun-color 1,1,1 --sun-intensity "$SUN_I"
    --sigma-s "$SIG_S,$SIG_S,$SIG_S" --sigma-a "$SIG_A,$SIG_A,$SIG_A" --no-layers)
OURS=("$TV" -q render "${OURS_COMMON[@]}" --step 1 --spp 1 --out "$OUT/ours.exr")
OURS_RAY=("$TV" -q render "${OURS_COMMON[@]}" --step 1 --spp 1 --shadows ray --shadow-step 3 --out "$OUT/ours_ray.exr")
OURS_NANO=("$TV" -q render "${OURS_COMMON[@]}" --step 1 --spp 1 --sampler nanovdb --out "$OUT/ours_nanovdb.exr")
OURS_4=("$TV" -q render "${OURS_COMMON[@]}" --step 1 --spp 4 --out "$OUT/ours_4spp.exr")

median() { sort -g | awk '{a[NR]=$1} END{print (NR%2)? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
timeit() {  # wall seconds of a whole process, median of RUNS after one warm-up
    "$@" >/dev/null 2>&1
    for _ in $(seq "$RUNS"); do /usr/bin/time -f %e "$@" 2>&1 >/dev/null | tail -1; done | median
}
rms() {  # RMS of R,G,B differences
    oiiotool "$1" --ch R,G,B "$2" --ch R,G,B --diff 2>&1 | awk '/RMS error/{print $NF; exit}'
}

if [ ! -f "$OUT/reference_$RES.exr" ]; then
  echo "rendering the reference ($REF_SPP spp, unbiased ratio tracking)..." >&2
  "$TV" -q render "${OURS_COMMON[@]}" --mode reference --spp "$REF_SPP" --out "$OUT/reference_$RES.exr" >/dev/null
fi
REF="$OUT/reference_$RES.exr"

t_vr=$(timeit "${VR[@]}")
t_ours=$(timeit "${OURS[@]}")
t_ray=$(timeit "${OURS_RAY[@]}")
t_nano=$(timeit "${OURS_NANO[@]}")
t_4=$(timeit "${OURS_4[@]}")
printf '\n%-44s %10s %10s %12s\n' "renderer ($RES, step 1 voxel)" "seconds" "speed-up" "RMS vs ref"
printf '%-44s %10.3f %10s %12s\n' "vdb_render (shadow step 3, gain 0)" "$t_vr" "1.0x" "$(rms "$OUT/vdb_render.exr" "$REF")"
printf '%-44s %10.3f %9.1fx %12s\n' "tornadovdb blocks + cache, 1 spp (default)" "$t_ours" "$(awk "BEGIN{print $t_vr/$t_ours}")" "$(rms "$OUT/ours.exr" "$REF")"
printf '%-44s %10.3f %9.1fx %12s\n' "tornadovdb NanoVDB sampler + cache, 1 spp" "$t_nano" "$(awk "BEGIN{print $t_vr/$t_nano}")" "$(rms "$OUT/ours_nanovdb.exr" "$REF")"
printf '%-44s %10.3f %9.1fx %12s\n' "tornadovdb march + shadow rays, 1 spp" "$t_ray" "$(awk "BEGIN{print $t_vr/$t_ray}")" "$(rms "$OUT/ours_ray.exr" "$REF")"
printf '%-44s %10.3f %9.1fx %12s\n' "tornadovdb march + cache, 4 spp" "$t_4" "$(awk "BEGIN{print $t_vr/$t_4}")" "$(rms "$OUT/ours_4spp.exr" "$REF")"

# Equal error: vdb_render with finer steps, to see what it needs to come near our 1-spp error.
printf '\n%-44s %10s %10s %12s\n' "vdb_render at finer steps ($RES)" "seconds" "ours is" "RMS vs ref"
for cfg in "0.5 1" "0.25 0.5"; do
  set -- $cfg
  VRF=(vdb_render "$VDB" "$OUT/vdb_render_$1.exr" -res "$RES" -translate "$CAM_POS" -lookat "$CAM_AT" -fov "$FOV"
       -step "$1" -shadowstep "$2" -gain 0 -light 0.3,0.3,0,0.7,0.7,0.7 -absorb 0.1,0.1,0.1 -scatter 1.5,1.5,1.5)
  t=$(timeit "${VRF[@]}")
  printf '%-44s %10.3f %9.1fx %12s\n' "vdb_render step $1, shadow step $2" "$t" "$(awk "BEGIN{print $t/$t_ours}")" \
    "$(rms "$OUT/vdb_render_$1.exr" "$REF")"
done

# Phases inside each process (one run each): what both pay (loading the libraries, reading the
# VDB, writing the EXR) against the rendering itself. vdb_render -v reports its read, ray-trace
# and write; ours -v its read, prepare (dense blocks), light cache, march and write.
vr_phases=$("${VR[@]}" -v 2>&1 | awk '/reading/{p="read"} /ray-tracing/{p="render"} /writing/{p="write"}
  /completed in/{printf "%s %.0f ms  ", p, $(NF-1)*1000}')
our_phases=$("$TV" -v render "${OURS_COMMON[@]}" --step 1 --spp 1 --out "$OUT/ours.exr" 2>&1 | sed -n 's/.*frame [0-9]*: \(read .*\)/\1/p')
echo
echo "vdb_render phases: $vr_phases"
echo "tornadovdb phases: $our_phases"
vr_render=$(echo "$vr_phases" | awk '{for (i = 1; i < NF; ++i) if ($i == "render") print $(i+1)}')
our_render=$(echo "$our_phases" | awk -F'[ ,]+' '{for (i = 1; i < NF; ++i) {if ($i == "prepare" || $i == "march") s += $(i+1); if ($i == "light") s += $(i+2)} print s}')
printf 'rendering alone (vdb_render ray-trace vs our prepare + light cache + march): %s ms vs %s ms = %.1fx\n' \
  "$vr_render" "$our_render" "$(awk "BEGIN{print $vr_render/$our_render}")"

# Full scene: ground, 300 debris, sky, multiple-scattering octaves, all AOVs, 1280x720, 4 spp.
FULL=("$TV" -q render --vdb "$VDB" --res 1280x720 --position "$CAM_POS" --look-at 0,40,0 --fov 45
      --sun-dir 0.4,0.6,0.3 --debris 300 --debris-size 2 --spp 4 --out "$OUT/full.exr")
t_full=$(timeit "${FULL[@]}")
printf '\n%-44s %10.3f s/frame (whole process, incl. VDB load + EXR write)\n' "full scene 1280x720, 4 spp, ground+debris" "$t_full"
