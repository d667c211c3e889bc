# Compiles every public header on its own in its own translation unit (catches missing includes).
file(GLOB_RECURSE _em_headers CONFIGURE_DEPENDS RELATIVE "${PROJECT_SOURCE_DIR}/include"
     "${PROJECT_SOURCE_DIR}/include/envmotion/*.hpp")
set(_em_tus "")
foreach(_h IN LISTS _em_headers)
  if(_h MATCHES "openni2" AND NOT ENVMOTION_WITH_OPENNI2)
    continue()
  endif()
  # The umbrella alone (18 CPU s, the heaviest) is headers_no_exceptions' translation unit below,
  # included twice there too; compiling it a second time here would check nothing new.
  if(_h STREQUAL "envmotion/envmotion.hpp")
    continue()
  endif()
  string(MAKE_C_IDENTIFIER "${_h}" _id)
  set(_tu "${CMAKE_CURRENT_BINARY_DIR}/${_id}.cpp")
  set(_content "// generated: compiles ${_h} alone\n#include <${_h}>\n#include <${_h}>  // include guard works\nint envmotion_header_test_${_id}() { return 0; }\n")
  if(EXISTS "${_tu}")
    file(READ "${_tu}" _old)
  else()
    set(_old "")
  endif()
  if(NOT _old STREQUAL _content)
    file(WRITE "${_tu}" "${_content}")
  endif()
  list(APPEND _em_tus "${_tu}")
endforeach()
# Nothing here runs, so the check is -fsyntax-only (parse and instantiate, no code generation) and
# the object library is left out of `all`: the ctest entry below is the only place it is compiled.
# (It writes no object files, so every run compiles the headers again, which is the test.)
add_library(envmotion_header_tests OBJECT EXCLUDE_FROM_ALL ${_em_tus})
target_link_libraries(envmotion_header_tests PRIVATE envmotion::envmotion envmotion_project_options)
target_compile_options(envmotion_header_tests PRIVATE -fsyntax-only)
add_test(NAME headers_self_contained
  COMMAND ${CMAKE_COMMAND} --build "${PROJECT_BINARY_DIR}" --target envmotion_header_tests)
set_tests_properties(headers_self_contained PROPERTIES RESOURCE_LOCK envmotion_build_tree LABELS headers)

# Game engines build with -fno-exceptions -fno-rtti: the whole umbrella header must compile there,
# with every error path going through ENVMOTION_THROW's abort branch.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set(_em_noexc_tu "${CMAKE_CURRENT_BINARY_DIR}/umbrella_no_exceptions.cpp")
  file(WRITE "${_em_noexc_tu}.in"
    "// generated: the umbrella header under -fno-exceptions -fno-rtti\n"
    "#include <envmotion/envmotion.hpp>\n#include <envmotion/envmotion.hpp>  // include guard works\n"
    "#if ENVMOTION_HAS_EXCEPTIONS\n#error \"ENVMOTION_HAS_EXCEPTIONS must be 0 under -fno-exceptions\"\n#endif\n"
    "int envmotion_no_exceptions_probe() { return envmotion::version::major; }\n")
  configure_file("${_em_noexc_tu}.in" "${_em_noexc_tu}" COPYONLY)
  add_library(envmotion_header_no_exceptions OBJECT EXCLUDE_FROM_ALL "${_em_noexc_tu}")
  target_link_libraries(envmotion_header_no_exceptions PRIVATE envmotion::envmotion envmotion_project_options)
  target_compile_options(envmotion_header_no_exceptions PRIVATE -fno-exceptions -fno-rtti -fsyntax-only)
  add_test(NAME headers_no_exceptions
    COMMAND ${CMAKE_COMMAND} --build "${PROJECT_BINARY_DIR}" --target envmotion_header_no_exceptions)
  set_tests_properties(headers_no_exceptions PROPERTIES RESOURCE_LOCK envmotion_build_tree LABELS headers)
endif()
