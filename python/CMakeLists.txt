# envmotion_python: the pybind11 module envmotion._envmotion (one translation unit), built into
# <build>/python/envmotion/ next to copies of the pure-Python package, so that
# `PYTHONPATH=<build>/python /usr/bin/python3 -c "import envmotion"` finds both (docs/python.md).
# NO_EXTRAS: no LTO (-flto would re-optimise the runtime differently from the CLI, and results must match it bit for bit), no strip.
pybind11_add_module(envmotion_python MODULE NO_EXTRAS envmotion_python.cpp)
set_target_properties(envmotion_python PROPERTIES
  OUTPUT_NAME _envmotion
  LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/python/envmotion"
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
target_link_libraries(envmotion_python PRIVATE envmotion::envmotion envmotion_project_options)
if(ENVMOTION_BUILD_CHECKS_O0)  # cmake/envmotion_build_speed.cmake; the network kernels stay optimised (dispatch)
  target_compile_options(envmotion_python PRIVATE -O0)
endif()
if(TARGET envmotion_dispatch)
  envmotion_use_dispatch(envmotion_python)  # the network kernels chosen from CPUID, as in the CLI (nn/dispatch.hpp)
endif()
# The pure-Python files, copied when they change.
file(GLOB _em_py CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/envmotion/*.py")
set(_em_py_out "")
foreach(_f IN LISTS _em_py)
  get_filename_component(_n "${_f}" NAME)
  set(_o "${PROJECT_BINARY_DIR}/python/envmotion/${_n}")
  add_custom_command(OUTPUT "${_o}" COMMAND ${CMAKE_COMMAND} -E copy_if_different "${_f}" "${_o}" DEPENDS "${_f}" VERBATIM)
  list(APPEND _em_py_out "${_o}")
endforeach()
add_custom_target(envmotion_python_files DEPENDS ${_em_py_out})
add_dependencies(envmotion_python envmotion_python_files)
