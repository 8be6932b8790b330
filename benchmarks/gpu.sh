#!/usr/bin/env bash
# The prepared GPU benchmark (benchmarks/gpu.py): run it as is on a machine with a CUDA GPU,
#   bash benchmarks/gpu.sh [--out FILE]
# or with a tiny budget on a CPU, as CI does:
#   bash benchmarks/gpu.sh --small
# It needs only what `pip install -e ".[dmc]"` installs (with a CUDA build of torch on the GPU machine, whose
# triton wheel torch.compile uses); see the README's "Speed" for an offline install from wheels.
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
exec python benchmarks/gpu.py "$@"
