#!/usr/bin/env bash
# Installs everything gwtool needs on a fresh Debian machine: Eigen (C++ core), chromium
# (browser tests of the demo recorder), torch 2.13.0 CPU explicitly, then the package itself.
set -euo pipefail
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
need=""
dpkg -s libeigen3-dev >/dev/null 2>&1 || need="$need libeigen3-dev"
if [ "${GWTOOL_NO_BROWSER:-0}" != "1" ]; then
  command -v chromium >/dev/null 2>&1 || need="$need chromium"
  command -v chromedriver >/dev/null 2>&1 || need="$need chromium-driver"
fi
if [ -n "$need" ]; then
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $need >/dev/null
fi
python3 -m pip install -q --upgrade pip >/dev/null 2>&1 || true
python3 -c "import torch" 2>/dev/null || python3 -m pip install -q torch==2.13.0
python3 -m pip install -q scikit-build-core pybind11 ninja cmake
python3 -m pip install -q --no-build-isolation ".[test]"
