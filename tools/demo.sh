#!/usr/bin/env bash
# The main job on the bundled default: install what is missing, build, make the synthetic
# default clip (first use only), segment and fit it, and print where the results are.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install_deps.sh
BUILD=${BUILD:-build}
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DTORNADO_BUILD_TESTS=OFF -DTORNADO_BUILD_BENCH=OFF >/dev/null
cmake --build "$BUILD" -j"$(nproc)"
OUT=${OUT:-out/default}
if [ ! -f "$OUT/footage/clip.mp4" ]; then
  "$BUILD/tornadovdb" synth --out "$OUT/footage"
fi
"$BUILD/tornadovdb" fit "$OUT/footage/clip.mp4" --out "$OUT/fit" "$@"
echo
echo "footage:     $OUT/footage/clip.mp4 (truth in $OUT/footage/truth)"
echo "silhouettes: $OUT/fit/silhouettes/silhouette.####.png"
echo "fit:         $OUT/fit/fit.json, $OUT/fit/model.####.png, $OUT/fit/overlay.####.png, $OUT/fit/params.png"
