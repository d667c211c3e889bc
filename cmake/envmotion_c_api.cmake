# envmotion_c (alias envmotion::c): the C ABI of include/envmotion/c_api.h as a small shared library,
# the only compiled part of envmotion (optional). Symbols are hidden except the em_* API.
option(ENVMOTION_BUILD_C_API "Build the C ABI shared library envmotion_c (include/envmotion/c_api.h)" ${ENVMOTION_IS_TOP_LEVEL})
if(NOT ENVMOTION_BUILD_C_API)
  return()
endif()

add_library(envmotion_c SHARED "${PROJECT_SOURCE_DIR}/cmake/envmotion_c.cpp")
add_library(envmotion::c ALIAS envmotion_c)
target_link_libraries(envmotion_c PRIVATE envmotion::envmotion $<BUILD_INTERFACE:envmotion_project_options>)
target_include_directories(envmotion_c PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_definitions(envmotion_c PRIVATE ENVMOTION_C_BUILDING=1)
if(TARGET envmotion_dispatch)
  envmotion_use_dispatch(envmotion_c)  # the kernels chosen from CPUID at start-up (nn/dispatch.hpp)
endif()
set_target_properties(envmotion_c PROPERTIES
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}
  EXPORT_NAME c)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang" AND NOT APPLE AND NOT WIN32)
  # -fvisibility=hidden alone still exports weak instantiations of libstdc++ templates (declared with
  # default visibility): the version script keeps the dynamic symbol table to em_*.
  set(_em_c_map "${PROJECT_SOURCE_DIR}/cmake/envmotion_c.map")
  # (No --no-undefined: clang links the sanitizer runtimes into executables only, so a sanitized
  # shared library has undefined __asan_* symbols until the program loads.)
  target_link_options(envmotion_c PRIVATE "LINKER:--version-script=${_em_c_map}")
  set_property(TARGET envmotion_c APPEND PROPERTY LINK_DEPENDS "${_em_c_map}")
endif()

if(ENVMOTION_INSTALL)
  # The header is installed with the rest of include/ (cmake/envmotion_install.cmake).
  install(TARGETS envmotion_c EXPORT envmotion_cTargets
    LIBRARY DESTINATION "${CMAKE_INSTALL_LIBDIR}"
    ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}"
    RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
  install(EXPORT envmotion_cTargets NAMESPACE envmotion:: DESTINATION "${CMAKE_INSTALL_DATADIR}/cmake/envmotion")
endif()
