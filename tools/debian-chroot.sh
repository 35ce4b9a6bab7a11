# Sourced by tools/minimal-debian-check.sh and tools/bare-debian-deb-check.sh: a fresh Debian 12 chroot made
# by debootstrap's minbase variant under $root (with its log in $dir/debootstrap.log), what the installer
# writes that debootstrap leaves out, and every mount under it undone, deepest first, when the script ends.
# The sourcing script sets root, dir and mirror, and runs as root.

# every mount point under the chroot, deepest first
mounted() { awk -v r="$root" '$5 == r || index($5, r "/") == 1 { print $5 }' /proc/self/mountinfo | sort -r -u; }
unmount_all() {
  local m pass
  for pass in 1 2 3 4 5; do # mounts stacked on one point go one per pass
    [ -n "$(mounted)" ] || break
    for m in $(mounted); do umount "$m" 2>/dev/null || umount -l "$m" 2>/dev/null || true; done
  done
  if [ -n "$(mounted)" ]; then
    echo "still mounted under $root:" >&2
    mounted >&2
    return 1
  fi
}

# a new chroot at $root (one left by an earlier run removed first, once nothing is mounted in it), with the
# host's name servers and localhost
make_chroot() {
  trap unmount_all EXIT
  mkdir -p "$dir"
  if [ -e "$root" ]; then
    unmount_all
    rm -rf --one-file-system "$root"
  fi
  echo "== debootstrap --variant=minbase bookworm $root" >&2
  debootstrap --variant=minbase bookworm "$root" "$mirror" > "$dir/debootstrap.log" 2>&1 ||
    { tail -20 "$dir/debootstrap.log" >&2; exit 1; }
  cp /etc/resolv.conf "$root/etc/resolv.conf"
  # what the installer writes on every Debian system (debootstrap leaves it out): localhost for the tests' servers
  printf '127.0.0.1\tlocalhost\n::1\t\tlocalhost ip6-localhost ip6-loopback\n' > "$root/etc/hosts"
}

# /proc, /sys and /dev (with /dev/pts, the simulated servos' pseudo-terminals, and /dev/shm) in the chroot
mount_system() {
  mount -t proc proc "$root/proc"
  mount -t sysfs sysfs "$root/sys"
  mount --rbind /dev "$root/dev"
  mount --make-rslave "$root/dev"
}
