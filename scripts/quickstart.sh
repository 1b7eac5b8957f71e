#!/usr/bin/env bash
# Installs what is missing, builds the driver, and runs the default scene (a small bulk
# cooling quench A3 -> A1, under a minute) into default.h5.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)" --target shaker
build/drivers/shaker run scenes/default.toml --overwrite --json
