#!/usr/bin/env bash
# Install what is missing, build everything and run every test (arguments go to ctest).
# TORNADO_SANITIZE=1 builds with ASan+UBSan in build-asan instead and runs the tests there: any
# ASan error, UBSan report (halt_on_error) or leak outside tools/sanitizers/lsan.supp fails.
set -euo pipefail
cd "$(dirname "$0")/.."
# The Blender integration test is part of "all the tests": install it unless told not to.
export TORNADO_WITH_BLENDER=${TORNADO_WITH_BLENDER:-1}
# So is the render-farm test on a single-node SLURM (slurm-wlm, munge).
export TORNADO_WITH_SLURM=${TORNADO_WITH_SLURM:-1}
bash tools/install_deps.sh
BUILD=${BUILD:-build}
EXTRA=()
if [ "${TORNADO_SANITIZE:-0}" = 1 ]; then
  BUILD=${BUILD%/}-asan
  # -O1 -g1: what ASan recommends, line tables for the reports, and a build that fits in CI.
  EXTRA+=(-DTORNADO_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1"
          -DTORNADO_BUILD_BENCH=OFF)
  # Exported before the build: test discovery runs the instrumented binaries too. The child
  # tornadovdb processes the tests start inherit them.
  # Full malloc stacks, so suppressions can name the library frame (see tools/sanitizers/lsan.supp);
  # intercept_tls_get_addr=0: GCC 12's LSan otherwise records a stale dynamic-TLS block of a
  # library the ffmpeg reader dlopens and its tracer crashes on it ("Tracer caught signal 11").
  export LSAN_OPTIONS="suppressions=$PWD/tools/sanitizers/lsan.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
  export ASAN_OPTIONS="fast_unwind_on_malloc=0:intercept_tls_get_addr=0${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
  export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
fi
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DTORNADO_BUILD_TESTS=ON -DTORNADO_BUILD_BENCH=ON "${EXTRA[@]}" >/dev/null
cmake --build "$BUILD" -j"$(nproc)"
cd "$BUILD"
ctest --output-on-failure -j"$(nproc)" "$@"
