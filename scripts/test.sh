#!/usr/bin/env bash
# Set up (first run), check the import layers (import-linter), and run the whole test suite.
# The suite runs on two pytest-xdist workers, a test file per worker at a time (module fixtures are built
# once): on a 2-core machine that halves the wall time of a suite whose tests mostly run one core each.
# PYTEST_WORKERS=N changes the count (0: no workers, one process).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
. scripts/setup.sh
lint-imports
workers=${PYTEST_WORKERS:-2}
if [ "$workers" = "0" ]; then
  python -m pytest -q "$@"
else
  python -m pytest -q -n "$workers" --dist loadfile "$@"
fi
