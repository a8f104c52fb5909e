#!/usr/bin/env bash
# One-time set-up on a fresh Debian/Ubuntu machine with Python >= 3.11:
#  1. Debian packages for headless EGL rendering (Mesa llvmpipe) and libusb (which Open3D's
#     wheel links), installed when missing;
#  2. a virtual environment in $VENV (default .venv) with tubeaug and all its extras.
# Idempotent: reruns only what changed (pyproject.toml newer than the stamp).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}
EXTRAS=${EXTRAS:-all}

debs=(libegl1 libegl-mesa0 libgl1-mesa-dri libgl1 libusb-1.0-0)
missing=()
for d in "${debs[@]}"; do
  dpkg-query -W -f='${Status}' "$d" 2>/dev/null | grep -q "install ok installed" || missing+=("$d")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[setup] installing Debian packages: ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "[setup] creating virtual environment $VENV"
  "$PYTHON" -m venv "$VENV"
fi
stamp="$VENV/.tubeaug-installed-$EXTRAS"
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  echo "[setup] installing tubeaug[$EXTRAS] into $VENV (first time: a few minutes)"
  "$VENV/bin/python" -m pip install -q --upgrade pip
  "$VENV/bin/python" -m pip install -q -e ".[$EXTRAS]"
  # robomimic's own dataset loader and training entry point, for the export tests: its pinned
  # requirements (torchvision, egl_probe, ...) do not install beside this project's CPU torch
  # (torchvision's wheels need a CUDA torch), so it is installed without them, with the two
  # pure-Python ones its config and logging import (six, termcolor).
  "$VENV/bin/python" -m pip install -q --no-deps "robomimic==0.3.0" "termcolor>=2,<4" \
    "six>=1.16,<2"
  touch "$stamp"
fi
