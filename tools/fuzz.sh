#!/usr/bin/env bash
# Runs the libFuzzer harnesses longer than the fuzz-smoke ctest entries (docs/fuzzing.md).
#   tools/fuzz.sh [seconds per harness (default 600)] [harness names (default: all)]
#   RUNS=1000000 tools/fuzz.sh 0 bvh     (a number of executions; with seconds > 0 also a time cap)
# Environment: BUILD (default build-fuzz, configured with -DENVMOTION_FUZZ=ON), RUNS (stop after
# that many executions instead of the time), JOBS (parallel harnesses, default 1), NO_BUILD=1
# (skip rebuilding the harnesses first).
# Each harness keeps its corpus in $BUILD/fuzz/corpus/<name> (grown run after run, seeded from
# the seed folders), writes findings to $BUILD/fuzz/artifacts/<name>/ and its log to
# $BUILD/fuzz/logs/<name>.log. Exit status 1 when any harness left a finding.
set -euo pipefail
# A smaller ASan quarantine and no fill of fresh allocations: about 2x the executions per CPU
# second (the parsers allocate per line and token; fresh quarantine-evicted pages fault in).
# Use-after-free is still detected for the last 16 MB freed. Set ASAN_OPTIONS to override.
export ASAN_OPTIONS="${ASAN_OPTIONS:-quarantine_size_mb=16:max_malloc_fill_size=0}"
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${BUILD:-$here/build-fuzz}"
seconds="${1:-600}"
shift || true
names=("$@")
[ ${#names[@]} -eq 0 ] && names=(bvh pose_csv kinect_csv ntu scene_json model dataset)

[ -z "${NO_BUILD:-}" ] && cmake --build "$build" -j2 --target "${names[@]/#/fuzz_}" >/dev/null

run_one() {
    local name="$1" seeds="$build/tests/fuzz/fuzz_$1.seeds"
    local corpus="$build/fuzz/corpus/$name" art="$build/fuzz/artifacts/$name/" log="$build/fuzz/logs/$name.log"
    mkdir -p "$corpus" "$art" "$(dirname "$log")"
    local exe dict
    exe="$(sed -n 1p "$seeds")"
    dict="$(sed -n 2p "$seeds")"
    mapfile -t dirs < <(tail -n +3 "$seeds")
    local budget=(-max_total_time="$seconds")
    if [ -n "${RUNS:-}" ]; then  # runs, and the time as a cap when it is > 0
        budget=(-runs="$RUNS")
        [ "$seconds" != 0 ] && budget+=(-max_total_time="$seconds")
    fi
    local rc=0
    "$exe" "$corpus" "${dirs[@]}" -dict="$dict" "${budget[@]}" -timeout=10 -rss_limit_mb=2048 \
        -malloc_limit_mb=256 -print_final_stats=1 -artifact_prefix="$art" >"$log" 2>&1 || rc=$?
    local done_line runs secs
    done_line="$(grep -E '^#[0-9]+[[:space:]]+DONE' "$log" | tail -n1 || true)"
    runs="$(grep -E '^stat::number_of_executed_units' "$log" | awk '{print $2}' || true)"
    secs="$(grep -E '^Done [0-9]+ runs in' "$log" | awk '{print $5}' || true)"
    printf '%-11s rc=%d runs=%s seconds=%s corpus_files=%s findings=%s\n  %s\n' "$name" "$rc" "${runs:-?}" "${secs:-?}" \
        "$(find "$corpus" -type f | wc -l)" "$(find "$art" -type f | wc -l)" "${done_line:-$(tail -n3 "$log")}"
}

status=0
pids=()
for name in "${names[@]}"; do
    run_one "$name" &
    pids+=($!)
    if [ ${#pids[@]} -ge "${JOBS:-1}" ]; then
        wait "${pids[0]}" || true
        pids=("${pids[@]:1}")
    fi
done
for p in "${pids[@]}"; do wait "$p" || true; done
for name in "${names[@]}"; do
    if [ -n "$(find "$build/fuzz/artifacts/$name" -type f 2>/dev/null)" ]; then
        echo "finding(s) of fuzz_$name in $build/fuzz/artifacts/$name/" >&2
        status=1
    fi
done
exit $status
