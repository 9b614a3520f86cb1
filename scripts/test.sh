#!/usr/bin/env bash
# README command 2: installs what is missing, builds camrig with warnings as errors, and runs every test.
#   scripts/test.sh                 Debian's default libraries (libcamera 0.0.3, libgpiod 1.6 on Debian 12)
#   CAMRIG_SANITIZE=address,undefined scripts/test.sh   the same under ASan/UBSan (build dir build-asan)
#   CAMRIG_BACKPORTS=1 scripts/test.sh                  also a second build against bookworm-backports'
#                                                       libgpiod 2.1 and libcamera 0.3 (what CI runs)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

scripts/install-deps.sh

jobs=$(nproc)
build=${CAMRIG_BUILD_DIR:-build}
sanitize=${CAMRIG_SANITIZE:-}
if [ -n "$sanitize" ]; then build=${CAMRIG_BUILD_DIR:-build-san}; fi

cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCAMRIG_SANITIZE="$sanitize"
cmake --build "$build" -j"$jobs"
# Tests start real processes and fake buses; two at a time suits a 2-core machine.
(cd "$build" && ctest --output-on-failure -j"$jobs" --timeout 900)

if [ "${CAMRIG_BACKPORTS:-0}" = "1" ]; then
  scripts/ci-backports.sh
fi
