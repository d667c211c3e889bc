# ctest fuzz_smoke_<name>: runs one harness over its seed corpora (read-only) plus SECONDS of
# fuzzing into a fresh scratch corpus; fails on any finding (crash, sanitizer report, leak,
# timeout, huge allocation). Arguments: FUZZER, WORK, CORPORA ("|"-separated), DICT, SECONDS.
foreach(_v FUZZER WORK CORPORA DICT SECONDS)
  if(NOT DEFINED ${_v})
    message(FATAL_ERROR "run_smoke.cmake: -D${_v}=... is required")
  endif()
endforeach()
string(REPLACE "|" ";" _corpora "${CORPORA}")
foreach(_c IN LISTS _corpora)
  if(NOT IS_DIRECTORY "${_c}")
    message(FATAL_ERROR "fuzz smoke: seed corpus folder ${_c} is missing (build the fuzz_seeds target; is ENVMOTION_DATA_DIR right?)")
  endif()
endforeach()
file(REMOVE_RECURSE "${WORK}")
file(MAKE_DIRECTORY "${WORK}/corpus" "${WORK}/artifacts")
execute_process(
  COMMAND "${FUZZER}" "${WORK}/corpus" ${_corpora}
    -dict=${DICT} -max_total_time=${SECONDS} -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=256
    -seed=1 -print_final_stats=1 -artifact_prefix=${WORK}/artifacts/
  RESULT_VARIABLE _rc
  OUTPUT_VARIABLE _out
  ERROR_VARIABLE _out)
string(REGEX MATCHALL "#[0-9]+[^\n]*DONE[^\n]*" _done "${_out}")
message(STATUS "${_done}")
file(GLOB _artifacts "${WORK}/artifacts/*")
if(NOT _rc EQUAL 0 OR _artifacts)
  message("${_out}")
  message(FATAL_ERROR "fuzz smoke: ${FUZZER} exited with ${_rc}; findings: ${_artifacts}")
endif()
