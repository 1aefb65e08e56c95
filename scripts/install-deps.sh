#!/usr/bin/env bash
# Installs every Debian 12 package gait needs to build, test and benchmark.
# Safe to run again; needs root (or sudo).
set -euo pipefail
packages=(
  cmake g++ make pkg-config
  coinor-libipopt-dev libsundials-dev libnlopt-cxx-dev libnlopt-dev
  libhdf5-dev hdf5-tools libeigen3-dev libcli11-dev libtomlplusplus-dev
  nlohmann-json3-dev libcairo2-dev
  libgtest-dev libgmock-dev libbenchmark-dev
)
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages already installed"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
