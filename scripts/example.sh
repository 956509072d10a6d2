#!/usr/bin/env bash
# Installs what is missing, builds, and calibrates the bundled example, printing the truth
# next to the estimate.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
ex=examples/simulated
echo
echo "== imualign calibrate on $ex (default method) =="
build/imualign calibrate --imu "$ex/imu.csv" --optical "$ex/optical.csv" --truth "$ex/truth.json" \
  --out build/example_result.json
echo
echo "== the same with --method paper (the paper's pipeline, for comparison) =="
build/imualign calibrate --method paper --imu "$ex/imu.csv" --optical "$ex/optical.csv" --truth "$ex/truth.json"
echo
echo "JSON result: build/example_result.json"
