#!/usr/bin/env bash
# Sets up a fresh machine (scripts/setup.sh) and runs the whole test suite on the GPU Vulkan
# adapter, or on lavapipe where there is none; then checks that the API docs build without
# warnings. Arguments go to `cargo test` (and skip the docs check).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh
cargo test --workspace --locked "$@"
if [ "$#" -eq 0 ]; then
    RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked
fi
