# The library's tests again under -fno-exceptions -fno-rtti (how game engines build), where every
# ENVMOTION_THROW prints its message and aborts (error.hpp).
#
# test_no_exceptions: the test files of the folders below, compiled into one doctest binary with
# DOCTEST_CONFIG_NO_EXCEPTIONS_BUT_WITH_ALL_ASSERTS. doctest's CHECK_THROWS* and the project's
# ENVMOTION_CHECK_THROWS_WITH_SUBSTR compile to nothing there (their operand would abort); every
# other check of those test cases runs. Files that cannot compile without exceptions (try/catch,
# throw, typeid, dynamic_cast) or that only drive the CLI (built with exceptions) are left out;
# configure prints which.
# error_path_<case>: a parser on bad input must abort with the same message the exceptions build
# throws (error_paths.cpp, run_error_path.cmake).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  return()
endif()
option(ENVMOTION_NO_EXCEPTIONS_TESTS "Build and run test_no_exceptions (the tests again under -fno-exceptions -fno-rtti)" ON)
set(_em_noexc_folders math skeleton io sensor nn input)

set(_em_noexc_flags -fno-exceptions -fno-rtti)
if(ENVMOTION_NO_EXCEPTIONS_TESTS)
  set(_em_noexc_srcs "")
  set(_em_noexc_skipped "")
  foreach(_folder IN LISTS _em_noexc_folders)
    file(GLOB _files CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/../${_folder}/test_*.cpp")
    foreach(_f IN LISTS _files)
      get_filename_component(_name "${_f}" NAME)
      file(STRINGS "${_f}" _needs_exceptions REGEX "(^|[^A-Za-z0-9_])(try|catch|throw|typeid|dynamic_cast)[ ({;]")
      file(STRINGS "${_f}" _runs_cli REGEX "cli_runner\\.hpp|ENVMOTION_TEST_CLI")
      if(_runs_cli)
        list(APPEND _em_noexc_skipped "${_folder}/${_name} (runs the CLI)")
      elseif(_needs_exceptions)
        list(APPEND _em_noexc_skipped "${_folder}/${_name} (uses try/catch/throw/RTTI)")
      else()
        list(APPEND _em_noexc_srcs "${_f}")
      endif()
    endforeach()
  endforeach()
  list(JOIN _em_noexc_skipped ", " _skipped_text)
  message(STATUS "envmotion: test_no_exceptions leaves out ${_skipped_text}")

  add_executable(test_no_exceptions "${CMAKE_CURRENT_SOURCE_DIR}/../support/doctest_main.cpp" ${_em_noexc_srcs})
  target_link_libraries(test_no_exceptions PRIVATE envmotion::envmotion doctest::doctest envmotion_project_options)
  target_include_directories(test_no_exceptions PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/../support")
  get_target_property(_em_test_defs envmotion_test_main INTERFACE_COMPILE_DEFINITIONS)
  target_compile_definitions(test_no_exceptions PRIVATE ${_em_test_defs} DOCTEST_CONFIG_NO_EXCEPTIONS_BUT_WITH_ALL_ASSERTS)
  # Operands of the compiled-out throw checks (bad inputs, helpers) are otherwise unused.
  target_compile_options(test_no_exceptions PRIVATE ${_em_noexc_flags}
    -Wno-unused-variable -Wno-unused-but-set-variable -Wno-unused-function -Wno-unused-local-typedefs)
  # Each of these files is compiled a second time here, with other flags (objects cannot be shared
  # between the two builds), so the dependency headers are precompiled once for the ~20 files.
  # doctest_main.cpp defines DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN before including doctest: it goes
  # without the precompiled header.
  set_source_files_properties("${CMAKE_CURRENT_SOURCE_DIR}/../support/doctest_main.cpp" TARGET_DIRECTORY test_no_exceptions
    PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
  if(NOT ENVMOTION_UNITY)  # one unity unit below (doctest_main.cpp goes without): no gain from a PCH
    envmotion_build_speed(test_no_exceptions PCH <doctest/doctest.h>)
  endif()
  # With ENVMOTION_UNITY (CI): all these files as one unity translation unit (file-local names are
  # unique across the six folders, as in the grouped test binaries of tests/CMakeLists.txt; gcc:
  # one unit per folder took 101 CPU s); doctest_main.cpp stays alone (no UNITY_GROUP).
  if(ENVMOTION_UNITY)
    set_target_properties(test_no_exceptions PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
    foreach(_f IN LISTS _em_noexc_srcs)
      set_source_files_properties("${_f}" TARGET_DIRECTORY test_no_exceptions PROPERTIES UNITY_GROUP "noexc")
    endforeach()
  endif()
  add_test(NAME no_exceptions COMMAND test_no_exceptions)
  set_tests_properties(no_exceptions PROPERTIES LABELS "unit;no_exceptions")
endif()

foreach(_variant with without)
  add_executable(error_paths_${_variant} error_paths.cpp)
  target_link_libraries(error_paths_${_variant} PRIVATE envmotion::envmotion envmotion_project_options)
  if(ENVMOTION_BUILD_CHECKS_O0)  # one bad file each (cmake/envmotion_build_speed.cmake)
    target_compile_options(error_paths_${_variant} PRIVATE -O0)
  endif()
endforeach()
target_compile_options(error_paths_without PRIVATE ${_em_noexc_flags})
foreach(_case bvh scene_json model)
  add_test(NAME error_path_${_case}
    COMMAND ${CMAKE_COMMAND} -DWITH=$<TARGET_FILE:error_paths_with> -DWITHOUT=$<TARGET_FILE:error_paths_without>
      -DCASE=${_case} -P "${CMAKE_CURRENT_SOURCE_DIR}/run_error_path.cmake")
  set_tests_properties(error_path_${_case} PROPERTIES LABELS "no_exceptions")
endforeach()
