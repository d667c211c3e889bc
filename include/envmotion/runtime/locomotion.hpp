// runtime locomotion features: root speed / turn rate / path look-ahead / ceiling ahead and behind in the heading frame, shared by dataset and driver.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_LOCOMOTION_HPP
#define ENVMOTION_RUNTIME_LOCOMOTION_HPP

#include <envmotion/math/aabb.hpp>
#include <envmotion/math/vec3.hpp>
#include <envmotion/sensor/broad_phase.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

namespace envmotion::runtime {

/// The optional locomotion inputs a model can take (after the pose values and the sensor
/// cells, in the order its metadata field `extra.locomotion_inputs` lists their names). All
/// in the avatar's heading frame at this frame: +Z = facing direction, +X = the avatar's left
/// (heading h faces (sin h, 0, cos h) in the world; +Y up, metres, seconds, radians).
/// The dataset (dataset::build_dataset with DatasetOptions::locomotion) and the driver compute
/// them with the same code (LocomotionTracker, heading_frame, ceiling_ahead), so train and run match.
enum class LocomotionFeature : std::uint8_t {
    speed_forward,   ///< m/s along +Z: root displacement over the last velocity_window_seconds / that time
    speed_sideways,  ///< m/s along +X (avatar's left), same window
    turn_rate,       ///< rad/s, heading change over the same window (positive turns toward +X)
    ahead_0_x,       ///< root position lookahead_seconds[0] ahead minus the current one, heading frame x (m)
    ahead_0_z,
    ahead_1_x,
    ahead_1_z,
    ahead_2_x,
    ahead_2_z,
    ceiling_0,       ///< 1 if a scene box overlaps the head column above the look-ahead point 0, else 0
    ceiling_1,
    ceiling_2,
    /// 1 if a scene box overlaps the head column above the point behind_metres[0] back along the
    /// path the root has travelled (LocomotionTracker::point_behind), else 0: whether the body has
    /// cleared a ceiling it walked under. Optional: datasets add them with
    /// DatasetOptions::ceiling_behind, models that list them get them.
    ceiling_behind_0,
    ceiling_behind_1,
    ceiling_behind_2,
    /// How far below the standing head top the lowest underside of the boxes over the head
    /// column lies (metres, clamped to [0, ceiling_below]; 0 without a box): above the root now,
    /// then above the look-ahead points 0, 1, 2. How deep a ceiling asks the avatar to crouch,
    /// which the binary cells and ceiling_ahead values do not say. Optional: datasets add them
    /// with DatasetOptions::ceiling_drop.
    ceiling_drop_now,
    ceiling_drop_0,
    ceiling_drop_1,
    ceiling_drop_2,
};
inline constexpr std::size_t locomotion_feature_count = 19;
/// The features `dataset build --locomotion` gives (speed, turn rate, look-ahead, ceiling ahead):
/// the first 12 in enum order; the ceiling-behind ones follow with --ceiling-behind, then the
/// ceiling-drop ones with --ceiling-drop.
inline constexpr std::size_t locomotion_base_feature_count = 12;
inline constexpr std::size_t ceiling_behind_count = 3;
inline constexpr std::size_t ceiling_drop_count = 4;
static_assert(locomotion_base_feature_count + ceiling_behind_count + ceiling_drop_count == locomotion_feature_count);

/// The groups a dataset build adds together (and a driver computes together).
enum class LocomotionGroup : std::uint8_t { base, ceiling_behind, ceiling_drop };
inline constexpr LocomotionGroup locomotion_group(LocomotionFeature f) noexcept {
    const auto i = static_cast<std::size_t>(f);
    return i < locomotion_base_feature_count                          ? LocomotionGroup::base
           : i < locomotion_base_feature_count + ceiling_behind_count ? LocomotionGroup::ceiling_behind
                                                                      : LocomotionGroup::ceiling_drop;
}

/// Path look-ahead times (seconds after the current frame).
inline constexpr std::array<float, 3> lookahead_seconds{0.25f, 0.5f, 1.0f};
/// Ceiling-behind distances (metres of travelled path, arc length, before the current root).
/// A distance, not a time: whether the body has cleared a ceiling depends on how far it has
/// walked past the edge, at any speed.
inline constexpr std::array<float, ceiling_behind_count> behind_metres{0.25f, 0.5f, 0.75f};
/// Velocity and turn rate are finite differences over this window (a box filter of the
/// per-frame velocity: 6 frames at 30 fps). Short enough that a stop reads 0 m/s 0.2 s later,
/// long enough to average most of the root's per-step sway in mocap.
inline constexpr double velocity_window_seconds = 0.2;
/// The ceiling-ahead column above a look-ahead point: a square of half-width ceiling_radius,
/// from standing head top - ceiling_below to standing head top + ceiling_above over the floor
/// (the band where a ceiling would meet an upright head; the sensor's layer 0 uses the same bottom).
inline constexpr float ceiling_below = 0.35f;
inline constexpr float ceiling_above = 0.10f;
inline constexpr float ceiling_radius = 0.2f;

/// Feature names as stored in model and dataset metadata (index = LocomotionFeature value).
inline constexpr std::array<std::string_view, locomotion_feature_count> locomotion_feature_names{
    "speed_forward",       "speed_sideways",     "turn_rate",         "ahead_0.25s_x",
    "ahead_0.25s_z",       "ahead_0.5s_x",       "ahead_0.5s_z",      "ahead_1s_x",
    "ahead_1s_z",          "ceiling_ahead_0.25s", "ceiling_ahead_0.5s", "ceiling_ahead_1s",
    "ceiling_behind_0.25m", "ceiling_behind_0.5m", "ceiling_behind_0.75m", "ceiling_drop_now",
    "ceiling_drop_0.25s",   "ceiling_drop_0.5s",   "ceiling_drop_1s"};

inline std::optional<LocomotionFeature> parse_locomotion_feature(std::string_view name) noexcept {
    for (std::size_t i = 0; i < locomotion_feature_count; ++i)
        if (locomotion_feature_names[i] == name) return static_cast<LocomotionFeature>(i);
    return std::nullopt;
}

/// Frames of the velocity window at `fps` (at least 1).
inline std::size_t velocity_window_frames(double fps) noexcept {
    return static_cast<std::size_t>(std::max(1.0, std::round(velocity_window_seconds * fps)));
}

/// A world-frame floor displacement (dx, dz) in the heading frame of heading h: returns
/// (x, z) with z along the facing direction (sin h, cos h) and x along (cos h, -sin h) (the
/// avatar's left). The inverse of turning by +h about +Y.
inline std::array<float, 2> heading_frame(float dx, float dz, float heading) noexcept {
    const float c = std::cos(heading), s = std::sin(heading);
    return {dx * c - dz * s, dx * s + dz * c};
}

/// Where the root is `tau` seconds ahead, in the current heading frame, when the heading-frame
/// velocity (vx, vz) stays constant while the heading turns at `omega` rad/s (a circular arc;
/// a straight line when omega is ~0).
inline std::array<float, 2> extrapolate_arc(float vx, float vz, float omega, float tau) noexcept {
    float S, C;  // integral over [0, tau] of cos(omega t) and sin(omega t)
    if (std::abs(omega * tau) < 1e-4f) {
        S = tau;
        C = 0.5f * omega * tau * tau;
    } else {
        S = std::sin(omega * tau) / omega;
        C = (1.0f - std::cos(omega * tau)) / omega;
    }
    // Turning by a about +Y maps heading-frame (x, z) to (x cos a + z sin a, -x sin a + z cos a).
    return {vx * S + vz * C, -vx * C + vz * S};
}

/// The ceiling-ahead query box above a floor point (world frame, metres).
inline math::Aabb<float> ceiling_column(float x, float z, float floor, float standing_head_top) noexcept {
    return math::Aabb<float>::from_min_max(math::Vec3<float>(x - ceiling_radius, floor + standing_head_top - ceiling_below, z - ceiling_radius),
                                           math::Vec3<float>(x + ceiling_radius, floor + standing_head_top + ceiling_above, z + ceiling_radius));
}

/// 1 if any box of `bvh` overlaps the ceiling column above (x, z), else 0. noexcept, no allocation.
inline float ceiling_ahead(const sensor::BoxBvh<float>& bvh, float x, float z, float floor, float standing_head_top) noexcept {
    bool hit = false;
    bvh.query(ceiling_column(x, z, floor, standing_head_top), [&](const math::Aabb<float>&, std::size_t) {
        hit = true;
        return false;
    });
    return hit ? 1.0f : 0.0f;
}

/// Both column values from one query: `ahead` as ceiling_ahead, `drop` as ceiling_drop below (the
/// driver's per-frame inputs of a model that takes both). noexcept, no allocation.
struct CeilingProbe {
    float ahead = 0.0f;
    float drop = 0.0f;
};
inline CeilingProbe ceiling_probe(const sensor::BoxBvh<float>& bvh, float x, float z, float floor, float standing_head_top) noexcept {
    CeilingProbe p;
    bvh.query(ceiling_column(x, z, floor, standing_head_top), [&](const math::Aabb<float>& b, std::size_t) {
        p.ahead = 1.0f;
        p.drop = std::max(p.drop, floor + standing_head_top - b.min.y());
        return true;
    });
    p.drop = std::clamp(p.drop, 0.0f, ceiling_below);
    return p;
}

/// How far (metres) below the standing head top the lowest underside of the boxes of `bvh` that
/// overlap the ceiling column above (x, z) lies, clamped to [0, ceiling_below]; 0 when none does
/// (also for a box whose underside is at or above the standing head top). noexcept, no allocation.
inline float ceiling_drop(const sensor::BoxBvh<float>& bvh, float x, float z, float floor, float standing_head_top) noexcept {
    return ceiling_probe(bvh, x, z, floor, standing_head_top).drop;
}

/// The root's recent floor positions and headings (a fixed ring, no allocation), giving the
/// velocity and turn rate as finite differences over the last min(window, frames seen - 1)
/// frames: (p_now - p_then) / (k / fps). 0 before the second frame. Headings are unwrapped
/// (successive differences wrapped to [-pi, pi]). Also the point a given arc length back along
/// the travelled path (point_behind).
class LocomotionTracker {
public:
    static constexpr std::size_t max_window = 63;

    explicit LocomotionTracker(double fps = 30.0) noexcept { set_fps(fps); }
    void set_fps(double fps) noexcept {
        fps_ = fps > 0.0 ? fps : 30.0;
        window_ = std::min(max_window, velocity_window_frames(fps_));
        reset();
    }
    void reset() noexcept { count_ = 0; }
    std::size_t window() const noexcept { return window_; }

    /// Adds this frame's root (world floor position x, z; heading in radians).
    void push(float x, float z, float heading) noexcept {
        if (count_ > 0) {
            const Entry& last = ring_[(count_ - 1) % ring_.size()];
            float d = heading - last.wrapped;
            d = std::remainder(d, 6.283185307179586f);
            Entry e{x, z, last.heading + d, heading, std::hypot(x - last.x, z - last.z)};
            ring_[count_ % ring_.size()] = e;
        } else {
            ring_[0] = Entry{x, z, heading, heading, 0.0f};
        }
        ++count_;
    }

    /// World-frame velocity (vx, vz) in m/s over the window.
    std::array<float, 2> velocity() const noexcept {
        const std::size_t k = span();
        if (k == 0) return {0.0f, 0.0f};
        const Entry& a = at(k);
        const Entry& b = at(0);
        const float s = static_cast<float>(fps_ / static_cast<double>(k));
        return {(b.x - a.x) * s, (b.z - a.z) * s};
    }
    /// Turn rate (rad/s) over the window.
    float turn_rate() const noexcept {
        const std::size_t k = span();
        if (k == 0) return 0.0f;
        return (at(0).heading - at(k).heading) * static_cast<float>(fps_ / static_cast<double>(k));
    }

    /// The floor point (x, z) `metres` of arc length back along the path of the frames pushed
    /// (straight lines between frames, interpolated within one). Fewer metres travelled in the
    /// ring (max_window + 1 frames) or since reset(): the oldest point kept, so a root that has
    /// not moved gives its own position. {0, 0} before the first push.
    std::array<float, 2> point_behind(float metres) const noexcept {
        if (count_ == 0) return {0.0f, 0.0f};
        const std::size_t kept = std::min(count_, ring_.size());
        float travelled = 0.0f;
        for (std::size_t back = 0; back + 1 < kept; ++back) {
            const Entry& a = at(back);  // newer end of the segment back .. back + 1
            if (travelled + a.step >= metres && a.step > 0.0f) {
                const Entry& b = at(back + 1);
                const float t = (metres - travelled) / a.step;
                return {a.x + (b.x - a.x) * t, a.z + (b.z - a.z) * t};
            }
            travelled += a.step;
        }
        const Entry& oldest = at(kept - 1);
        return {oldest.x, oldest.z};
    }

private:
    struct Entry {
        float x = 0, z = 0, heading = 0, wrapped = 0;
        float step = 0;  ///< distance from the previous frame's point (0 for the first)
    };
    std::size_t span() const noexcept { return count_ == 0 ? 0 : std::min(window_, count_ - 1); }
    /// The entry `back` frames before the newest.
    const Entry& at(std::size_t back) const noexcept { return ring_[(count_ - 1 - back) % ring_.size()]; }

    std::array<Entry, max_window + 1> ring_{};
    std::size_t count_ = 0, window_ = 6;
    double fps_ = 30.0;
};

}  // namespace envmotion::runtime

#endif
