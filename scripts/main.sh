#!/usr/bin/env bash
# Set up (first run) and run the main job: train, evaluate against the baselines, report.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
. scripts/setup.sh
python train.py "$@"
