#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job on the bundled examples: the real BROAD
# recording as it is, the same with a known rotation, offset and bias applied (recovered next to
# the truth), and a simulated recording with known truth.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
real=examples/broad/07_undisturbed_fast_rotation_B.hdf5
echo
echo "== imualign calibrate on the real recording $real (one file, both streams) =="
build/imualign calibrate --imu "$real" --optical "$real" --out build/example_broad.json
echo
echo "== the same recording with a known change applied: the IMU turned, its clock 876.5 ms off, a bias added =="
build/imualign perturb --imu "$real" --optical "$real" --out-dir build/example_broad_perturbed \
  --q-delta 0.8,0.2,-0.4,0.4 --time-offset-s 0.8765 --gyro-bias-rad-s 0.01,-0.02,0.015 --base build/example_broad.json
build/imualign calibrate --imu build/example_broad_perturbed/imu.csv --optical build/example_broad_perturbed/optical.csv \
  --truth build/example_broad_perturbed/truth.json
ex=examples/simulated
echo
echo "== a simulated recording with known truth ($ex), default method and the paper's =="
build/imualign calibrate --imu "$ex/imu.csv" --optical "$ex/optical.csv" --truth "$ex/truth.json" \
  --out build/example_result.json
build/imualign calibrate --method paper --imu "$ex/imu.csv" --optical "$ex/optical.csv" --truth "$ex/truth.json" | tail -4
