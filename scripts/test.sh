#!/usr/bin/env bash
# Installs what is missing, builds (warnings are errors), fuzzes the file readers for a bounded
# time, and runs the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
IMUALIGN_CMAKE_ARGS="-DIMUALIGN_WERROR=ON ${IMUALIGN_CMAKE_ARGS:-}" bash scripts/setup.sh
# The readers under libFuzzer with AddressSanitizer and UBSan, for a bounded time (FUZZ_SECONDS).
FUZZ_SECONDS="${FUZZ_SECONDS:-30}" bash scripts/fuzz.sh
# With IMUALIGN_REQUIRE_DATA=1 (CI, which always has ../shared/data) a test skipped for missing
# data is a failure: ctest would count it as passed.
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
ctest --test-dir build --output-on-failure -j "$(nproc)" | tee "$log"
if [ "${IMUALIGN_REQUIRE_DATA:-0}" = 1 ] && grep -q "(Skipped)" "$log"; then
  echo "test: tests were skipped (../shared/data missing?), which CI does not allow:" >&2
  grep "(Skipped)" "$log" >&2
  exit 1
fi
