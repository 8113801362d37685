#!/usr/bin/env bash
# Installs what Veach needs on a fresh Debian/Ubuntu machine: a Rust toolchain (rustup, if
# cargo is missing) and a Vulkan driver (Mesa's, which includes the lavapipe software
# renderer) when no Vulkan adapter is present. Safe to run again; does nothing when all is there.
set -euo pipefail

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
  export PATH="$HOME/.cargo/bin:$PATH"
fi
if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: installing Rust with rustup" >&2
  if ! command -v curl >/dev/null 2>&1; then
    $SUDO apt-get update -qq && $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq curl ca-certificates
  fi
  curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
  export PATH="$HOME/.cargo/bin:$PATH"
fi

have_vulkan_adapter() {
  # Any ICD manifest plus the loader is enough for wgpu to enumerate an adapter. (grep reads
  # all of ldconfig's output: `grep -q` would exit early, and under pipefail ldconfig's
  # SIGPIPE would fail the check.)
  ls /usr/share/vulkan/icd.d/*.json >/dev/null 2>&1 && ldconfig -p 2>/dev/null | grep libvulkan.so.1 >/dev/null
}
if ! have_vulkan_adapter; then
  echo "setup: no Vulkan driver found; installing Mesa's (lavapipe)" >&2
  $SUDO apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mesa-vulkan-drivers libvulkan1
fi

# The viewer example's test opens its window under Xvfb (winit's X11 backend loads the xkb,
# cursor, input and randr libraries at run time).
if ! command -v xvfb-run >/dev/null 2>&1; then
  echo "setup: installing Xvfb (for the viewer example's test)" >&2
  $SUDO apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq xvfb xauth \
    libxkbcommon-x11-0 libx11-xcb1 libxcursor1 libxi6 libxrandr2
fi

# Mesa's WSI prints an error when XDG_RUNTIME_DIR is unset, even headless.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
  export XDG_RUNTIME_DIR="${TMPDIR:-/tmp}/veach-xdg-$(id -u)"
  mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
fi
