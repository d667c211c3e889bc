#!/usr/bin/env bash
# The project's whole test run (the README's test command; .ci/run calls exactly this).
# Three configurations so both compilers, both SIMD widths, the sanitizers and the optional adapter
# are exercised:
#   gcc        g++ 12, -march=native (AVX-512 here: 16 floats per batch), warnings as errors; every
#              test, including test_no_exceptions and error_path_* (tests/no_exceptions: the library
#              tests again under -fno-exceptions -fno-rtti, and error paths that must abort with
#              their message) and the source checks (arm64 cross build, clang-format), except the
#              header checks (clang-asan runs those: clang parses the headers 30 % faster); the
#              benchmarks are built at -O0 (ENVMOTION_BENCHMARKS_BUILD_ONLY: built, not run), so are the
#              small examples, the single-header test, the Python module, the error-path programs and
#              the consumer projects (ENVMOTION_BUILD_CHECKS_O0: they only have to compile and work); g++'s
#              garbage collector waits for a 4 GB heap (ENVMOTION_GCC_GC_HEAP_MB: big units 12-16 % faster).
#              With ENVMOTION_WITH_OPENNI2=ON it also builds and runs the OpenNI2 adapter's tests
#              (test_openni2; clang-asan and tsan build without the adapter, as a default build does).
#   clang-asan clang 14, no arch flags (SSE2: 4 floats per batch), warnings as errors, built with
#              AddressSanitizer + LeakSanitizer + UndefinedBehaviorSanitizer at -O1 with
#              ENVMOTION_ASSERT on (the error-path programs at -O0: ENVMOTION_BUILD_CHECKS_O0). It
#              builds only what it runs instrumented: the library's test binaries, the CLI and the
#              tests that start it, the C ABI tests, the error_path_* checks and ENVMOTION_FUZZ's
#              fuzz_smoke_* (each libFuzzer harness over its seeds, then 10 s of fuzzing). Any
#              sanitizer report from any process fails the configuration.
#              It also runs the header checks (-fsyntax-only: nothing instrumented).
#              Built by gcc only, where a second instrumented copy would check nothing new: the
#              allocation-count tests (runtime_alloc, nn_alloc: ENVMOTION_SKIP_TEST_FOLDERS), the
#              benchmarks, test_no_exceptions, the source checks, the single-header tests, the
#              consumer projects, the outside-reader checks, the small examples and the Python side
#              (an instrumented module cannot load into an uninstrumented python3).
#   tsan       clang 14 with ThreadSanitizer at -O1: builds ONLY the threading tests (test_crowd: the
#              crowd on two threads, scenes replaced while it steps, the network step on two threads;
#              c_api_reference: C ABI drivers on four threads, em_crowd with scene swaps) and runs
#              crowd, c_api_threads and c_api_crowd; any report fails it. No CLI, no other test.
#   openni2    g++ 12 with ENVMOTION_WITH_OPENNI2=ON: builds and runs only the OpenNI2 adapter's tests
#              (not in the default list since stop 24: the gcc configuration runs them; a separate
#              tree cost ~12 s of configure, kernels and test main for a 5 s test binary)
# Usage: tools/ci_tests.sh [gcc|clang-asan|tsan|openni2 ...]   (default: gcc clang-asan tsan; `clang` is an alias of
# clang-asan). Build trees go to build-ci/<name>. Ninja when it is installed (tools/install_deps.sh
# installs it), unity builds and precompiled headers (cmake/envmotion_build_speed.cmake).
# Each configuration's wall time is printed, and a table of all of them at the end: the whole of
# .ci/run must stay within 40 minutes on the slowest machine the project gets (a 2-core Intel
# Skylake-SP at 2.0 GHz; docs/DEVELOPING.md has the measurements).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs="${ENVMOTION_JOBS:-$(nproc)}"
generator=()
if command -v ninja >/dev/null 2>&1; then generator=(-G Ninja); fi
summary=()
configs=("$@")
[ ${#configs[@]} -eq 0 ] && configs=(gcc clang-asan tsan)

# Sanitizer runtime options for every instrumented process (test binaries and the CLI they start).
# Reports go to files under the build tree, not to stderr: tests capture the CLI's stderr and some
# expect it to fail, which would hide a report there. run_config prints the files and fails.
sanitizer_env() {
  local logs="$1"
  export ASAN_OPTIONS="halt_on_error=1:detect_leaks=1:print_stacktrace=1:check_initialization_order=1:strict_init_order=1:detect_stack_use_after_return=1:log_path=$logs/asan"
  export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:log_path=$logs/ubsan"
  export LSAN_OPTIONS="print_suppressions=0"
  export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:log_path=$logs/tsan"
}

run_config() {
  local name="$1"; shift
  local dir="build-ci/$name"
  local start=$SECONDS status=0
  echo "=== [$name] configure: $*"
  cmake "${generator[@]}" -S . -B "$dir" -DCMAKE_BUILD_TYPE=Release -DENVMOTION_WERROR=ON "$@"
  echo "=== [$name] build ${targets:-all}"
  cmake --build "$dir" -j"$jobs" ${targets:+--target $targets}
  local built=$((SECONDS - start))
  echo "=== [$name] built in ${built} s"
  echo "=== [$name] test ${tests:-all}"
  local logs
  logs="$(pwd)/$dir/sanitizer-logs"
  if [ -n "${sanitize:-}" ]; then
    rm -rf "$logs" && mkdir -p "$logs"
    # ThreadSanitizer (clang 14) needs the address layout it knows: without ASLR it also runs on
    # kernels with vm.mmap_rnd_bits > 28 (setarch -R; when setarch is missing, run as is).
    local launch=()
    if [ "$sanitize" = tsan ] && setarch "$(uname -m)" -R true 2>/dev/null; then launch=(setarch "$(uname -m)" -R); fi
    ( sanitizer_env "$logs"
      "${launch[@]}" ctest --test-dir "$dir" --output-on-failure -j"$jobs" --timeout 900 ${tests:+-R "$tests"} ) || status=$?
    if [ -n "$(ls -A "$logs")" ]; then
      echo "=== [$name] sanitizer reports:" >&2
      for f in "$logs"/*; do echo "--- $f" >&2; cat "$f" >&2; done
      status=1
    fi
  else
    ctest --test-dir "$dir" --output-on-failure -j"$jobs" --timeout 900 ${tests:+-R "$tests"} || status=$?
  fi
  [ "$status" -eq 0 ] || { echo "=== [$name] FAILED after $((SECONDS - start)) s" >&2; exit "$status"; }
  echo "=== [$name] done in $((SECONDS - start)) s (build ${built} s, tests $((SECONDS - start - built)) s)"
  summary+=("$(printf '%-11s %6d s  (build %5d s, tests %5d s)' "$name" $((SECONDS - start)) "$built" $((SECONDS - start - built)))")
}

# -O1 (not Release's -O3): instrumented -O2 compiles 2.1x and -O1 1.4x as long as plain -O3 (cmd_drive.cpp,
# clang 14), and stack traces stay readable; -gline-tables-only gives them file:line.
asan_flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -gline-tables-only"

for c in "${configs[@]}"; do
  case "$c" in
    gcc)   targets="" tests="" sanitize="" run_config gcc -DCMAKE_CXX_COMPILER=g++-12 -DCMAKE_CXX_FLAGS=-march=native -DENVMOTION_UNITY=ON \
             -DENVMOTION_HEADER_TESTS=OFF -DENVMOTION_BENCHMARKS_BUILD_ONLY=ON -DENVMOTION_BUILD_CHECKS_O0=ON -DENVMOTION_GCC_GC_HEAP_MB=4096 \
             -DENVMOTION_WITH_OPENNI2=ON ;;
    clang|clang-asan)
           targets="" tests="" sanitize=1 run_config clang-asan -DCMAKE_CXX_COMPILER=clang++-14 -DENVMOTION_UNITY=ON \
             -DENVMOTION_SOURCE_CHECKS=OFF "-DENVMOTION_SKIP_TEST_FOLDERS=runtime_alloc;nn_alloc" "-DCMAKE_CXX_FLAGS=$asan_flags" \
             "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -DNDEBUG -DENVMOTION_ENABLE_ASSERTS" \
             -DENVMOTION_FUZZ=ON -DENVMOTION_FUZZ_SMOKE_SECONDS=10 -DENVMOTION_NO_EXCEPTIONS_TESTS=OFF -DENVMOTION_BUILD_CHECKS_O0=ON \
             -DENVMOTION_BUILD_BENCHMARKS=OFF -DENVMOTION_SINGLE_HEADER_TESTS=OFF -DENVMOTION_CONSUMER_TESTS=OFF \
             -DENVMOTION_OUTSIDE_TESTS=OFF -DENVMOTION_BUILD_SMALL_EXAMPLES=OFF \
             -DENVMOTION_BUILD_PYTHON=OFF -DENVMOTION_PYTHON_TESTS=OFF ;;
    tsan)  targets="test_crowd c_api_reference" tests="^(crowd|c_api_threads|c_api_crowd)$" sanitize=tsan run_config tsan \
             -DCMAKE_CXX_COMPILER=clang++-14 "-DCMAKE_CXX_FLAGS=-fsanitize=thread -fno-omit-frame-pointer -gline-tables-only" \
             "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -DNDEBUG -DENVMOTION_ENABLE_ASSERTS" -DENVMOTION_BUILD_EXAMPLES=OFF \
             -DENVMOTION_HEADER_TESTS=OFF -DENVMOTION_SOURCE_CHECKS=OFF -DENVMOTION_BUILD_BENCHMARKS=OFF -DENVMOTION_NO_EXCEPTIONS_TESTS=OFF \
             -DENVMOTION_SINGLE_HEADER_TESTS=OFF -DENVMOTION_CONSUMER_TESTS=OFF -DENVMOTION_OUTSIDE_TESTS=OFF \
             -DENVMOTION_BUILD_PYTHON=OFF -DENVMOTION_PYTHON_TESTS=OFF ;;
    openni2) targets="test_openni2" tests="^openni2$" sanitize="" run_config openni2 -DCMAKE_CXX_COMPILER=g++-12 \
               -DENVMOTION_WITH_OPENNI2=ON -DENVMOTION_GCC_GC_HEAP_MB=4096 -DENVMOTION_HEADER_TESTS=OFF -DENVMOTION_SOURCE_CHECKS=OFF -DENVMOTION_BUILD_BENCHMARKS=OFF \
               -DENVMOTION_BUILD_EXAMPLES=OFF ;;
    *) echo "tools/ci_tests.sh: unknown configuration '$c' (expected gcc, clang-asan, tsan or openni2)" >&2; exit 2 ;;
  esac
done
echo "=== wall time per configuration ($(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //')):"
printf '    %s\n' "${summary[@]}"
echo "=== all configurations passed: ${configs[*]} in ${SECONDS} s (budget for all of .ci/run: 2400 s on the 2-core Skylake-SP)"
