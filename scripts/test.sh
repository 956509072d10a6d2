#!/usr/bin/env bash
# Installs what is missing, builds (warnings are errors), and runs the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
IMUALIGN_CMAKE_ARGS="-DIMUALIGN_WERROR=ON ${IMUALIGN_CMAKE_ARGS:-}" bash scripts/setup.sh
ctest --test-dir build --output-on-failure -j "$(nproc)"
