#!/usr/bin/env bash
# Sets up a fresh machine (scripts/setup.sh), builds Veach and prints the adapter and the
# default scene's statistics.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh
cargo run --release --locked -p veach-cli -- info assets/scenes/cornell-box.gltf "$@"
