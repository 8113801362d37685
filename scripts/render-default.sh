#!/usr/bin/env bash
# Sets up a fresh machine (scripts/setup.sh), builds Veach and renders the built-in default
# scene (the Cornell box) to cornell-box.png. Extra arguments go to `veach render`.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh
cargo run --release --locked -p veach-cli -- render -o cornell-box.png --width 512 --height 512 --spp 64 "$@"
