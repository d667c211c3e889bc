// libFuzzer harness: the weight readers on the same bytes — io::parse_model_file (.emw),
// io::parse_safetensors and io::parse_npz, then params_from_tensors on what they return.
// SPDX-License-Identifier: MIT
#include <envmotion/io/npz.hpp>
#include <envmotion/io/safetensors.hpp>
#include <envmotion/io/weights.hpp>

#include "fuzz_common.hpp"

ENVMOTION_FUZZ_TEST_ONE_INPUT(model) {
    const std::span<const unsigned char> bytes(data, size);
    envmotion_fuzz::guarded([&] {
        const auto mf = envmotion::io::parse_model_file(bytes, "fuzz.emw");
        mf.params.validate("fuzz_model");
        envmotion_fuzz::keep(mf.params.hidden());
    });
    envmotion_fuzz::guarded([&] {
        const auto tensors = envmotion::io::parse_safetensors(bytes, "fuzz.safetensors");
        const auto p = envmotion::io::params_from_tensors(tensors, "fuzz.safetensors");
        p.validate("fuzz_model");
    });
    envmotion_fuzz::guarded([&] {
        const auto tensors = envmotion::io::parse_npz(bytes, "fuzz.npz");
        const auto p = envmotion::io::params_from_tensors(tensors, "fuzz.npz");
        p.validate("fuzz_model");
    });
    return 0;
}
