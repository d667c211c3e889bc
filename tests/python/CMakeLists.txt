# The Python tests (pytest, Debian's /usr/bin/python3 with python3-numpy / python3-torch / python3-pytest):
#   python_data      envmotion.data / .rng against the C++ reader and initial weights (numpy only)
#   python_train     PyTorch trainer vs C++ trainer (losses of 25 updates), resume, a Python model in `envmotion drive`;
#                    envmotion.ensemble (K models as one LSTM: PyTorch and `envmotion nn verify` agree);
#                    tools/crossval.py (recipes on several held-out splits, tiny networks on real clips)
#   python_ddp       2 gloo processes under torchrun == 1 process with the same global batch; resume under torchrun
#   python_bindings  the pybind11 module (target envmotion_python): stepping from Python == `envmotion drive`
# torch missing: those tests fail under CI=true and are skipped with a message elsewhere.
if(NOT Python3_EXECUTABLE)
  find_package(Python3 COMPONENTS Interpreter QUIET)
endif()
if(NOT Python3_EXECUTABLE OR NOT TARGET envmotion_cli)
  return()
endif()
set(_em_py_env
  "ENVMOTION_CLI=${PROJECT_BINARY_DIR}/bin/envmotion"
  "ENVMOTION_DATA_DIR=${ENVMOTION_DATA_DIR}"
  "ENVMOTION_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
  "PYTHONDONTWRITEBYTECODE=1")
function(envmotion_python_test name pythonpath)
  add_test(NAME ${name} COMMAND ${Python3_EXECUTABLE} "${CMAKE_CURRENT_SOURCE_DIR}/run_pytest.py" ${ARGN})
  set_tests_properties(${name} PROPERTIES LABELS "python" SKIP_RETURN_CODE 77
    ENVIRONMENT "${_em_py_env};PYTHONPATH=${pythonpath}")
endfunction()
envmotion_python_test(python_data "${PROJECT_SOURCE_DIR}/python" test_data.py)
envmotion_python_test(python_train "${PROJECT_SOURCE_DIR}/python" test_train.py test_ensemble.py test_crossval.py)
envmotion_python_test(python_ddp "${PROJECT_SOURCE_DIR}/python" test_ddp.py)
if(TARGET envmotion_python)
  envmotion_python_test(python_bindings "${PROJECT_BINARY_DIR}/python" test_bindings.py)
endif()
