// libFuzzer harness: text -> io::parse_csv_table -> io::clip_from_pose_table onto the CMU-31
// skeleton of a real CMU BVH (read once at start-up from the data folder).
// SPDX-License-Identifier: MIT
#include <envmotion/io/bvh.hpp>
#include <envmotion/io/csv.hpp>

#include "fuzz_common.hpp"

#include <cstdio>
#include <memory>

namespace {
std::shared_ptr<const envmotion::skeleton::Skeleton<double>> g_skel;
std::shared_ptr<const envmotion::skeleton::Skeleton<float>> g_skel_f;
}  // namespace

ENVMOTION_FUZZ_INITIALIZE(pose_csv) {
    const std::string path = envmotion_fuzz::data_dir() + "/mocap/cmu/02_01.bvh";
    try {
        g_skel = envmotion::io::read_bvh<double>(path).skeleton_ptr();
        g_skel_f = envmotion::io::read_bvh<float>(path).skeleton_ptr();
    } catch (const envmotion::error& e) {
        std::fprintf(stderr, "fuzz_pose_csv: cannot read the skeleton from %s: %s\n", path.c_str(), e.what());
        std::abort();
    }
    return 0;
}

ENVMOTION_FUZZ_TEST_ONE_INPUT(pose_csv) {
    const auto text = envmotion_fuzz::as_text(data, size);
    envmotion_fuzz::guarded([&] {
        const auto table = envmotion::io::parse_csv_table(text, "fuzz.csv");
        // Bit 1 of the size: a given frame time (skips the >= 2 rows rule and the derived step).
        const bool given_dt = (size & 2u) != 0;
        if (envmotion_fuzz::use_float(size)) {
            const auto clip = envmotion::io::clip_from_pose_table(
                table, g_skel_f, "fuzz.csv", given_dt ? std::optional<float>(1.0f / 120.0f) : std::nullopt);
            envmotion_fuzz::keep(clip.frames());
        } else {
            const auto clip = envmotion::io::clip_from_pose_table(
                table, g_skel, "fuzz.csv", given_dt ? std::optional<double>(1.0 / 120.0) : std::nullopt);
            envmotion_fuzz::keep(clip.frames());
        }
    });
    return 0;
}
