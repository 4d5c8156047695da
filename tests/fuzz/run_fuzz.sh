#!/usr/bin/env bash
# run_fuzz.sh FUZZER SOURCE_DIR WORK_DIR [SECONDS] — a bounded libFuzzer run of the scene loader
# (ctest fuzz_scene_loader). Starts from the seed corpus (tests/fuzz/corpus: the bundled scenes and
# hand-written edge cases) and the kept findings (tests/fuzz/regressions), in a scratch corpus
# under WORK_DIR so the source tree is never written. Exit 0: no finding in SECONDS (default 60);
# otherwise the crashing input is in WORK_DIR/artifacts: fix the bug, then keep the input in
# tests/fuzz/regressions/ (replayed by the fuzz_regressions test in every build).
# Exit 77 (ctest: skipped) when FUZZER was not built (no clang with libFuzzer at configure time).
set -u
fuzzer=$1 src=$2 work=$3 seconds=${4:-${SNELL_FUZZ_SECONDS:-60}}
if [ ! -x "$fuzzer" ]; then
    echo "fuzz_scene_loader: skipped: $fuzzer was not built (needs clang and libclang-rt-14-dev; tools/setup installs them)"
    exit 77
fi
# an earlier run's findings are kept (artifacts-TIME), not wiped by the rerun that follows a failure
if [ -n "$(ls -A "$work/artifacts" 2> /dev/null)" ]; then mv "$work/artifacts" "$work/artifacts-$(date +%Y%m%d-%H%M%S)"; fi
rm -rf "$work/corpus" "$work/artifacts"
mkdir -p "$work/corpus" "$work/artifacts"
cp "$src"/corpus/* "$work/corpus/"
# Crashes, sanitizer reports, leaks, a run over 10 s or over 2 GiB are all findings.
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:${UBSAN_OPTIONS:-}"
"$fuzzer" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -max_len=16384 \
    -dict="$src/scene.dict" -artifact_prefix="$work/artifacts/" -print_final_stats=1 \
    "$work/corpus" "$src/regressions" 2>"$work/fuzz.log"
rc=$?
grep -E "^(#[0-9]+.*DONE|stat::number_of_executed_units|stat::peak_rss_mb|stat::new_units_added)" "$work/fuzz.log"
if [ $rc -ne 0 ]; then
    tail -n 60 "$work/fuzz.log"
    echo "fuzz_scene_loader: FINDING (exit $rc); inputs: $(ls "$work/artifacts")"
    exit 1
fi
echo "fuzz_scene_loader: no finding in ${seconds} s; corpus $(ls "$work/corpus" | wc -l) inputs"
