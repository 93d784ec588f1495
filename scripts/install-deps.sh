#!/usr/bin/env bash
# Installs every Debian package wingman needs to build, test and plot. Idempotent:
# packages already present are left alone. Needs root (or sudo).
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libslicot-dev libnlopt-cxx-dev libceres-dev libpagmo-dev liblapack-dev libblas-dev gfortran
  libsqlite3-dev sqlite3 librandom123-dev libboost-math-dev libopenmpi-dev openmpi-bin
  libcpp-httplib-dev libsleef-dev libxsimd-dev libopenturns-dev
  clang-format python3 python3-matplotlib python3-yaml
  chromium
  clang libclang-rt-dev libomp-dev
  time
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "install-deps: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
