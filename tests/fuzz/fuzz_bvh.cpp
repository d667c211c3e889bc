// libFuzzer harness: io::parse_bvh (double or float, see use_float) on arbitrary text.
// SPDX-License-Identifier: MIT
#include <envmotion/io/bvh.hpp>

#include "fuzz_common.hpp"

ENVMOTION_FUZZ_TEST_ONE_INPUT(bvh) {
    const auto text = envmotion_fuzz::as_text(data, size);
    envmotion_fuzz::guarded([&] {
        if (envmotion_fuzz::use_float(size)) {
            const auto clip = envmotion::io::parse_bvh<float>(text, "fuzz.bvh");
            envmotion_fuzz::keep(clip.frames());
        } else {
            const auto clip = envmotion::io::parse_bvh<double>(text, "fuzz.bvh");
            envmotion_fuzz::keep(clip.frames());
        }
    });
    return 0;
}
