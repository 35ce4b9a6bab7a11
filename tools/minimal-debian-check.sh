#!/usr/bin/env bash
# Proves the README's set-up complete on a new machine: a bare Debian 12 made by debootstrap (the minbase
# variant: Debian's essential packages and apt, nothing else) gets a fresh clone of this checkout's commit,
# runs tools/setup-debian.sh as root, then the README's test command, `cargo test --all-targets`, built from
# nothing in the clone's own target folder with crates downloaded anew.
#
#   sudo bash tools/minimal-debian-check.sh [DIR]
#
# DIR (default /var/tmp/kaspar-debian12) holds the chroot, DIR/root, and the run's log, DIR/test.log. Needs
# root, debootstrap (apt-get install debootstrap), Debian's package mirror, crates.io and PyPI, about 5 GB and,
# on 2 cores, about 20 minutes (15 of them the build). Rust comes from the host, not from rustup's server:
# the host's rustup folder is mounted read-only at the chroot's /root/.rustup and its cargo/bin (rustup's
# proxies) at /root/.cargo/bin, where rustup's installer would have put them. Only committed work is checked.
#
# Of the host the chroot also gets what a new machine on the same network would be given: /etc/resolv.conf,
# the certificate authorities added under /usr/local/share/ca-certificates (a company's proxy; taken in when
# setup-debian.sh installs ca-certificates), /etc/pip.conf, and the proxy variables. Everything else of the
# host's environment is left out. A chroot left by an earlier run is removed first (only after checking that
# nothing is mounted in it); this run's is kept for a look afterwards, with nothing mounted in it.
# Environment: MIRROR (default http://deb.debian.org/debian).
set -euo pipefail

dir=$(realpath -m "${1:-/var/tmp/kaspar-debian12}")
root=$dir/root
mirror=${MIRROR:-http://deb.debian.org/debian}
src=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel)
commit=$(git -C "$src" rev-parse HEAD)

[ "$(id -u)" -eq 0 ] || { echo "run as root (a chroot, mounts): sudo bash $0" >&2; exit 1; }
command -v debootstrap >/dev/null || { echo "debootstrap is missing: apt-get install debootstrap" >&2; exit 1; }

# the invoking user's toolchain, also under sudo
home=$HOME
[ -n "${SUDO_USER:-}" ] && home=$(getent passwd "$SUDO_USER" | cut -d: -f6)
rustup_home=${RUSTUP_HOME:-$home/.rustup}
cargo_bin=${CARGO_HOME:-$home/.cargo}/bin
[ -d "$rustup_home/toolchains" ] && [ -x "$cargo_bin/cargo" ] ||
  { echo "no rustup toolchain in $rustup_home and $cargo_bin" >&2; exit 1; }
[ -z "$(git -C "$src" status --porcelain --untracked-files=no)" ] ||
  echo "note: uncommitted changes in $src are not part of the check (commit $commit is)" >&2

# shellcheck source=tools/debian-chroot.sh
. "$(dirname "$0")/debian-chroot.sh"
start=$SECONDS
make_chroot
if compgen -G '/usr/local/share/ca-certificates/*.crt' >/dev/null; then
  mkdir -p "$root/usr/local/share/ca-certificates"
  cp /usr/local/share/ca-certificates/*.crt "$root/usr/local/share/ca-certificates/"
fi
[ -f /etc/pip.conf ] && cp /etc/pip.conf "$root/etc/pip.conf"

echo "== git clone $src at $commit" >&2
git clone -q --no-checkout "$src" "$root/root/kaspar-teach"
git -C "$root/root/kaspar-teach" checkout -q --detach "$commit"

mount_system
mkdir -p "$root/root/.rustup" "$root/root/.cargo/bin"
mount --bind "$rustup_home" "$root/root/.rustup"
mount -o remount,bind,ro "$root/root/.rustup"
mount --bind "$cargo_bin" "$root/root/.cargo/bin"
mount -o remount,bind,ro "$root/root/.cargo/bin"

env=(HOME=/root USER=root LANG=C.UTF-8 TERM=dumb
  PATH=/root/.cargo/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin)
for v in http_proxy https_proxy no_proxy HTTP_PROXY HTTPS_PROXY NO_PROXY; do
  [ -n "${!v:-}" ] && env+=("$v=${!v}")
done

echo "== in the chroot: bash tools/setup-debian.sh, then cargo test --all-targets (log: $dir/test.log)" >&2
set +e
chroot "$root" /usr/bin/env -i "${env[@]}" /bin/bash -c '
  set -e
  cd /root/kaspar-teach
  bash tools/setup-debian.sh
  cargo --version
  cargo test --all-targets
' > "$dir/test.log" 2>&1
status=$?
set -e

grep -E '^test result:|^error|FAILED|panicked' "$dir/test.log" >&2 || true
passed=$(awk '/^test result:/ { for (i = 1; i <= NF; i++) if ($(i + 1) ~ /^passed;?$/) p += $i } END { print p + 0 }' "$dir/test.log")
failed=$(awk '/^test result:/ { for (i = 1; i <= NF; i++) if ($(i + 1) ~ /^failed;?$/) f += $i } END { print f + 0 }' "$dir/test.log")
echo "== commit $commit on a minimal Debian 12: exit status $status, $passed passed, $failed failed, $((SECONDS - start)) s in all" >&2
exit "$status"
