# Sourced by the Debian 13 CI scripts (ci-trixie.sh, ci-arm64.sh, ci-nspawn.sh): runs commands inside a
# root made by scripts/ci-trixie-roots.sh. Each call gets its own mount namespace, so /proc, /sys, /dev,
# a fresh /tmp and /run and the source tree (at /src) are mounted for that call only and vanish with it,
# whatever way the call ends: there is nothing to unmount afterwards.
#   trixie_run ROOT_DIR COMMAND [ARGS...]     (COMMAND runs with a clean environment plus TRIXIE_ENV)

# shellcheck shell=bash
trixie_src=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
TRIXIE_ENV=${TRIXIE_ENV:-}

trixie_run() {
  local rootdir=$1
  shift
  # shellcheck disable=SC2016
  unshare --mount --propagation private -- bash -euc '
    r=$1 src=$2 env=$3
    shift 3
    # The root becomes a mount point of its own, so tests that make namespaces inside it
    # (unshare --propagation, the packaging test) can change its propagation.
    mount --bind "$r" "$r"
    mount -t proc proc "$r/proc"
    mount --rbind /sys "$r/sys"
    mount --rbind /dev "$r/dev"
    mount -t tmpfs -o mode=1777 tmpfs "$r/tmp"
    mount -t tmpfs -o mode=755 tmpfs "$r/run"
    mkdir -p "$r/src"
    mount --bind "$src" "$r/src"
    cp -L /etc/resolv.conf "$r/etc/resolv.conf" 2>/dev/null || true
    # shellcheck disable=SC2086
    exec chroot "$r" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root LANG=C.UTF-8 \
      TERM=dumb $env "$@"
  ' trixie_run "$rootdir" "$trixie_src" "$TRIXIE_ENV" "$@"
}

# Sets `dir` (CAMRIG_TRIXIE_DIR, default build-trixie) and `rel` (the same, relative to the source tree,
# which the roots see as /src); refuses a folder outside the tree. $1 names the caller in the error.
trixie_dirs() {
  # shellcheck disable=SC2034  # dir and rel are the callers'
  dir=${CAMRIG_TRIXIE_DIR:-$trixie_src/build-trixie}
  case "$dir" in "$trixie_src"/*) ;; *)
    echo "$1: CAMRIG_TRIXIE_DIR must be inside the source tree ($trixie_src), which the roots see as /src" >&2
    exit 1
    ;;
  esac
  # shellcheck disable=SC2034
  rel=${dir#"$trixie_src"/}
}

# Minutes and seconds since a `date +%s` value.
trixie_elapsed() {
  local s=$(($(date +%s) - $1))
  printf '%dm%02ds' $((s / 60)) $((s % 60))
}
