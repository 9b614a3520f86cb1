#!/usr/bin/env bash
# CI's sanitizer step (Debian 12, GCC 12): two more builds of the libraries, each with only the test
# binaries that prove its point, so the step costs minutes, not another full build:
#   asan  ASan + UBSan (-fno-sanitize-recover: the first report fails the test), with leak checks:
#         the codec (PNG/TIFF encoders, multi-thread TaskPool), the YAML reader and atomic files, the
#         node's capture core (frame sink, spool, writer pool), the control API (HTTP request parsing,
#         the server under a connection flood, hostile bodies), the node config, the trigger side's
#         HTTP client and rig config, and the file contracts;
#   tsan  ThreadSanitizer for the tests that run threads: codec (TaskPool, the multi-thread encoder),
#         capture core (writer threads, spool drain), control server (HTTP threads handing commands to
#         the loop), the trigger side's node client.
# Test binaries missing from the tree (a slice not landed yet) are skipped and named.
#   scripts/ci-sanitizers.sh [asan] [tsan]      (default both; build dirs build-asan, build-tsan, wiped)
#   CAMRIG_SAN_KEEP=1 scripts/ci-sanitizers.sh  keep the build dirs (development)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

jobs=${CAMRIG_JOBS:-$(nproc)}
kinds=("$@")
if [ ${#kinds[@]} -eq 0 ]; then kinds=(asan tsan); fi

asan_tests=(codec_test common_test capture_core_test capture_control_test capture_config_test
  trigger_test contract_test gpio_test)
tsan_tests=(codec_test capture_core_test capture_control_test trigger_test)

# The reports must fail the run, print a full stack and (ASan) check for leaks at exit.
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:halt_on_error=1:detect_stack_use_after_return=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1

elapsed() { echo "$(($(date +%s) - $1)) s"; }

run_kind() {
  local kind=$1 build="$root/build-$1" sanitize targets=() have t start
  case "$kind" in
    asan) sanitize="address;undefined" && targets=("${asan_tests[@]}") ;;
    tsan) sanitize="thread" && targets=("${tsan_tests[@]}") ;;
    *) echo "ci-sanitizers: unknown kind '$kind' (asan or tsan)" >&2 && exit 2 ;;
  esac
  start=$(date +%s)
  if [ "${CAMRIG_SAN_KEEP:-0}" != "1" ]; then rm -rf "$build"; fi
  # Warnings are not errors here: GCC's sanitizer instrumentation gives false -Wstringop-overflow
  # reports (GCC's manual says so); the Debian 12 and 13 builds enforce -Werror on the same code.
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCAMRIG_WERROR=OFF \
    -DCAMRIG_BUILD_BENCH=OFF -DCAMRIG_SANITIZE="$sanitize" >"$build.configure.log" 2>&1 ||
    { cat "$build.configure.log"; exit 1; }
  have=$(ninja -C "$build" -t targets all | sed -n 's/^\([A-Za-z0-9_.-]*\): .*/\1/p')
  local build_targets=()
  for t in "${targets[@]}"; do
    if grep -qx "$t" <<<"$have"; then build_targets+=("$t"); else echo "ci-sanitizers: $kind: no $t in this tree, skipped"; fi
  done
  echo "ci-sanitizers: $kind (-fsanitize=${sanitize//;/,}): building ${build_targets[*]}"
  cmake --build "$build" -j"$jobs" --target "${build_targets[@]}"
  echo "ci-sanitizers: $kind build took $(elapsed "$start")"
  local test_start
  test_start=$(date +%s)
  # Binaries not built here register a *_NOT_BUILT placeholder in CTest: leave those out.
  (cd "$build" && ctest --output-on-failure -j"$jobs" --timeout 600 -E '_NOT_BUILT' -LE 'integration|slow|packaging|fault|hardware')
  echo "ci-sanitizers: $kind tests took $(elapsed "$test_start"); all of $kind $(elapsed "$start")"
}

for kind in "${kinds[@]}"; do run_kind "$kind"; done
