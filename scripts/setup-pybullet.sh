#!/usr/bin/env bash
# Installs vispred's PyBullet worlds (python/vispred_pybullet) and the environment SDK into a
# virtual environment: `python3 -m venv` plus `pip install ./python[pybullet]`, which brings
# pybullet 3.2.7 (a ~100 MB binary wheel for CPython 3.11 on Linux, no build step) and numpy
# from the package index. Prints the venv's python on its last line.
#
#   scripts/setup-pybullet.sh            # into .venv-pybullet at the repository's root
#   scripts/setup-pybullet.sh DIR        # into DIR
#
# Then: cargo run --release -- learn --env-cmd "$(scripts/setup-pybullet.sh | tail -1) -m vispred_pybullet.cover"
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
venv="${1:-$root/.venv-pybullet}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv" >&2
fi
# A copy of the package directory, so pip's build leaves nothing in the repository.
build="$(mktemp -d)"
trap 'rm -rf "$build"' EXIT
cp -r "$root/python/." "$build/"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "$build[pybullet]" >&2
"$venv/bin/python" -c "import pybullet, vispred_pybullet.cover" 2>/dev/null \
  || { echo "setup-pybullet: the install in $venv does not import" >&2; exit 1; }
echo "$venv/bin/python"
