#!/usr/bin/env bash
# One-command set-up of lowlight_mm and its OpenMMLab stack (what `make setup` runs).
#
#   PYTHON=/path/to/python   install into that interpreter's environment instead of ./.venv
#   LOWLIGHT_MM_WHEELHOUSE=D take mmcv / xtcocotools wheels from directory D (else build them)
#   FORCE_CUDA=1             build mmcv's CUDA ops too (only where nvcc and a GPU exist)
#   LOWLIGHT_MM_LOCK=F       the lock file (default requirements/constraints.txt); empty:
#                            install unpinned (the requirements' ranges only)
#
#   tools/setup_env.sh --lock   (make lock) rewrite the lock from the environment
#
# Every pip install takes the lock as a constraints file (-c), so that an
# install resolves to the versions it names: every package pip resolves for
# requirements/*.txt, pinned with ==. `--lock` installs whatever requirement is
# missing (unpinned), then writes the ==-pins of the environment's packages
# that those requirements reach (pip and lowlight_mm itself left out); to move
# a package, `pip install -U NAME` in the environment (or edit its requirement)
# and run `make lock`, then `make setup`.
#
# Idempotent: a stamp records the inputs of the last successful run; when they
# are unchanged, the environment still imports and agrees with the lock, the
# run ends in seconds.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
log() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] ERROR: %s\n' "$*" >&2; exit 1; }
# Temporary files and folders, removed on any exit (set -e included). One EXIT
# trap for all of them: a second `trap ... EXIT` would replace the first.
TMPS=()
trap 'rm -rf -- ${TMPS[@]+"${TMPS[@]}"}' EXIT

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
LOCK=${LOWLIGHT_MM_LOCK-requirements/constraints.txt}
if [ -n "$LOCK" ]; then
  [ -f "$LOCK" ] || [ "${1:-}" = --lock ] || die "no lock file $LOCK (LOWLIGHT_MM_LOCK= installs unpinned)"
  CONSTRAINTS=(-c "$LOCK")
else
  CONSTRAINTS=()
fi
# pip with the lock as its constraints
PIPC() { "${PIP[@]}" "$1" "${CONSTRAINTS[@]}" "${@:2}"; }
PREFIX=$("$PY" -c 'import sys; print(sys.prefix)')
STAMP=$PREFIX/.lowlight_mm_setup_stamp
WHEELHOUSE=${LOWLIGHT_MM_WHEELHOUSE:-}
if [ -n "$WHEELHOUSE" ] && [ ! -d "$WHEELHOUSE" ]; then
  log "LOWLIGHT_MM_WHEELHOUSE=$WHEELHOUSE is not a directory; building from source"
  WHEELHOUSE=
fi

# The requirements the lock covers, besides requirements/*.txt: what this script
# installs by name (the build needs and setuptools).
RUNTIME_SETUPTOOLS="setuptools>=77.0.3,<81"
BOOTSTRAP=(wheel "cython>=0.29" "numpy>=1.24")
# Installed --no-deps (mminstall.txt says why): their declared requirements are
# not followed into the lock.
NO_DEPS="mmengine mmcv xtcocotools mmdet mmpose mmaction2"

# lock_tool check: print each locked package the environment lacks or has at
# another version (exit 1 if any). lock_tool write: rewrite the lock from the
# environment (the closure of the requirements over the installed metadata).
lock_tool() {
  "$PY" - "$1" "$LOCK" "$NO_DEPS" "$RUNTIME_SETUPTOOLS" "${BOOTSTRAP[@]}" <<'PYEOF'
import glob, os, platform, sys
from importlib import metadata
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name as canon
from packaging.version import Version

mode, lock, no_deps, extra_roots = sys.argv[1], sys.argv[2], set(sys.argv[3].split()), sys.argv[4:]
dists = {}
for d in metadata.distributions():
    dists.setdefault(canon(d.metadata['Name']), d)

def lock_pins(path):
    pins = {}
    for ln in open(path):
        ln = ln.split('#')[0].strip()
        if ln:
            name, ver = ln.split('==')
            pins[canon(name)] = (name.strip(), ver.strip())
    return pins

if mode == 'check':
    bad = []
    for key, (name, ver) in lock_pins(lock).items():
        d = dists.get(key)
        if d is None:
            bad.append(f'{name}=={ver} is not installed')
        elif Version(d.version) != Version(ver):
            bad.append(f'{name}=={ver} is installed at {d.version}')
    for b in bad:
        print('  ' + b)
    sys.exit(1 if bad else 0)

roots = [Requirement(r) for r in extra_roots]
for path in sorted(glob.glob('requirements/*.txt')):
    if os.path.abspath(path) == os.path.abspath(lock):
        continue
    for ln in open(path):
        ln = ln.split('#')[0].strip()
        if ln and not ln.startswith('-'):
            roots.append(Requirement(ln))
seen, missing, stack = {}, [], [(r, 'requirements') for r in roots]
while stack:
    req, parent = stack.pop()
    key = canon(req.name)
    d = dists.get(key)
    if d is None:
        missing.append(f'{req} (for {parent})')
        continue
    if key in seen and not req.extras - seen[key]:
        continue
    seen[key] = seen.get(key, set()) | set(req.extras)
    if key in no_deps:
        continue
    envs = [{'extra': e} for e in seen[key]] + [{'extra': ''}]
    for spec in d.requires or []:
        r = Requirement(spec)
        if r.marker is None or any(r.marker.evaluate(e) for e in envs):
            stack.append((r, key))
if missing:
    sys.exit('[setup] ERROR: not installed, so not lockable: ' + '; '.join(sorted(set(missing))))
seen.pop('pip', None)  # the installer: it comes with the environment
seen.pop('lowlight-mm', None)
lines = sorted((dists[k].metadata['Name'], str(Version(dists[k].version))) for k in seen)
lines.sort(key=lambda nv: nv[0].lower())
head = f"""\
# The pinned environment of `make setup`: every package that pip resolves for
# requirements/*.txt (and tools/setup_env.sh's build needs), ==-pinned, taken from
# a set-up environment by `make lock` (tools/setup_env.sh --lock); do not edit by
# hand. Every pip install of setup_env.sh takes it with -c. Written on
# CPython {platform.python_version()}, {platform.system()} {platform.machine()}: markers elsewhere may ask for
# packages this file does not pin.
"""
with open(lock + '.tmp', 'w') as f:
    f.write(head + ''.join(f'{n}=={v}\n' for n, v in lines))
os.replace(lock + '.tmp', lock)
print(f'[setup] wrote {len(lines)} pins to {lock}')
PYEOF
}

inputs_hash() {
  { cat requirements/*.txt setup.py tools/setup_env.sh; echo "lock=$LOCK";
    [ ! -f "${LOCK:-/nonexistent}" ] || cat "$LOCK"; } | sha256sum | cut -c1-16
}
HASH=$(inputs_hash)
# The peers the tests compare against (requirements/tests.txt): without them those
# tests would skip, and tests/conftest.py fails a run with a skip that is not the GPU one.
TEST_PEERS='import skimage.filters, sklearn.mixture, statsmodels.stats.contingency_tables, rosbags, onnxruntime, cyclonedds.domain, mcap_ros2, orjson'

if [ "${1:-}" = --lock ]; then
  [ -n "$LOCK" ] || die "--lock needs LOWLIGHT_MM_LOCK to name a file"
  "$PY" -c 'import torch, mmcv, mmpose, mmaction, lowlight_mm' 2>/dev/null \
    || die "lock a set-up environment: run make setup first"
  log "installing the requirements that $PY lacks (unpinned: satisfied ones stay)"
  "${PIP[@]}" install -q "$RUNTIME_SETUPTOOLS" "${BOOTSTRAP[@]}" -r requirements/runtime.txt \
    -r requirements/optional.txt -r requirements/tests.txt -r requirements/bench.txt
  old=$(mktemp); TMPS+=("$old")
  cp "$LOCK" "$old" 2>/dev/null || : > "$old"
  lock_tool write
  changed=$(diff <(grep -v '^#' "$old") <(grep -v '^#' "$LOCK") | grep '^[<>]' || true)
  if [ -n "$changed" ]; then log "pins changed (< old, > new):"; echo "$changed"; else log "no pin changed"; fi
  rm -f "$old"
  log "now run make setup (it installs from the new lock)"
  exit 0
fi
[ -z "${1:-}" ] || die "unknown argument $1 (only --lock)"

if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$HASH" ] && "$PY" tools/check_env.py --quiet \
    && "$PY" -c "$TEST_PEERS" >/dev/null 2>&1 \
    && { [ -z "$LOCK" ] || lock_tool check >/dev/null; }; then
  log "already set up ($PY); nothing to do"
  exit 0
fi

has() { "$PY" -c "$1" >/dev/null 2>&1; }

# RUNTIME_SETUPTOOLS (above): torch >= 2.10 requires setuptools >= 77.0.3;
# mmengine's package lookup (used by the 'mmpose::' config prefix) imports
# pkg_resources, which setuptools 81 dropped.
# mmcv 2.1.0's setup.py needs an older setuptools to build (see the mmcv step).
BUILD_SETUPTOOLS="setuptools<70"

log "bootstrap: wheel, cython, numpy (build needs of mmcv and xtcocotools)"
PIPC install -q "${BOOTSTRAP[@]}"

# torch + torchvision: pip on this project's machines takes 2.14.1 / 0.29.1 from
# their disk (pip.conf's find-links). In .venv they are installed as requirements/
# torch.txt and the lock pin them (a no-op when they already are); in a PYTHON=
# environment a working torch is kept.
if [ -n "${PYTHON:-}" ] && has 'import torch, torchvision'; then
  log "keeping the installed torch $("$PY" -c 'import torch; print(torch.__version__)')"
else
  log "torch + torchvision (requirements/torch.txt)"
  PIPC install -q -r requirements/torch.txt
fi

log "runtime, optional back-end, test and benchmark requirements (tests.txt has the peers the tests compare against)"
PIPC install -q "$RUNTIME_SETUPTOOLS" -r requirements/runtime.txt -r requirements/optional.txt \
  -r requirements/tests.txt -r requirements/bench.txt

log "mmengine (no deps: it would pull opencv-python)"
PIPC install -q --no-deps "$(grep -E '^mmengine==' requirements/mminstall.txt)"

MMCV_REQ=$(grep -E '^mmcv==' requirements/mminstall.txt)
MMCV_VER=${MMCV_REQ#mmcv==}
if has "import mmcv, mmcv.ops; assert mmcv.__version__ == '$MMCV_VER'"; then
  log "mmcv $MMCV_VER with ops already installed"
elif [ -n "$WHEELHOUSE" ] && ls "$WHEELHOUSE"/mmcv-"$MMCV_VER"-*.whl >/dev/null 2>&1; then
  log "mmcv $MMCV_VER from wheelhouse $WHEELHOUSE"
  PIPC install -q --no-deps --no-index --find-links "$WHEELHOUSE" "$MMCV_REQ"
else
  log "building mmcv $MMCV_VER with ops from the sdist (28 CPU-minutes measured; docs/benchmarks.md)"
  # Not with the lock: it pins the runtime setuptools, which is put back below.
  "${PIP[@]}" install -q "$BUILD_SETUPTOOLS"
  BUILD=$(mktemp -d); TMPS+=("$BUILD")
  "${PIP[@]}" download -q --no-deps --no-binary :all: -d "$BUILD" "$MMCV_REQ"
  tar -xzf "$BUILD"/mmcv-"$MMCV_VER".tar.gz -C "$BUILD"
  # mmcv 2.1.0 passes -std=c++17 for torch > 1.12; torch >= 2.10's ATen headers need C++20.
  sed -i "s/'-std=c++17'/'-std=c++20'/g" "$BUILD"/mmcv-"$MMCV_VER"/setup.py
  grep -q "c++20" "$BUILD"/mmcv-"$MMCV_VER"/setup.py || die "could not patch mmcv's C++ standard flag"
  # A local directory cannot be constrained (pip refuses -c here); $MMCV_REQ fixed it.
  MMCV_WITH_OPS=1 FORCE_CUDA=${FORCE_CUDA:-0} MAX_JOBS=${MAX_JOBS:-$(nproc)} \
    "${PIP[@]}" install -q --no-deps --no-build-isolation "$BUILD"/mmcv-"$MMCV_VER"
fi

XTC_REQ=$(grep -E '^xtcocotools==' requirements/mminstall.txt)
XTC_VER=${XTC_REQ#xtcocotools==}
if has "import xtcocotools.coco, importlib.metadata as m; assert m.version('xtcocotools') == '$XTC_VER'"; then
  log "xtcocotools $XTC_VER already installed"
elif [ -n "$WHEELHOUSE" ] && ls "$WHEELHOUSE"/xtcocotools-"$XTC_VER"-*.whl >/dev/null 2>&1; then
  log "xtcocotools $XTC_VER from wheelhouse"
  PIPC install -q --no-deps --no-index --find-links "$WHEELHOUSE" "$XTC_REQ"
else
  # PyPI's wheel is built against numpy 1 ('numpy.dtype size changed' on numpy 2).
  log "building xtcocotools $XTC_VER against the installed numpy"
  PIPC install -q --no-deps --no-binary xtcocotools --no-build-isolation "$XTC_REQ"
fi
# Undo the build-time setuptools pin, if a source build needed it.
PIPC install -q "$RUNTIME_SETUPTOOLS"

log "mmdet, mmpose, mmaction2 (no deps: chumpy, opencv-python, decord)"
PIPC install -q --no-deps $(grep -E '^(mmdet|mmpose|mmaction2)==' requirements/mminstall.txt)

# Some earlier install may have brought a second cv2 distribution; keep only the headless one.
for dist in opencv-python opencv-contrib-python; do
  if "${PIP[@]}" show -q "$dist" >/dev/null 2>&1; then
    log "removing $dist (two cv2 distributions would overwrite each other)"
    "${PIP[@]}" uninstall -q -y "$dist"
    PIPC install -q --force-reinstall --no-deps opencv-python-headless
  fi
done

log "lowlight_mm (editable)"
"${PIP[@]}" install -q --no-deps --no-build-isolation -e .

"$PY" tools/check_env.py
"$PY" -c "$TEST_PEERS" || die "the test peers (requirements/tests.txt) do not import"
if [ -n "$LOCK" ] && ! lock_tool check; then
  if [ -n "${PYTHON:-}" ]; then
    log "WARNING: $PY differs from $LOCK where shown above (a kept torch brings its own)"
  else
    die "the environment differs from $LOCK where shown above"
  fi
fi
echo "$HASH" > "$STAMP"
log "done: $PY"
