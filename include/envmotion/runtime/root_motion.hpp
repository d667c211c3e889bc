// runtime::RootMotion: where the avatar is in one frame (path point, heading, optional velocity and look-ahead).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_ROOT_MOTION_HPP
#define ENVMOTION_RUNTIME_ROOT_MOTION_HPP

// Apart from avatar_driver.hpp so that what only produces root motion (root_path.hpp) does not
// pull in the driver, the network and the sensor (the header check of root_path.hpp went 7.1 -> 1.6 CPU s).
#include <envmotion/math/vec3.hpp>

#include <array>
#include <optional>

namespace envmotion::runtime {

/// Where the avatar is this frame: a point of its path on the floor (y is ignored: the floor
/// height comes from the scene / options) and its heading (radians about +Y, 0 = facing +Z,
/// pi/2 = facing +X). World frame: metres, +Y up, right-handed.
struct RootMotion {
    math::Vec3<float> position = math::Vec3<float>::Zero();
    float heading = 0.0f;
    /// Optional, read by models with locomotion inputs (DriverModel::locomotion_inputs): the
    /// caller's own root velocity (world frame, m/s; y ignored) and turn rate (rad/s about +Y,
    /// positive turns toward +X). Absent (or not finite) = finite differences of the position
    /// and heading stream over runtime::velocity_window_seconds, as the training data.
    std::optional<math::Vec3<float>> velocity;
    std::optional<float> turn_rate;
    /// Optional: the path's floor points runtime::lookahead_seconds (0.25, 0.5, 1 s) ahead,
    /// world frame (y ignored). Absent (or not finite) = extrapolated from the velocity and
    /// turn rate along a circular arc (runtime::extrapolate_arc).
    std::optional<std::array<math::Vec3<float>, 3>> ahead;
};

}  // namespace envmotion::runtime

#endif
