#!/usr/bin/env bash
# The project's test command: formatting, lints, and every test on lavapipe with the
# Khronos validation layer on. Needs the packages that .ci/run installs.
set -euo pipefail
cd "$(dirname "$0")/.."
# Lavapipe only, no shader cache between runs (hermetic timings and results).
export VK_DRIVER_FILES=${VK_DRIVER_FILES:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}
export MESA_SHADER_CACHE_DISABLE=true
cargo fmt --all -- --check
cargo clippy --all-targets -- -D warnings
cargo test -- --test-threads=2
