#!/usr/bin/env bash
# One command: install what is missing, build with AddressSanitizer and UBSan (Debug), run every
# test (C++ suites, the Python client against a live server, the web client in headless Chromium),
# then every fuzz harness briefly (tests/fuzz/run.sh, a clang build of its own).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
bash deploy/install.sh
bash deploy/install-python.sh
bash deploy/install-web.sh
cmake --preset debug-asan >/dev/null
cmake --build --preset debug-asan -j"$(nproc)"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
ctest --preset debug-asan
# The libFuzzer harnesses (tests/fuzz), briefly each: a clang build of the parsers under
# ASan+UBSan, every harness from its seeds (FUZZ_SECONDS each, docs/testing.md).
FUZZ_SECONDS=${FUZZ_SECONDS:-10} bash tests/fuzz/run.sh
