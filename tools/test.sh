#!/usr/bin/env bash
# Install what is missing, build everything and run every test.
# TORNADO_SANITIZE=1 builds with ASan+UBSan in build-asan instead.
set -euo pipefail
cd "$(dirname "$0")/.."
# The Blender integration test is part of "all the tests": install it unless told not to.
export TORNADO_WITH_BLENDER=${TORNADO_WITH_BLENDER:-1}
bash tools/install_deps.sh
BUILD=${BUILD:-build}
EXTRA=()
if [ "${TORNADO_SANITIZE:-0}" = 1 ]; then
  BUILD=${BUILD%/}-asan
  EXTRA+=(-DTORNADO_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTORNADO_BUILD_BENCH=OFF)
fi
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DTORNADO_BUILD_TESTS=ON -DTORNADO_BUILD_BENCH=ON "${EXTRA[@]}" >/dev/null
cmake --build "$BUILD" -j"$(nproc)"
cd "$BUILD"
ctest --output-on-failure -j"$(nproc)" "$@"
