# Build-time levers for the project's own binaries (tests, CLI, benchmarks; never applied to users of
# envmotion::envmotion): unity builds and precompiled dependency headers. What each one bought is
# measured in docs/DEVELOPING.md ("Where the CI time goes").
# Unity builds pay off from scratch (CI) and cost in incremental work (touching one file recompiles
# its whole batch), so they are off by default and tools/ci_tests.sh turns them on.
option(ENVMOTION_UNITY "Compile the CLI, the benchmarks and the test binaries as unity translation units (CI)" OFF)
# Targets that only show that code compiles alone and works at all, whose optimised code the other
# binaries already test: the standalone examples (built, never run), the single-header test (the
# one file alone; it runs in well under a second even so), the Python module (the library code the
# CLI runs, with the CLI's dispatched network kernels; its test compares it with the CLI bit for
# bit), the two error-path programs (a parser on one bad file) and the consumer projects ctest
# builds (they check add_subdirectory / find_package / FetchContent, still as Release, i.e. with
# NDEBUG). At -O0 they compile in 50-75 % of -O3's time (g++ 12: test_single_header 51 -> 31 CPU s,
# example_clip_positions 24 -> 18 s, the Python module 55 -> 28 s, the add_subdirectory consumer's
# umbrella unit 31 -> 18 s). The CI's gcc and clang-asan configurations turn it on; the benchmarks
# have their own ENVMOTION_BENCHMARKS_BUILD_ONLY.
option(ENVMOTION_BUILD_CHECKS_O0 "Compile what only has to compile and work (standalone examples, single-header test, Python module, error-path programs, consumer projects) at -O0 (CI)" OFF)
option(ENVMOTION_PCH "Precompile the heavy dependency headers (Eigen, nlohmann/json, doctest, benchmark) for the project's own binaries" ON)

# g++ collects its garbage from a 128 MB heap on (its default on a machine with more than 1 GB); a
# unit of this project (the CLI, a test group) grows to 3-5 GB. Holding the collector off to 4 GB
# makes them 12-16 % faster (each pair compiled at the same time: CLI unit 118 -> 100 s,
# test_group2 138 -> 121 s; docs/DEVELOPING.md, stop 23).
# ENVMOTION_GCC_GC_HEAP_MB holds it off until the heap reaches that many
# MB (--param ggc-min-heapsize, and ggc-min-expand=400 after it): faster, and each g++ process may
# then use that much memory (plan the -j for it). 0 = g++'s own heuristics. The CI sets 4096 (two
# jobs, 24 GB). Only g++ reads it; it does not change the code generated.
set(ENVMOTION_GCC_GC_HEAP_MB "0" CACHE STRING "g++ only: collect garbage once the compiler's heap reaches this many MB (0 = g++'s default; the CI uses 4096)")
if(NOT ENVMOTION_GCC_GC_HEAP_MB MATCHES "^[0-9]+$")
  message(FATAL_ERROR "ENVMOTION_GCC_GC_HEAP_MB: expected a whole number of megabytes (0 = g++'s default), found '${ENVMOTION_GCC_GC_HEAP_MB}'")
endif()
if(ENVMOTION_GCC_GC_HEAP_MB GREATER 0 AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  math(EXPR _em_ggc_kb "${ENVMOTION_GCC_GC_HEAP_MB} * 1024")
  # Directory scope: every target of this tree (the library's compiled parts, tests, CLI, Python
  # module); consumer projects that ctest builds are separate trees and keep their own flags.
  add_compile_options("$<$<COMPILE_LANGUAGE:CXX>:--param=ggc-min-heapsize=${_em_ggc_kb};--param=ggc-min-expand=400>")
endif()

# envmotion_build_speed(<target> [UNITY BATCH n] [PCH <header>...] [PCH_FROM <target>])
#   UNITY BATCH n    with ENVMOTION_UNITY, compile the target as unity translation units of n source
#                    files (0 = all in one): the CLI, the benchmarks and every test_<folder> binary.
#                    The files of one target then share a translation unit, so file-local names
#                    (anonymous-namespace helpers, `using V = ...` aliases) must not clash between
#                    them: give them distinct names or move shared helpers to tests/support/
#                    (CI builds with ENVMOTION_UNITY=ON and fails on a clash).
#   PCH <header>...  precompile Eigen, nlohmann/json and these headers for this target (not with
#                    ENVMOTION_UNITY and BATCH 0: one translation unit gains nothing from it)
#   PCH_FROM <tgt>   use <tgt>'s precompiled header instead (same compile flags required: the test
#                    binaries share one, built once, since compiling it costs about what it saves
#                    in three translation units)
# Source files that must stay alone (e.g. the one defining DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN) set
# SKIP_UNITY_BUILD_INCLUSION and SKIP_PRECOMPILE_HEADERS themselves.
function(envmotion_build_speed target)
  cmake_parse_arguments(PARSE_ARGV 1 ARG "UNITY" "BATCH;PCH_FROM" "PCH")
  if(ENVMOTION_UNITY AND ARG_UNITY)
    if(NOT DEFINED ARG_BATCH)
      set(ARG_BATCH 0)
    endif()
    set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE BATCH UNITY_BUILD_BATCH_SIZE ${ARG_BATCH})
  endif()
  # A target compiled as one unity translation unit parses its headers once anyway: its own
  # precompiled header would only add the time to build it (g++, CLI unit: 101.5 CPU s without,
  # 102.5 s with, plus 6.8 s for the header). Only a header shared with other targets pays there.
  if(ENVMOTION_PCH)
    if(ARG_PCH_FROM)
      target_precompile_headers(${target} REUSE_FROM ${ARG_PCH_FROM})
    elseif(NOT (ENVMOTION_UNITY AND ARG_UNITY AND ARG_BATCH EQUAL 0))
      target_precompile_headers(${target} PRIVATE <Eigen/Core> <Eigen/Geometry> <nlohmann/json.hpp> ${ARG_PCH})
    endif()
  endif()
endfunction()
