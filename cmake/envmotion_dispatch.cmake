# envmotion_dispatch (alias envmotion::dispatch): the Simd network kernels compiled once per
# instruction set, one chosen at start-up from CPUID (include/envmotion/nn/dispatch.hpp). Linked
# into the compiled parts (CLI, envmotion_c, benchmarks); header-only users never need it.
#
# Only src/dispatch/kernels.cpp (the kernel headers, nothing else) is compiled per level, as one
# small object library each, so the CI pays for the kernels three times, not for the library.
# -march comes after CMAKE_CXX_FLAGS on the command line, so a -march=native build still gets
# exactly these levels (and the same code as the README build: -mtune=generic for all).
option(ENVMOTION_DISPATCH "Build the run-time dispatched kernels for the compiled parts" ${ENVMOTION_IS_TOP_LEVEL})
if(NOT ENVMOTION_DISPATCH)
  return()
endif()

set(_em_dispatch_src "${PROJECT_SOURCE_DIR}/src/dispatch/kernels.cpp")
set(_em_x86 OFF)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set(_em_x86 ON)
  set(ENVMOTION_DISPATCH_LEVELS sse2 avx2 avx512)
  set(_em_march_sse2 x86-64)
  set(_em_march_avx2 x86-64-v3)
  set(_em_march_avx512 x86-64-v4)
else()
  set(ENVMOTION_DISPATCH_LEVELS native)  # one level, the target's own flags (e.g. NEON on arm64)
endif()

add_library(envmotion_dispatch STATIC "${PROJECT_SOURCE_DIR}/src/dispatch/dispatch.cpp")
add_library(envmotion::dispatch ALIAS envmotion_dispatch)
foreach(_lvl IN LISTS ENVMOTION_DISPATCH_LEVELS)
  set(_t envmotion_kernels_${_lvl})
  add_library(${_t} OBJECT "${_em_dispatch_src}")
  target_link_libraries(${_t} PRIVATE envmotion::envmotion envmotion_project_options)
  target_compile_definitions(${_t} PRIVATE ENVMOTION_DISPATCH_LEVEL=${_lvl})
  if(_em_x86)
    target_compile_options(${_t} PRIVATE -march=${_em_march_${_lvl}} -mtune=generic)
  endif()
  set_target_properties(${_t} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_sources(envmotion_dispatch PRIVATE $<TARGET_OBJECTS:${_t}>)
endforeach()
target_link_libraries(envmotion_dispatch PUBLIC envmotion::envmotion PRIVATE envmotion_project_options)
target_compile_definitions(envmotion_dispatch PRIVATE ENVMOTION_DISPATCH_X86=$<BOOL:${_em_x86}>)
set_target_properties(envmotion_dispatch PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The compiled parts use it through make_network (runtime/network.hpp) when this is defined:
# envmotion_use_dispatch(<target>) links it and defines ENVMOTION_RUNTIME_DISPATCH=1.
function(envmotion_use_dispatch target)
  target_link_libraries(${target} PRIVATE $<BUILD_INTERFACE:envmotion_dispatch>)
  target_compile_definitions(${target} PRIVATE ENVMOTION_RUNTIME_DISPATCH=1)
endfunction()
