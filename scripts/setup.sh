#!/usr/bin/env bash
# Installs the Debian packages imualign needs (only those missing), then configures and builds
# it in build/. Works on a bare Debian 12 machine as root or with sudo; safe to run again.
# Extra CMake arguments: IMUALIGN_CMAKE_ARGS="-DIMUALIGN_WERROR=ON" bash scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(cmake ninja-build g++ libeigen3-dev libcli11-dev nlohmann-json3-dev libfast-float-dev
          libgtest-dev libgmock-dev libbenchmark-dev libhdf5-dev zlib1g-dev clang libclang-rt-14-dev time
          python3 python3-dev pybind11-dev python3-numpy python3-pytest python3-setuptools chromium)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  echo "setup: installing ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# shellcheck disable=SC2086
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release ${IMUALIGN_CMAKE_ARGS:-} >/dev/null
cmake --build build

# The Python module: build/python on the user's site path (a .pth file, so that it is the build's
# current module), for Debian's python3 and any other python3 of the same version.
for py in /usr/bin/python3 "$(command -v python3 || true)"; do
  [ -x "$py" ] || continue
  site="$("$py" -m site --user-site)"
  mkdir -p "$site"
  echo "$PWD/build/python" > "$site/imualign.pth"
done
