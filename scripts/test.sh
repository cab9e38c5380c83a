#!/usr/bin/env bash
# All tests: the C++ unit tests and the consumer projects (against a shared install) through ctest,
# then pytest; then the fast tests again with the oldest dependency versions pyproject.toml allows
# (scripts/test-minimum.sh); then the same C++ tests (the consumers against a static install) and
# the end-to-end tests under AddressSanitizer + UBSan (scripts/sanitize.sh) and a minute of each
# fuzz target (scripts/fuzz.sh).
# Run scripts/bootstrap.sh --test first (the README's test command does both).
set -euo pipefail
cd "$(dirname "$0")/.."

jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build/cpp -G Ninja -DCMAKE_BUILD_TYPE=Release -DMVMOCAP_BUILD_TESTS=ON -DMVMOCAP_BUILD_BENCH=ON
cmake --build build/cpp -j "$jobs"
ctest --test-dir build/cpp --output-on-failure -j "$jobs"

.venv/bin/python -m pytest -q
bash scripts/test-minimum.sh

bash scripts/sanitize.sh
bash scripts/fuzz.sh
