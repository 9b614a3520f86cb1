#!/usr/bin/env bash
# Installs the Debian packages camrig builds and tests with (Debian 12 bookworm or 13 trixie,
# Raspberry Pi OS). Idempotent: packages already present are not touched, and apt is not called at all
# when nothing is missing.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config ccache git
  libopencv-dev libopencv-contrib-dev libceres-dev libeigen3-dev
  libyaml-cpp-dev nlohmann-json3-dev libcli11-dev libspdlog-dev libfmt-dev
  libsystemd-dev libgpiod-dev libcamera-dev libmatio-dev libcpp-httplib-dev libssl-dev libcairo2-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  zlib1g-dev libtiff-dev pngcheck python3-pil python3-numpy
  systemd iproute2 util-linux procps shellcheck file dpkg-dev poppler-utils
  python3-prometheus-client
  # headless browser for the rig page test (tests/trigger/sim_test.cpp)
  chromium
)
if [ "${CAMRIG_DEPS_EXTRA:-}" != "" ]; then
  # shellcheck disable=SC2206
  packages+=(${CAMRIG_DEPS_EXTRA})
fi

# --list prints the package names, one a line, for tools that build a root from them
# (scripts/ci-trixie-roots.sh) instead of installing them here.
if [ "${1:-}" = "--list" ]; then
  printf '%s\n' "${packages[@]}"
  exit 0
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
echo "install-deps: installing ${missing[*]}"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
