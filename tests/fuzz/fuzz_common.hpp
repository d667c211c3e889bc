// Shared pieces of the libFuzzer harnesses: the one exception a parser may throw, data paths.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TESTS_FUZZ_FUZZ_COMMON_HPP
#define ENVMOTION_TESTS_FUZZ_FUZZ_COMMON_HPP

#include <envmotion/error.hpp>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

// Every harness names its libFuzzer entry points through these two macros. They become plain
// functions, envmotion_fuzz_test_<name> and envmotion_fuzz_init_<name>, which fuzz_entry.cpp
// forwards LLVMFuzzerTestOneInput and LLVMFuzzerInitialize to: the harnesses are then one static
// library (one translation unit with ENVMOTION_UNITY, where the seven compile in about half the
// time they take apart) and each fuzz_<name> binary is that library plus its own small entry file.
#define ENVMOTION_FUZZ_TEST_ONE_INPUT(name) int envmotion_fuzz_test_##name(const std::uint8_t* data, std::size_t size)
#define ENVMOTION_FUZZ_INITIALIZE(name) int envmotion_fuzz_init_##name([[maybe_unused]] int* argc, [[maybe_unused]] char*** argv)

namespace envmotion_fuzz {

/// Runs one parse. Only envmotion::error (the documented exception type) may leave a parser;
/// any other exception escapes the harness, std::terminate aborts and libFuzzer records the
/// input as a crash.
template <class F>
int guarded(F&& parse) {
    try {
        parse();
    } catch (const envmotion::error&) {
        // Rejected input: the expected outcome for most mutations.
    }
    return 0;
}

inline std::string_view as_text(const std::uint8_t* data, std::size_t size) noexcept {
    return {reinterpret_cast<const char*>(data), size};
}

/// Which instantiation an input exercises: float for odd sizes, double for even ones. Running
/// both on every input would halve the speed; the size changes with most mutations, so both see
/// the corpus, and an input always replays the same way.
inline bool use_float(std::size_t size) noexcept { return (size & 1u) != 0; }

/// Folder with mocap/ and kinect/: $ENVMOTION_DATA_DIR, else the configure-time default.
inline std::string data_dir() {
    if (const char* env = std::getenv("ENVMOTION_DATA_DIR"); env && *env) return env;
    return ENVMOTION_FUZZ_DATA_DIR;
}

/// Keeps a computed value alive so the optimiser cannot drop the work that produced it.
template <class T>
inline void keep(const T& v) noexcept {
    asm volatile("" : : "g"(&v) : "memory");
}

}  // namespace envmotion_fuzz

#endif
