#!/usr/bin/env bash
# Set up (first run), check the import layers (import-linter), and run the whole test suite.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
. scripts/setup.sh
lint-imports
python -m pytest -q "$@"
