#!/usr/bin/env bash
# Whole-process timings of the benchmark cases of issue 10, with their peak memory.
#
# Makes the recordings with `imualign simulate` (once, into $BENCH_DIR, default
# /tmp/imualign_bench), then runs each command $RUNS times (default 5) after one warm-up and
# prints a Markdown table: the median wall time with min and max, and the largest peak resident
# memory of any run (GNU time's %M). Run it on an unloaded machine; it uses build/imualign.
# The in-process figures (parsing, integration, each method) are Google Benchmark's:
# build/bench/imualign_bench.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="$PWD/build/imualign"
dir="${BENCH_DIR:-/tmp/imualign_bench}"
runs="${RUNS:-5}"
[ -x "$bin" ] || { echo "bench: build first (bash scripts/setup.sh)" >&2; exit 2; }
[ -x /usr/bin/time ] || { echo "bench: needs GNU time (/usr/bin/time; Debian package 'time', installed by scripts/setup.sh)" >&2; exit 2; }
mkdir -p "$dir"

recording() {  # name, simulate options...
  local name="$1"
  shift
  [ -f "$dir/$name/optical.csv" ] || "$bin" simulate --out-dir "$dir/$name" "$@" >/dev/null
}
recording ten_minutes --duration-s 600 --time-offset-s 0.3 --clock-drift-ppm 20 --seed 3
recording hour_rich --duration-s 3600 --time-offset-s 0.3 --clock-drift-ppm 20 --seed 4
recording hour_walking --duration-s 3600 --motion walking --rest-phases 30 --time-offset-s 1.1 \
  --clock-drift-ppm 20 --seed 5

measure() {  # label, command...
  local label="$1"
  shift
  local times=() peak=0 out
  out="$(mktemp)"
  for i in $(seq 0 "$runs"); do
    /usr/bin/time -f '%e %M' -o "$out" "$@" >/dev/null 2>&1 || true
    read -r wall kb < <(tail -n 1 "$out")  # GNU time puts "Command exited with ..." first
    [ "$i" -eq 0 ] && continue  # the warm-up
    times+=("$wall")
    [ "$kb" -gt "$peak" ] && peak="$kb"
  done
  rm -f "$out"
  sorted="$(printf '%s\n' "${times[@]}" | sort -g)"
  median="$(echo "$sorted" | sed -n "$(((runs + 1) / 2))p")"
  printf '| %s | %s s (%s–%s) | %d MB |\n' "$label" "$median" "$(echo "$sorted" | head -1)" \
    "$(echo "$sorted" | tail -1)" $((peak / 1024))
}

echo "$(nproc) cores, $(uname -m), $(date -u +%Y-%m-%d); $runs runs after a warm-up"
echo
echo "| work | wall time, median (min–max) | peak memory |"
echo "|---|---|---|"
t="$dir/ten_minutes"
measure "10-minute recording, end to end ($(du -m "$t/imu.csv" | cut -f1) MB + $(du -m "$t/optical.csv" | cut -f1) MB CSV)" \
  "$bin" calibrate --imu "$t/imu.csv" --optical "$t/optical.csv" --quiet
measure "the same, --time-offset-s 0.3 --clock-drift off" \
  "$bin" calibrate --imu "$t/imu.csv" --optical "$t/optical.csv" --time-offset-s 0.3 --clock-drift off --quiet
measure "info on its IMU CSV" "$bin" info "$t/imu.csv"
measure "one BROAD trial (examples/broad, HDF5)" \
  "$bin" calibrate --imu examples/broad/07_undisturbed_fast_rotation_B.hdf5 \
  --optical examples/broad/07_undisturbed_fast_rotation_B.hdf5 --quiet
measure "info on that BROAD trial" "$bin" info examples/broad/07_undisturbed_fast_rotation_B.hdf5
t="$dir/hour_rich"
measure "info on the hour's IMU CSV ($(du -m "$t/imu.csv" | cut -f1) MB: parsing, as a process)" "$bin" info "$t/imu.csv"
measure "info on the hour's markers CSV ($(du -m "$t/optical.csv" | cut -f1) MB)" "$bin" info "$t/optical.csv"
measure "1 h, 1 kHz IMU / 200 Hz markers, rich motion, end to end" \
  "$bin" calibrate --imu "$t/imu.csv" --optical "$t/optical.csv" --quiet
t="$dir/hour_walking"
measure "1 h walking with rests, offset 1.1 s, 20 ppm, end to end" \
  "$bin" calibrate --imu "$t/imu.csv" --optical "$t/optical.csv" --quiet
