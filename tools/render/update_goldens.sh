#!/usr/bin/env bash
# Regenerates the renderer's golden EXRs in tests/data/golden/ (64x48, a few KB each).
# Review the new images (e.g. `oiiotool tests/data/golden/*.exr --info`) before committing.
# usage: tools/render/update_goldens.sh [BUILD_DIR=build-render]
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BUILD="${1:-$ROOT/build-render}"
cmake --build "$BUILD" -j2 --target render_test tornadovdb
TORNADO_UPDATE_GOLDENS=1 "$BUILD/tests/render_test" --gtest_filter='Golden.*'
ls -l "$ROOT/tests/data/golden/"
