#!/usr/bin/env bash
# Installs what a bare Debian 12 (or Ubuntu) needs to build kaspar-teach, run its tests and open its window:
# a C toolchain, pkg-config and the ALSA headers for the build; Xvfb, xdotool, ImageMagick and the software
# Vulkan driver for the real-window test; Python with ROBOTIS's Dynamixel SDK (in .venv-sdk/) for the test
# that drives the simulated Kaspar with it. Rust itself comes from rustup (see the README). Run as root, or it
# uses sudo. What is already there is skipped, so it is quick the second time.
set -euo pipefail

packages=(build-essential pkg-config libasound2-dev xvfb xdotool imagemagick mesa-vulkan-drivers python3 python3-venv)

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

# ROBOTIS's own SDK, in a folder of the project's (Debian's Python takes no packages of its own)
cd "$(dirname "$0")/.."
if [ ! -x .venv-sdk/bin/python ] || ! .venv-sdk/bin/python -c 'import dynamixel_sdk' 2>/dev/null; then
  /usr/bin/python3 -m venv .venv-sdk
  .venv-sdk/bin/pip install -q dynamixel-sdk==4.1.0
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "Rust is not installed: get it from https://rustup.rs (curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh), version 1.95 or newer" >&2
  exit 1
fi
