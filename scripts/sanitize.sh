#!/usr/bin/env bash
# Builds shaker with AddressSanitizer + UndefinedBehaviorSanitizer (GCC) in its own build
# directory and runs the test suite under them; any report fails the test that provoked it
# (UBSan does not recover, ASan aborts). MPI and the benchmarks are left out of this build.
#   scripts/sanitize.sh                 # build-sanitize/, the whole suite
#   scripts/sanitize.sh -R 'Scene|Driver'   # further arguments go to ctest (a subset)
# Environment: JOBS (build and ctest jobs, default nproc), BUILD_DIR (default build-sanitize),
# TARGETS (build only these targets).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${JOBS:-$(nproc)}
dir=${BUILD_DIR:-build-sanitize}
cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
      -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" -DSHAKER_SANITIZE=ON \
      -DSHAKER_MPI=OFF -DSHAKER_BUILD_BENCHMARKS=OFF
# TARGETS="shaker test_scene ..." builds only those (a subset; then pass ctest -R to match).
# shellcheck disable=SC2086
cmake --build "$dir" -j"$jobs" ${TARGETS:+--target $TARGETS}
# halt_on_error: the first report ends the process with an error status, so ctest sees it.
# detect_leaks=0: OpenMP's and HDF5's process-lifetime allocations are not leaks of shaker.
export ASAN_OPTIONS=${ASAN_OPTIONS:-halt_on_error=1:detect_leaks=0:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
# The tests run the shaker binary and Python; ASan must not be preloaded into Python.
ctest --test-dir "$dir" --output-on-failure -j"$jobs" --timeout 1800 "$@"
