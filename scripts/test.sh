#!/usr/bin/env bash
# Installs what is missing, builds (warnings are errors), fuzzes the file readers for a bounded
# time, and runs the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
IMUALIGN_CMAKE_ARGS="-DIMUALIGN_WERROR=ON ${IMUALIGN_CMAKE_ARGS:-}" bash scripts/setup.sh
# The readers under libFuzzer with AddressSanitizer and UBSan, for a bounded time (FUZZ_SECONDS).
FUZZ_SECONDS="${FUZZ_SECONDS:-30}" bash scripts/fuzz.sh
ctest --test-dir build --output-on-failure -j "$(nproc)"
