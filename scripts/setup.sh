#!/usr/bin/env bash
# Installs corde_rl and everything the recipes and tests use (CPU torch on machines without CUDA).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if ! "$PY" -c "import torch" 2>/dev/null; then
  "$PY" -m pip install --quiet "torch==2.13.0"
fi
"$PY" -m pip install --quiet -e '.[all]'
