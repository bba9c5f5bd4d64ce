#!/usr/bin/env bash
# The main job on the bundled default scene: install what is missing, build, and run the whole
# pipeline (synthetic footage on first use, segment, fit, VDB cache, render, sprite preview,
# comparison). Ends by printing where the VDBs, EXRs and contact sheet are. Extra arguments go
# to `tornadovdb run` (e.g. --force, --out DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install_deps.sh
BUILD=${BUILD:-build}
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$BUILD" -j"$(nproc)" --target tornadovdb
"$BUILD/tornadovdb" run scenes/default.json "$@"
