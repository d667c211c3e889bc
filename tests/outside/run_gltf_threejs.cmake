# Driver for the three.js GLTFLoader check (ctest runs it with cmake -P): export a real CMU clip with
# `envmotion gltf` (.gltf and .glb), write envmotion's FK positions with `envmotion bvh positions`,
# and let gltf_threejs.mjs compare at the sample times; then once more between samples: envmotion
# resamples the clip to 240 fps (slerp / lerp) and three.js interpolates the 120 fps glTF at those
# times. The Khronos glTF-Validator must report no error and no warning on both files. Exit 77 (skip) only outside CI when node/npm or the data are
# missing; under CI=true those fail.
set(_ci "$ENV{CI}")
if(DEFINED ENV{ENVMOTION_DATA_DIR} AND NOT "$ENV{ENVMOTION_DATA_DIR}" STREQUAL "")
  set(DATA_DIR "$ENV{ENVMOTION_DATA_DIR}")
endif()
set(_clip "${DATA_DIR}/mocap/cmu/07_01.bvh")
macro(_missing what)
  if(_ci STREQUAL "true")
    message(FATAL_ERROR "outside_gltf_threejs: ${what} (required under CI=true)")
  endif()
  message("outside_gltf_threejs: skipping: ${what}")
  # cmake_language(EXIT) needs CMake 3.29; older ones stop the script and ctest's
  # SKIP_REGULAR_EXPRESSION on the message above marks the test skipped.
  if(CMAKE_VERSION VERSION_GREATER_EQUAL 3.29)
    cmake_language(EXIT 77)
  endif()
  return()
endmacro()
if(NOT NODE OR NOT NPM)
  _missing("node/npm not found")
endif()
if(NOT EXISTS "${_clip}")
  _missing("data file ${_clip} not found (set ENVMOTION_DATA_DIR)")
endif()
# One npm call for both packages: a later `npm install --no-save` of one would prune the other.
if(NOT EXISTS "${WORK}/node_modules/three/package.json" OR NOT EXISTS "${WORK}/node_modules/gltf-validator/package.json")
  execute_process(COMMAND "${NPM}" install --no-audit --no-fund --no-save --prefix "${WORK}" "three@${THREE_VERSION}"
                          "gltf-validator@${GLTF_VALIDATOR_VERSION}"
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "npm install three@${THREE_VERSION} gltf-validator@${GLTF_VALIDATOR_VERSION} failed (${rc}):\n${out}\n${err}")
  endif()
endif()
set(_scale 0.056444)
foreach(step
    "${CLI};gltf;${_clip};--out;${WORK}/motion.gltf;--scale;${_scale}"
    "${CLI};gltf;${_clip};--out;${WORK}/motion.glb;--scale;${_scale}"
    "${NODE};${WORK}/gltf_validate.mjs;${WORK}/motion.gltf;${WORK}/motion.glb"
    "${CLI};bvh;positions;${_clip};--scale;${_scale};--out;${WORK}/gltf_envmotion_positions.csv"
    "${NODE};${WORK}/gltf_threejs.mjs;${WORK}/motion.gltf;${WORK}/gltf_envmotion_positions.csv;${_scale}"
    "${NODE};${WORK}/gltf_threejs.mjs;${WORK}/motion.glb;${WORK}/gltf_envmotion_positions.csv;${_scale}"
    "${CLI};bvh;convert;${_clip};${WORK}/gltf_240fps.bvh;--fps;240"
    "${CLI};bvh;positions;${WORK}/gltf_240fps.bvh;--scale;${_scale};--out;${WORK}/gltf_envmotion_positions_240fps.csv"
    "${NODE};${WORK}/gltf_threejs.mjs;${WORK}/motion.gltf;${WORK}/gltf_envmotion_positions_240fps.csv;${_scale};csv-times")
  execute_process(COMMAND ${step} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "step failed (${rc}): ${step}")
  endif()
endforeach()
