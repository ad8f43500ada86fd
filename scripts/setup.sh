#!/usr/bin/env bash
# scripts/setup.sh [test] — set up prepass on this machine, from nothing:
#   1. a Python >= 3.11 virtual environment in .venv with prepass installed (editable;
#      with its test extras when called as `setup.sh test`);
#   2. a WebGPU adapter: if wgpu finds none, install Mesa's CPU rasterizer lavapipe
#      (Debian/Ubuntu package mesa-vulkan-drivers) when running as root, otherwise
#      print the exact command to run.
# Safe to run again: it only does what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

extras=""
[ "${1:-}" = "test" ] && extras="[test]"

py="${PYTHON:-}"
if [ -z "$py" ]; then
  for cand in python3.13 python3.12 python3.11 python3; do
    if command -v "$cand" >/dev/null 2>&1 && "$cand" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
      py="$cand"; break
    fi
  done
fi
if [ -z "$py" ]; then
  echo "setup: prepass needs Python >= 3.11 (set PYTHON=/path/to/python3.11 or install it)" >&2
  exit 1
fi

if [ ! -x .venv/bin/python ]; then
  if ! "$py" -m venv .venv 2>/dev/null; then
    rm -rf .venv
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
      apt-get update -qq && apt-get install -y -qq python3-venv >/dev/null
      "$py" -m venv .venv
    else
      echo "setup: '$py -m venv' failed; install venv support: sudo apt-get install -y python3-venv" >&2
      exit 1
    fi
  fi
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
.venv/bin/python -m pip install -q -e ".${extras}"

# the probe asks for any usable adapter ("auto", whatever PREPASS_ADAPTER says): exit 3 when
# there is none (lavapipe would help), 1 with the message for anything else
probe='
import sys
from prepass.errors import NoAdapterError
from prepass.gpu import get_gpu
try:
    print("setup: WebGPU adapter:", get_gpu("auto").describe())
except NoAdapterError as exc:
    print(f"setup: {exc}", file=sys.stderr)
    sys.exit(3)
'
rc=0
.venv/bin/python -c "$probe" || rc=$?  # (its message says why, on standard error)
if [ "$rc" != 0 ]; then
  if [ "$rc" = 3 ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "setup: installing Mesa's lavapipe (mesa-vulkan-drivers)"
    if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mesa-vulkan-drivers >/dev/null; }; then
      echo "setup: installing mesa-vulkan-drivers failed (apt-get's message above says why)" >&2
      exit 1
    fi
    if ! .venv/bin/python -c "$probe"; then
      echo "setup: lavapipe is installed but no adapter works (the message above says why)" >&2
      exit 1
    fi
  elif [ "$rc" != 3 ]; then
    exit 1
  else
    echo "setup: no WebGPU adapter found. Install Mesa's CPU rasterizer lavapipe with:" >&2
    echo "    sudo apt-get install -y mesa-vulkan-drivers" >&2
    exit 1
  fi
fi
