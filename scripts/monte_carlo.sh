#!/usr/bin/env bash
# The Monte-Carlo study of accuracy and 1-sigma coverage (issues 3 and 8): RUNS (default 200)
# simulated recordings per scenario, each checked against 60-76 % of errors within 1 sigma,
# >= 98 % within 3 sigma, no usable result beyond 5 sigma, and a least share of usable results.
# Takes several minutes; the test command runs a reduced version (tests/CMakeLists.txt).
# Run after scripts/setup.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
status=0
for scenario in realistic short2 short5 walking walking_scale_est walking_scaled walking_scaled_fixed drift coning periodic \
                small_planar small_planar_inverse paper; do
  build/tests/imualign_monte_carlo --runs "${RUNS:-200}" --scenario "$scenario" --check || status=1
  echo
done
exit $status
