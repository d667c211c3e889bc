# envmotion: header-only C++20 library driving a whole-body avatar from upper-body pose + environment sensor.
cmake_minimum_required(VERSION 3.20)

# The version lives in include/envmotion/version.hpp only; parse it from there.
file(READ "${CMAKE_CURRENT_SOURCE_DIR}/include/envmotion/version.hpp" _em_version_hpp)
string(REGEX MATCH "ENVMOTION_VERSION_MAJOR ([0-9]+)" _ "${_em_version_hpp}")
set(_em_major "${CMAKE_MATCH_1}")
string(REGEX MATCH "ENVMOTION_VERSION_MINOR ([0-9]+)" _ "${_em_version_hpp}")
set(_em_minor "${CMAKE_MATCH_1}")
string(REGEX MATCH "ENVMOTION_VERSION_PATCH ([0-9]+)" _ "${_em_version_hpp}")
set(_em_patch "${CMAKE_MATCH_1}")

project(envmotion VERSION ${_em_major}.${_em_minor}.${_em_patch} LANGUAGES CXX)

if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(ENVMOTION_IS_TOP_LEVEL ON)
else()
  set(ENVMOTION_IS_TOP_LEVEL OFF)
endif()

option(ENVMOTION_BUILD_TESTS "Build the envmotion tests" ${ENVMOTION_IS_TOP_LEVEL})
option(ENVMOTION_BUILD_EXAMPLES "Build the example programs (including bin/envmotion)" ${ENVMOTION_IS_TOP_LEVEL})
option(ENVMOTION_BUILD_BENCHMARKS "Build the Google Benchmark binary" ${ENVMOTION_IS_TOP_LEVEL})
option(ENVMOTION_INSTALL "Generate install and export rules" ${ENVMOTION_IS_TOP_LEVEL})
option(ENVMOTION_USE_XSIMD "Use xsimd for the backend::Simd kernels (else portable scalar fallback)" ${ENVMOTION_IS_TOP_LEVEL})
option(ENVMOTION_WITH_OPENNI2 "Build the optional OpenNI2 input adapter" OFF)
option(ENVMOTION_HEADER_TESTS "Compile every public header on its own, and the umbrella under -fno-exceptions (part of the tests)" ${ENVMOTION_IS_TOP_LEVEL})
option(ENVMOTION_SOURCE_CHECKS "Checks of the source tree that do not use this tree's compiler: the arm64 NEON cross build and clang-format (part of the tests)" ${ENVMOTION_IS_TOP_LEVEL})
option(ENVMOTION_WERROR "Treat warnings as errors in the project's own targets" OFF)
set(ENVMOTION_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder holding mocap/ and kinect/ (real data used by tests and examples; never copied into the repo)")

# Before any install-interface path is formed (CMAKE_INSTALL_INCLUDEDIR below).
include(GNUInstallDirs)
include(cmake/envmotion_dependencies.cmake)
include(cmake/envmotion_build_speed.cmake)  # unity builds + precompiled headers for our own binaries

add_library(envmotion INTERFACE)
add_library(envmotion::envmotion ALIAS envmotion)
target_compile_features(envmotion INTERFACE cxx_std_20)
target_include_directories(envmotion INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(envmotion INTERFACE Eigen3::Eigen nlohmann_json::nlohmann_json)
if(ENVMOTION_USE_XSIMD)
  target_link_libraries(envmotion INTERFACE xsimd)
  target_compile_definitions(envmotion INTERFACE ENVMOTION_HAS_XSIMD=1)
else()
  target_compile_definitions(envmotion INTERFACE ENVMOTION_HAS_XSIMD=0)
endif()

# Flags for the project's own binaries (never forced on consumers).
add_library(envmotion_project_options INTERFACE)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(envmotion_project_options INTERFACE -Wall -Wextra -Wpedantic -Wshadow
    $<$<BOOL:${ENVMOTION_WERROR}>:-Werror>)
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC fuses a * b + c into one FMA wherever its optimiser sees both after inlining
  # (-ffp-contract=fast, GCC's default outside ISO C), so the same inline function can round
  # differently in two binaries that inline it differently: the Python module (-fPIC) and the CLI
  # differed in the last bit of a toe position. The project's binaries promise bit-identical
  # results across them (Python vs `envmotion drive`, C ABI vs C++, crowd vs drivers): no implicit
  # contraction. The Simd kernels and Eigen fuse explicitly and are unaffected; clang's default
  # (fuse within one source expression only) is already the same in every binary.
  target_compile_options(envmotion_project_options INTERFACE -ffp-contract=off)
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports -Wmaybe-uninitialized inside its own AVX-512 intrinsic headers whenever Eigen or
  # xsimd code is inlined with -march=native (GCC bug 105593, fixed in GCC 13). clang 14 keeps
  # checking uninitialised use in CI.
  target_compile_options(envmotion_project_options INTERFACE -Wno-maybe-uninitialized)
  # GCC 12 at -O3 also reports std::string concatenation inside libstdc++'s char_traits::copy as a
  # memcpy out of bounds (-Warray-bounds, -Wstringop-overflow, -Wstringop-overread, -Wrestrict),
  # depending on what else was inlined: with the precompiled header (cmake/envmotion_build_speed.cmake)
  # `std::string(...) + " " + args` in tests/nn/test_cli.cpp and tests/sensor/test_cli_sensor.cpp,
  # and cmd_sensor.cpp inside a unity batch, tripped them. False positives of GCC 12 in libstdc++
  # (gone in GCC 13); clang 14 keeps -Warray-bounds on, and ASan checks real overflows at run time.
  target_compile_options(envmotion_project_options INTERFACE -Wno-array-bounds -Wno-stringop-overflow
    -Wno-stringop-overread -Wno-restrict)
endif()

# envmotion::openni2, only with ENVMOTION_WITH_OPENNI2=ON (the core never depends on it).
include(cmake/envmotion_openni2.cmake)
include(cmake/envmotion_dispatch.cmake)  # envmotion_dispatch: run-time chosen Simd kernels (nn/dispatch.hpp)
include(cmake/envmotion_c_api.cmake)  # envmotion_c: the C ABI shared library (docs/c_api.md)

# Debian's interpreter: its python3-torch / numpy / pytest / pybind11 are what the Python tests and
# the bindings use (a python3 earlier on PATH, e.g. pyenv's, has none of them). Top level only: a
# project that adds envmotion with add_subdirectory keeps its own Python.
if(ENVMOTION_IS_TOP_LEVEL AND NOT DEFINED Python3_EXECUTABLE AND EXISTS "/usr/bin/python3")
  set(Python3_EXECUTABLE "/usr/bin/python3" CACHE FILEPATH "Python 3 for the bindings and the Python tests")
endif()

# envmotion_python: pybind11 bindings of the runtime plus the pure-Python package, in build/python
# (docs/python.md). On at top level when Debian's pybind11-dev (CMake config) and the Python headers are found.
if(ENVMOTION_IS_TOP_LEVEL OR ENVMOTION_BUILD_PYTHON)
  find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
  if(Python3_Development.Module_FOUND)
    set(PYBIND11_FINDPYTHON ON)
    find_package(pybind11 CONFIG QUIET)
  endif()
endif()
if(ENVMOTION_IS_TOP_LEVEL AND pybind11_FOUND)
  set(_em_python_default ON)
else()
  set(_em_python_default OFF)
endif()
option(ENVMOTION_BUILD_PYTHON "Build the pybind11 module envmotion_python into build/python (pybind11-dev, python3-dev)" ${_em_python_default})
if(ENVMOTION_BUILD_PYTHON)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "ENVMOTION_BUILD_PYTHON=ON needs pybind11's CMake package and the Python headers (Debian: pybind11-dev python3-dev)")
  endif()
  add_subdirectory(python)
endif()

if(ENVMOTION_INSTALL)
  include(cmake/envmotion_install.cmake)
endif()

if(ENVMOTION_BUILD_TESTS OR ENVMOTION_BUILD_EXAMPLES OR ENVMOTION_BUILD_BENCHMARKS)
  set(CMAKE_RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")
endif()

# Order matters for the build's length: Ninja starts jobs roughly in this order, and the CLI and
# the benchmarks are the longest translation units of a unity (CI) build (~130 s and ~100 s), so
# they go before the many test binaries instead of running alone at the end.
if(ENVMOTION_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(ENVMOTION_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(ENVMOTION_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# libFuzzer harnesses for every parser (clang only; docs/fuzzing.md).
option(ENVMOTION_FUZZ "Build the libFuzzer harnesses (tests/fuzz) and the fuzz-smoke ctest label (clang)" OFF)
if(ENVMOTION_FUZZ)
  include(cmake/envmotion_fuzz.cmake)
endif()
