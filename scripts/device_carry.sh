#!/usr/bin/env bash
# Prepare, on this (networked, Debian 12 amd64) machine, what scripts/device_check.sh needs on the
# GPU machine, which has no network and another Python (docs/building.md, "On a GPU machine"):
#   build/device-carry/debs/   .debs unpacked there into a private prefix with dpkg -x (headers and
#                              libraries of assimp, GLM, meshoptimizer, stb, EGL/GL, pkg-config)
#   build/device-carry/gl/     the GL runtime the device README unpacks into / (libEGL, libOpenGL, ...)
#   build/device-carry/wheels/ pyrender and the pure-Python packages it needs that the image lacks
#   build/device-carry/shared/data/torcs-cars/  the TORCS test cars (../shared does not travel)
# then checks that the working tree plus this folder fit the 64 MiB the device takes, and prints
# the `carry` list to pass. build/ is git-ignored, so none of it is committed.
# Usage: scripts/device_carry.sh [--force]   (a second run reuses what is there)
set -euo pipefail
cd "$(dirname "$0")/.."
DEST=build/device-carry
LIMIT=$((64 * 1024 * 1024))
[ "${1:-}" = "--force" ] && rm -rf "$DEST"
mkdir -p "$DEST/debs" "$DEST/gl" "$DEST/wheels" "$DEST/shared/data"

# Headers and libraries the build links (prefix), then the GL runtime (the device README's list).
DEBS=(libassimp-dev libassimp5 libdraco7 libminizip1 libglm-dev libmeshoptimizer-dev libmeshoptimizer2d
      libstb-dev libegl-dev libgl-dev libglx-dev pkgconf pkgconf-bin libpkgconf3)
GL_DEBS=(libegl1 libglvnd0 libopengl0 libgl1 libglx0 libgles2)
download_debs() {  # FOLDER PACKAGE...
  local dir=$1
  shift
  local want=()
  for p in "$@"; do compgen -G "$dir/${p}_*.deb" >/dev/null || want+=("$p"); done
  [ ${#want[@]} -eq 0 ] || (cd "$dir" && apt-get download -q "${want[@]}")
}
download_debs "$DEST/debs" "${DEBS[@]}"
download_debs "$DEST/gl" "${GL_DEBS[@]}"
# libEGL.so (libegl-dev) links to libEGL.so.1: the prefix needs the runtime too.
cp -n "$DEST"/gl/libegl1_*.deb "$DEST"/gl/libglvnd0_*.deb "$DEST/debs/"

# pyrender 0.1.45 pins PyOpenGL 3.1.0, which PyPI has only as a source archive: 3.1.7 (a wheel)
# is installed with --no-deps instead. The image already holds numpy, scipy, Pillow, imageio,
# networkx and six (the device's KINDS.md); six comes along for machines without it (the dry run's).
WHEELS=(pyrender==0.1.45 PyOpenGL==3.1.7 pyglet==1.5.27 freetype-py==2.5.1 trimesh==5.2.5 six==1.17.0)
if ! compgen -G "$DEST/wheels/six-*.whl" >/dev/null; then
  PY=${PYTHON:-.venv/bin/python}
  [ -x "$PY" ] || PY=python3
  "$PY" -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
    --platform manylinux1_x86_64 -d "$DEST/wheels" "${WHEELS[@]}"
fi

SHARED=../shared/data/torcs-cars
[ -d "$SHARED" ] || { echo "device_carry: $SHARED is missing (the TORCS test cars)" >&2; exit 1; }
rm -rf "$DEST/shared/data/torcs-cars"
cp -r "$SHARED" "$DEST/shared/data/torcs-cars"

# What travels: tracked files, untracked files git does not ignore, and the carried folder.
tree_bytes=$(git ls-files -z --cached --others --exclude-standard | xargs -0 stat -c %s 2>/dev/null |
             awk '{s += $1} END {print s + 0}')
carry_bytes=$(du -sb "$DEST" | cut -f1)
total=$((tree_bytes + carry_bytes))
mib() { awk -v b="$1" 'BEGIN {printf "%.1f MiB", b / 1048576}'; }
echo "device_carry: working tree $(mib "$tree_bytes") + $DEST $(mib "$carry_bytes") = $(mib "$total")" \
     "of $(mib "$LIMIT")"
ls "$DEST/debs" "$DEST/gl" "$DEST/wheels" | sed 's/^/  /'
if [ "$total" -gt "$LIMIT" ]; then
  echo "device_carry: over the device's 64 MiB limit" >&2
  exit 1
fi
echo "carry: [\"$DEST\"]"
