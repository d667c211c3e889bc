// libFuzzer harness: io::parse_kinect_csv (KinectReader CSV) (double or float) and the timing statistics of what it returns.
// SPDX-License-Identifier: MIT
#include <envmotion/io/kinect_csv.hpp>

#include "fuzz_common.hpp"

ENVMOTION_FUZZ_TEST_ONE_INPUT(kinect_csv) {
    const auto text = envmotion_fuzz::as_text(data, size);
    envmotion_fuzz::guarded([&] {
        if (envmotion_fuzz::use_float(size)) {
            const auto rec = envmotion::io::parse_kinect_csv<float>(text, "fuzz.csv");
            envmotion_fuzz::keep(envmotion::io::kinect_timing(rec.timestamps));
        } else {
            const auto rec = envmotion::io::parse_kinect_csv<double>(text, "fuzz.csv");
            envmotion_fuzz::keep(envmotion::io::kinect_timing(rec.timestamps));
        }
    });
    return 0;
}
