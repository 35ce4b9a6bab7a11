#!/usr/bin/env bash
# Installs what a bare Debian 12 (or Ubuntu) needs to build kaspar-teach, run its tests and open its window:
# - the build: a C toolchain, pkg-config and the ALSA headers; ca-certificates (crates.io and PyPI over TLS)
#   and curl (rustup's installer); git (the build stamps the commit it was built from, `--version`); GStreamer 1.22's headers and its free plugins (base: decoding, Vorbis,
#   Opus, conversion, resampling, the app sink; good: Matroska, VP8, WAV), for the session's media;
# - the window's run-time libraries, which winit and wgpu open with dlopen when the window opens, so that no
#   build step notices them missing: Xlib with its XCB glue, Xcursor, XInput2, XRandR and xkbcommon's X11 part (winit),
#   the Vulkan loader with Mesa's software driver and EGL with Mesa's software GL (wgpu);
# - the programs the tests run: Xvfb, xdotool and ImageMagick for the real-window test, Python with ROBOTIS's
#   Dynamixel SDK (in .venv-sdk/) for the test that drives the simulated Kaspar with it (and for
#   tools/paper-comparison.sh), pympi for the tests that read the ELAN documents as ELAN's users do, SciPy
#   for the study tests' p values, and Debian's NumPy for the NumPy version of the Monte Carlo's game
#   (tools/numpy_simulate.py). Signals are sent by the tests themselves, so procps is not needed;
# - the package's build and inspection (tools/package-deb.sh, tools/check-deb.sh): dpkg-dev (the Depends of
#   the linked libraries, dpkg-shlibdeps), desktop-file-utils (desktop-file-validate), man-db (man -l), and
#   zsh and fish (their completions parsed and tried).
# Rust itself comes from rustup (see the README). Run as root, or it uses sudo. What is already there is
# skipped, so it is quick the second time. tools/minimal-debian-check.sh proves the list complete on a fresh
# debootstrap of Debian 12; tests/setup.rs checks that it names what the tests are known to need.
set -euo pipefail

packages=(
  build-essential pkg-config libasound2-dev ca-certificates curl git
  libx11-6 libx11-xcb1 libxcursor1 libxi6 libxkbcommon-x11-0 libxrandr2
  libvulkan1 mesa-vulkan-drivers libegl1 libegl-mesa0 libgl1-mesa-dri
  xvfb xdotool imagemagick python3 python3-venv python3-numpy
  libgstreamer1.0-dev libgstreamer-plugins-base1.0-dev gstreamer1.0-plugins-base gstreamer1.0-plugins-good
  dpkg-dev desktop-file-utils man-db zsh fish
)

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

# ROBOTIS's own SDK, pympi (an ELAN document reader, for the EAF tests) and SciPy (the p values the study
# tests check the report's against), in a folder of the project's
# (Debian's Python takes no packages of its own)
cd "$(dirname "$0")/.."
if [ ! -x .venv-sdk/bin/python ] || ! .venv-sdk/bin/python -c 'import dynamixel_sdk, pympi, scipy' 2>/dev/null; then
  /usr/bin/python3 -m venv .venv-sdk
  .venv-sdk/bin/pip install -q dynamixel-sdk==4.1.0 pympi-ling==1.71 scipy==1.11.4
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "The system packages are installed; Rust is not yet: get it from https://rustup.rs (curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh), version 1.95 or newer" >&2
fi
