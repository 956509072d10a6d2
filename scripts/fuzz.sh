#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (AddressSanitizer + UBSan) in build-fuzz/ and runs each
# for a bounded time (FUZZ_SECONDS, default 30): the C3D reader, the generic CSV readers, and any
# file through detection, info and the loaders (every vendor text reader), seeded with the real
# C3D files, the example CSVs and the heads of the vendor exports. Fails on any crash, leak,
# undefined behaviour or timeout. Part of scripts/test.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${FUZZ_SECONDS:-30}"
CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DIMUALIGN_BUILD_FUZZ=ON \
  -DIMUALIGN_BUILD_TESTS=OFF -DIMUALIGN_BUILD_BENCH=OFF >/dev/null
cmake --build build-fuzz --target imualign_fuzz_c3d imualign_fuzz_csv imualign_fuzz_text
corpus=build-fuzz/corpus
rm -rf "$corpus"
mkdir -p "$corpus/c3d" "$corpus/csv" "$corpus/text"
# Seeds: small real C3D files (when ../shared/data is here) and heads of the example CSVs.
if [ -d ../shared/data/c3d ]; then
  find ../shared/data/c3d -name '*.c3d' -size -300k -exec cp {} "$corpus/c3d/" \; 2>/dev/null || true
fi
head -c 4000 examples/simulated/imu.csv > "$corpus/csv/imu.csv"
head -c 4000 examples/simulated/optical.csv > "$corpus/csv/optical.csv"
printf 'time,qw,qx,qy,qz\n0,1,0,0,0\n0.01,1,0,0,0\n' > "$corpus/csv/quat.csv"
# The generic CSV's detection paths: a byte-order mark, ';' with decimal commas, tabs, no final newline.
printf '\xef\xbb\xbftime,gyr_x,gyr_y,gyr_z\n0,0.1,0.2,0.3\n0.001,0.1,0.2,0.3\n' > "$corpus/csv/bom.csv"
printf 'time;gyr_x;gyr_y;gyr_z\n0;0,1;0,2;0,3\n0,001;0,1;0,2;0,3\n' > "$corpus/csv/semicolon.csv"
printf 'time\tM1_x\tM1_y\tM1_z\n0\t0.1\t0.2\t0.3\n0.01\t0.1\t0.2\t0.3' > "$corpus/csv/tabs.csv"
# The text target: the heads of every vendor export, and the CSV seeds.
cp "$corpus"/csv/* "$corpus/text/"
for f in ../shared/data/optical_exports/*/* ../shared/data/imu_exports/*/*; do
  if [ -f "$f" ]; then head -c 6000 "$f" > "$corpus/text/$(basename "$f")"; fi
done
for target in c3d csv text; do
  echo "fuzzing the $target reader for ${seconds} s"
  ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
    "build-fuzz/fuzz/imualign_fuzz_$target" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -max_len=200000 -print_final_stats=0 "$corpus/$target" 2>&1 | tail -n 3
  [ "${PIPESTATUS[0]}" -eq 0 ] || { echo "fuzz_$target failed"; exit 1; }
done
