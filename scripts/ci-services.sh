#!/usr/bin/env bash
# What the end-to-end tests that need outside programs use: PyBullet in a virtual environment
# (the physics worlds), and, installed from Debian's packages and started on this machine, a
# single-node Slurm cluster (the sweep's Slurm test) and Chromium (the report's model pages
# rendered headless). Prints the environment variables that make those tests required rather
# than skipped; `.ci/run` evaluates them. Slurm and Chromium need root and apt; without them
# those tests say they were skipped. PyBullet needs the package index, and is always required.
set -uo pipefail
cd "$(dirname "$0")/.."
# PyBullet, for the physics worlds' tests (python/vispred_pybullet): a virtual environment
# outside the repository, from the package index (scripts/setup-pybullet.sh); no root needed.
# On CI those tests are required: an install that fails makes them fail, not skip.
venv="${XDG_CACHE_HOME:-$HOME/.cache}/vispred/pybullet-venv"
echo "export VISPRED_REQUIRE_PYBULLET=1"
if py="$(scripts/setup-pybullet.sh "$venv" | tail -1)" && [ -x "$py" ]; then
  printf 'export VISPRED_PYBULLET_PYTHON=%q\n' "$py"
else
  echo "ci-services: PyBullet could not be installed into $venv (see above); its tests will fail" >&2
fi
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
  echo "ci-services: not root with apt-get; the Slurm and browser tests will be skipped" >&2
  exit 0
fi
need=()
command -v slurmctld >/dev/null || need+=(slurm-wlm)
command -v munged >/dev/null || need+=(munge)
command -v chromium >/dev/null || need+=(chromium)
if [ ${#need[@]} -gt 0 ]; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y -qq "${need[@]}" >/dev/null 2>&1 || { apt-get update -qq >/dev/null && apt-get install -y -qq "${need[@]}" >/dev/null; }
fi
if scripts/slurm-single-node.sh >&2; then echo "export VISPRED_REQUIRE_SLURM=1"; fi
if command -v chromium >/dev/null; then echo "export VISPRED_REQUIRE_BROWSER=1"; fi
