#!/usr/bin/env bash
# Install what orbitnet needs on a Debian machine: the renderer's system libraries (apt, only the
# missing ones) and a virtual environment with torch (pinned) and the package itself.
# Idempotent: a second run only checks. Usage: scripts/bootstrap.sh [VENV_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${1:-.venv}
PYTHON=${PYTHON:-python3}

APT_PACKAGES=(build-essential pkg-config libegl-dev libgl-dev libosmesa6-dev libegl-mesa0
              libgl1-mesa-dri libassimp-dev libglm-dev libopenimageio-dev libmeshoptimizer-dev libstb-dev)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ! "$PYTHON" -c "import venv, ensurepip" >/dev/null 2>&1; then
  missing+=(python3-venv python3-dev)
fi
if [ ${#missing[@]} -gt 0 ]; then
  echo "bootstrap: installing system packages: ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "bootstrap: creating $VENV"
  "$PYTHON" -m venv "$VENV"
fi
PIP=("$VENV/bin/python" -m pip install -q --disable-pip-version-check)
# torch first and pinned (the version the tests run with). Where it comes from is pip's
# configuration: this project's machines carry a CPU wheel (find-links); elsewhere PyPI's Linux
# wheel brings CUDA libraries of several GB, and TORCH_INDEX_URL (for example
# https://download.pytorch.org/whl/cpu) names the index to take it from instead.
"$VENV/bin/python" -c "import torch" >/dev/null 2>&1 || \
  "${PIP[@]}" ${TORCH_INDEX_URL:+--index-url "$TORCH_INDEX_URL"} "torch==2.13.0"
"${PIP[@]}" "scikit-build-core>=0.8" "pybind11>=2.11" cmake ninja
echo "bootstrap: building and installing orbitnet into $VENV"
"${PIP[@]}" --no-build-isolation -e ".[test]"
