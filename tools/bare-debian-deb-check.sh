#!/usr/bin/env bash
# Installs the Debian package on a bare Debian 12, with no Rust and no build tools, and uses it there as a
# researcher would:
#   1. debootstrap's minbase variant (Debian's essential packages and apt, nothing else) under DIR/root;
#   2. `apt-get install ./kaspar-teach_*.deb` as root, which must pull in everything the program needs;
#   3. as a user `researcher` with a home of their own: `kaspar-teach --version`, `kaspar-teach headless
#      --fast` (its recording must be in ~/.local/share/kaspar-teach/sessions), the same on the shipped
#      Kaspar 3 by its name (`--body kaspar-3`), `kaspar-teach report` on them,
#      `man kaspar-teach-headless`, and `kaspar-teach` under Xvfb: its window must open and draw (a
#      screenshot, DIR/window.png, with more than a few colours);
#   4. `apt-get remove kaspar-teach`: the program is gone, the recordings are untouched (same checksums).
# Xvfb, xdotool and ImageMagick are installed into the chroot for step 3 after the package's own check, so
# that they cannot supply a library the package forgot.
#
#   sudo bash tools/bare-debian-deb-check.sh PACKAGE.deb [DIR]
#
# DIR (default /var/tmp/kaspar-deb-debian12) holds the chroot and the run's log, DIR/check.log. Needs root,
# debootstrap and Debian's package mirror (MIRROR, default http://deb.debian.org/debian); about 1 GB and,
# on 2 cores, about 5 minutes. Of the host the chroot gets /etc/resolv.conf and the proxy variables.
set -euo pipefail

deb=$(realpath "${1:?usage: sudo bash $0 PACKAGE.deb [DIR]}")
dir=$(realpath -m "${2:-/var/tmp/kaspar-deb-debian12}")
root=$dir/root
mirror=${MIRROR:-http://deb.debian.org/debian}
[ "$(id -u)" -eq 0 ] || { echo "run as root (a chroot, mounts): sudo bash $0 $*" >&2; exit 1; }
command -v debootstrap >/dev/null || { echo "debootstrap is missing: apt-get install debootstrap" >&2; exit 1; }

# shellcheck source=tools/debian-chroot.sh
. "$(dirname "$0")/debian-chroot.sh"
start=$SECONDS
make_chroot
cp "$deb" "$root/tmp/"
mount_system

env=(HOME=/root USER=root LANG=C.UTF-8 TERM=dumb DEBIAN_FRONTEND=noninteractive
  PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin)
for v in http_proxy https_proxy no_proxy HTTP_PROXY HTTPS_PROXY NO_PROXY; do
  [ -n "${!v:-}" ] && env+=("$v=${!v}")
done

echo "== in the chroot (log: $dir/check.log)" >&2
set +e
chroot "$root" /usr/bin/env -i "${env[@]}" DEB="/tmp/$(basename "$deb")" /bin/bash -c '
  set -euo pipefail
  step() { echo "== $*"; }
  step "no Rust, no compiler"
  for tool in cargo rustc cc gcc; do
    if command -v "$tool"; then echo "$tool is here: not a bare system"; exit 11; fi
  done
  step "apt-get install $DEB"
  apt-get update -qq
  apt-get install -y -qq "$DEB"
  dpkg -s kaspar-teach | sed -n "s/^Depends: //p"
  useradd --create-home --shell /bin/bash researcher
  as() { su researcher -c "cd ~ && $*"; }

  step "kaspar-teach --version"
  as "kaspar-teach --version" | tee /tmp/version
  grep -qE "^kaspar-teach [0-9.]+ \(commit [0-9a-f]{7,}" /tmp/version

  step "kaspar-teach headless --fast"
  recording=$(as "kaspar-teach headless --fast --seed 11")
  echo "$recording"
  case "$recording" in /home/researcher/.local/share/kaspar-teach/sessions/*.ron) ;; *) exit 10 ;; esac
  [ -s "$recording" ]
  [ ! -e /home/researcher/sessions ]

  step "kaspar-teach headless --fast --body kaspar-3 (a shipped body by its name)"
  as "kaspar-teach headless --fast --seed 12 --body kaspar-3"

  step "kaspar-teach report"
  as "kaspar-teach report ~/.local/share/kaspar-teach/sessions -o ~/report"
  [ -s /home/researcher/report/summary.json ]

  step "man kaspar-teach-headless"
  apt-get install -y -qq man-db >/dev/null
  as "MANWIDTH=80 man kaspar-teach-headless" | grep -q -- "--sessions"

  step "kaspar-teach under Xvfb"
  apt-get install -y -qq --no-install-recommends xvfb xdotool imagemagick >/dev/null
  as "Xvfb :7 -screen 0 1400x900x24 >/tmp/xvfb.log 2>&1 & echo \$! > /tmp/xvfb.pid"
  sleep 2
  as "DISPLAY=:7 kaspar-teach > /tmp/window.log 2>&1 & echo \$! > /tmp/window.pid"
  for i in $(seq 1 60); do
    DISPLAY=:7 xdotool search --name "^kaspar-teach$" >/dev/null 2>&1 && break
    sleep 1
  done
  DISPLAY=:7 xdotool search --name "^kaspar-teach$"
  sleep 5
  kill -0 "$(cat /tmp/window.pid)"
  DISPLAY=:7 import -window root /tmp/window.png
  colours=$(convert /tmp/window.png -format %k info:)
  echo "the screenshot has $colours colours"
  [ "$colours" -gt 20 ]
  kill "$(cat /tmp/window.pid)"; sleep 2; kill "$(cat /tmp/xvfb.pid)" || true
  cat /tmp/window.log

  step "apt-get remove kaspar-teach"
  (cd /home/researcher/.local/share/kaspar-teach && find . -type f -print0 | sort -z | xargs -0 sha256sum) > /tmp/before
  apt-get remove -y -qq kaspar-teach
  if command -v kaspar-teach; then echo "still installed"; exit 12; fi
  [ ! -e /usr/share/kaspar-teach ]
  (cd /home/researcher/.local/share/kaspar-teach && find . -type f -print0 | sort -z | xargs -0 sha256sum) > /tmp/after
  cmp /tmp/before /tmp/after
  echo "recordings kept: $(grep -c "\.ron$" /tmp/after) files"
  step "all well"
' > "$dir/check.log" 2>&1
status=$?
set -e
cp "$root/tmp/window.png" "$dir/window.png" 2>/dev/null || true
grep '^== \|^kaspar-teach \|recordings kept\|colours' "$dir/check.log" >&2 || true
[ "$status" -eq 0 ] || tail -30 "$dir/check.log" >&2
echo "== $(basename "$deb") on a bare Debian 12: exit status $status, $((SECONDS - start)) s" >&2
exit "$status"
