#!/usr/bin/env bash
# Installs what is missing, builds (Release) and runs the whole test suite with ctest.
# Where nvcc (CUDA) is installed, the optional GPU build is compiled too and its test runs
# (it skips with a message when the machine has no GPU). The main suite runs last.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
jobs=$(nproc)
nvcc=$(command -v nvcc || ls /usr/local/cuda/bin/nvcc 2>/dev/null || true)
if [ -n "$nvcc" ]; then
  cmake -S . -B build-cuda -G Ninja -DCMAKE_BUILD_TYPE=Release -DSHAKER_CUDA=ON \
        -DSHAKER_BUILD_BENCHMARKS=OFF -DCMAKE_CUDA_COMPILER="$nvcc" -DCMAKE_CUDA_ARCHITECTURES=90
  cmake --build build-cuda -j"$jobs" --target test_soft_cuda
  ctest --test-dir build-cuda --output-on-failure -R SoftCuda
fi
# SHAKER_MPI=ON: the MPI tests (mpirun -np 2 against the serial file) must run, not skip.
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DSHAKER_MPI=ON
cmake --build build -j"$jobs"
ctest --test-dir build --output-on-failure -j"$jobs" --timeout 900
