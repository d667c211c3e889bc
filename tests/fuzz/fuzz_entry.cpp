// The libFuzzer entry points of one fuzz_<name> binary: they forward to the harness functions that
// ENVMOTION_FUZZ_TEST_ONE_INPUT / ENVMOTION_FUZZ_INITIALIZE (fuzz_common.hpp) define in the
// fuzz_harnesses library. Compiled once per harness with ENVMOTION_FUZZ_NAME=<name> and
// ENVMOTION_FUZZ_HAS_INIT=0 or 1 (tests/fuzz/CMakeLists.txt).
// SPDX-License-Identifier: MIT
#include <cstddef>
#include <cstdint>

#if !defined(ENVMOTION_FUZZ_NAME) || !defined(ENVMOTION_FUZZ_HAS_INIT)
#error "fuzz_entry.cpp needs -DENVMOTION_FUZZ_NAME=<harness> and -DENVMOTION_FUZZ_HAS_INIT=0|1"
#endif

#define ENVMOTION_FUZZ_CAT_(a, b) a##b
#define ENVMOTION_FUZZ_CAT(a, b) ENVMOTION_FUZZ_CAT_(a, b)
#define ENVMOTION_FUZZ_TEST_FN ENVMOTION_FUZZ_CAT(envmotion_fuzz_test_, ENVMOTION_FUZZ_NAME)
#define ENVMOTION_FUZZ_INIT_FN ENVMOTION_FUZZ_CAT(envmotion_fuzz_init_, ENVMOTION_FUZZ_NAME)

int ENVMOTION_FUZZ_TEST_FN(const std::uint8_t* data, std::size_t size);

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    return ENVMOTION_FUZZ_TEST_FN(data, size);
}

#if ENVMOTION_FUZZ_HAS_INIT
int ENVMOTION_FUZZ_INIT_FN(int* argc, char*** argv);

extern "C" int LLVMFuzzerInitialize(int* argc, char*** argv) { return ENVMOTION_FUZZ_INIT_FN(argc, argv); }
#endif
