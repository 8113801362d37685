#!/usr/bin/env bash
# Sets up a fresh machine (scripts/setup.sh) and runs the whole test suite on the GPU Vulkan
# adapter, or on lavapipe where there is none; then checks that the API docs build without
# warnings and that the library packages on its own (its WGSL inside the crate) and builds
# from the package without warnings. Arguments go to `cargo test` (and skip those checks).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh
# The browser test (tests/browser.rs) runs the page in headless Chromium: install it where it
# is missing and build the page (the wasm32 target and wasm-bindgen-cli come with the build).
if ! command -v chromium >/dev/null 2>&1 && [ "${VEACH_SKIP_BROWSER:-}" != 1 ]; then
  echo "test: installing Chromium (for the browser test)" >&2
  $SUDO apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium
fi
if [ "${VEACH_SKIP_BROWSER:-}" != 1 ]; then
  examples/web/build.sh
fi
# On lavapipe, run each device's work on its queue's own thread instead of handing every
# dispatch to a thread pool: the suite's renders are small (16×16 to 64×64), where the
# hand-off costs more than the work (a 16×16 pt pass is 3× faster inline on 2 cores), and
# libtest already runs two tests at once, each on its own device (tests/lib.rs: gpu()).
# Other Vulkan drivers ignore it.
export LP_NUM_THREADS="${LP_NUM_THREADS:-0}"
cargo test --workspace --locked "$@"
if [ "$#" -eq 0 ]; then
    RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked
    RUSTFLAGS="-D warnings" cargo package -p veach --allow-dirty
fi
