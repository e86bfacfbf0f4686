#!/usr/bin/env bash
# QGIS 3.40 LTR (Debian 13 "trixie", Python 3.13, numpy 2) in a chroot, for `make test-lts`.
#   tools/lts_chroot.sh build            build the root file system once (cached; a stamp marks it done)
#   tools/lts_chroot.sh run CMD...       run CMD inside it, in the checkout (bind-mounted at its own
#                                        path, so that absolute links in .build/ and .deps/ resolve)
# Needs root (debootstrap, chroot, mount) and Debian's debootstrap (apt-get install debootstrap).
set -euo pipefail
HERE="$(cd "$(dirname "$0")/.." && pwd)"
ROOT="${LTS_ROOT:-$HERE/.build/trixie}"
SUITE="${LTS_SUITE:-trixie}"
# the mirror this machine's apt uses (first URIs:/deb line), else deb.debian.org
MIRROR="${LTS_MIRROR:-$(grep -rhoE '^(URIs:|deb)[[:space:]]+https?://[^[:space:]]+/debian/?([[:space:]]|$)' \
  /etc/apt/sources.list /etc/apt/sources.list.d/ 2>/dev/null | awk '{print $2}' | head -n1 || true)}"
MIRROR="${MIRROR:-http://deb.debian.org/debian}"
PACKAGES="qgis python3-qgis qgis-providers python3-pip python3-numpy python3-scipy python3-pyproj \
python3-shapely python3-pytest python3-matplotlib python3-pil ca-certificates make xvfb xauth python3-typing-extensions git chromium"
SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo

mounted=()
cleanup() {
  local i
  for (( i=${#mounted[@]}-1; i>=0; i-- )); do $SUDO umount -l "${mounted[$i]}" 2>/dev/null || true; done
}
trap cleanup EXIT
bind() {  # bind SRC DEST (DEST inside ROOT)
  $SUDO mkdir -p "$ROOT$2"
  mountpoint -q "$ROOT$2" || { $SUDO mount --bind "$1" "$ROOT$2"; mounted+=("$ROOT$2"); }
}
mount_system() {
  $SUDO mkdir -p "$ROOT/proc" "$ROOT/dev" "$ROOT/sys"
  mountpoint -q "$ROOT/proc" || { $SUDO mount -t proc proc "$ROOT/proc"; mounted+=("$ROOT/proc"); }
  bind /dev /dev
  mountpoint -q "$ROOT/dev/pts" || { $SUDO mount -t devpts devpts "$ROOT/dev/pts" 2>/dev/null && mounted+=("$ROOT/dev/pts") || true; }
  bind /sys /sys
  $SUDO cp -L /etc/resolv.conf "$ROOT/etc/resolv.conf" 2>/dev/null || true
}
trust_host_cas() {
  # the certificate authorities this machine adds to Debian's (a TLS-inspecting proxy in front of
  # PyPI, say) are trusted inside too, so that pip reaches PyPI there as it does here
  local extra=(/usr/local/share/ca-certificates/*.crt) want have
  [ -e "${extra[0]}" ] || return 0
  want="$(cat "${extra[@]}" | sha256sum)"
  have="$(cat "$ROOT"/usr/local/share/ca-certificates/*.crt 2>/dev/null | sha256sum || true)"
  [ "$want" = "$have" ] && return 0
  $SUDO rm -f "$ROOT"/usr/local/share/ca-certificates/*.crt
  $SUDO cp "${extra[@]}" "$ROOT/usr/local/share/ca-certificates/"
  $SUDO chroot "$ROOT" update-ca-certificates >/dev/null
}

build() {
  # the stamp holds the package list: a changed list installs the difference
  if [ "$(cat "$ROOT/.lts-ready" 2>/dev/null)" = "$PACKAGES" ]; then
    echo "Debian $SUITE root file system is ready: $ROOT"; return
  fi
  command -v debootstrap >/dev/null || { echo "installing debootstrap"; $SUDO apt-get install -y -qq debootstrap; }
  local t0=$SECONDS
  if [ ! -f "$ROOT/.debootstrap-done" ]; then
    echo "debootstrap $SUITE from $MIRROR into $ROOT (first build only; see README for the time it takes)"
    # never delete through a bind mount of the checkout left behind by an interrupted run
    if grep -q " $ROOT/" /proc/mounts; then echo "$ROOT still has mounts: umount them first" >&2; exit 1; fi
    $SUDO rm -rf --one-file-system "$ROOT"; $SUDO mkdir -p "$ROOT"
    $SUDO debootstrap --variant=minbase "$SUITE" "$ROOT" "$MIRROR"
    $SUDO touch "$ROOT/.debootstrap-done"
  fi
  mount_system
  echo "apt-get install in the chroot: $PACKAGES"
  $SUDO chroot "$ROOT" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin DEBIAN_FRONTEND=noninteractive \
    sh -c "apt-get update -qq && apt-get install -y -qq --no-install-recommends $PACKAGES && apt-get clean"
  echo "$PACKAGES" | $SUDO tee "$ROOT/.lts-ready" >/dev/null
  echo "Debian $SUITE root file system built in $(( SECONDS - t0 )) s: $ROOT"
}

run() {
  build
  mount_system
  trust_host_cas
  bind "$HERE" "$HERE"
  # .deps in a worktree may be a link to a folder outside the checkout: mount that folder at the same
  # path inside, so that the link resolves there too
  if [ -L "$HERE/.deps" ]; then local t; t="$(readlink -f "$HERE/.deps")"; mkdir -p "$t"; bind "$t" "$t"; fi
  $SUDO chroot "$ROOT" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root LANG=C.UTF-8 \
    QT_QPA_PLATFORM=offscreen ${PYTEST_ARGS:+PYTEST_ARGS="$PYTEST_ARGS"} \
    sh -c 'cd "$0" && exec "$@"' "$HERE" "$@"
}

case "${1:-}" in
  build) build ;;
  run) shift; run "$@" ;;
  *) echo "usage: $0 build | run CMD..." >&2; exit 2 ;;
esac
