#!/usr/bin/env bash
# Extracts the bookworm-backports development packages of libgpiod 2.x and libcamera into a private
# prefix, so that the second library generation (libgpiod 2.x, as on Debian 13 / Raspberry Pi OS trixie)
# can be compile-checked on Debian 12 without replacing the system's libgpiod 1.6.
#
#   scripts/fetch-backports-prefix.sh PREFIX
#   PKG_CONFIG_PATH=PREFIX/root/usr/lib/<multiarch>/pkgconfig cmake -S . -B build-gpiod2 -G Ninja
#   cmake --build build-gpiod2 --target camrig_gpio gpio_test
#
# The .pc files are rewritten to point at PREFIX, so the configure compiles and links against PREFIX's
# headers and libraries; CMake's build-tree RPATH finds them when the tests run (LD_LIBRARY_PATH,
# printed at the end, is for anything else). Idempotent: packages already downloaded are reused.
# Debian 12 only: on Debian 13 the system's own packages are already the newer generation.
set -euo pipefail

if [ $# -ne 1 ]; then
  echo "usage: $0 PREFIX" >&2
  exit 2
fi
prefix=$(realpath -m "$1")
mkdir -p "$prefix/debs" "$prefix/root"

sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi

# shellcheck source=/dev/null
. /etc/os-release
if [ "${VERSION_CODENAME:-}" != "bookworm" ]; then
  echo "fetch-backports-prefix: this is ${PRETTY_NAME:-an unknown system}, not Debian 12 bookworm;" \
       "its own packages are the newer generation already" >&2
  exit 1
fi

list=/etc/apt/sources.list.d/bookworm-backports.list
if ! grep -rqs "bookworm-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
  echo "deb http://deb.debian.org/debian bookworm-backports main" | $sudo tee "$list" >/dev/null
fi
$sudo apt-get update -qq

# libgpiod 2.x (C API only) and the libcamera dev packages, with the runtime libraries they link.
packages=(libgpiod-dev libgpiod3)
# libcamera: the backports package names carry the ABI version (libcamera0.3); pick what backports has.
camera_lib=$(apt-cache -t bookworm-backports depends libcamera-dev 2>/dev/null |
  grep -o 'libcamera0\.[0-9]*' | sort -uV | tail -n1 || true)
packages+=(libcamera-dev)
if [ -n "$camera_lib" ]; then packages+=("$camera_lib"); fi

cd "$prefix/debs"
# apt downloads as the _apt user where it can; let it write here (else it warns and downloads as root).
if id _apt >/dev/null 2>&1 && [ "$(id -u)" -eq 0 ]; then chown _apt "$prefix/debs"; fi
for p in "${packages[@]}"; do
  if ls "${p}"_*.deb >/dev/null 2>&1; then continue; fi
  apt-get download -t bookworm-backports "$p"
done
for d in *.deb; do
  dpkg -x "$d" "$prefix/root"
done

# The .pc files say prefix=/usr: point them at the private root.
find "$prefix/root" -name '*.pc' -print0 | while IFS= read -r -d '' pc; do
  sed -i -E "s|^prefix=/usr\$|prefix=$prefix/root/usr|" "$pc"
done

multiarch=$(dpkg-architecture -qDEB_HOST_MULTIARCH 2>/dev/null || gcc -print-multiarch)
pcdir="$prefix/root/usr/lib/$multiarch/pkgconfig"
echo "fetch-backports-prefix: packages in $prefix/root:"
for d in *.deb; do dpkg-deb -f "$d" Package Version | paste -sd' '; done
echo "PKG_CONFIG_PATH=$pcdir"
echo "LD_LIBRARY_PATH=$prefix/root/usr/lib/$multiarch"
gpiod_version=$(PKG_CONFIG_PATH="$pcdir" pkg-config --modversion libgpiod)
echo "libgpiod $gpiod_version, libcamera $(PKG_CONFIG_PATH="$pcdir" pkg-config --modversion libcamera)"
case "$gpiod_version" in
  2.*) ;;
  *) echo "fetch-backports-prefix: expected libgpiod 2.x in $pcdir, found $gpiod_version" >&2; exit 1 ;;
esac
