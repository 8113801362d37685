#!/usr/bin/env bash
# Builds the browser page: Veach for wasm32-unknown-unknown with wgpu's WebGPU backend, and
# wasm-bindgen's JavaScript glue, into examples/web/pkg/. Installs what is missing first: the
# wasm32 target (rustup) and wasm-bindgen-cli at the version Cargo.lock pins (from crates.io).
# Then serve the folder as a static site, e.g. python3 -m http.server -d examples/web 8000,
# and open http://localhost:8000 in a browser with WebGPU.
set -euo pipefail
cd "$(dirname "$0")/../.."
if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
  export PATH="$HOME/.cargo/bin:$PATH"
fi
if ! rustup target list --installed 2>/dev/null | grep -x wasm32-unknown-unknown >/dev/null; then
  echo "web: adding the wasm32-unknown-unknown target" >&2
  rustup target add wasm32-unknown-unknown
fi
version=$(grep -A1 '^name = "wasm-bindgen"$' Cargo.lock | sed -n 's/^version = "\(.*\)"/\1/p')
if [ "$(wasm-bindgen --version 2>/dev/null | cut -d' ' -f2)" != "$version" ]; then
  # An unoptimised build of the tool: it compiles in about half the time, and it only
  # rewrites one module per build.
  echo "web: installing wasm-bindgen-cli $version (a few minutes, once)" >&2
  cargo install --debug wasm-bindgen-cli --version "$version"
fi
# No debug info in the module (the release profile keeps line tables for native backtraces).
CARGO_PROFILE_RELEASE_DEBUG=0 cargo build --release --locked --target wasm32-unknown-unknown -p veach-web
wasm-bindgen --target web --no-typescript --out-dir examples/web/pkg \
  "${CARGO_TARGET_DIR:-target}/wasm32-unknown-unknown/release/veach_web.wasm"
echo "web: built examples/web/pkg; serve examples/web and open index.html" >&2
