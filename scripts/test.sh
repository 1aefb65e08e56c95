#!/usr/bin/env bash
# Builds gait and runs the whole test suite.
#   scripts/test.sh             Release build in build/, all tests (unit, CLI, packaging)
#   scripts/test.sh --sanitize  AddressSanitizer + UBSan build in build-asan/, the tests labelled unit
#                               (not the whole-gait integration tests: see tests/CMakeLists.txt)
# Installs the Debian dependencies first if any is missing (needs root or sudo).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
mode=release
[ "${1:-}" = "--sanitize" ] && mode=sanitize
jobs=${GAIT_JOBS:-2}

bash "$here/scripts/install-deps.sh"

if [ "$mode" = release ]; then
  build="$here/build"
  cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=Release
  cmake --build "$build" -j"$jobs"
  ctest --test-dir "$build" --output-on-failure -j"$jobs"
else
  build="$here/build-asan"
  cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DGAIT_SANITIZE=ON -DGAIT_BUILD_BENCH=OFF -DGAIT_BUILD_INTEGRATION_TESTS=OFF
  cmake --build "$build" -j"$jobs"
  # Leak checking is off: Ipopt/MUMPS and OpenMPI keep process-lifetime allocations.
  # This build keeps Eigen's debug assertions (no NDEBUG), which check among other things that
  # AutoDiffScalar derivative vectors are coherent.
  ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir "$build" --output-on-failure -j"$jobs" -L unit
fi
