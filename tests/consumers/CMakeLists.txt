# Three tiny consumer projects, each configured and built by ctest the way a user integrates envmotion.
set(_em_consumer_args
  --build-generator "${CMAKE_GENERATOR}"
  --build-options
    "-DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}"
    "-DCMAKE_BUILD_TYPE=Release"
    "-DENVMOTION_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
    "-Denvmotion_DIR=${PROJECT_BINARY_DIR}")
# ENVMOTION_BUILD_CHECKS_O0 (cmake/envmotion_build_speed.cmake): still Release (NDEBUG), without the
# optimiser; they check the integration, not the code generation (umbrella unit 31 -> 18 CPU s).
if(ENVMOTION_BUILD_CHECKS_O0)
  list(APPEND _em_consumer_args "-DCMAKE_CXX_FLAGS_RELEASE=-O0 -DNDEBUG")
endif()
foreach(_kind add_subdirectory find_package fetchcontent)
  add_test(NAME consumer_${_kind}
    COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test
      "${CMAKE_CURRENT_SOURCE_DIR}/${_kind}" "${CMAKE_CURRENT_BINARY_DIR}/${_kind}"
      ${_em_consumer_args}
      --test-command "${CMAKE_CURRENT_BINARY_DIR}/${_kind}/consumer")
  set_tests_properties(consumer_${_kind} PROPERTIES LABELS "consumer")
endforeach()

# An installed prefix (cmake --install to a folder of the build tree), then a C++ and a C consumer
# built against it with find_package only: the include directory and envmotion::c must come from
# the package. Cheap (one light header, one C file): about 3 s.
if(ENVMOTION_INSTALL AND TARGET envmotion_c)
  enable_language(C)
  add_test(NAME consumer_installed
    COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DPREFIX=${CMAKE_CURRENT_BINARY_DIR}/installed_prefix
      -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/installed -DWORK=${CMAKE_CURRENT_BINARY_DIR}/installed
      "-DGENERATOR=${CMAKE_GENERATOR}" -DCXX=${CMAKE_CXX_COMPILER} -DCC=${CMAKE_C_COMPILER}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/install_and_build.cmake)
  set_tests_properties(consumer_installed PROPERTIES LABELS "consumer")
endif()
