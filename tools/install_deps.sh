#!/usr/bin/env bash
# Installs every Debian 12 package tornadovdb builds, tests and demos with.
# Idempotent: packages already present are skipped by apt-get itself.
set -euo pipefail
PKGS=(
  build-essential cmake pkg-config git
  libopenvdb-dev libnanovdb-dev libboost-dev libboost-iostreams-dev libopenvdb-tools
  libopenexr-dev openexr
  libopenimageio-dev openimageio-tools
  libavformat-dev libavcodec-dev libswscale-dev libavutil-dev
  libembree-dev libtbb-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-video-dev libopencv-photo-dev
  nlohmann-json3-dev libcli11-dev
  ffmpeg
  time
)
# Opt-in (large): Blender, which the VDB cache's render integration test drives headless
# (tests/vdb/blender_render_test.cpp skips without it). TORNADO_WITH_BLENDER=1 or --with-blender.
if [ "${TORNADO_WITH_BLENDER:-0}" = 1 ] || [ "${1:-}" = "--with-blender" ]; then
  PKGS+=(blender)
fi
# Opt-in: a single-node SLURM for the render-farm integration test (tests/pipeline/
# slurm_farm_test.sh starts its own munged, slurmctld and slurmd; it skips without them).
# TORNADO_WITH_SLURM=1 or --with-slurm; tools/test.sh and CI turn it on.
if [ "${TORNADO_WITH_SLURM:-0}" = 1 ] || [ "${1:-}" = "--with-slurm" ]; then
  PKGS+=(slurm-wlm munge)
fi
# Opt-in: clang and its libFuzzer runtime for tools/fuzz.sh (TORNADO_WITH_FUZZ=1 or --with-fuzz).
if [ "${TORNADO_WITH_FUZZ:-0}" = 1 ] || [ "${1:-}" = "--with-fuzz" ]; then
  PKGS+=(clang libclang-rt-14-dev)
fi
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#PKGS[@]} packages present" >&2
  exit 0
fi
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
echo "install_deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
