#!/bin/bash
# Runs INSIDE the Debian 13 root that scripts/ci-nspawn.sh boots under systemd-nspawn, as the oneshot
# unit camrig-ci.service after multi-user.target; the container powers off when it ends. It checks
# camrig-node.service under systemd itself (fake GPIO bus, synthetic camera, the share a mount unit):
#   1. RequiresMountsFor=: with the share absent the node is never started;
#   2. Type=notify: once the share is mounted, the unit turns active only after the node's first frame;
#   3. the unit's hardening (systemd-analyze security) leaves it working: triggers -> frames on the share;
#   4. a hung node (SIGSTOP) is killed by the watchdog and restarted;
#   5. SIGTERM drains: every accepted frame is on the share or in the spool, within TimeoutStopSec;
#   6. journald priorities: the node's lines carry their level, `journalctl -p err` shows exactly its
#      error lines.
# Writes its log to stdout and its result (0 = all passed) to /ci-out/rc.
# shellcheck disable=SC2016  # wait_for's conditions are evaluated later, on purpose
set -uo pipefail
unit=camrig-node.service
fail=0
bad() {
  echo "FAIL: $*"
  fail=1
}
ok() { echo "ok: $*"; }
prop() { systemctl show -P "$2" "$1"; }
pngs() { find "$1" -name 'cam0_*.png' 2>/dev/null | wc -l; }
# Waits up to $1 s for the shell condition $2.
wait_for() {
  local until=$(($(date +%s) + $1))
  while ! eval "$2"; do
    [ "$(date +%s)" -lt "$until" ] || return 1
    sleep 0.2
  done
}
fire() { camrig trigger --bus /run/camrig-bus --line trigger --count "$1" --rate "$2" --no-realtime >/dev/null; }

echo "== camrig-node under $(systemctl --version | head -n1), in $(systemd-detect-virt)"
systemctl is-system-running --wait >/dev/null || true

echo "== 1. the share is absent (mnt-camrig.mount binds /srv/share, which does not exist)"
echo "mnt-camrig.mount: $(prop mnt-camrig.mount ActiveState)/$(prop mnt-camrig.mount Result);" \
  "$unit: $(prop $unit ActiveState), main process started at $(prop $unit ExecMainStartTimestampMonotonic)"
[ "$(prop mnt-camrig.mount ActiveState)" = failed ] || bad "the share's mount did not fail"
[ "$(prop $unit ActiveState)" = inactive ] || bad "$unit is $(prop $unit ActiveState) without its share"
[ "$(prop $unit ExecMainStartTimestampMonotonic)" = 0 ] || bad "$unit's process was started without its share"
journalctl -b -u $unit -o cat | grep -q "Dependency failed" || bad "no 'Dependency failed' for $unit in the journal"
[ $fail -eq 0 ] && ok "RequiresMountsFor=/mnt/camrig kept the node from starting: $(journalctl -b -u $unit -o cat | grep -m1 'Dependency failed')"

echo "== 2. the share arrives (a 3 MB tmpfs, so it fills up in step 5); Type=notify"
mkdir -p /etc/systemd/system/mnt-camrig.mount.d
printf '[Mount]\nWhat=tmpfs\nType=tmpfs\nOptions=size=3m,mode=0755,uid=camrig,gid=camrig\n' \
  >/etc/systemd/system/mnt-camrig.mount.d/ci-share.conf
systemctl daemon-reload
systemctl reset-failed mnt-camrig.mount $unit
systemctl start mnt-camrig.mount
touch /mnt/camrig/.camrig-storage
systemctl start --no-block $unit
states=""
while :; do
  s=$(prop $unit ActiveState)
  case " $states " in *" $s "*) ;; *) states="$states $s" ;; esac
  case "$s" in active | failed) break ;; esac
  sleep 0.02
done
echo "states seen while starting:$states"
[ "$(prop $unit ActiveState)" = active ] || bad "$unit did not become active"
main_start=$(prop $unit ExecMainStartTimestampMonotonic)
active=$(prop $unit ActiveEnterTimestampMonotonic)
ready_line=$(journalctl -b -u $unit -t camrig-node -o export | awk -v RS= '/MESSAGE=ready: /' |
  sed -n 's/^__MONOTONIC_TIMESTAMP=//p' | tail -n1)
echo "process started at ${main_start} us, 'ready:' logged at ${ready_line:-never}, unit active at ${active} us (monotonic)"
if [ -z "$ready_line" ]; then
  bad "the node never logged 'ready:'"
elif [ "$active" -lt "$ready_line" ] || [ "$active" -le "$main_start" ]; then
  bad "the unit became active before the node's first frame (READY=1)"
else
  ok "active $(((active - main_start) / 1000)) ms after exec, $(((active - ready_line) / 1000)) ms after the node's 'ready:' line"
fi

echo "== 3. hardening"
systemd-analyze security --no-pager $unit >/tmp/security.txt 2>&1 || true
exposure=$(sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p' /tmp/security.txt)
grep 'Overall exposure' /tmp/security.txt
# docs/ci.md has the level measured when this check was written; a unit that loses its hardening
# (exposure above 4.0, "MEDIUM" and worse) fails.
if [ -z "$exposure" ] || awk -v e="$exposure" 'BEGIN { exit !(e > 4.0) }'; then
  bad "exposure level ${exposure:-unknown} (above 4.0)"
fi
fire 5 5
if wait_for 15 '[ "$(pngs /mnt/camrig)" -ge 5 ]'; then
  ok "5 triggers -> $(pngs /mnt/camrig) frames on the share, written by the hardened unit"
else
  bad "5 triggers gave $(pngs /mnt/camrig) frames on the share"
fi

echo "== 4. watchdog: the node is stopped with SIGSTOP"
pid=$(prop $unit MainPID)
# shellcheck disable=SC2034  # used in the wait_for condition
restarts=$(prop $unit NRestarts)
kill -STOP "$pid"
t0=$(date +%s)
if wait_for 90 '[ "$(prop $unit NRestarts)" -gt "$restarts" ] && [ "$(prop $unit ActiveState)" = active ] && [ "$(prop $unit MainPID)" != "$pid" ]'; then
  ok "hung node $pid killed and restarted as $(prop $unit MainPID) after $(($(date +%s) - t0)) s (WatchdogSec=$(prop $unit WatchdogUSec))"
else
  bad "no watchdog restart within 90 s (state $(prop $unit ActiveState), restarts $(prop $unit NRestarts))"
fi
journalctl -b -u $unit -o cat | grep -E "[Ww]atchdog timeout|SIGABRT" | sed 's/^/  journal | /'

echo "== 5. SIGTERM drain: 10 triggers, then systemctl stop at once"
before=$(($(pngs /mnt/camrig) + $(pngs /var/spool/camrig)))
fire 10 20
t0=$(date +%s%N)
systemctl stop $unit
stop_ms=$((($(date +%s%N) - t0) / 1000000))
after_share=$(pngs /mnt/camrig) after_spool=$(pngs /var/spool/camrig)
echo "stop took ${stop_ms} ms (TimeoutStopSec=$(prop $unit TimeoutStopUSec)); result $(prop $unit Result)," \
  "exit status $(prop $unit ExecMainStatus); frames: share $after_share + spool $after_spool (before the 10: $before)"
[ "$(prop $unit Result)" = success ] || bad "stop result $(prop $unit Result)"
[ "$(prop $unit ExecMainStatus)" = 0 ] || bad "the node exited with $(prop $unit ExecMainStatus) on SIGTERM"
[ $((after_share + after_spool)) -eq $((before + 10)) ] || bad "$((after_share + after_spool - before)) of 10 accepted frames were kept"
partial=$(find /mnt/camrig /var/spool/camrig -type f \( -name '*.tmp' -o -name '.*.part' -o -name '*~' \) | wc -l)
[ "$partial" -eq 0 ] || bad "$partial partial files left"
[ $fail -eq 0 ] && ok "drained in ${stop_ms} ms: all 10 frames kept, none partial"
journalctl -b -u $unit -t camrig-node -o cat | grep -E "draining|stopped:" | tail -n2 | sed 's/^/  journal | /'

echo "== 6. journald priorities of the node's lines"
for p in 0 1 2 3 4 5 6 7; do
  n=$(journalctl -b -t camrig-node -p "$p..$p" -o cat | wc -l)
  [ "$n" -gt 0 ] && echo "priority $p: $n lines"
done
prefixed=$(journalctl -b -t camrig-node -o cat | grep -c '^<' || true)
[ "$prefixed" -eq 0 ] || bad "$prefixed node lines still start with a '<level>' prefix journald did not take"
journalctl -b -t camrig-node -p info..info -o cat | grep -q '^ready: ' || bad "the 'ready:' line is not at priority 6 (info)"
journalctl -b -t camrig-node -p warning..warning -o cat | grep -q 'storage: ' ||
  bad "no storage warning at priority 4 (the share filled up in step 5)"
echo "journalctl -t camrig-node -p err:"
journalctl -b -t camrig-node -p err -o cat | sed 's/^/  | /'
errors=$(journalctl -b -t camrig-node -p err -o cat | wc -l)
not_errors=$(journalctl -b -t camrig-node -p err -o cat | grep -cvE 'write failed|DROPPED|FAILED|manifest of|control: ' || true)
[ "$errors" -gt 0 ] || bad "no error line, though the share filled up"
[ "$not_errors" -eq 0 ] || bad "$not_errors lines at priority err are not the node's error messages"

echo "== the unit's journal (state transitions)"
journalctl -b -u $unit -u mnt-camrig.mount -o short-monotonic --no-hostname | grep -vE '^\s*$' | tail -n 60
echo "ci-nspawn checks: $([ $fail -eq 0 ] && echo passed || echo FAILED)"
echo $fail >/ci-out/rc
