#!/usr/bin/env bash
# Set up (first run) and run the main job: train, evaluate against the baselines, report.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
. scripts/setup.sh
if [ -f train.py ]; then
  python train.py "$@"
else
  python -m hyperloop_env.reproduce --out reproduction "$@"
fi
