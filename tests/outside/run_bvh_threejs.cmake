# Driver for the three.js BVHLoader check (ctest runs it with cmake -P).
# Exit 77 (skip) only outside CI when node/npm or the data are missing; under CI=true those fail.
set(_ci "$ENV{CI}")
if(DEFINED ENV{ENVMOTION_DATA_DIR} AND NOT "$ENV{ENVMOTION_DATA_DIR}" STREQUAL "")
  set(DATA_DIR "$ENV{ENVMOTION_DATA_DIR}")
endif()
set(_clip "${DATA_DIR}/mocap/cmu/07_01.bvh")
macro(_missing what)
  if(_ci STREQUAL "true")
    message(FATAL_ERROR "outside_bvh_threejs: ${what} (required under CI=true)")
  endif()
  message("outside_bvh_threejs: skipping: ${what}")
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
if(NOT EXISTS "${WORK}/node_modules/three/package.json")
  execute_process(COMMAND "${NPM}" install --no-audit --no-fund --no-save --prefix "${WORK}" "three@${THREE_VERSION}"
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "npm install three@${THREE_VERSION} failed (${rc}):\n${out}\n${err}")
  endif()
endif()
set(_scale 0.056444)
foreach(step
    "${CLI};bvh;convert;${_clip};${WORK}/written.bvh;--fps;30;--drop-first-frame;--scale;${_scale}"
    "${CLI};bvh;positions;${WORK}/written.bvh;--out;${WORK}/envmotion_positions.csv"
    "${NODE};${WORK}/bvh_threejs.mjs;${WORK}/written.bvh;${WORK}/envmotion_positions.csv;${_scale}")
  execute_process(COMMAND ${step} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "step failed (${rc}): ${step}")
  endif()
endforeach()
