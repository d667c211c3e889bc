// Loading a BVH clip the way every stage expects it, and the clip's heading: what the dataset
// builder and the runtime's mocap input (runtime/pose_source.hpp) share, apart from the builder.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_DATASET_CLIP_PREP_HPP
#define ENVMOTION_DATASET_CLIP_PREP_HPP

#include <envmotion/dataset/delay.hpp>
#include <envmotion/dataset/operator_sim.hpp>
#include <envmotion/error.hpp>
#include <envmotion/io/bvh.hpp>
#include <envmotion/math/euler.hpp>
#include <envmotion/math/quat.hpp>
#include <envmotion/math/vec3.hpp>
#include <envmotion/skeleton/clip_ops.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>
#include <envmotion/skeleton/pose.hpp>

#include <cmath>
#include <cstddef>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace envmotion::dataset {

/// Loads a BVH clip the way every stage expects it: converter T-pose frame 0 and all-zero frames
/// dropped, units times `scale` (metres), resampled to `fps` with slerp.
template <class T>
skeleton::Clip<T> prepare_clip(const std::filesystem::path& bvh, T scale, T fps, std::size_t* zero_frames = nullptr) {
    auto clip = io::read_bvh<T>(bvh);
    if (clip.frames() < 2)
        ENVMOTION_THROW(invalid_argument, bvh.string() + ": expected at least 2 frames (T-pose + motion), found " +
                                              std::to_string(clip.frames()));
    clip = skeleton::drop_zero_frames(skeleton::drop_first_frame(clip), zero_frames);
    return skeleton::resample(skeleton::scaled(clip, scale), fps);
}

/// Per-frame heading (yaw about +Y, radians, 0 = facing +Z) from the hip line, unwrapped and
/// smoothed over 2 * radius + 1 frames (gait sways the hips by +-10 degrees each step; the path
/// heading a runtime supplies is smooth, so targets keep the sway and placement does not).
template <class T>
std::vector<T> hip_headings(const skeleton::Clip<T>& clip, std::size_t radius = 15) {
    const Cmu31Joints ix = Cmu31Joints::resolve(clip.skeleton());
    std::vector<math::Vec3<T>> pos(clip.frames() * clip.joints());
    skeleton::clip_positions(clip, std::span(pos));
    std::vector<T> h(clip.frames());
    for (std::size_t f = 0; f < clip.frames(); ++f) {
        h[f] = heading_from_hips(pos[f * clip.joints() + ix.left_up_leg], pos[f * clip.joints() + ix.right_up_leg]);
        if (f > 0) h[f] = h[f - 1] + math::wrap_angle(h[f] - h[f - 1]);
    }
    return smooth<T>(h, radius);
}

/// The clip turned about +Y (around its first root position) so that its net displacement points
/// along +Z, which keeps axis-aligned scene boxes aligned with the path. Clips that barely move
/// are turned so their mean heading faces +Z.
template <class T>
skeleton::Clip<T> align_path_to_z(const skeleton::Clip<T>& clip) {
    math::Vec3<T> d = clip.root_position(clip.frames() - 1) - clip.root_position(0);
    d.y() = T(0);
    T yaw;
    if (d.norm() > T(0.3)) {
        yaw = std::atan2(d.x(), d.z());
    } else {
        const auto h = hip_headings(clip, 0);
        T s = T(0), c = T(0);
        for (T v : h) {
            s += std::sin(v);
            c += std::cos(v);
        }
        yaw = std::atan2(s, c);
    }
    const math::Quat<T> turn(Eigen::AngleAxis<T>(-yaw, math::Vec3<T>::UnitY()));
    skeleton::Clip<T> out = clip;
    const math::Vec3<T> origin(clip.root_position(0).x(), T(0), clip.root_position(0).z());
    for (std::size_t f = 0; f < clip.frames(); ++f) {
        out.rotations(f)[0] = turn * clip.rotations(f)[0];
        out.translations(f)[0] = turn * (clip.translations(f)[0] - origin);
    }
    return out;
}

}  // namespace envmotion::dataset

#endif  // ENVMOTION_DATASET_CLIP_PREP_HPP
