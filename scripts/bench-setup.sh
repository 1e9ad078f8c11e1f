#!/usr/bin/env bash
# Installs the planners `vispred bench plan` compares against into a Python virtual
# environment: Fast Downward (the `up-fast-downward` wheel, which bundles the driver and a
# compiled search, plus its translator) and pyperplan, all from PyPI at fixed versions so
# that the figures in docs/benchmarks.md can be measured again.
#
#   scripts/bench-setup.sh [VENV]        # default /tmp/planbench/venv
#
# PYTHON picks the interpreter (default python3.11, the version the wheels were measured
# with). Running it again is cheap: a venv that already holds these versions is left alone.
# Prints the Fast Downward driver's path last.
set -euo pipefail

VENV=${1:-/tmp/planbench/venv}
PYTHON=${PYTHON:-python3.11}
PINNED=(pyperplan==2.1 up-fast-downward==1.0.0 fast-downward.translate==26.6.0)

if ! command -v "$PYTHON" >/dev/null && [ ! -x "$VENV/bin/python" ]; then
    echo "bench-setup: $PYTHON not found (set PYTHON to a Python 3.11 interpreter)" >&2
    exit 1
fi
if [ ! -x "$VENV/bin/python" ]; then
    mkdir -p "$(dirname "$VENV")"
    "$PYTHON" -m venv "$VENV"
fi

# pip freeze spells names with '-' or '_' and in either case; compare normalised.
normalise() { tr '[:upper:]_' '[:lower:]-'; }
installed=$("$VENV/bin/python" -m pip freeze 2>/dev/null | normalise)
missing=()
for spec in "${PINNED[@]}"; do
    if ! grep -qx -- "$(printf '%s' "$spec" | normalise)" <<<"$installed"; then
        missing+=("$spec")
    fi
done
if [ ${#missing[@]} -gt 0 ]; then
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "${PINNED[@]}"
fi

site=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
driver="$site/up_fast_downward/downward/fast-downward.py"
if [ ! -f "$driver" ]; then
    echo "bench-setup: no Fast Downward driver at $driver" >&2
    exit 1
fi
"$VENV/bin/python" "$driver" --version >&2
"$VENV/bin/python" -c 'import pyperplan' || { echo "bench-setup: pyperplan does not import" >&2; exit 1; }
echo "$driver"
