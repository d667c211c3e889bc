# Outside readers: files envmotion writes, read back by other people's code.
# three.js BVHLoader (node): a BVH written by `envmotion bvh convert` from a real CMU clip must give
# the same world joint positions as envmotion's FK (`envmotion bvh positions`).
find_program(ENVMOTION_NODE node)
find_program(ENVMOTION_NPM npm)
# One pin for three.js: tools/viewer/package.json (what view.html embeds, docs/viewer.md).
file(READ "${PROJECT_SOURCE_DIR}/tools/viewer/package.json" _viewer_pkg)
string(JSON _three_pinned GET "${_viewer_pkg}" dependencies three)
set(ENVMOTION_THREE_VERSION "${_three_pinned}" CACHE STRING "three.js version the BVHLoader check installs from npm")
set(_dir "${CMAKE_CURRENT_BINARY_DIR}")
configure_file(bvh_threejs.mjs "${_dir}/bvh_threejs.mjs" COPYONLY)
configure_file(run_bvh_threejs.cmake "${_dir}/run_bvh_threejs.cmake" COPYONLY)
add_test(NAME outside_bvh_threejs
  COMMAND ${CMAKE_COMMAND}
    -DNODE=${ENVMOTION_NODE} -DNPM=${ENVMOTION_NPM} -DTHREE_VERSION=${ENVMOTION_THREE_VERSION}
    -DCLI=$<TARGET_FILE:envmotion_cli> -DDATA_DIR=${ENVMOTION_DATA_DIR} -DWORK=${_dir}
    -P "${_dir}/run_bvh_threejs.cmake")
set_tests_properties(outside_bvh_threejs PROPERTIES LABELS "outside" SKIP_RETURN_CODE 77 TIMEOUT 300
                     SKIP_REGULAR_EXPRESSION "outside_bvh_threejs: skipping")

# three.js GLTFLoader + AnimationMixer (node): a .gltf and a .glb written by `envmotion gltf` from a
# real CMU clip must give the same world joint positions as envmotion's FK, and the skinned bone
# mesh must follow the joints; the Khronos glTF-Validator (npm) must find no error or warning.
set(ENVMOTION_GLTF_VALIDATOR_VERSION "2.0.0-dev.3.10" CACHE STRING "gltf-validator version the glTF check installs from npm")
configure_file(gltf_threejs.mjs "${_dir}/gltf_threejs.mjs" COPYONLY)
configure_file(gltf_validate.mjs "${_dir}/gltf_validate.mjs" COPYONLY)
configure_file(run_gltf_threejs.cmake "${_dir}/run_gltf_threejs.cmake" COPYONLY)
add_test(NAME outside_gltf_threejs
  COMMAND ${CMAKE_COMMAND}
    -DNODE=${ENVMOTION_NODE} -DNPM=${ENVMOTION_NPM} -DTHREE_VERSION=${ENVMOTION_THREE_VERSION}
    -DGLTF_VALIDATOR_VERSION=${ENVMOTION_GLTF_VALIDATOR_VERSION}
    -DCLI=$<TARGET_FILE:envmotion_cli> -DDATA_DIR=${ENVMOTION_DATA_DIR} -DWORK=${_dir}
    -P "${_dir}/run_gltf_threejs.cmake")
set_tests_properties(outside_gltf_threejs PROPERTIES LABELS "outside" SKIP_RETURN_CODE 77 TIMEOUT 300
                     SKIP_REGULAR_EXPRESSION "outside_gltf_threejs: skipping")
# Both node checks install three.js into the same folder: never run them at the same time.
set_tests_properties(outside_bvh_threejs outside_gltf_threejs PROPERTIES RESOURCE_LOCK envmotion_outside_node_modules)

# view.html in a real browser (docs/viewer.md): the pages `envmotion drive|figure --html` and
# `envmotion view` write for a real CMU clip, loaded from file:// by headless Debian chromium.
find_program(ENVMOTION_CHROMIUM NAMES chromium chromium-browser)
set(ENVMOTION_THREE_BUNDLE "${PROJECT_SOURCE_DIR}/tools/viewer/dist/three-viewer.js" CACHE FILEPATH
    "three.js bundle view.html embeds (tools/install_deps.sh builds it)")
configure_file(viewer_chromium.mjs "${_dir}/viewer_chromium.mjs" COPYONLY)
configure_file(run_viewer_chromium.cmake "${_dir}/run_viewer_chromium.cmake" COPYONLY)
add_test(NAME outside_viewer_chromium
  COMMAND ${CMAKE_COMMAND}
    -DNODE=${ENVMOTION_NODE} -DCHROMIUM=${ENVMOTION_CHROMIUM} -DTHREE_BUNDLE=${ENVMOTION_THREE_BUNDLE}
    -DCLI=$<TARGET_FILE:envmotion_cli> -DDATA_DIR=${ENVMOTION_DATA_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DWORK=${_dir}
    -P "${_dir}/run_viewer_chromium.cmake")
set_tests_properties(outside_viewer_chromium PROPERTIES LABELS "outside" SKIP_RETURN_CODE 77 TIMEOUT 300
                     SKIP_REGULAR_EXPRESSION "outside_viewer_chromium: skipping")
