# arm64_build: the nn kernels compile for arm64 NEON with Debian's cross compiler (build only: the
# CI machine cannot run them). src/dispatch/kernels.cpp is compiled to an object (-O2 -Werror: the
# NEON code is generated) and checked to hold the neon namespace; the nn and runtime network headers
# are parsed with -fsyntax-only. The cross compiler does not search /usr/include, so only the
# architecture-independent dependencies (xsimd, Eigen, nlohmann/json) are linked into a folder.
# -DCXX= -DSRC= -DWORK= -DXSIMD_DIR= -DEIGEN_DIR= -DJSON_DIR= -DNM=
file(REMOVE_RECURSE "${WORK}")
file(MAKE_DIRECTORY "${WORK}/inc")
file(CREATE_LINK "${XSIMD_DIR}" "${WORK}/inc/xsimd" SYMBOLIC)
file(CREATE_LINK "${EIGEN_DIR}" "${WORK}/inc/Eigen" SYMBOLIC)
file(CREATE_LINK "${JSON_DIR}" "${WORK}/inc/nlohmann" SYMBOLIC)
set(_flags -std=c++20 -Wall -Wextra -Wpedantic -Wshadow -Werror -I${SRC}/include -isystem ${WORK}/inc)
execute_process(COMMAND "${CXX}" ${_flags} -O2 -DENVMOTION_DISPATCH_LEVEL=native -c "${SRC}/src/dispatch/kernels.cpp"
                        -o "${WORK}/kernels_neon.o" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the nn kernels do not compile for arm64 (${rc})")
endif()
execute_process(COMMAND "${NM}" -C --defined-only "${WORK}/kernels_neon.o" OUTPUT_VARIABLE _syms)
if(NOT _syms MATCHES "envmotion::nn::detail::simd::neon::gemv_arrays<float>")
  message(FATAL_ERROR "the arm64 kernels are not the NEON ones:\n${_syms}")
endif()
file(WRITE "${WORK}/headers.cpp" "#include <envmotion/nn/lstm_dense.hpp>\n#include <envmotion/nn/dynamic_simd_lstm_dense.hpp>\n"
                                 "#include <envmotion/runtime/network.hpp>\n#include <envmotion/sensor/cube_grid.hpp>\n"
                                 "static_assert(envmotion::nn::simd_width == 4, \"NEON: 4 floats\");\nint main() {}\n")
execute_process(COMMAND "${CXX}" ${_flags} -fsyntax-only "${WORK}/headers.cpp" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the nn / runtime network headers do not compile for arm64 (${rc})")
endif()
message(STATUS "arm64: NEON kernels compiled (${WORK}/kernels_neon.o), nn and runtime network headers parse")
