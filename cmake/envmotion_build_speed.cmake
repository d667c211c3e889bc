# Build-time levers for the project's own binaries (tests, CLI, benchmarks; never applied to users of
# envmotion::envmotion): unity builds and precompiled dependency headers. What each one bought is
# measured in docs/DEVELOPING.md ("Where the CI time goes").
# Unity builds pay off from scratch (CI) and cost in incremental work (touching one file recompiles
# its whole batch), so they are off by default and tools/ci_tests.sh turns them on.
option(ENVMOTION_UNITY "Compile the CLI, the benchmarks and the test binaries as unity translation units (CI)" OFF)
option(ENVMOTION_PCH "Precompile the heavy dependency headers (Eigen, nlohmann/json, doctest, benchmark) for the project's own binaries" ON)

# envmotion_build_speed(<target> [UNITY BATCH n] [PCH <header>...] [PCH_FROM <target>])
#   UNITY BATCH n    with ENVMOTION_UNITY, compile the target as unity translation units of n source
#                    files (0 = all in one): the CLI, the benchmarks and every test_<folder> binary.
#                    The files of one target then share a translation unit, so file-local names
#                    (anonymous-namespace helpers, `using V = ...` aliases) must not clash between
#                    them: give them distinct names or move shared helpers to tests/support/
#                    (CI builds with ENVMOTION_UNITY=ON and fails on a clash).
#   PCH <header>...  precompile Eigen, nlohmann/json and these headers for this target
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
  if(ENVMOTION_PCH)
    if(ARG_PCH_FROM)
      target_precompile_headers(${target} REUSE_FROM ${ARG_PCH_FROM})
    else()
      target_precompile_headers(${target} PRIVATE <Eigen/Core> <Eigen/Geometry> <nlohmann/json.hpp> ${ARG_PCH})
    endif()
  endif()
endfunction()
