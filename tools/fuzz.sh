#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, ASan+UBSan) and runs each for a bounded time.
# Usage: tools/fuzz.sh [seconds per target, default 60]
#        FUZZ_RUNS=N tools/fuzz.sh   (N inputs per target from seed 1: repeatable, as CI runs it)
set -euo pipefail
cd "$(dirname "$0")/.."
TORNADO_WITH_FUZZ=1 bash tools/install_deps.sh
SECONDS_PER_TARGET=${1:-60}
OUT=${FUZZ_BUILD:-build-fuzz}
mkdir -p "$OUT"
CXX=${FUZZ_CXX:-clang++}
FLAGS=(-std=c++17 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -Iinclude
       -DTORNADO_VERSION=\"fuzz\")
COMMON=(src/core/error.cpp src/core/atomic_file.cpp src/core/log.cpp src/core/image.cpp
        src/fit/revolute_model.cpp src/fit/fit_io.cpp src/fit/fitter.cpp src/fit/fit_options.cpp src/fit/xor_cost.cpp
        src/fit/nelder_mead.cpp src/core/json_fields.cpp src/track/camera_track.cpp)
SCENE_SOURCES=(src/scene/scene.cpp
  src/fields/funnel_density.cpp src/fields/funnel_bake.cpp src/fields/density_source.cpp src/fields/cloud_deck.cpp src/fields/dust_cloud.cpp src/fields/volume_layer.cpp src/fields/noise.cpp src/fields/wind_model.cpp src/vdb/cache_options.cpp
  src/motion/motion.cpp src/motion/video_texture.cpp src/motion/extend_options.cpp src/preview/preview_options.cpp
  src/render/render_options.cpp src/shape/funnel_shape.cpp src/shape/shape_options.cpp src/core/frame_range.cpp
  src/footage/footage_options.cpp src/synth/synth_options.cpp src/segment/segment_options.cpp
  src/track/clean_plate_options.cpp)
# Each source is compiled once into an object of its own, on every core, and only again when it or
# a header changed; both targets link the objects they need.
obj() { local o=${1//\//_}; echo "$OUT/obj/${o%.cpp}.o"; }
compile_all() {
  mkdir -p "$OUT/obj"
  local todo=()
  for src in "$@"; do
    local o; o=$(obj "$src")
    if [ ! -f "$o" ] || [ "$src" -nt "$o" ] || [ -n "$(find include -newer "$o" -print -quit)" ]; then todo+=("$src"); fi
  done
  [ ${#todo[@]} -eq 0 ] && return 0
  echo "fuzz: compiling ${#todo[@]} sources on $(nproc) cores" >&2
  export CXX OUT
  export FLAGS_TEXT="${FLAGS[*]}"
  printf '%s\n' "${todo[@]}" | xargs -P "$(nproc)" -I{} bash -c \
    'src={}; o=${src//\//_}; o="$OUT/obj/${o%.cpp}.o"; $CXX $FLAGS_TEXT -c "$src" -o "$o.tmp" && mv "$o.tmp" "$o"'
}
link() {
  local name=$1; shift
  local objs=()
  for src in "$@" "${COMMON[@]}"; do objs+=("$(obj "$src")"); done
  echo "fuzz: linking $name" >&2
  "$CXX" "${FLAGS[@]}" "${objs[@]}" -ltbb -lpthread -o "$OUT/$name.tmp" && mv "$OUT/$name.tmp" "$OUT/$name"
}
# The scene reaches every stage's option structs (and their validate()).
compile_all tests/fuzz/scene_fuzz.cpp tests/fuzz/fit_json_fuzz.cpp "${SCENE_SOURCES[@]}" "${COMMON[@]}"
link scene_fuzz tests/fuzz/scene_fuzz.cpp "${SCENE_SOURCES[@]}"
link fit_json_fuzz tests/fuzz/fit_json_fuzz.cpp
status=0
for t in scene_fuzz fit_json_fuzz; do
  corpus="$OUT/corpus_${t%_fuzz}"
  mkdir -p "$corpus"
  # A fresh corpus folder from the committed seeds each time: the runs do not depend on history.
  rm -rf "$corpus"
  mkdir -p "$corpus"
  cp tests/fuzz/corpus/${t%_fuzz}/* "$corpus/"
  if [ -n "${FUZZ_RUNS:-}" ]; then what="$FUZZ_RUNS inputs"; else what="${SECONDS_PER_TARGET}s"; fi
  echo "fuzz: running $t ($what)" >&2
  if [ -n "${FUZZ_RUNS:-}" ]; then limit=(-runs="$FUZZ_RUNS" -seed=1); else limit=(-max_total_time="$SECONDS_PER_TARGET"); fi
  if ! "$OUT/$t" "${limit[@]}" -max_len=4096 -timeout=10 -print_final_stats=1 \
       -artifact_prefix="$OUT/$t-" "$corpus" > "$OUT/$t.log" 2>&1; then
    echo "fuzz: $t FAILED, see $OUT/$t.log" >&2
    tail -40 "$OUT/$t.log" >&2
    status=1
  else
    grep -E "stat::number_of_executed_runs|Done" "$OUT/$t.log" | tail -2 >&2 || true
  fi
done
exit $status
