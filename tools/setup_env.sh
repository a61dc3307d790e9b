#!/usr/bin/env bash
# One-command set-up of lowlight_mm and its OpenMMLab stack (what `make setup` runs).
#
#   PYTHON=/path/to/python   install into that interpreter's environment instead of ./.venv
#   LOWLIGHT_MM_WHEELHOUSE=D take mmcv / xtcocotools wheels from directory D (else build them)
#   FORCE_CUDA=1             build mmcv's CUDA ops too (only where nvcc and a GPU exist)
#
# Idempotent: a stamp records the inputs of the last successful run; when they
# are unchanged and the environment still imports, the run ends in seconds.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
log() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] ERROR: %s\n' "$*" >&2; exit 1; }

if [ -n "${PYTHON:-}" ]; then
  PY=$PYTHON
  command -v "$PY" >/dev/null || die "PYTHON=$PY is not an executable"
else
  if [ ! -x .venv/bin/python ]; then
    log "creating .venv"
    python3 -m venv .venv
  fi
  PY=$ROOT/.venv/bin/python
fi
PIP=("$PY" -m pip --disable-pip-version-check)
PREFIX=$("$PY" -c 'import sys; print(sys.prefix)')
STAMP=$PREFIX/.lowlight_mm_setup_stamp
WHEELHOUSE=${LOWLIGHT_MM_WHEELHOUSE:-}
if [ -n "$WHEELHOUSE" ] && [ ! -d "$WHEELHOUSE" ]; then
  log "LOWLIGHT_MM_WHEELHOUSE=$WHEELHOUSE is not a directory; building from source"
  WHEELHOUSE=
fi

inputs_hash() {
  cat requirements/*.txt setup.py tools/setup_env.sh | sha256sum | cut -c1-16
}
HASH=$(inputs_hash)
# The peers the tests compare against (requirements/tests.txt): without them those
# tests would skip, and tests/conftest.py fails a run with a skip that is not the GPU one.
TEST_PEERS='import skimage.filters, sklearn.mixture, statsmodels.stats.contingency_tables, rosbags, onnxruntime, cyclonedds.domain, mcap_ros2, orjson'
if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$HASH" ] && "$PY" tools/check_env.py --quiet \
    && "$PY" -c "$TEST_PEERS" >/dev/null 2>&1; then
  log "already set up ($PY); nothing to do"
  exit 0
fi

has() { "$PY" -c "$1" >/dev/null 2>&1; }

# torch >= 2.10 requires setuptools >= 77.0.3; mmengine's package lookup (used by
# the 'mmpose::' config prefix) imports pkg_resources, which setuptools 81 dropped.
RUNTIME_SETUPTOOLS="setuptools>=77.0.3,<81"
# mmcv 2.1.0's setup.py needs an older setuptools to build (see the mmcv step).
BUILD_SETUPTOOLS="setuptools<70"

log "bootstrap: wheel, cython, numpy (build needs of mmcv and xtcocotools)"
"${PIP[@]}" install -q wheel "cython>=0.29" "numpy>=1.24"

if has 'import torch, torchvision'; then
  log "keeping the installed torch $("$PY" -c 'import torch; print(torch.__version__)')"
else
  log "installing torch + torchvision (requirements/torch.txt)"
  "${PIP[@]}" install -q -r requirements/torch.txt
fi

log "runtime, optional back-end and test requirements (tests.txt has the peers the tests compare against)"
"${PIP[@]}" install -q "$RUNTIME_SETUPTOOLS" -r requirements/runtime.txt -r requirements/optional.txt -r requirements/tests.txt

log "mmengine (no deps: it would pull opencv-python)"
"${PIP[@]}" install -q --no-deps "$(grep -E '^mmengine==' requirements/mminstall.txt)"

MMCV_REQ=$(grep -E '^mmcv==' requirements/mminstall.txt)
MMCV_VER=${MMCV_REQ#mmcv==}
if has "import mmcv, mmcv.ops; assert mmcv.__version__ == '$MMCV_VER'"; then
  log "mmcv $MMCV_VER with ops already installed"
elif [ -n "$WHEELHOUSE" ] && ls "$WHEELHOUSE"/mmcv-"$MMCV_VER"-*.whl >/dev/null 2>&1; then
  log "mmcv $MMCV_VER from wheelhouse $WHEELHOUSE"
  "${PIP[@]}" install -q --no-deps --no-index --find-links "$WHEELHOUSE" "$MMCV_REQ"
else
  log "building mmcv $MMCV_VER with ops from the sdist (28 CPU-minutes measured; docs/benchmarks.md)"
  "${PIP[@]}" install -q "$BUILD_SETUPTOOLS"
  BUILD=$(mktemp -d)
  trap 'rm -rf "$BUILD"' EXIT
  "${PIP[@]}" download -q --no-deps --no-binary :all: -d "$BUILD" "$MMCV_REQ"
  tar -xzf "$BUILD"/mmcv-"$MMCV_VER".tar.gz -C "$BUILD"
  # mmcv 2.1.0 passes -std=c++17 for torch > 1.12; torch >= 2.10's ATen headers need C++20.
  sed -i "s/'-std=c++17'/'-std=c++20'/g" "$BUILD"/mmcv-"$MMCV_VER"/setup.py
  grep -q "c++20" "$BUILD"/mmcv-"$MMCV_VER"/setup.py || die "could not patch mmcv's C++ standard flag"
  MMCV_WITH_OPS=1 FORCE_CUDA=${FORCE_CUDA:-0} MAX_JOBS=${MAX_JOBS:-$(nproc)} \
    "${PIP[@]}" install -q --no-deps --no-build-isolation "$BUILD"/mmcv-"$MMCV_VER"
fi

XTC_REQ=$(grep -E '^xtcocotools==' requirements/mminstall.txt)
XTC_VER=${XTC_REQ#xtcocotools==}
if has "import xtcocotools.coco, importlib.metadata as m; assert m.version('xtcocotools') == '$XTC_VER'"; then
  log "xtcocotools $XTC_VER already installed"
elif [ -n "$WHEELHOUSE" ] && ls "$WHEELHOUSE"/xtcocotools-"$XTC_VER"-*.whl >/dev/null 2>&1; then
  log "xtcocotools $XTC_VER from wheelhouse"
  "${PIP[@]}" install -q --no-deps --no-index --find-links "$WHEELHOUSE" "$XTC_REQ"
else
  # PyPI's wheel is built against numpy 1 ('numpy.dtype size changed' on numpy 2).
  log "building xtcocotools $XTC_VER against the installed numpy"
  "${PIP[@]}" install -q --no-deps --no-binary xtcocotools --no-build-isolation "$XTC_REQ"
fi
# Undo the build-time setuptools pin, if a source build needed it.
"${PIP[@]}" install -q "$RUNTIME_SETUPTOOLS"

log "mmdet, mmpose, mmaction2 (no deps: chumpy, opencv-python, decord)"
"${PIP[@]}" install -q --no-deps $(grep -E '^(mmdet|mmpose|mmaction2)==' requirements/mminstall.txt)

# Some earlier install may have brought a second cv2 distribution; keep only the headless one.
for dist in opencv-python opencv-contrib-python; do
  if "${PIP[@]}" show -q "$dist" >/dev/null 2>&1; then
    log "removing $dist (two cv2 distributions would overwrite each other)"
    "${PIP[@]}" uninstall -q -y "$dist"
    "${PIP[@]}" install -q --force-reinstall --no-deps opencv-python-headless
  fi
done

log "lowlight_mm (editable)"
"${PIP[@]}" install -q --no-deps --no-build-isolation -e .

"$PY" tools/check_env.py
"$PY" -c "$TEST_PEERS" || die "the test peers (requirements/tests.txt) do not import"
echo "$HASH" > "$STAMP"
log "done: $PY"
