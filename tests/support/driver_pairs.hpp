// Four drivers stepped on the same frames, compared in pairs (tests/runtime: a model's declared settings).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TESTS_SUPPORT_DRIVER_PAIRS_HPP
#define ENVMOTION_TESTS_SUPPORT_DRIVER_PAIRS_HPP

#include <envmotion/runtime/avatar_driver.hpp>

#include <algorithm>
#include <array>
#include <cstddef>

namespace envmotion::test {

/// Largest world-position distance of any joint at any frame between the poses of two drivers.
struct DriverPairDistances {
    double ab = 0.0, cd = 0.0, ac = 0.0;
};

/// Steps a, b, c and d on `frames` frames, frame(t, in, root) filling each frame's input, and
/// returns the largest joint distance between a and b, c and d, and a and c. The declared-settings
/// tests use it as: a (model declaring X) == b (model without, X given), c == d, a != c.
template <class Frame>
DriverPairDistances drive_pairs(runtime::AvatarDriver& a, runtime::AvatarDriver& b, runtime::AvatarDriver& c, runtime::AvatarDriver& d,
                                int frames, Frame frame) {
    DriverPairDistances r;
    runtime::UpperBodyFrame in;
    for (int t = 0; t < frames; ++t) {
        runtime::RootMotion root;
        frame(t, in, root);
        const auto& pa = a.step(in, root);
        const auto& pb = b.step(in, root);
        const auto& pc = c.step(in, root);
        const auto& pd = d.step(in, root);
        for (std::size_t j = 0; j < pa.world.size(); ++j) {
            r.ab = std::max(r.ab, static_cast<double>((pa.world[j].translation - pb.world[j].translation).norm()));
            r.cd = std::max(r.cd, static_cast<double>((pc.world[j].translation - pd.world[j].translation).norm()));
            r.ac = std::max(r.ac, static_cast<double>((pa.world[j].translation - pc.world[j].translation).norm()));
        }
    }
    return r;
}

}  // namespace envmotion::test

#endif
