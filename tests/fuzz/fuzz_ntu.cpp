// libFuzzer harness: io::parse_ntu_skeleton (NTU RGB+D .skeleton text).
// SPDX-License-Identifier: MIT
#include <envmotion/io/ntu_skeleton.hpp>

#include "fuzz_common.hpp"

ENVMOTION_FUZZ_TEST_ONE_INPUT(ntu) {
    const auto text = envmotion_fuzz::as_text(data, size);
    envmotion_fuzz::guarded([&] {
        if (envmotion_fuzz::use_float(size)) {
            const auto rec = envmotion::io::parse_ntu_skeleton<float>(text, "fuzz.skeleton");
            envmotion_fuzz::keep(envmotion::io::kinect_timing(rec.timestamps));
        } else {
            const auto rec = envmotion::io::parse_ntu_skeleton<double>(text, "fuzz.skeleton");
            envmotion_fuzz::keep(envmotion::io::kinect_timing(rec.timestamps));
        }
    });
    return 0;
}
