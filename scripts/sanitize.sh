#!/usr/bin/env bash
# The C++ library, tools and unit tests built with AddressSanitizer + UndefinedBehaviorSanitizer
# (build/asan): ctest, then the end-to-end tests with that sanitized mvmocap-server and
# mvmocap-sensor. Any memory error, undefined behaviour or leak fails the run. Run scripts/bootstrap.sh first.
set -euo pipefail
cd "$(dirname "$0")/.."

jobs=$(nproc 2>/dev/null || echo 2)
# Static libraries: the consumer tests then also cover a static install (build/cpp is shared).
cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMVMOCAP_SANITIZE=ON -DMVMOCAP_BUILD_TESTS=ON \
  -DBUILD_SHARED_LIBS=OFF
cmake --build build/asan -j "$jobs"
# Leaks inside Debian's OpenNI2 drivers are third-party; the file names them, nothing of ours.
export LSAN_OPTIONS="suppressions=$PWD/tests/sanitizers/lsan.supp"
# A small use-after-free quarantine (8 MiB, not 256): the soak's memory-flat check then sees the
# sanitized server plateau within a second instead of growing through the whole short run.
export ASAN_OPTIONS="detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1:quarantine_size_mb=8"
export UBSAN_OPTIONS="print_stacktrace=1"
ctest --test-dir build/asan --output-on-failure -j "$jobs"
# The brief soak is a timing test (every frame fused in its instant under a 100k/s flood on two
# cores): it runs against the regular build in the main test run; here the other hostile-traffic
# tests take the sanitized server through the same paths.
MVMOCAP_SERVER="$PWD/build/asan/mvmocap-server" MVMOCAP_SENSOR="$PWD/build/asan/mvmocap-sensor" \
  .venv/bin/python -m pytest -q -k "not soak" tests/python/test_server_e2e.py tests/python/test_hardening.py \
  tests/python/test_demo.py tests/python/test_cli.py tests/python/test_sensor.py
