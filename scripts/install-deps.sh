#!/usr/bin/env bash
# Installs the Debian 12 packages shaker builds and runs with. Idempotent: only what is
# missing is installed, so it is cheap on a machine that already has everything.
set -euo pipefail
pkgs=(build-essential cmake ninja-build pkg-config
      libeigen3-dev libhdf5-dev hdf5-tools libcli11-dev libtomlplusplus-dev
      libgtest-dev libgmock-dev libbenchmark-dev libfftw3-dev voro++-dev nlohmann-json3-dev
      libopenmpi-dev openmpi-bin
      python3-h5py python3-matplotlib python3-numpy python3-scipy python3-mdanalysis python3-gsd)
# Optional: `scripts/install-deps.sh --fuzz` adds what scripts/fuzz.sh needs (clang and
# libFuzzer); the main build does not use them.
if [ "${1:-}" = "--fuzz" ]; then
  pkgs+=(clang-14 libfuzzer-14-dev)
fi
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "install-deps: installing ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
