#!/usr/bin/env bash
# The peer benchmark: voltrace against Mitsuba 3 on scenes/peer/ (see README.md
# beside this file). Installs what it needs by itself, into target/peer/:
#
#   - Debian's libllvm19 (for Mitsuba's llvm_ad_rgb variant; libLLVM 15, the
#     default elsewhere on bookworm, aborts mid-render), through apt-get when
#     it is missing and we are root;
#   - a Python venv (target/peer/venv) with mitsuba and numpy from PyPI;
#   - voltrace in release (cargo build --release);
#   - the scene assets (python3 scenes/peer/make_assets.py).
#
# Then it runs benches/peer/bench.py with the arguments given here, e.g.
#
#   benches/peer/run.sh --quick          # a few minutes, small settings
#   benches/peer/run.sh                  # the full benchmark (about an hour)
#   benches/peer/run.sh --rr off         # no Russian roulette in either renderer
#   benches/peer/run.sh --help           # every option
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
PEER="$ROOT/target/peer"
VENV="$PEER/venv"
mkdir -p "$PEER"
cd "$ROOT"

# Where Debian puts libLLVM 19 (the package libllvm19).
find_libllvm19() {
    local f
    for f in /usr/lib/x86_64-linux-gnu/libLLVM-19.so /usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \
             /usr/lib/*/libLLVM-19.so /usr/lib/llvm-19/lib/libLLVM-19.so; do
        [ -e "$f" ] && { echo "$f"; return 0; }
    done
    return 1
}

if [ -z "${DRJIT_LIBLLVM_PATH:-}" ]; then
    if ! LIBLLVM="$(find_libllvm19)"; then
        if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
            echo "peer: installing libllvm19 (apt-get)" >&2
            apt-get update -qq >/dev/null
            DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null
            LIBLLVM="$(find_libllvm19)"
        else
            echo "peer: libLLVM 19 not found; install Debian's libllvm19 or set DRJIT_LIBLLVM_PATH" >&2
            exit 1
        fi
    fi
    # Dr.Jit loads libLLVM at run time; without this it may pick libLLVM 15.
    export DRJIT_LIBLLVM_PATH="$LIBLLVM"
fi

if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import mitsuba, numpy" 2>/dev/null; then
    echo "peer: creating $VENV with mitsuba and numpy (pip)" >&2
    if ! python3 -m venv "$VENV"; then
        # Debian's system Python keeps venv in a package of its own.
        if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
            DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
            rm -rf "$VENV"
            python3 -m venv "$VENV"
        else
            echo "peer: python3 -m venv failed; install python3-venv" >&2
            exit 1
        fi
    fi
    "$VENV/bin/pip" install -q --upgrade pip >/dev/null
    "$VENV/bin/pip" install -q mitsuba numpy
fi
# (bench.py points HOME at target/peer/... for the Mitsuba processes only: Dr.Jit
# keeps its kernel cache in $HOME/.drjit.)

echo "peer: cargo build --release" >&2
cargo build --release --quiet
echo "peer: scene assets" >&2
python3 scenes/peer/make_assets.py >/dev/null

echo "peer: mitsuba $("$VENV/bin/python" -c 'import mitsuba; print(mitsuba.__version__)'), DRJIT_LIBLLVM_PATH=$DRJIT_LIBLLVM_PATH" >&2
exec "$VENV/bin/python" "$ROOT/benches/peer/bench.py" "$@"
