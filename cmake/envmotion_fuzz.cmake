# ENVMOTION_FUZZ=ON: libFuzzer harnesses for every parser (tests/fuzz), one executable each,
# built with -fsanitize=fuzzer,address,undefined; ctest label fuzz-smoke runs each over its seeds.
# See docs/fuzzing.md.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR
    "ENVMOTION_FUZZ=ON needs clang (libFuzzer is part of clang's compiler-rt); this build uses "
    "${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION} (${CMAKE_CXX_COMPILER}). "
    "Configure a fresh build folder with -DCMAKE_CXX_COMPILER=clang++-14 (Debian: clang-14 and libclang-rt-14-dev).")
endif()

# Does this clang have the libFuzzer runtime? Fail at configure time, not at link time.
include(CheckCXXSourceCompiles)
set(_em_saved_flags "${CMAKE_REQUIRED_FLAGS}")
set(_em_saved_libs "${CMAKE_REQUIRED_LINK_OPTIONS}")
set(CMAKE_REQUIRED_FLAGS "-fsanitize=fuzzer,address,undefined")
set(CMAKE_REQUIRED_LINK_OPTIONS "-fsanitize=fuzzer,address,undefined")
check_cxx_source_compiles(
  "#include <cstddef>
   #include <cstdint>
   extern \"C\" int LLVMFuzzerTestOneInput(const std::uint8_t*, std::size_t) { return 0; }"
  ENVMOTION_HAVE_LIBFUZZER)
set(CMAKE_REQUIRED_FLAGS "${_em_saved_flags}")
set(CMAKE_REQUIRED_LINK_OPTIONS "${_em_saved_libs}")
if(NOT ENVMOTION_HAVE_LIBFUZZER)
  message(FATAL_ERROR
    "ENVMOTION_FUZZ=ON: ${CMAKE_CXX_COMPILER} cannot link -fsanitize=fuzzer,address,undefined "
    "(the libFuzzer / sanitizer runtimes are missing; Debian: apt-get install libclang-rt-14-dev).")
endif()

# ctest entries need testing enabled even when ENVMOTION_BUILD_TESTS is OFF.
enable_testing()
add_subdirectory("${PROJECT_SOURCE_DIR}/tests/fuzz" "${PROJECT_BINARY_DIR}/tests/fuzz")
