#!/usr/bin/env bash
# README command 1: installs what is missing, builds the master CLI and the node daemon, and runs a
# whole 4-camera rig on this machine (`camrig demo`): fake GPIO bus, synthetic cameras, 10 triggers at
# 2 Hz, then verifies the session. Frames land under ./camrig-demo/ (arguments go to `camrig demo`,
# e.g. --out DIR, --triggers N, --width 1640 --height 1232).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)

"$root/scripts/install-deps.sh"

build=${CAMRIG_BUILD_DIR:-$root/build}
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build" --target camrig camrig-node -j"$(nproc)"

exec "$build/trigger/camrig" demo "$@"
