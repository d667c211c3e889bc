# The C ABI (envmotion_c) tested from C99 and from C# under Mono (docs/c_api.md).
#   c_api_reference      the C++ driver's output on the shared input pattern -> reference.txt (fixture)
#   c_api_no_alloc       5000 frames through the C API allocate nothing after warm-up
#   c_api_threads        4 drivers on one model on 4 threads = sequential runs; last error per thread
#   c_api_crowd          em_crowd on 2 threads = em_drivers bit for bit, no allocation per step, scenes
#                        replaced from another thread while it steps
#   c_api_c99            tests/c_api/test_c_api.c, strict C99, against reference.txt
#   c_api_*_default      the reference and the C99 test again on the shipped default.emw
#   c_api_exports        the library exports the em_* functions and nothing else
#   c_api_csharp         P/Invoke from C# (mcs + mono); SKIP (77) without Mono unless CI=true
if(NOT TARGET envmotion_c)  # ENVMOTION_BUILD_C_API=OFF
  return()
endif()
include(CheckLanguage)
check_language(C)
if(NOT CMAKE_C_COMPILER)
  message(STATUS "envmotion: no C compiler, the C API tests are not built")
  return()
endif()
enable_language(C)

set(_em_model "${PROJECT_SOURCE_DIR}/examples/models/fast.emw")
set(_em_ref "${CMAKE_CURRENT_BINARY_DIR}/reference.txt")

add_executable(c_api_reference c_api_reference.cpp)
target_link_libraries(c_api_reference PRIVATE envmotion_c envmotion::envmotion envmotion_project_options)
target_include_directories(c_api_reference PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}/tests/support")
if(TARGET envmotion_dispatch)
  # The C++ side of the comparison runs the same dispatched kernels as envmotion_c (bit-identical
  # results; a README build would otherwise compare SSE2 compiled shapes with AVX-512 ones).
  envmotion_use_dispatch(c_api_reference)
endif()
add_test(NAME c_api_reference COMMAND c_api_reference --write "${_em_model}" "${_em_ref}")
set_tests_properties(c_api_reference PROPERTIES FIXTURES_SETUP em_c_api_reference LABELS "unit;c_api")
add_test(NAME c_api_no_alloc COMMAND c_api_reference --check-allocations "${_em_model}")
set_tests_properties(c_api_no_alloc PROPERTIES LABELS "unit;c_api")
find_package(Threads REQUIRED)
target_link_libraries(c_api_reference PRIVATE Threads::Threads)
add_test(NAME c_api_threads COMMAND c_api_reference --threads "${_em_model}")
set_tests_properties(c_api_threads PROPERTIES LABELS "unit;c_api")
add_test(NAME c_api_crowd COMMAND c_api_reference --crowd "${_em_model}")
set_tests_properties(c_api_crowd PROPERTIES LABELS "unit;c_api")

add_executable(test_c_api_c99 test_c_api.c)
target_link_libraries(test_c_api_c99 PRIVATE envmotion_c)
if(NOT WIN32)
  target_link_libraries(test_c_api_c99 PRIVATE m)
endif()
target_include_directories(test_c_api_c99 PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
# Linked by the C++ compiler with CMAKE_CXX_FLAGS, so a sanitized envmotion_c (e.g. the clang-asan CI
# configuration, CMAKE_CXX_FLAGS=-fsanitize=...) gets its runtime; the C code itself is plain C99.
set_target_properties(test_c_api_c99 PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF LINKER_LANGUAGE CXX)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(test_c_api_c99 PRIVATE -std=c99 -Wall -Wextra -pedantic -Werror)
endif()
target_compile_definitions(test_c_api_c99 PRIVATE EMT_DEFAULT_MODEL="${_em_model}" EMT_DEFAULT_REFERENCE="${_em_ref}")
add_test(NAME c_api_c99 COMMAND test_c_api_c99 "${_em_model}" "${_em_ref}")
set_tests_properties(c_api_c99 PROPERTIES FIXTURES_REQUIRED em_c_api_reference LABELS "unit;c_api")
# The same two on the shipped default.emw: an ensemble whose members take the ceiling-drop inputs,
# which the C API's driver computes from the scene and the root stream as the C++ one does.
set(_em_default "${PROJECT_SOURCE_DIR}/examples/models/default.emw")
set(_em_default_ref "${CMAKE_CURRENT_BINARY_DIR}/reference_default.txt")
add_test(NAME c_api_reference_default COMMAND c_api_reference --write "${_em_default}" "${_em_default_ref}")
set_tests_properties(c_api_reference_default PROPERTIES FIXTURES_SETUP em_c_api_reference_default LABELS "unit;c_api")
add_test(NAME c_api_c99_default COMMAND test_c_api_c99 "${_em_default}" "${_em_default_ref}")
set_tests_properties(c_api_c99_default PROPERTIES FIXTURES_REQUIRED em_c_api_reference_default LABELS "unit;c_api")

# The dynamic symbol table: em_* only (version script cmake/envmotion_c.map).
find_program(ENVMOTION_NM NAMES nm)
if(ENVMOTION_NM AND NOT WIN32 AND NOT APPLE)
  add_test(NAME c_api_exports COMMAND ${CMAKE_COMMAND} -DNM=${ENVMOTION_NM} -DLIB=$<TARGET_FILE:envmotion_c>
    -DHEADER=${PROJECT_SOURCE_DIR}/include/envmotion/c_api.h -P "${CMAKE_CURRENT_SOURCE_DIR}/check_exports.cmake")
  set_tests_properties(c_api_exports PROPERTIES LABELS "unit;c_api")
endif()

# C# through P/Invoke, the way Unity calls native plugins. Not with a sanitized library: mono cannot
# load it without preloading the sanitizer runtime into mono itself.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  message(STATUS "envmotion: c_api_csharp is not registered (sanitized build: ${CMAKE_CXX_FLAGS})")
  return()
endif()
add_test(NAME c_api_csharp COMMAND sh "${CMAKE_CURRENT_SOURCE_DIR}/run_csharp.sh" "${CMAKE_CURRENT_SOURCE_DIR}/CApiTest.cs"
  "${CMAKE_CURRENT_BINARY_DIR}/csharp" $<TARGET_FILE:envmotion_c> "${_em_model}" "${_em_ref}")
set_tests_properties(c_api_csharp PROPERTIES FIXTURES_REQUIRED em_c_api_reference SKIP_RETURN_CODE 77 LABELS "unit;c_api;csharp")
