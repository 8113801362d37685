#!/usr/bin/env bash
# Equal-time comparison of Veach with Mitsuba 3 on assets/scenes/ (compare.py; not part of
# the test suite). Installs what it needs where missing: LLVM 19 (Dr.Jit 1.5's LLVM backend
# does not work with Debian's LLVM 14 or 15) from apt, Mitsuba 3.9.1 and Dr.Jit 1.5.0 into a
# virtual environment under target/peers-venv, and builds Veach's release binary.
# Arguments go to compare.py (--budget SECONDS, --scenes a,b, --charts DIR, ...).
set -euo pipefail
cd "$(dirname "$0")/../.."
source scripts/setup.sh
LLVM=/usr/lib/x86_64-linux-gnu/libLLVM-19.so
if [ ! -e "$LLVM" ] && [ ! -e "$LLVM.1" ]; then
  echo "peers: installing LLVM 19 (for Mitsuba's LLVM backend)" >&2
  $SUDO apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19
fi
[ -e "$LLVM" ] || LLVM="$LLVM.1"
export DRJIT_LIBLLVM_PATH="$LLVM"
VENV=target/peers-venv
if [ ! -x "$VENV/bin/python" ]; then
  if ! python3 -m venv "$VENV" 2>/dev/null; then
    $SUDO apt-get update -qq
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv
    python3 -m venv "$VENV"
  fi
  "$VENV/bin/pip" install -q mitsuba==3.9.1 drjit==1.5.0 numpy
fi
cargo build --release --locked -p veach-cli
exec "$VENV/bin/python" benches/peers/compare.py "$@"
