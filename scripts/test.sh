#!/usr/bin/env bash
# The project's test command: formatting, lints, and every test on lavapipe with the
# Khronos validation layer on. Needs the packages that .ci/run installs.
set -euo pipefail
cd "$(dirname "$0")/.."
# Lavapipe only, no shader cache between runs (hermetic timings and results).
export VK_DRIVER_FILES=${VK_DRIVER_FILES:-/usr/share/vulkan/icd.d/lvp_icd.x86_64.json}
export MESA_SHADER_CACHE_DISABLE=true
# lavapipe compiles each pipeline with LLVM on the thread that creates it; Rust test threads
# default to 2 MiB of stack, the main thread of an application gets 8. Give tests 16.
export RUST_MIN_STACK=${RUST_MIN_STACK:-16777216}
cargo fmt --all -- --check
cargo clippy --all-targets -- -D warnings
# The renderer alone (no command line, benchmarks or plots) builds clean and pulls in none of
# the tools' dependencies.
cargo clippy --lib --no-default-features -- -D warnings
if cargo tree -e normal --no-default-features --prefix none | grep -E '^(clap|plotters|indicatif|nv-flip) '; then
    echo "the core depends on a tool's crate (above)" >&2
    exit 1
fi
cargo test -- --test-threads=2
# The examples, as an embedding application and a library user run them.
examples=$(mktemp -d)
trap 'rm -rf "$examples"' EXIT
cargo run --quiet --example embed_device -- "$examples/embed.exr"
cargo run --quiet --example turntable -- "$examples/turntable" 3
