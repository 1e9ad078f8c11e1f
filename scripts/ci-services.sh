#!/usr/bin/env bash
# What the end-to-end tests that need outside programs use, installed from Debian's packages
# and started on this machine: a single-node Slurm cluster (the sweep's Slurm test) and
# Chromium (the report's model pages rendered headless). Prints the environment variables
# that make those tests required rather than skipped; `.ci/run` evaluates them. Needs root
# and apt; without them it prints nothing and the tests say they were skipped.
set -uo pipefail
cd "$(dirname "$0")/.."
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
