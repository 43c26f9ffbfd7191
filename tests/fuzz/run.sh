#!/usr/bin/env bash
# Builds the libFuzzer harnesses (preset `fuzz`: clang, ASan+UBSan) and runs each for a bounded
# time from its seed corpus (tests/fuzz/<harness>/), one at a time, at low priority. Fails on any
# crash, leak, sanitizer report, timeout or out-of-memory; the input that caused it is left in
# build/fuzz/artifacts/<harness>/. Prints one line per harness: executions, cov and ft from
# libFuzzer's final stats. Inputs found along the way accumulate in build/fuzz/corpus/<harness>/
# (a later run starts from them), never in the seed folders.
#   FUZZ_SECONDS   per harness (default 30)
#   FUZZ_HARNESSES space-separated subset (default: all)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
seconds=${FUZZ_SECONDS:-30}
all="raw nrrd nifti tiff glstore frame core_json stream_message render_request batch_job"
harnesses=${FUZZ_HARNESSES:-$all}
launcher=()
if command -v ccache >/dev/null; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi
cmake --preset fuzz "${launcher[@]}" >/dev/null
targets=()
for h in $harnesses; do targets+=("fuzz_$h"); done
cmake --build build/fuzz -j"$(nproc)" --target "${targets[@]}"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
failed=()
for h in $harnesses; do
  corpus=build/fuzz/corpus/$h art=build/fuzz/artifacts/$h/ log=build/fuzz/logs/$h.log
  mkdir -p "$corpus" "$art" "$(dirname "$log")"
  rc=0
  nice -n 19 "build/fuzz/tests/fuzz/fuzz_$h" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -close_fd_mask=1 -artifact_prefix="$art" "$corpus" "tests/fuzz/$h" >"$log" 2>&1 || rc=$?
  execs=$(sed -n "s/^stat::number_of_executed_units: *//p" "$log" | head -n 1)
  last=$(grep -E '^#[0-9]+.*(cov|ft):' "$log" | tail -n 1 || true)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  printf '%-15s %5ss  execs %-9s cov %-6s ft %-6s %s\n' "$h" "$seconds" "${execs:-?}" "${cov:-?}" "${ft:-?}" \
    "$([ $rc -eq 0 ] && echo ok || echo "FAILED (rc $rc, $log)")"
  if [ $rc -ne 0 ]; then
    failed+=("$h")
    grep -E 'ERROR|SUMMARY|runtime error|internal check|Test unit written' "$log" | head -n 5 >&2 || true
  fi
done
if ((${#failed[@]})); then
  echo "tests/fuzz/run.sh: findings in: ${failed[*]}" >&2
  exit 1
fi
