// Example: load a CMU BVH clip, clean it, resample to 30 fps, and print the head's height per second.
// SPDX-License-Identifier: MIT
// Only the headers it uses (the umbrella <envmotion/envmotion.hpp> has everything, and costs
// every unit that includes it the whole library's compile time).
#include <envmotion/error.hpp>
#include <envmotion/io/bvh.hpp>
#include <envmotion/skeleton/clip_ops.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>

#include <cstdio>
#include <span>
#include <vector>

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s CLIP.bvh   (e.g. ../shared/data/mocap/cmu/07_01.bvh)\n", argv[0]);
        return 2;
    }
    namespace em = envmotion;
    try {
        auto clip = em::io::read_bvh<double>(argv[1]);             // BVH units, 120 fps
        clip = em::skeleton::drop_first_frame(clip);               // the converter's T-pose
        clip = em::skeleton::drop_zero_frames(clip);               // capture artefacts
        clip = em::skeleton::scaled(clip, 0.056444);               // CMU units -> metres
        clip = em::skeleton::resample(clip, 30.0);                 // slerp to 30 fps

        const auto head = clip.skeleton().find("Head");
        if (!head) {
            std::fprintf(stderr, "%s has no joint named Head\n", argv[1]);
            return 1;
        }
        std::vector<em::math::Vec3<double>> positions(clip.frames() * clip.joints());
        em::skeleton::clip_positions(clip, std::span(positions));  // world positions, metres, +Y up
        for (std::size_t f = 0; f < clip.frames(); f += 30)
            std::printf("t = %5.2f s  head height %.3f m\n", static_cast<double>(f) * clip.frame_time(),
                        positions[f * clip.joints() + *head].y());
    } catch (const em::error& e) {  // parse_error / io_error name the file and line
        std::fprintf(stderr, "%s\n", e.what());
        return 1;
    }
    return 0;
}
