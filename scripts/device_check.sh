#!/usr/bin/env bash
# One command for the GPU machine (docs/building.md, "On a GPU machine"): build orbitnet there
# without network from what scripts/device_carry.sh prepared (build/device-carry: .debs unpacked
# with dpkg -x into a private prefix, wheels for pyrender), run the GPU-relevant tests (EGL
# device platform, CUDA_VISIBLE_DEVICES mapping, a few training steps on CUDA with live
# rendering) and both benchmarks with short settings, within 4 minutes including the build.
# Figures and logs go to $OUT (the device tool brings that folder back; default build/device-out).
#
#   scripts/device_check.sh                 on the GPU machine (unpacks the GL runtime into /)
#   scripts/device_check.sh --cpu-dry-run   here: the same steps on a copy of the tree, with the
#                                           CPU and llvmpipe, the carried prefix instead of the
#                                           system's headers and libraries, nothing written to /
set -uo pipefail
MODE=gpu
[ "${1:-}" = "--cpu-dry-run" ] && MODE=cpu
# Each step's time limit is for the GPU machine's 16 cores; 2 busy cores with llvmpipe need more.
STEP_SCALE=1
[ "$MODE" = cpu ] && STEP_SCALE=${DEVICE_CHECK_STEP_SCALE:-5}
cd "$(dirname "$0")/.."
ROOT=$PWD
CARRY=$ROOT/build/device-carry
OUT=${OUT:-$ROOT/build/device-out}
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
BUDGET=${DEVICE_CHECK_BUDGET_S:-235}
START=$(date +%s)
SUMMARY=$OUT/summary.txt
LOG=$OUT/log.txt
: >"$SUMMARY"
: >"$LOG"
say() { echo "[device_check +$(($(date +%s) - START))s] $*" | tee -a "$SUMMARY"; }
left() { echo $((BUDGET - ($(date +%s) - START))); }
# step NAME MAX_SECONDS COMMAND...: run with a timeout within what is left; log everything.
FAILED=()
step() {
  local name=$1 max=$2
  shift 2
  local t
  max=$((max * STEP_SCALE))
  t=$(left)
  [ "$t" -gt "$max" ] && t=$max
  if [ "$t" -le 5 ]; then
    say "SKIP $name: out of time"
    FAILED+=("$name(no time)")
    return 1
  fi
  echo "=== $name (limit ${t}s): $*" >>"$LOG"
  local s rc
  s=$(date +%s)
  timeout --kill-after=5 "$t" "$@" >>"$LOG" 2>&1
  rc=$?
  say "$( [ $rc -eq 0 ] && echo ok || echo "FAIL rc=$rc") $name ($(($(date +%s) - s))s)"
  [ $rc -eq 0 ] || FAILED+=("$name")
  return $rc
}
[ -d "$CARRY/debs" ] || { say "no $CARRY: run scripts/device_carry.sh first and carry build/device-carry"; exit 2; }

if [ "$MODE" = cpu ] && [ "${DEVICE_CHECK_IN_COPY:-}" != 1 ]; then
  # The device runs in a copy of the tree: do the same here, in a scratch copy.
  COPY=$(mktemp -d /tmp/orbitnet-device-dry.XXXXXX)
  git ls-files -z --cached --others --exclude-standard | tar -c --null -T - | tar -x -C "$COPY"
  mkdir -p "$COPY/build" && cp -r "$CARRY" "$COPY/build/device-carry"
  say "cpu dry run in $COPY"
  DEVICE_CHECK_IN_COPY=1 OUT=$OUT DEVICE_CHECK_START=$START "$COPY/scripts/device_check.sh" --cpu-dry-run
  exit $?
fi
START=${DEVICE_CHECK_START:-$START}

# --- the machine -------------------------------------------------------------------------------
say "mode $MODE, $(nproc) cores, $(uname -m), tree $ROOT"
if [ "$MODE" = gpu ]; then
  nvidia-smi -L 2>&1 | tee -a "$SUMMARY"
  # The GL runtime, unpacked into / as the device README says (libEGL/libGLdispatch/libOpenGL).
  for f in "$CARRY"/gl/*.deb; do dpkg -x "$f" /; done
  ldconfig
  [ -f /usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json ] &&
    export __EGL_VENDOR_LIBRARY_FILENAMES=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
  PY=${PYTHON:-python3}
else
  # A Python with this machine's packages but not the editable install of /work/main (whose
  # import hook would take `orbitnet` from there): a bare venv that sees .venv's site-packages.
  SRC_VENV=${SRC_VENV:-/work/main/.venv}
  DRY=$(mktemp -d /tmp/orbitnet-dry-venv.XXXXXX)
  "$SRC_VENV/bin/python" -m venv --without-pip "$DRY"
  "$SRC_VENV/bin/python" -c "import site; print(site.getsitepackages()[0])" \
    >"$("$DRY/bin/python" -c "import site; print(site.getsitepackages()[0])")/orbit-dry.pth"
  PY=$DRY/bin/python
  export PATH=$SRC_VENV/bin:$PATH  # cmake, ninja
fi
"$PY" -c "import sys, torch; print('python', sys.version.split()[0], 'torch', torch.__version__, 'cuda', torch.cuda.is_available())" 2>&1 | tee -a "$SUMMARY"

# --- the prefix: .debs unpacked, no apt ----------------------------------------------------------
P=/tmp/orbitnet-prefix
rm -rf "$P" && mkdir -p "$P"
for f in "$CARRY"/debs/*.deb; do dpkg -x "$f" "$P"; done
LIB=$P/usr/lib/x86_64-linux-gnu
export LD_LIBRARY_PATH=$LIB${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
export PKG_CONFIG_LIBDIR=$LIB/pkgconfig:$P/usr/share/pkgconfig PKG_CONFIG_SYSROOT_DIR=$P
PKG_CONFIG=$(command -v pkg-config || echo "$P/usr/bin/pkgconf")
# assimp's own CMake files name the system's zlib, draco and minizip development files: a small
# config of our own points at the carried library instead.
mkdir -p "$P/cmake/assimp"
cat >"$P/cmake/assimp/assimpConfig.cmake" <<EOF
add_library(assimp::assimp SHARED IMPORTED)
set_target_properties(assimp::assimp PROPERTIES IMPORTED_LOCATION "$LIB/libassimp.so.5"
                      INTERFACE_INCLUDE_DIRECTORIES "$P/usr/include")
set(assimp_VERSION 5.2.5)
EOF
say "prefix $P: $(ls "$CARRY"/debs | wc -l) debs"

# --- build (no OpenImageIO, no OSMesa) -----------------------------------------------------------
B=$ROOT/build/device
PYBIND=$("$PY" -m pybind11 --cmakedir)
step configure 60 cmake -S "$ROOT" -B "$B" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DORBIT_BUILD_PYTHON=ON -DORBIT_BUILD_TESTS=ON -DORBIT_WITH_OIIO=OFF -DORBIT_WITH_OSMESA=OFF \
  -DPython_EXECUTABLE="$("$PY" -c 'import sys; print(sys.executable)')" -Dpybind11_DIR="$PYBIND" \
  -DPKG_CONFIG_EXECUTABLE="$PKG_CONFIG" -Dassimp_DIR="$P/cmake/assimp" -Dglm_DIR="$P/usr/share/cmake/glm" \
  -Dmeshoptimizer_DIR="$LIB/cmake/meshoptimizer" -DSTB_INCLUDE_DIR="$P/usr/include" \
  -DGLCOREARB_INCLUDE_DIR="$P/usr/include" -DCMAKE_BUILD_RPATH="$LIB" \
  -DCMAKE_EXE_LINKER_FLAGS="-Wl,-rpath-link,$LIB" -DCMAKE_SHARED_LINKER_FLAGS="-Wl,-rpath-link,$LIB" \
  -DCMAKE_MODULE_LINKER_FLAGS="-Wl,-rpath-link,$LIB" || { say "configure failed"; tail -40 "$LOG"; exit 1; }
grep -E "^(assimp_DIR|glm_DIR|meshoptimizer_DIR|STB_INCLUDE_DIR|GLCOREARB_INCLUDE_DIR|pkgcfg_lib_EGL_EGL)" \
  "$B/CMakeCache.txt" | tee -a "$SUMMARY"
step build 150 cmake --build "$B" -j "$(nproc)" || { say "build failed"; tail -40 "$LOG"; exit 1; }
# The module and its helpers into the tree's package folder (this is a copy of the tree).
cp "$B"/_render*.so "$ROOT/orbitnet/"
mkdir -p "$ROOT/orbitnet/bin" && cp "$B/orbit_import" "$B/render_orbits" "$ROOT/orbitnet/bin/"
say "ldd _render: $(ldd "$B"/_render*.so | wc -l) lines; $(ldd "$B"/_render*.so | grep -c "$P") from the prefix"
export PYTHONPATH=$ROOT${PYTHONPATH:+:$PYTHONPATH}
# ../shared does not travel: the carried copy of the test cars stands in for it.
[ -e "$ROOT/../shared" ] || ln -s "$CARRY/shared" "$ROOT/../shared"

# pyrender (the render benchmark's baseline) from the carried wheels, without network.
SITE=/tmp/orbitnet-site
step wheels 60 "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
  --target "$SITE" "$CARRY"/wheels/*.whl && export PYTHONPATH=$PYTHONPATH:$SITE

# --- tests ---------------------------------------------------------------------------------------
"$PY" -c "from orbitnet.render import Renderer, list_egl_devices; print('EGL devices', list_egl_devices()); print(Renderer(size=16).info())" 2>&1 | tee -a "$SUMMARY"
step ctest 60 ctest --test-dir "$B" --output-on-failure
step pytest-gpu 90 "$PY" -m pytest -q -p no:cacheprovider tests/render/test_gpu_device.py tests/render/test_render.py \
  -k "gpu or egl or hardware or device or cuda or shapes_dtypes"
DEV=cuda
[ "$MODE" = cpu ] && DEV=cpu
RUN=/tmp/orbitnet-device-run
rm -rf "$RUN"
step "train-$DEV-live" 90 "$PY" -c "import sys; from orbitnet.cli import main; sys.exit(main(sys.argv[1:]))" train \
  --device "$DEV" --live-render --workers 1 --steps 4 --batch-size 4 --preset cpu --no-val --log-every 1 \
  --checkpoint-every 1000 --no-tensorboard --no-plots --no-progress --split none --out "$RUN" &&
  cp "$RUN/metrics.csv" "$OUT/train_metrics.csv"

# --- benchmarks (short settings) -----------------------------------------------------------------
step render_bench 90 "$PY" benchmarks/render_bench.py --quick --json "$OUT/render_bench.json"
step train_bench 90 "$PY" benchmarks/train_bench.py --steps 3 --warmup 1 --json "$OUT/train_bench.json"
grep -E "views/s|samples/s|^ +ratio|^\| " "$LOG" | grep -v "^\[" >>"$SUMMARY"

if [ ${#FAILED[@]} -eq 0 ]; then
  say "all steps passed in $(($(date +%s) - START))s"
else
  say "failed: ${FAILED[*]}"
  exit 1
fi
