#!/usr/bin/env bash
# Installs what a fresh Debian 12 machine lacks to build and run sgcloth on lavapipe.
#
# Debian 12's libshaderc-dev is broken for linking (its library lacks the glslang symbols)
# and must not be installed: without it the shaderc crate builds shaderc from source, which
# needs cmake, g++, python3 and git (ninja-build speeds it up; ~2 minutes on 2 cores, once
# per clean target directory). Lavapipe needs mesa-vulkan-drivers and libvulkan1; the tests
# need the Khronos validation layer from vulkan-validationlayers.
set -euo pipefail

packages=(mesa-vulkan-drivers libvulkan1 vulkan-validationlayers cmake ninja-build g++ python3 git)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
SUDO=""
if [ "$(id -u)" -ne 0 ] && command -v sudo >/dev/null 2>&1; then SUDO="sudo"; fi
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
if dpkg-query -W -f='${Status}' libshaderc-dev 2>/dev/null | grep -q "install ok installed"; then
  echo "removing the broken libshaderc-dev (shaderc is built from source instead)"
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get remove -y -qq libshaderc-dev
fi
if ! command -v cargo >/dev/null 2>&1; then
  echo "cargo not found: install a Rust toolchain (https://rustup.rs)" >&2
  exit 1
fi
rustup component list --installed 2>/dev/null | grep -q rustfmt || rustup component add rustfmt clippy || true

