# One Google Benchmark binary, bin/envmotion_benchmarks, so every ratio comes from one run.
find_package(benchmark 1.7 REQUIRED)
file(GLOB _em_bench_srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp")
add_executable(envmotion_benchmarks ${_em_bench_srcs})
target_link_libraries(envmotion_benchmarks PRIVATE envmotion::envmotion benchmark::benchmark_main envmotion_project_options)
envmotion_build_speed(envmotion_benchmarks UNITY BATCH 0 PCH <benchmark/benchmark.h>)
if(TARGET envmotion_dispatch)
  envmotion_use_dispatch(envmotion_benchmarks)
endif()
target_compile_definitions(envmotion_benchmarks PRIVATE ENVMOTION_BENCH_DATA_DIR="${ENVMOTION_DATA_DIR}"
  ENVMOTION_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The CI compiles and links the benchmarks to check them but does not run them (timings on shared
# machines are measured by hand, docs/DEVELOPING.md): -O0 builds them in about 75 % of -O3's time.
# Such a binary says so in its context block; its timings mean nothing.
option(ENVMOTION_BENCHMARKS_BUILD_ONLY "Compile the benchmarks at -O0, only to check that they build (CI)" OFF)
if(ENVMOTION_BENCHMARKS_BUILD_ONLY)
  target_compile_options(envmotion_benchmarks PRIVATE -O0)
  target_compile_definitions(envmotion_benchmarks PRIVATE ENVMOTION_BENCH_BUILD_ONLY=1)
endif()

# Optional peer: the same LSTM+Dense step in LibTorch (Debian libtorch-dev), benchmark paper_fp32_libtorch.
option(ENVMOTION_BENCH_LIBTORCH "Add paper_fp32_libtorch to the benchmarks (needs libtorch-dev)" OFF)
if(ENVMOTION_BENCH_LIBTORCH)
  find_package(Torch REQUIRED)
  target_link_libraries(envmotion_benchmarks PRIVATE ${TORCH_LIBRARIES})
  target_compile_definitions(envmotion_benchmarks PRIVATE ENVMOTION_BENCH_LIBTORCH=1)
endif()
