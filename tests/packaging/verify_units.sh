#!/usr/bin/env bash
# Checks camrig's systemd units with systemd-analyze: `verify` (syntax, dependencies, ExecStart=
# binaries; any warning about our files counts as a failure), the node unit's required settings, and
# `security --offline` exposure. Negative controls first prove the checker fails for broken units.
#   verify_units.sh SOURCE_DIR BINARY_DIR
set -euo pipefail
src=$1
bin=$2
tmp=$(mktemp -d "/tmp/camrig-units-$$.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# verify_unit FILE: fails on a non-zero exit or on any message that names one of the files checked.
verify_unit() {
  local out rc=0
  out=$(systemd-analyze verify --man=no "$1" 2>&1) || rc=$?
  if [ $rc -ne 0 ] || grep -qF -e "$(basename "$1")" -e "$(dirname "$1")" <<<"$out"; then
    echo "$out"
    return 1
  fi
}

# Copies a unit into DIR, pointing its ExecStart= at the binary built in this tree.
stage_unit() {
  local unit=$1 dir=$2 exe=$3 built=$4
  mkdir -p "$dir"
  sed "s|^ExecStart=/usr/bin/$exe |ExecStart=$built |" "$unit" >"$dir/$(basename "$unit")"
  if [ -d "$unit.d" ]; then cp -r "$unit.d" "$dir/"; fi
}

# --- negative controls: the checker must reject these ---
mkdir -p "$tmp/neg"
stage_unit "$src/systemd/camrig-node.service" "$tmp/neg/typo" camrig-node /bin/true
sed -i 's/^WatchdogSec=/WatchdogSecs=/' "$tmp/neg/typo/camrig-node.service"
verify_unit "$tmp/neg/typo/camrig-node.service" >/dev/null && fail "a misspelt key was not detected"
stage_unit "$src/systemd/camrig-node.service" "$tmp/neg/exe" camrig-node "/nonexistent/camrig-node-$$"
verify_unit "$tmp/neg/exe/camrig-node.service" >/dev/null && fail "a missing ExecStart binary was not detected"
stage_unit "$src/systemd/camrig-node.service" "$tmp/neg/dropin" camrig-node /bin/true
printf '[Service]\nReadWritePath=/mnt/camrig\n' >"$tmp/neg/dropin/camrig-node.service.d/storage.conf"
verify_unit "$tmp/neg/dropin/camrig-node.service" >/dev/null && fail "a broken drop-in was not detected"
mkdir -p "$tmp/neg/mount"
sed 's|^Where=/mnt/camrig|Where=/mnt/elsewhere|' "$src/config/mount/mnt-camrig.mount" >"$tmp/neg/mount/mnt-camrig.mount"
verify_unit "$tmp/neg/mount/mnt-camrig.mount" >/dev/null && fail "a mount unit not matching its path was not detected"

# --- the real units, with the binaries built here ---
for pair in "camrig-node.service camrig-node capture/camrig-node" "camrig-master.service camrig-master trigger/camrig-master"; do
  read -r unit exe built <<<"$pair"
  if [ ! -x "$bin/$built" ]; then
    fail "$bin/$built is not built: build everything before running this test"
    continue
  fi
  stage_unit "$src/systemd/$unit" "$tmp/units" "$exe" "$bin/$built"
  verify_unit "$tmp/units/$unit" || fail "systemd-analyze verify $unit"
done
mkdir -p "$tmp/mount"
cp "$src/config/mount/mnt-camrig.mount" "$tmp/mount/"
verify_unit "$tmp/mount/mnt-camrig.mount" || fail "systemd-analyze verify mnt-camrig.mount"

# --- what the node unit must say (the lab relies on each of these) ---
node=$src/systemd/camrig-node.service
storage=$src/systemd/camrig-node.service.d/storage.conf
for line in Type=notify NotifyAccess=main Restart=on-failure User=camrig ProtectSystem=strict \
  NoNewPrivileges=yes ProtectHome=yes DevicePolicy=closed "DeviceAllow=char-video4linux rw" \
  "DeviceAllow=char-media rw" "DeviceAllow=char-dma_heap rw" "DeviceAllow=char-gpiochip rw" \
  ConditionPathExists=/etc/camrig/node.yaml "ReadWritePaths=/var/spool/camrig"; do
  grep -qxF "$line" "$node" || fail "camrig-node.service lacks '$line'"
done
grep -qE '^WatchdogSec=[1-9]' "$node" || fail "camrig-node.service has no WatchdogSec="
grep -qE '^SupplementaryGroups=.*\bvideo\b' "$node" || fail "camrig-node.service: not in group video"
grep -qE '^SupplementaryGroups=.*\bgpio\b' "$node" || fail "camrig-node.service: not in group gpio"
grep -qE '^PrivateDevices=(yes|true)' "$node" && fail "camrig-node.service: PrivateDevices hides the camera"
grep -qxF "RequiresMountsFor=/mnt/camrig" "$storage" || fail "storage.conf lacks RequiresMountsFor=/mnt/camrig"
grep -qxF "ReadWritePaths=/mnt/camrig" "$storage" || fail "storage.conf lacks ReadWritePaths=/mnt/camrig"

# --- exposure as systemd rates it (0 = locked down, 10 = unprotected; "OK" is below 5) ---
for unit in camrig-node.service camrig-master.service; do
  [ -f "$tmp/units/$unit" ] || continue
  score=$(systemd-analyze security --offline=yes "$tmp/units/$unit" 2>/dev/null |
    sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p')
  echo "$unit: exposure $score"
  if [ -z "$score" ] || ! awk -v s="$score" 'BEGIN { exit !(s <= 3.0) }'; then
    fail "$unit: exposure '$score' above 3.0"
  fi
done

if [ $failures -ne 0 ]; then
  echo "$failures check(s) failed"
  exit 1
fi
echo "units verified"
