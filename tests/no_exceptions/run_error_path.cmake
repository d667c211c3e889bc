# ctest driver (cmake -P) for one error path: the exceptions build's what() must be non-empty, and
# the -fno-exceptions build must die (not exit) with exactly that text on stderr.
# Inputs: WITH (exceptions binary), WITHOUT (-fno-exceptions binary), CASE.
execute_process(COMMAND "${WITH}" "${CASE}" RESULT_VARIABLE rc_with OUTPUT_VARIABLE expected ERROR_VARIABLE err_with)
string(STRIP "${expected}" expected)
if(NOT rc_with EQUAL 0 OR NOT expected MATCHES "^\\[envmotion\\.[a-z_]+\\] .+")
  message(FATAL_ERROR "with exceptions, case ${CASE}: exit ${rc_with}, expected an envmotion error on stdout, got:\n${expected}\n${err_with}")
endif()
execute_process(COMMAND "${WITHOUT}" "${CASE}" RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
# A signal death is reported as a string ("Child aborted", "Subprocess aborted", ...), never a number.
if(rc MATCHES "^[0-9]+$")
  message(FATAL_ERROR "-fno-exceptions, case ${CASE}: exited with code ${rc} instead of aborting\nstderr:\n${err}")
endif()
string(FIND "${err}" "${expected}\n" at)
if(at EQUAL -1)
  message(FATAL_ERROR "-fno-exceptions, case ${CASE}: stderr lacks the error message\nexpected: ${expected}\nstderr:\n${err}")
endif()
message(STATUS "case ${CASE}: aborted (${rc}) with: ${expected}")
