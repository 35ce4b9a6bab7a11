#!/usr/bin/env bash
# Installs what a bare Debian 12 (or Ubuntu) needs to build kaspar-teach, run its tests and open its window:
# a C toolchain, pkg-config and the ALSA headers for the build; Xvfb, xdotool, ImageMagick and the software
# Vulkan driver for the real-window test. Rust itself comes from rustup (see the README). Run as root, or it
# uses sudo. Packages already installed are skipped, so it is quick the second time.
set -euo pipefail

packages=(build-essential pkg-config libasound2-dev xvfb xdotool imagemagick mesa-vulkan-drivers)

need=()
for pkg in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
if [ "${#need[@]}" -gt 0 ]; then
  sudo=()
  [ "$(id -u)" -eq 0 ] || sudo=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "Rust is not installed: get it from https://rustup.rs (curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh), version 1.95 or newer" >&2
  exit 1
fi
