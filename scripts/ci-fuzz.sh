#!/bin/bash
# CI step: builds the libFuzzer targets (clang, ASan + UBSan) for the YAML config reader and the DIC
# field readers (CSV, DICe, GeoPIV-RG .mat) and the node's HTTP request rules, then runs each for a bounded time from the seeds in
# tests/fuzz/corpus. Self-contained: installs clang and the fuzzer runtime if missing; builds and
# works in a temporary directory it removes. Fails on any crash, leak, sanitizer report or timeout.
#   scripts/ci-fuzz.sh [SECONDS_PER_TARGET]   (default 40: five targets, under 4 minutes of fuzzing)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-40}

need=()
command -v clang++ >/dev/null || need+=(clang)
ls /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1 || need+=(libclang-rt-14-dev)
dpkg -s libyaml-cpp-dev libeigen3-dev >/dev/null 2>&1 || need+=(libyaml-cpp-dev libeigen3-dev)
dpkg -s libmatio-dev >/dev/null 2>&1 || need+=(libmatio-dev)
if ((${#need[@]})); then
  SUDO=$([ "$(id -u)" = 0 ] || echo sudo)
  $SUDO apt-get update -qq && $SUDO apt-get install -y -qq "${need[@]}"
fi

work=$(mktemp -d /tmp/camrig-fuzz.XXXXXX)
trap 'rm -rf "$work"' EXIT
flags=(-std=c++20 -O1 -g "-fsanitize=fuzzer,address,undefined" -fno-sanitize-recover=undefined -I. -I/usr/include/eigen3)
common=(common/status.cpp common/yaml_reader.cpp common/atomic_file.cpp)
start=$(date +%s)
clang++ "${flags[@]}" -o "$work/config_reader_fuzz" tests/fuzz/config_reader_fuzz.cpp "${common[@]}" -lyaml-cpp &
clang++ "${flags[@]}" -o "$work/control_request_fuzz" tests/fuzz/control_request_fuzz.cpp \
  capture/control_request.cpp capture/name_template.cpp common/status.cpp &
wait
matio_flags=(-DCAMRIG_WITH_MATIO=1)
for target in 1:csv 2:dice 3:mat; do
  n=${target%%:*} name=${target#*:}
  clang++ "${flags[@]}" "${matio_flags[@]}" -DCAMRIG_FUZZ_FIELD="$n" -o "$work/field_${name}_fuzz" \
    tests/fuzz/field_reader_fuzz.cpp calib/field_io.cpp "${common[@]}" -lyaml-cpp -lmatio &
  [ "$n" = 2 ] && wait  # two compilers at a time on a 2-core machine
done
wait
echo "ci-fuzz: built 5 targets in $(($(date +%s) - start)) s"

run() {  # NAME CORPUS_DIR
  local corpus="$work/corpus-$1"
  mkdir -p "$corpus"
  [ -d "$2" ] && cp -r "$2"/. "$corpus"/
  local t0; t0=$(date +%s)
  (cd "$work" && "./$1" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=1024 -max_len=65536 \
      -print_final_stats=1 "$corpus" >"$work/$1.log" 2>&1) || { tail -60 "$work/$1.log"; echo "ci-fuzz: $1 FAILED"; exit 1; }
  echo "ci-fuzz: $1: $(grep -o 'stat::number_of_executed_units: *[0-9]*' "$work/$1.log" | grep -o '[0-9]*$') runs," \
       "$(find "$corpus" -type f | wc -l) corpus files, $(($(date +%s) - t0)) s, no crash"
}
run config_reader_fuzz tests/fuzz/corpus/config
run field_csv_fuzz tests/fuzz/corpus/csv
run field_dice_fuzz tests/fuzz/corpus/dice
run field_mat_fuzz tests/fuzz/corpus/mat
run control_request_fuzz tests/fuzz/corpus/http
echo "ci-fuzz: all targets clean in $(($(date +%s) - start)) s"
