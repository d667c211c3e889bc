# bin/envmotion: main.cpp dispatches to subcommands; each cmd_<group>.cpp registers its own.
file(GLOB _em_cli_srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp")
add_executable(envmotion_cli main.cpp ${_em_cli_srcs})
set_target_properties(envmotion_cli PROPERTIES OUTPUT_NAME envmotion)
target_link_libraries(envmotion_cli PRIVATE envmotion::envmotion envmotion_project_options)
# One unity translation unit with ENVMOTION_UNITY (CI): clang-asan 156 CPU s against 251 s in
# batches of 4. Tests depend on the CLI, so this long job starts early and does not end the build.
envmotion_build_speed(envmotion_cli UNITY BATCH 0)
if(TARGET envmotion_dispatch)
  envmotion_use_dispatch(envmotion_cli)
endif()
target_compile_definitions(envmotion_cli PRIVATE ENVMOTION_DEFAULT_DATA_DIR="${ENVMOTION_DATA_DIR}")
# view.html (docs/viewer.md) embeds the three.js bundle tools/install_deps.sh builds in tools/viewer;
# the CLI reads it when it writes a page ($ENVMOTION_THREE_BUNDLE overrides the path) and checks
# its version against the one pinned in tools/viewer/package.json.
file(READ "${PROJECT_SOURCE_DIR}/tools/viewer/package.json" _em_viewer_pkg)
string(JSON _em_three_pinned GET "${_em_viewer_pkg}" dependencies three)
target_compile_definitions(envmotion_cli PRIVATE
  ENVMOTION_DEFAULT_THREE_BUNDLE="${PROJECT_SOURCE_DIR}/tools/viewer/dist/three-viewer.js"
  ENVMOTION_THREE_PINNED_VERSION="${_em_three_pinned}")
