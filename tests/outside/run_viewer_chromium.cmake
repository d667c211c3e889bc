# Driver for the view.html browser check (ctest runs it with cmake -P): writes the pages of
# `envmotion drive --html`, `envmotion figure --html` and `envmotion view` for a real CMU clip and
# loads them in headless Chromium (viewer_chromium.mjs). Exit 77 (skip) only outside CI when
# chromium, node, the three.js bundle or the data are missing; under CI=true those fail.
set(_ci "$ENV{CI}")
if(DEFINED ENV{ENVMOTION_DATA_DIR} AND NOT "$ENV{ENVMOTION_DATA_DIR}" STREQUAL "")
  set(DATA_DIR "$ENV{ENVMOTION_DATA_DIR}")
endif()
if(DEFINED ENV{ENVMOTION_THREE_BUNDLE} AND NOT "$ENV{ENVMOTION_THREE_BUNDLE}" STREQUAL "")
  set(THREE_BUNDLE "$ENV{ENVMOTION_THREE_BUNDLE}")
endif()
set(_clip "${DATA_DIR}/mocap/cmu/05_01.bvh")
macro(_missing what)
  if(_ci STREQUAL "true")
    message(FATAL_ERROR "outside_viewer_chromium: ${what} (required under CI=true)")
  endif()
  message("outside_viewer_chromium: skipping: ${what}")
  if(CMAKE_VERSION VERSION_GREATER_EQUAL 3.29)
    cmake_language(EXIT 77)
  endif()
  return()
endmacro()
if(NOT CHROMIUM)
  _missing("chromium not found (tools/install_deps.sh installs Debian's chromium)")
endif()
if(NOT NODE)
  _missing("node not found")
endif()
if(NOT EXISTS "${THREE_BUNDLE}")
  _missing("three.js bundle ${THREE_BUNDLE} not found (tools/install_deps.sh builds it: npm ci + npm run bundle in tools/viewer)")
endif()
if(NOT EXISTS "${_clip}")
  _missing("data file ${_clip} not found (set ENVMOTION_DATA_DIR)")
endif()
set(ENV{ENVMOTION_THREE_BUNDLE} "${THREE_BUNDLE}")
set(_out "${WORK}/viewer")
file(REMOVE_RECURSE "${_out}")
# 4 s of the clip: under the corridor's low ceiling from about 1.5 s on (cheap under the sanitizers).
set(_frames 120)
foreach(step
    "${CLI};drive;--model;${SOURCE_DIR}/examples/models/default.emw;--input;${_clip};--scene;${SOURCE_DIR}/examples/scenes/corridor.json;--frames;${_frames};--out;${_out}/drive;--html"
    "${CLI};figure;--model;${SOURCE_DIR}/examples/models/default.emw;--input;${_clip};--open;${SOURCE_DIR}/examples/scenes/open.json;--obstacle;${SOURCE_DIR}/examples/scenes/corridor.json;--frames;${_frames};--out;${_out}/figure;--html"
    "${CLI};view;${_out}/drive/motion.bvh;--scene;${SOURCE_DIR}/examples/scenes/corridor.json;--out;${_out}/bvh_view.html"
    "${NODE};${WORK}/viewer_chromium.mjs;${CHROMIUM};${_out};${_out}/drive/view.html=${_out}/drive/motion.csv;${_out}/figure/view.html=${_out}/figure/open/motion.csv,${_out}/figure/obstacle/motion.csv;${_out}/bvh_view.html=${_out}/drive/motion.csv")
  execute_process(COMMAND ${step} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "step failed (${rc}): ${step}")
  endif()
endforeach()
