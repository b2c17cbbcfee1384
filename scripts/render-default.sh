#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine and renders the bundled default scene (sunrise map,
# linen-plain, sphere, 512x512, 10 fitted lobes) to out/sphere.exr and out/sphere.png.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
mkdir -p out
export VK_DRIVER_FILES=${VK_DRIVER_FILES:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}
cargo run --release -- render --out out/sphere.exr "$@"
