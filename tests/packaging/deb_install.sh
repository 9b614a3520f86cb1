#!/usr/bin/env bash
# Builds camrig's .deb packages with CPack and checks them: contents, control fields, conffiles,
# maintainer script syntax, the packaged binaries running, `camrig-node --check-config` on the shipped
# example config, and (as root) a real `dpkg -i` / `dpkg --purge` in a throw-away root — an overlay
# of this machine's / in a private mount namespace, so the maintainer scripts really run (user,
# groups, spool, enabled units) without touching the machine itself.
#   deb_install.sh SOURCE_DIR BINARY_DIR
set -euo pipefail
src=$1
bin=$2
tmp=$(mktemp -d "/tmp/camrig-deb-$$.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
need() { [ -e "$1" ] || fail "missing $1"; }

(cd "$bin" && cpack -G DEB -B "$tmp/debs" >"$tmp/cpack.log" 2>&1) || {
  cat "$tmp/cpack.log"
  echo "FAIL: cpack"
  exit 1
}
version=$(sed -n 's/^set(CPACK_PACKAGE_VERSION "\(.*\)")$/\1/p' "$bin/CPackConfig.cmake")
arch=$(dpkg --print-architecture)

for package in camrig-node camrig-master camrig-calib; do
  deb="$tmp/debs/${package}_${version}_${arch}.deb"
  if [ ! -f "$deb" ]; then
    fail "$deb was not built"
    continue
  fi
  [ "$(dpkg-deb -f "$deb" Package)" = "$package" ] || fail "$deb: wrong Package field"
  mkdir -p "$tmp/root" "$tmp/control/$package"
  dpkg-deb -x "$deb" "$tmp/root"
  dpkg-deb -e "$deb" "$tmp/control/$package"
  echo "$package: Depends: $(dpkg-deb -f "$deb" Depends)"
  for script in "$tmp/control/$package"/{preinst,postinst,prerm,postrm}; do
    [ -f "$script" ] || continue
    sh -n "$script" || fail "$package $(basename "$script"): syntax"
    [ -x "$script" ] || fail "$package $(basename "$script"): not executable"
    if command -v shellcheck >/dev/null; then shellcheck -s sh "$script" || fail "$package $(basename "$script"): shellcheck"; fi
  done
done
root=$tmp/root

# --- contents ---
need "$root/usr/bin/camrig-node"
need "$root/usr/bin/camrig"
need "$root/usr/bin/camrig-master"
need "$root/usr/bin/camrig-calib"
need "$root/usr/lib/systemd/system/camrig-node.service"
need "$root/usr/lib/systemd/system/camrig-node.service.d/storage.conf"
need "$root/usr/lib/systemd/system/camrig-master.service"
need "$root/usr/lib/tmpfiles.d/camrig-node.conf"
need "$root/usr/lib/udev/rules.d/60-camrig-gpio.rules"
need "$root/usr/share/camrig/examples/mnt-camrig.mount"
need "$root/usr/share/camrig/examples/camrig-node.conf"
need "$root/usr/share/camrig/examples/camrig-master.conf"
need "$root/usr/share/doc/camrig-node/lab.md"
for pair in "node-pi.yaml node.yaml.example camrig-node" "rig.yaml rig.yaml.example camrig-master"; do
  read -r source example package <<<"$pair"
  [ -f "$src/config/$source" ] || continue
  need "$root/etc/camrig/$example"
  grep -qxF "/etc/camrig/$example" "$tmp/control/$package/conffiles" 2>/dev/null ||
    fail "$package: /etc/camrig/$example is not a conffile"
done
grep -q 'adduser' <<<"$(dpkg-deb -f "$tmp/debs/camrig-node_${version}_${arch}.deb" Depends 2>/dev/null)" ||
  fail "camrig-node does not depend on adduser"

# --- the packaged binaries run, and the node's check names what this machine lacks ---
if [ -x "$root/usr/bin/camrig-node" ]; then
  "$root/usr/bin/camrig-node" --version || fail "camrig-node --version"
  if [ -f "$root/etc/camrig/node.yaml.example" ]; then
    rc=0
    out=$("$root/usr/bin/camrig-node" --check-config --config "$root/etc/camrig/node.yaml.example" 2>&1) || rc=$?
    echo "camrig-node --check-config (exit $rc):"
    while IFS= read -r line; do echo "  | $line"; done <<<"$out"
    [ $rc -ne 0 ] || fail "--check-config passed on a machine without the rig's storage"
    if [ ! -e /mnt/camrig ]; then
      grep -q "/mnt/camrig" <<<"$out" || fail "--check-config does not name the missing storage /mnt/camrig"
    fi
  fi
fi
[ -x "$root/usr/bin/camrig" ] && { "$root/usr/bin/camrig" --help >/dev/null || fail "camrig --help"; }
[ -x "$root/usr/bin/camrig-master" ] && { "$root/usr/bin/camrig-master" --version || fail "camrig-master --version"; }
[ -x "$root/usr/bin/camrig-calib" ] && { "$root/usr/bin/camrig-calib" --help >/dev/null || fail "camrig-calib --help"; }

# --- install and purge for real in an overlay root ---
if [ "$(id -u)" -ne 0 ] || ! command -v unshare >/dev/null; then
  echo "NOTE: dpkg -i in an overlay root needs root and unshare; not run"
else
  mkdir -p "$tmp/ov/upper" "$tmp/ov/work" "$tmp/ov/root"
  cat >"$tmp/ov/inside.sh" <<'INSIDE'
set -u
fail=0
bad() { echo "FAIL (installed root): $*"; fail=1; }
# Dependencies are this machine's own libraries; a build against a private prefix (backports) names
# packages this machine does not have installed, hence --force-depends.
dpkg --force-depends -i /debs/*.deb >/tmp/dpkg-install.log 2>&1 || { cat /tmp/dpkg-install.log; bad "dpkg -i"; }
id camrig || bad "no camrig user"
id -nG camrig | grep -qw video || bad "camrig not in video"
id -nG camrig | grep -qw gpio || bad "camrig not in gpio"
[ "$(stat -c '%U:%G %a' /var/spool/camrig 2>/dev/null)" = "camrig:camrig 750" ] || bad "spool /var/spool/camrig not camrig:camrig 750"
[ -L /etc/systemd/system/multi-user.target.wants/camrig-node.service ] || bad "camrig-node.service not enabled"
[ -L /etc/systemd/system/multi-user.target.wants/camrig-master.service ] || bad "camrig-master.service not enabled"
[ -e /etc/camrig/node.yaml ] && bad "/etc/camrig/node.yaml exists: the node would start unconfigured"
out=$(systemd-analyze verify --man=no /usr/lib/systemd/system/camrig-node.service /usr/lib/systemd/system/camrig-master.service 2>&1) || bad "installed units fail verify: $out"
grep -q camrig <<<"$out" && bad "installed units: $out"
dpkg --purge camrig-node camrig-master camrig-calib >/tmp/dpkg-purge.log 2>&1 || { cat /tmp/dpkg-purge.log; bad "dpkg --purge"; }
getent passwd camrig >/dev/null && bad "camrig user left after purge"
[ -e /etc/systemd/system/multi-user.target.wants/camrig-node.service ] && bad "enable symlink left after purge"
[ -e /usr/bin/camrig-node ] && bad "/usr/bin/camrig-node left after purge"
[ $fail -eq 0 ] && echo "installed, configured and purged in the overlay root"
exit $fail
INSIDE
  rc=0
  # shellcheck disable=SC2016  # the inner script expands its own arguments
  unshare -m --propagation private bash -c '
    set -e
    ov=$1 debs=$2
    mount -t overlay overlay -o "lowerdir=/,upperdir=$ov/upper,workdir=$ov/work" "$ov/root"
    mount -t proc proc "$ov/root/proc"
    mount --rbind /dev "$ov/root/dev"
    mount -t tmpfs tmpfs "$ov/root/run"
    mount -t tmpfs tmpfs "$ov/root/tmp"
    mkdir -p "$ov/root/debs"
    mount --bind "$debs" "$ov/root/debs"
    cp "$ov/inside.sh" "$ov/root/tmp/inside.sh"
    chroot "$ov/root" bash /tmp/inside.sh
  ' overlay "$tmp/ov" "$tmp/debs" || rc=$?
  [ $rc -eq 0 ] || fail "install test in the overlay root (exit $rc)"
fi

if [ $failures -ne 0 ]; then
  echo "$failures check(s) failed"
  exit 1
fi
echo "packages verified"
