#!/usr/bin/env bash
# The Monte-Carlo study of accuracy and 1-sigma coverage (issue 3): 200 simulated recordings per
# scenario, each checked against the bands 55-80 % within 1 sigma per axis and >= 97 % within
# 3 sigma. Takes a few minutes; not part of CI. Run after scripts/setup.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
status=0
for scenario in realistic walking drift; do
  build/tests/imualign_monte_carlo --runs "${RUNS:-200}" --scenario "$scenario" --check || status=1
  echo
done
exit $status
