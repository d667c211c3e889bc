// A small CMU-named biped for leg and clearance tests (tests/runtime: foot lock, safety net).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TESTS_SUPPORT_TEST_BIPED_HPP
#define ENVMOTION_TESTS_SUPPORT_TEST_BIPED_HPP

#include <envmotion/skeleton/skeleton_builder.hpp>

#include <optional>
#include <string>

namespace envmotion::test {

/// Metres: hips 0.93 m above the floor when the legs are straight; thigh and shin 0.42 m each,
/// ankle 0.08 m above the floor, toe 0.12 m forward (+Z) and 0.06 m down; head joint at hips + 0.58 m.
inline skeleton::Skeleton<float> small_biped() {
    skeleton::SkeletonBuilder<float> b;
    const auto ch = skeleton::SkeletonBuilder<float>::bvh_default_channels(false);
    const auto hips = b.add_joint("Hips", std::nullopt, {0, 0, 0}, skeleton::SkeletonBuilder<float>::bvh_default_channels(true));
    for (float side : {1.0f, -1.0f}) {
        const std::string s = side > 0 ? "Left" : "Right";
        const auto up = b.add_joint(s + "UpLeg", hips, {0.1f * side, -0.05f, 0}, ch);
        const auto knee = b.add_joint(s + "Leg", up, {0, -0.42f, 0}, ch);
        const auto foot = b.add_joint(s + "Foot", knee, {0, -0.42f, 0}, ch);
        b.add_joint(s + "ToeBase", foot, {0, -0.06f, 0.12f}, ch);
    }
    const auto lb = b.add_joint("LowerBack", hips, {0, 0.05f, 0}, ch);
    const auto sp = b.add_joint("Spine", lb, {0, 0.15f, 0}, ch);
    const auto sp1 = b.add_joint("Spine1", sp, {0, 0.15f, 0}, ch);
    b.add_joint("LeftArm", sp1, {0.18f, 0.05f, 0}, ch);
    b.add_joint("RightArm", sp1, {-0.18f, 0.05f, 0}, ch);
    const auto neck = b.add_joint("Neck", sp1, {0, 0.1f, 0}, ch);
    const auto neck1 = b.add_joint("Neck1", neck, {0, 0.05f, 0}, ch);
    b.add_joint("Head", neck1, {0, 0.08f, 0}, ch);
    return b.build();
}

}  // namespace envmotion::test

#endif
