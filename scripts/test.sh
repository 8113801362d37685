#!/usr/bin/env bash
# Sets up a fresh machine (scripts/setup.sh) and runs the whole test suite on the GPU Vulkan
# adapter, or on lavapipe where there is none; then checks that the API docs build without
# warnings and that the library packages on its own (its WGSL inside the crate) and builds
# from the package without warnings. Arguments go to `cargo test` (and skip those checks).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh
cargo test --workspace --locked "$@"
if [ "$#" -eq 0 ]; then
    RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked
    RUSTFLAGS="-D warnings" cargo package -p veach --allow-dirty
fi
