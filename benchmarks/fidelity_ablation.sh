#!/usr/bin/env bash
# The fidelity ablation at CPU scale (README "Encoder steps and latents: the ablation"): the grid
# src/srl/experiments/fidelity.yaml on a local Ray instance (60 runs, 2 at a time on a 2-core CPU: about 3 hours),
# then its tables, final and best evaluation, and its curves. Relaunching skips finished runs and resumes the
# others; extra arguments go to `srl sweep` (--address auto for a cluster).
set -euo pipefail
cd "$(dirname "$0")/.."
srl sweep experiment=fidelity "$@"
srl table runs/fidelity --protocol final
srl table runs/fidelity --protocol best
srl plot runs/fidelity
