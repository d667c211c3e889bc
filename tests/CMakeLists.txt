# Tests: one doctest binary per folder of tests/<folder>/test_*.cpp (mirrors include/envmotion/<folder>),
# plus the header, single-header, consumer-project and outside-reader checks.
find_package(doctest 2.4 REQUIRED)

add_library(envmotion_test_main STATIC support/doctest_main.cpp)
target_link_libraries(envmotion_test_main PUBLIC envmotion::envmotion doctest::doctest envmotion_project_options)
target_include_directories(envmotion_test_main PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/support")
target_compile_definitions(envmotion_test_main PUBLIC
  ENVMOTION_TEST_DATA_DIR="${ENVMOTION_DATA_DIR}"
  ENVMOTION_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  ENVMOTION_TEST_BINARY_DIR="${CMAKE_CURRENT_BINARY_DIR}"
  ENVMOTION_TEST_CLI="${PROJECT_BINARY_DIR}/bin/envmotion")
# doctest's "super fast" asserts: each CHECK / REQUIRE is one call into doctest instead of an
# inlined result builder with its own try/catch (same checks and messages; an exception thrown by
# an assert's expression fails the test case instead of that one assert). Test units compile 6-11 %
# faster (test_group2: g++ -O3 127 -> 114 CPU s, clang-asan 195 -> 184 s). Turn it off to have a
# debugger stop at the failing assert's line rather than one frame below it.
option(ENVMOTION_TEST_FAST_ASSERTS "Compile the tests with DOCTEST_CONFIG_SUPER_FAST_ASSERTS" ON)
if(ENVMOTION_TEST_FAST_ASSERTS)
  target_compile_definitions(envmotion_test_main PUBLIC DOCTEST_CONFIG_SUPER_FAST_ASSERTS)
endif()

# One precompiled header (Eigen, nlohmann/json, doctest) shared by every test_<folder> binary: they
# all compile with envmotion_test_main's flags and nothing else.
if(ENVMOTION_PCH)
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/pch_anchor.cpp" "// generated: the object that owns the tests' precompiled header\n")
  add_library(envmotion_test_pch OBJECT "${CMAKE_CURRENT_BINARY_DIR}/pch_anchor.cpp")
  target_link_libraries(envmotion_test_pch PRIVATE envmotion_test_main)
  envmotion_build_speed(envmotion_test_pch PCH <doctest/doctest.h>)
endif()

# A doctest binary of test sources. With ENVMOTION_UNITY (CI) its files compile as one translation
# unit: it parses the library and generates its inline code once instead of once per file or batch
# (clang-asan, runtime + dataset + nn + sensor: 495 CPU s in batches of 4, 344 s as one each;
# docs/DEVELOPING.md). The CLI tests start bin/envmotion, so it is built before the binary is linked.
function(_em_test_binary exe)
  add_executable(${exe} ${ARGN})
  target_link_libraries(${exe} PRIVATE envmotion_test_main)
  envmotion_build_speed(${exe} UNITY BATCH 0 PCH_FROM envmotion_test_pch)
  if(TARGET envmotion_cli)
    # Only the link waits for bin/envmotion (so that building one test target builds the CLI its
    # tests start), not the compile: with add_dependencies the test groups' units, the longest of
    # the build, could not start before the CLI's own unit had finished (clang-asan: 64 s of the
    # build's end on one core).
    set_property(TARGET ${exe} APPEND PROPERTY LINK_DEPENDS "$<TARGET_FILE:envmotion_cli>")
  endif()
endfunction()

# Every folder with test_*.cpp files becomes one ctest entry <folder>, and by default one binary
# test_<folder>. With ENVMOTION_UNITY (CI) the folders of each group in ENVMOTION_TEST_GROUPS
# compile into one binary test_group<N> instead (one unity translation unit: the library's inline
# code is generated once per group instead of once per folder; clang-asan, runtime + dataset + nn +
# train: 270 CPU s as one unit against about 400 s as four, docs/DEVELOPING.md), and each folder's
# ctest entry runs that binary with doctest's --source-file filter on its folder. The folders that
# replace the global operator new (*_alloc) share a group of their own; dispatch and openni2 (other
# libraries) stay binaries of their own. crowd joins the second group here (clang-asan: 243 CPU s
# for test_group2 and test_crowd, 200 s as one unit); without ENVMOTION_UNITY, as in the tsan
# configuration, which builds it alone, it is test_crowd.
set(ENVMOTION_TEST_GROUPS "dataset,train,io,math,cli;runtime,nn,input,sensor,skeleton,crowd;runtime_alloc,nn_alloc" CACHE STRING
  "With ENVMOTION_UNITY: groups (;) of test folders (,) that share one test binary each")
set(ENVMOTION_SKIP_TEST_FOLDERS "" CACHE STRING
  "Test folders (;) this tree does not build or run (the CI's sanitizer configuration: runtime_alloc;nn_alloc, whose allocation counts the gcc configuration checks)")
set(_em_grouped "")
set(_em_group_index 0)
if(ENVMOTION_UNITY)
  foreach(_group IN LISTS ENVMOTION_TEST_GROUPS)
    math(EXPR _em_group_index "${_em_group_index} + 1")
    string(REPLACE "," ";" _members "${_group}")
    set(_group_srcs "")
    set(_group_dirs "")
    foreach(_dir IN LISTS _members)
      if(_dir IN_LIST ENVMOTION_SKIP_TEST_FOLDERS)
        continue()
      endif()
      file(GLOB _srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${_dir}/test_*.cpp")
      if(_srcs)
        list(APPEND _group_srcs ${_srcs})
        list(APPEND _group_dirs ${_dir})
      endif()
    endforeach()
    if(NOT _group_srcs)
      continue()
    endif()
    set(_exe "test_group${_em_group_index}")
    _em_test_binary(${_exe} ${_group_srcs})
    foreach(_dir IN LISTS _group_dirs)
      add_test(NAME ${_dir} COMMAND ${_exe} "--source-file=*/tests/${_dir}/test_*")
      # A filter that selects nothing would pass silently: doctest's summary must count test cases.
      set_tests_properties(${_dir} PROPERTIES LABELS "unit;${_dir}" FAIL_REGULAR_EXPRESSION "test cases: +0 [|]")
      list(APPEND _em_grouped ${_dir})
    endforeach()
  endforeach()
endif()

file(GLOB _em_test_dirs LIST_DIRECTORIES true RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/*")
foreach(_dir IN LISTS _em_test_dirs)
  file(GLOB _srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${_dir}/test_*.cpp")
  if(NOT _srcs OR _dir STREQUAL "single_header" OR _dir IN_LIST _em_grouped OR _dir IN_LIST ENVMOTION_SKIP_TEST_FOLDERS)
    continue()
  endif()
  # Without the adapter its test file compiles to no test case at all: an entry that could not fail.
  if(_dir STREQUAL "openni2" AND NOT ENVMOTION_WITH_OPENNI2)
    message(STATUS "envmotion: no openni2 test entry (ENVMOTION_WITH_OPENNI2=OFF)")
    continue()
  endif()
  set(_exe "test_${_dir}")
  _em_test_binary(${_exe} ${_srcs})
  add_test(NAME ${_dir} COMMAND ${_exe})
  set_tests_properties(${_dir} PROPERTIES LABELS "unit;${_dir}")
endforeach()
# Debian's OpenNI2 file driver can crash in its own playback thread when the machine is busy
# while other tests run beside it (twice in stop 25's CI); alone (0.6 s) it has not in 40 runs.
if(TEST openni2)
  set_tests_properties(openni2 PROPERTIES RUN_SERIAL TRUE)
endif()

# The run-time dispatched kernels (tests/dispatch): linked with envmotion::dispatch, plus a check of
# the per-level objects' symbols and instructions (nm / objdump, well under a second).
if(TARGET test_dispatch)
  if(TARGET envmotion_dispatch)
    target_link_libraries(test_dispatch PRIVATE envmotion_dispatch)
  else()
    message(FATAL_ERROR "tests/dispatch needs ENVMOTION_DISPATCH=ON")
  endif()
  find_program(ENVMOTION_OBJDUMP NAMES objdump)
  if(CMAKE_NM AND ENVMOTION_OBJDUMP)
    set(_em_objs "")
    foreach(_lvl IN LISTS ENVMOTION_DISPATCH_LEVELS)
      list(APPEND _em_objs "${_lvl}=$<TARGET_OBJECTS:envmotion_kernels_${_lvl}>")
    endforeach()
    add_test(NAME dispatch_symbols COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DOBJDUMP=${ENVMOTION_OBJDUMP}
      "-DOBJECTS=${_em_objs}" -P "${CMAKE_CURRENT_SOURCE_DIR}/dispatch/check_symbols.cmake")
    set_tests_properties(dispatch_symbols PROPERTIES LABELS "unit;dispatch")
  endif()
endif()

# arm64 NEON, build only (tests/dispatch/check_arm64.cmake): about 30 CPU s with the cross compiler.
find_program(ENVMOTION_AARCH64_CXX NAMES aarch64-linux-gnu-g++-12)
find_program(ENVMOTION_AARCH64_NM NAMES aarch64-linux-gnu-nm nm)
find_path(_em_xsimd_inc xsimd/xsimd.hpp)
find_path(_em_json_inc nlohmann/json.hpp)
find_path(_em_eigen_inc Eigen/Core PATH_SUFFIXES eigen3)
if(NOT ENVMOTION_SOURCE_CHECKS)
  # (CI: the gcc configuration runs the source checks, clang-asan the header checks)
elseif(ENVMOTION_AARCH64_CXX AND _em_xsimd_inc AND _em_json_inc AND _em_eigen_inc)
  add_test(NAME arm64_build COMMAND ${CMAKE_COMMAND} -DCXX=${ENVMOTION_AARCH64_CXX} -DNM=${ENVMOTION_AARCH64_NM}
    -DSRC=${PROJECT_SOURCE_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/arm64_build -DXSIMD_DIR=${_em_xsimd_inc}/xsimd
    -DEIGEN_DIR=${_em_eigen_inc}/Eigen -DJSON_DIR=${_em_json_inc}/nlohmann
    -P "${CMAKE_CURRENT_SOURCE_DIR}/dispatch/check_arm64.cmake")
  set_tests_properties(arm64_build PROPERTIES LABELS "build;arm64")
elseif("$ENV{CI}" STREQUAL "true")
  message(FATAL_ERROR "arm64_build needs aarch64-linux-gnu-g++-12 (Debian g++-12-aarch64-linux-gnu, tools/install_deps.sh)")
else()
  message(STATUS "arm64_build skipped: no aarch64-linux-gnu-g++-12")
endif()

# .clang-format on every tracked C/C++ file not yet reformatted (tools/check_format.sh): about 2 s.
find_program(ENVMOTION_CLANG_FORMAT NAMES clang-format-14)
if(ENVMOTION_SOURCE_CHECKS AND ENVMOTION_CLANG_FORMAT AND EXISTS "${PROJECT_SOURCE_DIR}/.git")
  add_test(NAME clang_format COMMAND "${PROJECT_SOURCE_DIR}/tools/check_format.sh" "${ENVMOTION_CLANG_FORMAT}")
  set_tests_properties(clang_format PROPERTIES LABELS "format")
elseif(ENVMOTION_SOURCE_CHECKS AND "$ENV{CI}" STREQUAL "true")
  message(FATAL_ERROR "clang_format needs clang-format-14 (Debian clang-format-14, tools/install_deps.sh)")
endif()

# Checks that build a second copy of the library or run other programs over its output. The CI's
# gcc configuration runs them all; the sanitizer configuration turns them off (each would only
# compile the same code again, instrumented: docs/DEVELOPING.md).
option(ENVMOTION_SINGLE_HEADER_TESTS "Build and run the single-header tests (test_single_header, single_header_fresh)" ON)
option(ENVMOTION_CONSUMER_TESTS "Configure and build the three consumer projects under ctest (tests/consumers)" ON)
option(ENVMOTION_OUTSIDE_TESTS "Check the CLI's outputs with outside readers (tests/outside: three.js, glTF-Validator)" ON)

if(ENVMOTION_SINGLE_HEADER_TESTS)
# The single header alone, with no include path to include/: a user who copies one file.
add_executable(test_single_header single_header/test_single_header.cpp)
target_include_directories(test_single_header PRIVATE "${PROJECT_SOURCE_DIR}/single_include")
target_compile_features(test_single_header PRIVATE cxx_std_20)
get_target_property(_em_defs envmotion INTERFACE_COMPILE_DEFINITIONS)
target_compile_definitions(test_single_header PRIVATE ${_em_defs} ENVMOTION_SINGLE_HEADER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(test_single_header PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json doctest::doctest envmotion_project_options)
if(ENVMOTION_TEST_FAST_ASSERTS)
  target_compile_definitions(test_single_header PRIVATE DOCTEST_CONFIG_SUPER_FAST_ASSERTS)
endif()
if(ENVMOTION_BUILD_CHECKS_O0)
  target_compile_options(test_single_header PRIVATE -O0)
endif()
if(ENVMOTION_USE_XSIMD)
  target_link_libraries(test_single_header PRIVATE xsimd)
endif()
add_test(NAME single_header COMMAND test_single_header)

# The checked-in single header must equal what tools/amalgamate.py generates now.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME single_header_fresh
  COMMAND ${Python3_EXECUTABLE} "${PROJECT_SOURCE_DIR}/tools/amalgamate.py" --check)
endif()

if(ENVMOTION_HEADER_TESTS)
  add_subdirectory(headers)
endif()
# The tests again under -fno-exceptions -fno-rtti, and error paths that must abort with their message.
add_subdirectory(no_exceptions)
add_subdirectory(c_api)  # the C ABI from C99 and C# (only with ENVMOTION_BUILD_C_API)
option(ENVMOTION_PYTHON_TESTS "Run the Python tests (pytest: the PyTorch trainer, DDP, the pybind11 module; tests/python)" ON)
if(ENVMOTION_PYTHON_TESTS)
  add_subdirectory(python)
endif()
if(ENVMOTION_CONSUMER_TESTS)
  add_subdirectory(consumers)
endif()
if(ENVMOTION_OUTSIDE_TESTS AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/outside/CMakeLists.txt" AND TARGET envmotion_cli)
  add_subdirectory(outside)
endif()
