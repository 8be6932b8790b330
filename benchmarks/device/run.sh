#!/usr/bin/env bash
# Every GPU figure of the README in one call of the device tool, in under 7 minutes on one H100:
#
#   bash benchmarks/device/kit.sh                          # here, once: the kit in .whl/ (git-ignored)
#   device run: command="bash benchmarks/device/run.sh", carry=[".whl"], timeout_s=480
#   device run: command='bash benchmarks/device/run.sh "fph srl 8"', carry=[".whl"]    # one stage again
#
#   bash benchmarks/device/run.sh --cpu-dry [--out DIR]    # every stage on this CPU with tiny budgets
#
# On the GPU machine (Python 3.12, PyTorch 2.11, no network) it installs the kit into /tmp/site, unpacks the
# GL loaders if the image has no libEGL.so.1, checks that MuJoCo renders through the NVIDIA driver's EGL
# (gl_check.py), then runs the plan of benchmarks/gpu.py: seven stages, most important first, each in a
# process of its own under a time box, within 390 s together (see PLAN there). Every figure goes to
# $OUT/gpu_benchmark.json as soon as it is measured, everything printed to $OUT/log.txt, the GL check to
# $OUT/gl.json. Exit status 0 when every stage gave its figures.
set -uo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD

DRY=0
OUT_DIR=${OUT:-$ROOT/device_out}
ONLY=()
while [ $# -gt 0 ]; do
    case "$1" in
        --cpu-dry) DRY=1 ;;
        --out) OUT_DIR=$2; shift ;;
        -*) echo "run.sh: unknown option $1: use --cpu-dry, --out DIR and stage names such as \"fph srl 8\"" >&2
            exit 2 ;;
        *) ONLY+=("$1") ;;
    esac
    shift
done
mkdir -p "$OUT_DIR"
RESULT=$OUT_DIR/gpu_benchmark.json
rm -f "$RESULT"
exec > >(tee "$OUT_DIR/log.txt") 2>&1
PYTHON=${PYTHON:-python3}
export MUJOCO_GL=egl PYOPENGL_PLATFORM=egl PYTHONUNBUFFERED=1
export TORCHINDUCTOR_CACHE_DIR=${TORCHINDUCTOR_CACHE_DIR:-/tmp/srl-inductor-cache}  # one cache for every stage
# dm_control's named indexing sets array shapes, which numpy 2.5 deprecates: harmless, and it floods the log.
export PYTHONWARNINGS="ignore:Setting the shape on a NumPy array:DeprecationWarning"

ARGS=(--out "$RESULT")
if [ "$DRY" = 1 ]; then
    ARGS+=(--small)
else
    if [ ! -d .whl ]; then
        echo "run.sh: there is no .whl/ here: run bash benchmarks/device/kit.sh first and name .whl in carry"
        exit 2
    fi
    "$PYTHON" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site \
        .whl/*.whl || { echo "run.sh: the kit did not install"; exit 1; }
    export PYTHONPATH=/tmp/site:$ROOT/src${PYTHONPATH:+:$PYTHONPATH}
    if ! ldconfig -p | grep -q 'libEGL.so.1 '; then  # libglvnd's loaders; the driver brings libEGL_nvidia
        for f in .whl/gl/*.deb; do dpkg -x "$f" /; done
        ldconfig
    fi
    vendor=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
    if [ -f "$vendor" ] && ! ls /usr/share/glvnd/egl_vendor.d/*nvidia* >/dev/null 2>&1; then
        export __EGL_VENDOR_LIBRARY_FILENAMES=$vendor
    fi
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true
fi

echo "== set-up done in $SECONDS s; GL check"
if timeout -k 5 60 "$PYTHON" benchmarks/device/gl_check.py > "$OUT_DIR/gl.json"; then
    cat "$OUT_DIR/gl.json"
    if [ "$DRY" = 0 ] && ! grep -q '"gl_vendor": "NVIDIA' "$OUT_DIR/gl.json"; then
        echo "GL check: MuJoCo does not render through the NVIDIA driver: the frames-per-hour figures are not the GPU's"
    fi
else
    echo "GL check: FAILED, MuJoCo cannot render with EGL here: the frames-per-hour stages will fail too"
fi

[ ${#ONLY[@]} -gt 0 ] && ARGS+=(all --only "${ONLY[@]}") || ARGS+=(all)
"$PYTHON" benchmarks/gpu.py "${ARGS[@]}"
status=$?
echo "== done in $SECONDS s"
exit $status
