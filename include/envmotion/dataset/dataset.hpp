// Training data: real mocap -> (seated operator input + sensor values, full-body targets), and the .emds file.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_DATASET_DATASET_HPP
#define ENVMOTION_DATASET_DATASET_HPP

#include <envmotion/dataset/clip_prep.hpp>
#include <envmotion/dataset/crouch.hpp>
#include <envmotion/dataset/delay.hpp>
#include <envmotion/dataset/operator_sim.hpp>
#include <envmotion/dataset/scene_gen.hpp>
#include <envmotion/error.hpp>
#include <envmotion/input/kinect_adapter.hpp>
#include <envmotion/io/bvh.hpp>
#include <envmotion/io/detail/text.hpp>
#include <envmotion/math/encoding.hpp>
#include <envmotion/math/euler.hpp>
#include <envmotion/runtime/locomotion.hpp>
#include <envmotion/sensor/broad_phase.hpp>
#include <envmotion/sensor/cube_grid.hpp>
#include <envmotion/skeleton/clip_ops.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <limits>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <mutex>
#include <numeric>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace envmotion::dataset {

/// The sensor the datasets are built with: the paper's 5 x 5 x 2 = 50 cubes.
using DatasetSensor = sensor::CubeGrid<5, 5, 2, float>;

/// Sensor layout calibrated to a skeleton: cells 0.4 m, centred on the root, layer 0 from
/// head_top - 0.35 m to head_top + 0.05 m (where a low ceiling meets the head), layer 1 from
/// there to head_top + 0.45 m (just above the head). For the CMU subjects (head top ~1.45 m)
/// this is 1.10-1.50 m and 1.50-1.90 m, DESIGN.md's default; a tall user's model shifts it up.
inline DatasetSensor::Layout sensor_layout_for_head_top(double head_top) {
    DatasetSensor::Layout l;
    l.cell_edge = 0.4f;
    l.center_offset = math::Vec3<float>::Zero();
    l.layers[0] = {static_cast<float>(head_top - 0.35), static_cast<float>(head_top + 0.05)};
    l.layers[1] = {static_cast<float>(head_top + 0.05), static_cast<float>(head_top + 0.45)};
    return l;
}

inline nlohmann::ordered_json sensor_layout_json(const DatasetSensor::Layout& l, sensor::ValueMode mode) {
    nlohmann::ordered_json j;
    j["columns"] = 5;
    j["rows"] = 5;
    j["layers"] = 2;
    j["cell_edge"] = l.cell_edge;
    j["center_offset"] = {l.center_offset.x(), l.center_offset.y(), l.center_offset.z()};
    j["layer_ranges"] = nlohmann::ordered_json::array();
    for (const auto& r : l.layers) j["layer_ranges"].push_back({r.bottom, r.top});
    j["mode"] = mode == sensor::ValueMode::binary ? "binary" : "graded";
    j["cell_order"] = "index = (layer * rows + row) * columns + column; column 0 = avatar's right, row 0 = rear, layer 0 = lowest";
    return j;
}

/// The clip played `factor` times as fast, at `fps` again: the same poses over 1 / factor of the
/// time (slerp between frames, skeleton::resample), so cadence, speed and the arm swing all scale
/// together and the stride stays. The speed augmentation of DatasetOptions::time_warps.
/// invalid_argument when factor is not a finite number > 0.
template <class T>
skeleton::Clip<T> time_warped(const skeleton::Clip<T>& clip, T factor, T fps) {
    if (!(factor > T(0)) || !std::isfinite(factor))
        ENVMOTION_THROW(invalid_argument, "time_warped: factor must be a finite number > 0, found " + std::to_string(factor));
    skeleton::Clip<T> fast(clip.skeleton_ptr(), clip.frame_time() / factor, clip.frames());
    for (std::size_t f = 0; f < clip.frames(); ++f)
        for (std::size_t j = 0; j < clip.joints(); ++j) {
            fast.rotations(f)[j] = clip.rotations(f)[j];
            fast.translations(f)[j] = clip.translations(f)[j];
        }
    return skeleton::resample(fast, fps);
}

/// A factor DatasetOptions::time_warps accepts: in [0.5, 2] and not 1.
inline bool is_time_warp_factor(double w) noexcept { return w >= 0.5 && w <= 2.0 && w != 1.0; }

/// Mirror image of a CMU-31 clip across the avatar's sagittal plane (x -> -x): the motion of
/// every Left* / L* joint moves to its Right* / R* partner and vice versa, rotations reflected
/// as (w, x, y, z) -> (w, x, -y, -z), translations as x -> -x. The skeleton (bone offsets, which
/// differ slightly between sides in CMU data) is kept, so mirrored poses are approximate there.
template <class T>
skeleton::Clip<T> mirror_clip(const skeleton::Clip<T>& clip) {
    const auto& s = clip.skeleton();
    std::vector<std::size_t> partner(s.size());
    auto swap_name = [](const std::string& n) {
        for (auto [a, b] : {std::pair<std::string, std::string>{"Left", "Right"}, {"Right", "Left"}})
            if (n.rfind(a, 0) == 0) return b + n.substr(a.size());
        if (n.size() > 1 && (n[0] == 'L' || n[0] == 'R') && std::isupper(static_cast<unsigned char>(n[1])))
            return std::string(1, n[0] == 'L' ? 'R' : 'L') + n.substr(1);
        return n;
    };
    for (std::size_t j = 0; j < s.size(); ++j) {
        const auto p = s.find(swap_name(s.name(j)));
        partner[j] = p ? *p : j;
    }
    auto reflect_q = [](const math::Quat<T>& q) { return math::Quat<T>(q.w(), q.x(), -q.y(), -q.z()); };
    skeleton::Clip<T> out = clip;
    for (std::size_t f = 0; f < clip.frames(); ++f)
        for (std::size_t j = 0; j < s.size(); ++j) {
            const std::size_t m = partner[j];
            out.rotations(f)[j] = reflect_q(clip.rotations(f)[m]);
            math::Vec3<T> t = clip.translations(f)[m] - s.offset(m);
            t.x() = -t.x();
            if (j == 0) {
                out.translations(f)[j] = math::Vec3<T>(-clip.translations(f)[0].x(), clip.translations(f)[0].y(), clip.translations(f)[0].z());
            } else {
                out.translations(f)[j] = s.offset(j) + (s.has_position_channels(j) ? t : math::Vec3<T>::Zero());
            }
        }
    return out;
}

/// Per frame, the height (metres) of the top of the head (Head End Site, else Head) above the
/// lowest foot point (LeftFoot / RightFoot joints and the toes' End Sites): head-top height over
/// the ground the subject stands on, also on uneven terrain.
template <class T>
std::vector<T> head_top_above_feet(const skeleton::Clip<T>& clip) {
    const auto& s = clip.skeleton();
    const auto head = s.find("Head");
    if (!head) ENVMOTION_THROW(invalid_argument, "head_top_above_feet: the skeleton has no joint 'Head'");
    std::vector<std::size_t> feet;
    for (const char* n : {"LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"})
        if (auto j = s.find(n)) feet.push_back(*j);
    if (feet.empty()) ENVMOTION_THROW(invalid_argument, "head_top_above_feet: the skeleton has no LeftFoot / RightFoot joints");
    std::vector<math::Transform<T>> world(clip.joints());
    std::vector<T> out(clip.frames());
    for (std::size_t f = 0; f < clip.frames(); ++f) {
        skeleton::forward_kinematics(s, clip.rotations(f), clip.translations(f), std::span(world));
        T low = std::numeric_limits<T>::infinity();
        for (auto j : feet) low = std::min({low, world[j].translation.y(), world[j].apply(s.end_site(j)).y()});
        out[f] = world[*head].apply(s.end_site(*head)).y() - low;
    }
    return out;
}

/// The network's pose input for every frame of a (simulated or real) Kinect recording in avatar
/// space: the same KinectAdapter path as live input, each frame's 17 rotations encoded
/// (frames x input::upper_body_value_count(e) values, frame-major).
template <class T>
std::vector<T> operator_pose_inputs(const OperatorRecording<T>& rec, math::RotationEncoding e = math::RotationEncoding::expmap,
                                    const input::KinectAdapter<T>& adapter_prototype = input::KinectAdapter<T>{}) {
    input::KinectAdapter<T> adapter = adapter_prototype;
    adapter.reset();
    input::UpperBodyPose<T> upper;
    const std::size_t n = input::upper_body_value_count(e);
    std::vector<T> out(rec.frames * n);
    std::array<skeleton::TrackingState, 25> states{};
    for (std::size_t f = 0; f < rec.frames; ++f) {
        for (std::size_t k = 0; k < 25; ++k) states[k] = static_cast<skeleton::TrackingState>(rec.states[f * 25 + k]);
        adapter.solve(rec.frame_positions(f), std::span<const skeleton::TrackingState, 25>(states), {}, upper);
        input::encode_upper_body<T>(std::span<const math::Quat<T>, 17>(upper.rotations), std::span<T>(out.data() + f * n, n), e);
    }
    return out;
}

/// Options of build_dataset. Units: metres, seconds, milliseconds where named.
struct DatasetOptions {
    double scale = 0.056444;  ///< BVH units -> metres (CMU)
    double fps = 30.0;
    /// Share of takes that also get a crouched copy (crouch segment in the middle of its walking part).
    double crouch_fraction = 0.5;
    bool mirror = false;  ///< add a mirrored copy of every take (same split as the source)
    /// Speed augmentation: for each factor, one more copy of every take (and of its mirror) played
    /// that many times as fast (time_warped: cadence, speed and arm swing scale together), same
    /// split as the source, its own random draws; named e.g. "07_01/speed0.85". Each factor in
    /// [0.5, 2] and not 1. Empty (default) = none.
    std::vector<double> time_warps;
    std::uint64_t seed = 1;
    double dev_fraction = 0.2;  ///< share of source files held out (all their copies), at least one
    math::RotationEncoding encoding = math::RotationEncoding::expmap;
    SeatedSpine spine = SeatedSpine::upright;
    bool with_sensor = true;  ///< false: the no-sensor baseline (pose inputs only)
    sensor::ValueMode sensor_mode = sensor::ValueMode::binary;
    /// Operator reaction delay drawn per take in [delay_min_ms, delay_max_ms], then estimated and corrected.
    double delay_min_ms = 100.0;
    double delay_max_ms = 400.0;
    bool correct_delay = true;
    /// Frames whose head top is this far (metres) below the standing head top, for >= 0.3 s, are
    /// real low postures: they count as crouch frames and get a ceiling just above the head.
    double low_posture_below_head = 0.30;
    /// Crouch copies: ceiling underside at standing head top minus U(min, max); pelvis drop
    /// follows (clamped to [depth_min, depth_max]); spine/neck flex until the head clears it.
    double ceiling_below_head_min = 0.08;
    double ceiling_below_head_max = 0.25;
    /// The crouch target clears the lowest ceiling of that range (standing head top minus
    /// ceiling_below_head_max), whatever height the slab of the take is drawn at. The sensor
    /// cells and the ceiling-ahead inputs say that a ceiling is there, not how low it is (every
    /// slab of the range fills the same layer-0 cells): a depth that follows the exact height is
    /// learned as its mean, which leaves the head in the lower slabs (docs/dataset.md). false:
    /// each target crouches just enough for its own slab.
    bool crouch_for_lowest_ceiling = true;
    /// The crouch target clears a ceiling this much (metres, >= 0) lower than the one above
    /// (its slab, or the lowest of the range): a margin for a network whose crouch depth is off
    /// by a few centimetres, so the head stays out of the slab without the driver's safety net.
    double crouch_ceiling_margin = 0.0;
    /// A crouch copy whose path comes back near its slab outside the crouch keeps this many
    /// seconds either side of the ceiling span (and is dropped if the path comes back even there;
    /// up to the check's own 1.5 s guard it cannot: slow wandering takes, e.g. 01_05 at 0.4 m/s,
    /// are still within 1.2 m of the slab 3 s after it).
    double crouch_window_seconds = 1.5;
    double depth_min = 0.15;
    double depth_max = 0.40;
    /// Only stretches where the root moves at walking speed (m/s) become crouch segments.
    double walk_speed_min = 0.3;
    double walk_speed_max = 2.2;
    OperatorOptions op;  ///< noise model etc.; delay_ms and seed are set per take
    SceneGenOptions<double> scene;
    /// Locomotion inputs after pose [+ sensor]: the 12 runtime::LocomotionFeature values in
    /// enum order (speed forward / sideways, turn rate, path look-ahead 0.25 / 0.5 / 1 s, ceiling
    /// ahead at those points), from the target's root path and smoothed hip heading through the
    /// same runtime::LocomotionTracker the driver uses. Off = the paper's inputs.
    bool locomotion = false;
    /// With `locomotion`: also the 3 ceiling-behind inputs (ceiling_behind_0.25m / 0.5m / 0.75m,
    /// runtime::behind_metres: the head column above the point that far back along the root's
    /// travelled path) after the 12. Needs `locomotion`.
    bool ceiling_behind = false;
    /// With `locomotion`: also the 4 ceiling-drop inputs (ceiling_drop_now / 0.25s / 0.5s / 1s,
    /// runtime::ceiling_drop: how far below the standing head top the ceiling over the root and
    /// over each look-ahead point is) after those. They tell a model how deep to crouch, so a
    /// build with them usually sets crouch_for_lowest_ceiling = false (the CLI's --ceiling-drop
    /// does both). Needs `locomotion`.
    bool ceiling_drop = false;
    /// Foot-contact targets after the root height: contact_left, contact_right in {0, 1} (see contact_labels).
    bool contacts = false;
    double contact_height = 0.05;  ///< metres above the clip's floor for that joint
    double contact_speed = 0.30;   ///< m/s horizontal
    std::size_t contact_smooth_radius = 2;  ///< majority vote over 2r+1 frames (removes 1-2 frame flicker)
    /// Threads over source files (>= 1; the default is every core). The output does not depend on it.
    std::size_t threads = std::max<std::size_t>(1, std::thread::hardware_concurrency());
    /// Pass 1 keeps the prepared clips up to this many bytes (56 bytes per joint and frame: 1.7 kB
    /// per CMU frame at 30 fps) for pass 2; the others are loaded again there.
    std::size_t clip_cache_bytes = std::size_t(256) << 20;
};

/// What one take contributed to the dataset.
struct TakeInfo {
    std::string name;       ///< e.g. "07_01", "07_01/crouch", "07_01/mirror"
    std::string source;     ///< BVH file name
    std::string variant;    ///< "upright" or "crouch"
    bool mirrored = false;
    std::string split;      ///< "train" or "dev"
    std::size_t first = 0;  ///< first row in the dataset arrays
    std::size_t frames = 0;
    std::size_t crouch_frames = 0;  ///< frames with crouch weight > 0
    std::size_t ceiling_frames = 0; ///< frames with any sensor cell on
    double injected_delay_ms = 0.0;
    double estimated_delay_ms = 0.0;
    double delay_correlation = 0.0;
};

/// A built dataset: row r of `inputs` (input_dim floats) pairs with row r of `targets`.
/// Inputs: 17 upper-body rotations (encoded, joint after joint) then the sensor cells (in the
/// grid's cell order) unless built without sensor. Targets: every joint's local rotation of the
/// CMU-31 skeleton (encoded; the root's with the smoothed hip heading removed, i.e. in the
/// avatar's heading frame) then the root height above the floor (metres).
struct Dataset {
    double fps = 30.0;
    math::RotationEncoding encoding = math::RotationEncoding::expmap;
    std::size_t input_dim = 0;
    std::size_t target_dim = 0;
    bool with_sensor = true;
    std::vector<std::string> input_names;
    std::vector<std::string> target_names;
    std::vector<std::string> target_joints;
    /// Names of the locomotion inputs (runtime::locomotion_feature_names, input order), the
    /// last input_names entries; empty without them.
    std::vector<std::string> locomotion_inputs;
    /// Names of the contact targets ("contact_left", "contact_right"), right after the root
    /// height; empty without them.
    std::vector<std::string> contact_targets;
    std::vector<int> target_parents;
    std::vector<std::array<double, 3>> target_offsets;  ///< rest offsets of the target skeleton (metres)
    nlohmann::ordered_json sensor;                      ///< layout (sensor_layout_json), null without sensor
    double standing_head_top = 0.0;
    std::vector<TakeInfo> takes;
    std::vector<float> inputs;
    std::vector<float> targets;
    std::vector<float> input_mean, input_std, target_mean, target_std;  ///< over the train split
    nlohmann::ordered_json build_info;

    std::size_t frames() const noexcept { return input_dim ? inputs.size() / input_dim : 0; }
};

namespace detail {
inline std::string file_stem(const std::filesystem::path& p) { return p.stem().string(); }

/// Frames where the root moves at walking speed, as the longest contiguous run.
template <class T>
std::pair<std::size_t, std::size_t> longest_walking_run(const skeleton::Clip<T>& c, double vmin, double vmax) {
    std::vector<T> speed(c.frames(), T(0));
    for (std::size_t f = 1; f < c.frames(); ++f) {
        math::Vec3<T> d = c.root_position(f) - c.root_position(f - 1);
        d.y() = T(0);
        speed[f] = d.norm() / c.frame_time();
    }
    if (c.frames() > 1) speed[0] = speed[1];
    const auto sm = smooth<T>(speed, 7);
    std::size_t best_a = 0, best_b = 0, a = 0;
    bool in = false;
    for (std::size_t f = 0; f <= sm.size(); ++f) {
        const bool walking = f < sm.size() && sm[f] >= T(vmin) && sm[f] <= T(vmax);
        if (walking && !in) {
            a = f;
            in = true;
        } else if (!walking && in) {
            if (f - a > best_b - best_a) {
                best_a = a;
                best_b = f;
            }
            in = false;
        }
    }
    return {best_a, best_b};
}

/// Per-column mean and standard deviation of rows added one after the other (double sums).
struct RunningStats {
    std::vector<double> s, s2;
    double n = 0;
    explicit RunningStats(std::size_t dim = 0) : s(dim, 0.0), s2(dim, 0.0) {}
    void add(const float* rows, std::size_t count) {
        const std::size_t dim = s.size();
        for (std::size_t r = 0; r < count; ++r) {
            for (std::size_t k = 0; k < dim; ++k) {
                const double v = rows[r * dim + k];
                s[k] += v;
                s2[k] += v * v;
            }
            n += 1;
        }
    }
    void finish(std::vector<float>& mean, std::vector<float>& stdev) const {
        const std::size_t dim = s.size();
        mean.assign(dim, 0.0f);
        stdev.assign(dim, 1.0f);
        if (n == 0) return;
        for (std::size_t k = 0; k < dim; ++k) {
            const double m = s[k] / n;
            const double var = std::max(0.0, s2[k] / n - m * m);
            mean[k] = static_cast<float>(m);
            // A constant channel (e.g. a sensor cell never on in training) keeps unit scale.
            stdev[k] = static_cast<float>(var > 1e-12 ? std::sqrt(var) : 1.0);
        }
    }
};

}  // namespace detail

/// Foot-contact labels of a CMU-31 clip (frames x 2: left, right; 0 or 1): a foot is in contact
/// when its ankle (LeftFoot) or toe joint (LeftToeBase) is within `height` metres of that
/// joint's lowest height over the clip (the clip's floor for it) and moves slower than `speed`
/// m/s horizontally (central difference); then a majority vote over 2 * radius + 1 frames.
template <class T>
std::vector<float> contact_labels(const skeleton::Clip<T>& clip, double height = 0.05, double speed = 0.30, std::size_t radius = 2) {
    const auto& s = clip.skeleton();
    const char* names[2][2] = {{"LeftFoot", "LeftToeBase"}, {"RightFoot", "RightToeBase"}};
    std::size_t ix[2][2];
    for (int side = 0; side < 2; ++side)
        for (int k = 0; k < 2; ++k) {
            const auto j = s.find(names[side][k]);
            if (!j) ENVMOTION_THROW(invalid_argument, std::string("contact_labels: the skeleton has no joint '") + names[side][k] + "'");
            ix[side][k] = *j;
        }
    const std::size_t F = clip.frames(), J = clip.joints();
    std::vector<math::Vec3<T>> pos(F * J);
    skeleton::clip_positions(clip, std::span(pos));
    std::vector<float> raw(F * 2, 0.0f), out(F * 2, 0.0f);
    for (int side = 0; side < 2; ++side) {
        std::vector<char> on(F, 0);
        for (int k = 0; k < 2; ++k) {
            const std::size_t j = ix[side][k];
            T low = std::numeric_limits<T>::infinity();
            for (std::size_t f = 0; f < F; ++f) low = std::min(low, pos[f * J + j].y());
            for (std::size_t f = 0; f < F; ++f) {
                const std::size_t a = f > 0 ? f - 1 : f, b = f + 1 < F ? f + 1 : f;
                math::Vec3<T> d = pos[b * J + j] - pos[a * J + j];
                d.y() = T(0);
                const T v = b > a ? d.norm() / (static_cast<T>(b - a) * clip.frame_time()) : T(0);
                if (pos[f * J + j].y() - low < T(height) && v < T(speed)) on[f] = 1;
            }
        }
        for (std::size_t f = 0; f < F; ++f) {
            const std::size_t a = f >= radius ? f - radius : 0, b = std::min(F - 1, f + radius);
            std::size_t n = 0;
            for (std::size_t g = a; g <= b; ++g) n += on[g] ? 1 : 0;
            out[f * 2 + static_cast<std::size_t>(side)] = 2 * n > b - a + 1 ? 1.0f : 0.0f;
        }
    }
    return out;
}

namespace detail {
/// The locomotion inputs a build with these options writes, in input order (enum order): the 12,
/// then the ceiling-behind ones, then the ceiling-drop ones; none without `locomotion`.
inline std::vector<runtime::LocomotionFeature> dataset_locomotion_features(const DatasetOptions& o) {
    std::vector<runtime::LocomotionFeature> f;
    if (!o.locomotion) return f;
    for (std::size_t i = 0; i < runtime::locomotion_feature_count; ++i) {
        const auto feature = static_cast<runtime::LocomotionFeature>(i);
        const auto group = runtime::locomotion_group(feature);
        if (group == runtime::LocomotionGroup::base || (group == runtime::LocomotionGroup::ceiling_behind ? o.ceiling_behind : o.ceiling_drop))
            f.push_back(feature);
    }
    return f;
}

/// Appends the 12 locomotion inputs of target frame tf (runtime::LocomotionFeature order), the 3
/// ceiling-behind ones with `behind` and the 4 ceiling-drop ones with `drop`; `tracker` must have
/// been pushed this frame's root already. path: floor points per frame.
template <class T>
void append_locomotion(std::vector<float>& out, const runtime::LocomotionTracker& tracker, const std::vector<math::Vec3<T>>& path,
                       const std::vector<T>& headings, std::size_t tf, double fps, const sensor::BoxBvh<float>& bvh, float floor,
                       float head_top, bool behind, bool drop) {
    const float h = static_cast<float>(headings[tf]);
    const auto v = tracker.velocity();
    const auto vl = runtime::heading_frame(v[0], v[1], h);
    out.push_back(vl[1]);
    out.push_back(vl[0]);
    out.push_back(tracker.turn_rate());
    std::array<std::array<float, 2>, 3> world{};
    const double last = static_cast<double>(path.size() - 1);
    for (std::size_t i = 0; i < 3; ++i) {
        // Linear interpolation at the fractional frame, held at the clip's last frame.
        const double fi = std::min(last, static_cast<double>(tf) + static_cast<double>(runtime::lookahead_seconds[i]) * fps);
        const auto i0 = static_cast<std::size_t>(fi);
        const std::size_t i1 = std::min(path.size() - 1, i0 + 1);
        const double a = fi - static_cast<double>(i0);
        const math::Vec3<T> p = path[i0] * (1.0 - a) + path[i1] * a;
        world[i] = {static_cast<float>(p.x()), static_cast<float>(p.z())};
        const auto l = runtime::heading_frame(static_cast<float>(p.x() - path[tf].x()), static_cast<float>(p.z() - path[tf].z()), h);
        out.push_back(l[0]);
        out.push_back(l[1]);
    }
    for (std::size_t i = 0; i < 3; ++i) out.push_back(runtime::ceiling_ahead(bvh, world[i][0], world[i][1], floor, head_top));
    if (behind)
        for (const float d : runtime::behind_metres) {
            const auto p = tracker.point_behind(d);
            out.push_back(runtime::ceiling_ahead(bvh, p[0], p[1], floor, head_top));
        }
    if (drop) {
        out.push_back(runtime::ceiling_drop(bvh, static_cast<float>(path[tf].x()), static_cast<float>(path[tf].z()), floor, head_top));
        for (std::size_t i = 0; i < 3; ++i) out.push_back(runtime::ceiling_drop(bvh, world[i][0], world[i][1], floor, head_top));
    }
}

/// "train" / "dev" per file: the first max(1, round(dev_fraction * n)) of a shuffle go to dev.
inline std::vector<std::string> assign_splits(std::size_t n, double dev_fraction, std::mt19937_64& rng) {
    std::vector<std::size_t> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    std::vector<std::string> split(n, "train");
    const auto n_dev = std::max<std::size_t>(n > 1 ? 1 : 0, static_cast<std::size_t>(std::lround(dev_fraction * static_cast<double>(n))));
    for (std::size_t i = 0; i < n_dev && i < n; ++i) split[order[i]] = "dev";
    return split;
}
}  // namespace detail

/// The split build_dataset gives each of n files (in the order given) for a seed and dev
/// fraction: "train" or "dev". Lets evaluation pick the dev clips of a model's dataset.
inline std::vector<std::string> file_splits(std::size_t n, std::uint64_t seed = 1, double dev_fraction = 0.2) {
    std::mt19937_64 rng(seed);
    return detail::assign_splits(n, dev_fraction, rng);
}

// ---- build_dataset, stage by stage -------------------------------------------------------------
// Pass 1, threads over files (the largest first): load_source, then head_top_above_feet; the
// median of every frame's head top calibrates the sensor (dataset_frame). Pass 2, per source
// file, a pipeline:
//   prepare_takes (threads)  the take sources of a file: aligned clip [+ mirror], real low
//                            postures, the noise-free operator that is the delay reference
//   plan_take (in order)     every random draw of the take: crouch copy, reaction delay, operator
//                            noise seed, scene. One generator seeded by DatasetOptions::seed, drawn
//                            file after file as before, so no draw depends on thread scheduling
//   make_variant_rows        operator, delay estimate, consistency window, sensor, targets; one
//     (threads over variants) task per variant (upright / crouch copy of the clip / its mirror)
//   the sink (in order)      statistics accumulate and rows go to memory or to disk
// The output is the same bytes for any thread count.

/// Stage 1: a source file as every later stage expects it (prepare_clip, then align_path_to_z).
inline skeleton::Clip<double> load_source(const std::filesystem::path& file, const DatasetOptions& o) {
    return align_path_to_z(prepare_clip<double>(file, o.scale, o.fps));
}

/// The header fields of a dataset built with `o` from clips of skeleton `skel` whose standing
/// head top is `head_top` (metres): fps, encoding, dimensions and names, target skeleton, sensor
/// layout. No takes, rows, statistics or build info yet.
inline Dataset dataset_frame(const skeleton::Skeleton<double>& skel, double head_top, const DatasetOptions& o) {
    Dataset ds;
    ds.fps = o.fps;
    ds.encoding = o.encoding;
    ds.with_sensor = o.with_sensor;
    ds.standing_head_top = head_top;
    const std::size_t J = skel.size();
    const std::size_t v = math::values_per_joint(o.encoding);
    const std::size_t pose_dim = input::upper_body_value_count(o.encoding);
    if ((o.ceiling_behind || o.ceiling_drop) && !o.locomotion)
        ENVMOTION_THROW(invalid_argument, std::string("build_dataset: option ") + (o.ceiling_behind ? "ceiling_behind" : "ceiling_drop") +
                                              " needs locomotion (its inputs follow the 12 locomotion inputs)");
    const auto loco = detail::dataset_locomotion_features(o);
    ds.input_dim = pose_dim + (o.with_sensor ? DatasetSensor::cell_count : 0) + loco.size();
    ds.target_dim = J * v + 1 + (o.contacts ? 2 : 0);
    for (std::size_t u = 0; u < 17; ++u)
        for (std::size_t k = 0; k < v; ++k)
            ds.input_names.push_back(std::string(skeleton::joint_sets::kinect_v2_upper.names[u]) + "_r" + std::to_string(k));
    if (o.with_sensor)
        for (std::size_t i = 0; i < DatasetSensor::cell_count; ++i)
            ds.input_names.push_back("cell_l" + std::to_string(i / 25) + "_r" + std::to_string((i / 5) % 5) + "_c" + std::to_string(i % 5));
    for (const auto f : loco) {
        ds.locomotion_inputs.emplace_back(runtime::locomotion_feature_names[static_cast<std::size_t>(f)]);
        ds.input_names.emplace_back(runtime::locomotion_feature_names[static_cast<std::size_t>(f)]);
    }
    for (std::size_t j = 0; j < J; ++j) {
        ds.target_joints.push_back(skel.name(j));
        ds.target_parents.push_back(skel.parent(j));
        ds.target_offsets.push_back({skel.offset(j).x(), skel.offset(j).y(), skel.offset(j).z()});
        for (std::size_t k = 0; k < v; ++k) ds.target_names.push_back(skel.name(j) + "_r" + std::to_string(k));
    }
    ds.target_names.push_back("root_height");
    if (o.contacts) {
        ds.contact_targets = {"contact_left", "contact_right"};
        for (const auto& n : ds.contact_targets) ds.target_names.push_back(n);
    }
    ds.sensor = o.with_sensor ? sensor_layout_json(sensor_layout_for_head_top(head_top), o.sensor_mode) : nlohmann::ordered_json();
    return ds;
}

/// Stage 2a output: one take's source before any random draw.
struct TakeSource {
    std::string name;               ///< "07_01" or "07_01/mirror"
    std::size_t file_index = 0;     ///< into the build's file list
    bool mirrored = false;
    skeleton::Clip<double> clip;    ///< load_source's clip, mirrored for the mirror take
    /// The upright take's crouch weight per frame (1 in real low postures, else 0) and the
    /// ceilings just above the head there.
    std::vector<double> low_weights;
    std::vector<CeilingSpan<double>> low_ceilings;
    /// Pose channels of the noise-free, undelayed operator: the delay reference of every variant
    /// of this take (empty without DatasetOptions::correct_delay).
    Channels<double> ideal_channels;
};

namespace detail {
/// "0.85", "1.2": a time-warp factor as the take names show it (%g: up to 6 significant digits).
inline std::string warp_label(double w) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", w);
    return buf;
}
}  // namespace detail

/// Stage 2a: the takes of one source file (the clip, then its mirror with DatasetOptions::mirror;
/// then the same for each DatasetOptions::time_warps factor):
/// real low postures (head top >= low_posture_below_head under `head_top` for >= 0.3 s, e.g.
/// 01_05 / 01_13 going under the playground equipment) get a ceiling 5 cm above the head, so the
/// sensor explains them; and the delay reference. No random draw.
inline std::vector<TakeSource> prepare_takes(skeleton::Clip<double> clip, const std::string& name, std::size_t file_index, double head_top,
                                             const DatasetOptions& o) {
    using T = double;
    std::vector<TakeSource> out;
    auto add = [&](skeleton::Clip<T>&& c, std::string take_name, bool mirrored) {
        TakeSource s;
        s.name = std::move(take_name);
        s.file_index = file_index;
        s.mirrored = mirrored;
        s.clip = std::move(c);
        s.low_weights.assign(s.clip.frames(), T(0));
        const auto h = head_top_above_feet(s.clip);
        std::size_t f = 0;
        while (f < h.size()) {
            if (h[f] >= head_top - o.low_posture_below_head) {
                ++f;
                continue;
            }
            std::size_t g = f;
            T top = T(0);
            while (g < h.size() && h[g] < head_top - o.low_posture_below_head) top = std::max(top, h[g++]);
            if (static_cast<double>(g - f) >= 0.3 * o.fps) {
                s.low_ceilings.push_back(CeilingSpan<T>{f, g, top + 0.05});
                for (std::size_t k = f; k < g; ++k) s.low_weights[k] = T(1);
            }
            f = g;
        }
        // The noise-free, undelayed operator is the same for every variant of this take (each
        // imitates the uncrouched source): its pose channels are the delay reference for all of
        // them. Per-side pose channels, not a speed: on walking a speed also peaks half a gait
        // cycle away (left and right arm swings look the same), the signed channels anti-correlate
        // there (dataset/delay.hpp).
        if (o.correct_delay) {
            OperatorOptions ideal = o.op;
            ideal.spine = o.spine;
            ideal.delay_ms = 0;
            ideal.jitter_m = 0;
            ideal.dropout_probability = 0;
            const auto ideal_rec = simulate_operator(s.clip, ideal);
            s.ideal_channels = kinect_upper_body_channels<T>(ideal_rec.positions, ideal_rec.states);
        }
        out.push_back(std::move(s));
    };
    std::vector<std::pair<skeleton::Clip<T>, std::string>> warped;
    for (const double w : o.time_warps) warped.emplace_back(time_warped(clip, w, o.fps), name + "/speed" + detail::warp_label(w));
    auto add_with_mirror = [&](skeleton::Clip<T>&& c, const std::string& take_name) {
        if (o.mirror) {
            auto m = mirror_clip(c);
            add(std::move(c), take_name, false);
            add(std::move(m), take_name + "/mirror", true);
        } else {
            add(std::move(c), take_name, false);
        }
    };
    add_with_mirror(std::move(clip), name);
    for (auto& [c, n] : warped) add_with_mirror(std::move(c), n);
    return out;
}

/// One variant of a take with its random draws made (stage 2b output).
struct VariantPlan {
    std::string kind;                        ///< "upright" or "crouch"
    skeleton::Clip<double> target;           ///< the full-body target (crouched for "crouch")
    std::vector<double> weights;             ///< crouch weight per target frame
    std::vector<CeilingSpan<double>> ceilings;
    OperatorOptions op;                      ///< with the drawn delay_ms and noise seed
    std::vector<double> headings;            ///< hip_headings(target)
    std::vector<math::Vec3<double>> path;    ///< root on the floor per frame (metres)
    GeneratedScene<double> scene;
};

/// A take with every random draw made: what make_variant_rows needs.
struct TakePlan {
    TakeSource source;
    std::vector<VariantPlan> variants;  ///< upright first, then the crouch copy if one is made
    std::vector<std::string> notes;     ///< why a crouch copy was not made
};

/// Stage 2b: the random part of a take, drawn from `rng` in the order build_dataset always used:
/// [crouch segment and depth] then per variant the reaction delay, the operator's noise seed and
/// the scene. `crouch`: this source file was chosen for a crouch copy (made when its longest
/// walking run lasts >= 1.5 s and the target can clear the ceiling).
inline TakePlan plan_take(TakeSource&& src, bool crouch, double head_top, const DatasetOptions& o, std::mt19937_64& rng) {
    using T = double;
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    TakePlan plan;
    plan.source = std::move(src);
    const auto& source = plan.source.clip;
    const std::string& take_name = plan.source.name;
    plan.variants.push_back({"upright", source, plan.source.low_weights, plan.source.low_ceilings, {}, {}, {}, {}});
    if (crouch) {
        const auto [wa, wb] = detail::longest_walking_run(source, o.walk_speed_min, o.walk_speed_max);
        const std::size_t run = wb - wa;
        if (static_cast<double>(run) >= 1.5 * o.fps) {
            const auto first = wa + static_cast<std::size_t>((0.2 + 0.15 * uni(rng)) * static_cast<double>(run));
            const auto end = wa + static_cast<std::size_t>((0.65 + 0.2 * uni(rng)) * static_cast<double>(run));
            const T ceiling = head_top - (o.ceiling_below_head_min + uni(rng) * (o.ceiling_below_head_max - o.ceiling_below_head_min));
            const T posture_ceiling = (o.crouch_for_lowest_ceiling ? T(head_top - o.ceiling_below_head_max) : ceiling) - o.crouch_ceiling_margin;
            CrouchOptions<T> co;
            co.depth = std::clamp(head_top - posture_ceiling + 0.05 + 0.07 * uni(rng), o.depth_min, o.depth_max);
            co.segments = {CrouchSegment{first, end}};
            co.ceiling = posture_ceiling;
            auto cr = crouch_clip(source, co);
            if (cr.report.ceiling_unmet_frames > 0) {
                // Uneven ground (CMU 03_01, 03_02, 03_04): the ceiling is a world height set from
                // the standing head top over the feet, the ground rises, and the spine cannot
                // flex far enough: a target with the head in the slab teaches the wrong thing.
                plan.notes.push_back(take_name + ": no crouch copy (" + std::to_string(cr.report.ceiling_unmet_frames) +
                                     " frames cannot clear the ceiling at full flexion)");
            } else {
                // The ceiling covers the segment and the blend-in: the avatar lowers as it enters.
                const auto blend = static_cast<std::size_t>(std::lround(co.blend_in_seconds * o.fps));
                const std::size_t c_first = first > blend / 2 ? first - blend / 2 : 0;
                plan.variants.push_back({"crouch", std::move(cr.clip), std::move(cr.weights), {CeilingSpan<T>{c_first, end, ceiling}}, {}, {}, {}, {}});
            }
        } else {
            plan.notes.push_back(take_name + ": no crouch copy (walking run " + std::to_string(run) + " frames < 1.5 s)");
        }
    }
    for (auto& var : plan.variants) {
        // Operator: imitates the uncrouched source (a seated user cannot crouch), delayed.
        var.op = o.op;
        var.op.spine = o.spine;
        var.op.delay_ms = o.delay_min_ms + uni(rng) * (o.delay_max_ms - o.delay_min_ms);
        var.op.seed = rng();
        // Scene along the target's path.
        const std::size_t F = var.target.frames();
        var.headings = hip_headings(var.target);
        var.path.resize(F);
        for (std::size_t f = 0; f < F; ++f)
            var.path[f] = math::Vec3<T>(var.target.root_position(f).x(), o.scene.floor_height, var.target.root_position(f).z());
        var.scene = generate_scene<T>(var.path, var.headings, var.ceilings, o.scene, rng);
    }
    return plan;
}

/// The rows of one take (stage 2c output): info.first is set by whoever places them.
struct TakeRows {
    TakeInfo info;
    std::vector<float> inputs;   ///< info.frames x input_dim
    std::vector<float> targets;  ///< info.frames x target_dim
};

/// Stage 2c output: the takes of one plan that have rows, and what was left out and why.
struct PlanRows {
    std::vector<TakeRows> takes;
    std::vector<std::string> notes;

    /// Moves `part`'s takes and notes to the end of these (variants are joined in plan order).
    void append(PlanRows&& part) {
        for (auto& t : part.takes) takes.push_back(std::move(t));
        for (auto& note : part.notes) notes.push_back(std::move(note));
    }
};

/// Stage 2c for one variant of a planned take (plan.variants[variant]): its rows, or none and a
/// note. The virtual operator (noise from the plan's seed) and its delay estimate and correction;
/// a crouch copy whose path comes back near the slab keeps a window around the ceiling or is
/// dropped; then per kept frame the pose inputs, sensor cells [and locomotion inputs], and the
/// targets. `frame`: dataset_frame's header (dimensions); `files`: the build's file list (take
/// sources are named by file name). No random draw, nothing shared with the other variants: a
/// build makes the variants of a file on several threads.
inline PlanRows make_variant_rows(const TakePlan& plan, std::size_t variant, const Dataset& frame,
                                  const std::vector<std::filesystem::path>& files, const std::vector<std::string>& split,
                                  const DatasetOptions& o) {
    using T = double;
    PlanRows out;
    const auto& source = plan.source.clip;
    const std::string& take_name = plan.source.name;
    const std::size_t file_index = plan.source.file_index;
    const std::size_t J = source.skeleton().size();
    const std::size_t v = math::values_per_joint(o.encoding);
    const std::size_t pose_dim = input::upper_body_value_count(o.encoding);
    const double head_top = frame.standing_head_top;
    DatasetSensor grid(sensor_layout_for_head_top(head_top));
    {
        const auto& var = plan.variants.at(variant);
        TakeRows rows;
        TakeInfo& info = rows.info;
        info.name = take_name + (var.kind == "crouch" ? "/crouch" : "");
        info.source = files[file_index].filename().string();
        info.variant = var.kind;
        info.mirrored = plan.source.mirrored;
        info.split = split[file_index];
        const auto& target = var.target;
        const std::size_t F = target.frames();
        info.injected_delay_ms = var.op.delay_ms;
        const auto rec = simulate_operator(source, var.op);
        AlignedRange range{0, 0, F};
        if (o.correct_delay) {
            const auto e = estimate_delay<T>(plan.source.ideal_channels, kinect_upper_body_channels<T>(rec.positions, rec.states), static_cast<T>(o.fps));
            info.estimated_delay_ms = e.lag_seconds * 1000.0;
            info.delay_correlation = e.correlation;
            range = align_by_lag(F, rec.frames, e.lag);
        }
        const auto& headings = var.headings;
        const auto& path = var.path;
        const auto& gen = var.scene;
        // Target frames [window_begin, window_end) become rows (all of them but for the case below).
        std::size_t window_begin = 0, window_end = F;
        if (var.kind == "crouch") {
            // A path that comes back under its slab outside the crouch (wandering takes: CMU
            // 01_05, 06_13, 09_12) would put an upright target under a ceiling: no consistent
            // target there. Same guard as runtime::evaluation (1.5 s around the span, 1.2 m
            // around the slab). Such a copy keeps only crouch_window_seconds either side of its
            // ceiling span, and is not made when the path comes back within that window too.
            const std::size_t guard = static_cast<std::size_t>(std::lround(1.5 * o.fps));
            if (frames_revisiting_ceiling<T>(path, gen.scene, var.ceilings, guard, T(1.2)) > 0) {
                const auto w = static_cast<std::size_t>(std::lround(o.crouch_window_seconds * o.fps));
                const auto& c = var.ceilings.front();
                window_begin = c.first > w ? c.first - w : 0;
                window_end = std::min(F, c.end + w);
                // Nor a frame not fully crouched with the root within 0.3 m of a slab's footprint
                // (the overhead sensor cells reach 0.2-0.28 m from the root): the window ends
                // before the first such frame either side of the span.
                auto near_slab = [&](std::size_t fr) { return near_ceiling_footprint<T>(gen.scene, path[fr], T(0.3)); };
                for (std::size_t fr = c.first; fr-- > window_begin;)
                    if (var.weights[fr] < T(1) && near_slab(fr)) {
                        window_begin = fr + 1;
                        break;
                    }
                for (std::size_t fr = c.end; fr < window_end; ++fr)
                    if (var.weights[fr] < T(1) && near_slab(fr)) {
                        window_end = fr;
                        break;
                    }
                std::vector<CeilingSpan<T>> local = var.ceilings;
                for (auto& l : local) {
                    l.first -= window_begin;
                    l.end -= window_begin;
                }
                const auto revisits = frames_revisiting_ceiling<T>(
                    std::span<const math::Vec3<T>>(path.data() + window_begin, window_end - window_begin), gen.scene,
                    std::span<const CeilingSpan<T>>(local), guard, T(1.2));
                if (revisits > 0) {
                    out.notes.push_back(info.name + ": no crouch copy (the path comes back under the ceiling in " + std::to_string(revisits) +
                                        " frames near the crouch)");
                    return out;
                }
                out.notes.push_back(info.name + ": frames " + std::to_string(window_begin) + ".." + std::to_string(window_end) +
                                    " only (the path comes back under the ceiling outside them)");
            }
        }
        {
            // Keep the aligned rows whose target frame lies in the window.
            const std::size_t lo = std::max(range.target_begin, window_begin);
            const std::size_t hi = std::min(range.target_begin + range.count, window_end);
            const std::size_t shift = lo - range.target_begin;
            range = hi > lo ? AlignedRange{lo, range.operator_begin + shift, hi - lo} : AlignedRange{lo, range.operator_begin, 0};
            if (range.count == 0) return out;
        }
        std::vector<math::Aabb<float>> boxes;
        for (const auto& b : gen.scene.boxes()) boxes.push_back(math::Aabb<float>::from_min_max(b.min.template cast<float>(), b.max.template cast<float>()));
        info.frames = range.count;
        rows.inputs.reserve(range.count * frame.input_dim);
        rows.targets.reserve(range.count * frame.target_dim);
        const auto pose_vals = operator_pose_inputs(rec, o.encoding);
        std::optional<sensor::BoxBvh<float>> bvh;
        runtime::LocomotionTracker tracker(o.fps);
        if (o.locomotion) bvh.emplace(std::span<const math::Aabb<float>>(boxes));
        const std::vector<float> contact = o.contacts ? contact_labels(target, o.contact_height, o.contact_speed, o.contact_smooth_radius)
                                                      : std::vector<float>{};
        std::array<float, DatasetSensor::cell_count> cells{};
        std::vector<T> enc(v);
        for (std::size_t i = 0; i < range.count; ++i) {
            const std::size_t tf = range.target_begin + i, of = range.operator_begin + i;
            for (std::size_t k = 0; k < pose_dim; ++k) rows.inputs.push_back(static_cast<float>(pose_vals[of * pose_dim + k]));
            if (o.with_sensor) {
                grid.place(sensor::Placement<float>::from_heading(path[tf].template cast<float>(), static_cast<float>(headings[tf])));
                grid.update(std::span<const math::Aabb<float>>(boxes), std::span<float, DatasetSensor::cell_count>(cells), o.sensor_mode);
                bool any = false;
                for (float c : cells) {
                    rows.inputs.push_back(c);
                    any = any || c > 0.0f;
                }
                info.ceiling_frames += any ? 1 : 0;
            }
            if (o.locomotion) {
                // The tracker starts at the take's first row, as a driver does after reset().
                tracker.push(static_cast<float>(path[tf].x()), static_cast<float>(path[tf].z()), static_cast<float>(headings[tf]));
                detail::append_locomotion(rows.inputs, tracker, path, headings, tf, o.fps, *bvh, static_cast<float>(o.scene.floor_height),
                                          static_cast<float>(head_top), o.ceiling_behind, o.ceiling_drop);
            }
            // Targets: heading-free root rotation, other joints as they are, root height.
            const math::Quat<T> unheading(Eigen::AngleAxis<T>(-headings[tf], math::Vec3<T>::UnitY()));
            for (std::size_t j = 0; j < J; ++j) {
                const math::Quat<T> q = j == 0 ? unheading * target.rotations(tf)[0] : target.rotations(tf)[j];
                math::encode_rotation(q, o.encoding, std::span<T>(enc));
                for (T x : enc) rows.targets.push_back(static_cast<float>(x));
            }
            rows.targets.push_back(static_cast<float>(target.root_position(tf).y() - o.scene.floor_height));
            if (o.contacts) {
                rows.targets.push_back(contact[tf * 2]);
                rows.targets.push_back(contact[tf * 2 + 1]);
            }
            info.crouch_frames += var.weights[tf] > T(0) ? 1 : 0;
        }
        out.takes.push_back(std::move(rows));
    }
    return out;
}

/// Stage 2c: a planned take's rows, variant after variant (make_variant_rows), after the plan's
/// own notes.
inline PlanRows make_take_rows(const TakePlan& plan, const Dataset& frame, const std::vector<std::filesystem::path>& files,
                               const std::vector<std::string>& split, const DatasetOptions& o) {
    PlanRows out;
    out.notes = plan.notes;
    for (std::size_t k = 0; k < plan.variants.size(); ++k) out.append(make_variant_rows(plan, k, frame, files, split, o));
    return out;
}

/// Totals the sink of a streamed build keeps for the report (dataset_report).
struct RowTotals {
    std::size_t frames = 0;
    std::array<double, 2> contact_sum{};  ///< sum of contact_left / contact_right targets (with contacts)
};

namespace detail {
inline std::size_t clip_bytes(const skeleton::Clip<double>& c) {
    return c.frames() * c.joints() * (sizeof(math::Quat<double>) + sizeof(math::Vec3<double>));
}

/// Records the error of item `index` (the lowest index wins, so the error a build reports does
/// not depend on scheduling) and runs `f` with exceptions caught when they exist.
struct FirstError {
    std::size_t index = std::numeric_limits<std::size_t>::max();
#if ENVMOTION_HAS_EXCEPTIONS
    std::exception_ptr error;
#endif
    template <class F>
    bool run(std::size_t i, std::mutex& m, F&& f) {
#if ENVMOTION_HAS_EXCEPTIONS
        try {
            f();
            return true;
        } catch (...) {
            std::lock_guard<std::mutex> lk(m);
            if (i < index) {
                index = i;
                error = std::current_exception();
            }
            return false;
        }
#else
        (void)i;
        (void)m;
        f();
        return true;
#endif
    }
    void rethrow() const {
#if ENVMOTION_HAS_EXCEPTIONS
        if (error) std::rethrow_exception(error);
#endif
    }
};

/// Runs f(i) for i in [0, n) on `threads` threads (the caller is one), items handed out in order.
template <class F>
void parallel_for(std::size_t n, std::size_t threads, F&& f) {
    std::atomic<std::size_t> next{0};
    auto work = [&] {
        for (std::size_t i = next++; i < n; i = next++) f(i);
    };
    std::vector<std::thread> pool;
    for (std::size_t t = 1; t < std::min(threads, n); ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
}
}  // namespace detail

/// The stages of build_dataset with the rows handed to `sink` take after take, in dataset order
/// (each TakeRows with info.first set to its first row in the whole dataset), instead of being
/// kept: memory holds at most about 2 x threads source files in flight (their clips, variants,
/// operator recordings and rows) plus, from pass 1, the prepared clips that fit in
/// DatasetOptions::clip_cache_bytes (the others are loaded again in pass 2) and one double per
/// source frame (head-top samples). Returns the dataset's header: every field but the two arrays
/// (takes, statistics over the train split, build info). Threads: DatasetOptions::threads; `sink`
/// is called by one thread at a time, not always the caller's (a sink that throws fails the build).
/// Errors are those of a one-thread build: the first file's, in file order.
inline Dataset build_dataset_streamed(const std::vector<std::filesystem::path>& files, const DatasetOptions& o,
                                      const std::function<void(const TakeRows&)>& sink) {
    using T = double;
    const auto t_start = std::chrono::steady_clock::now();
    if (files.empty()) ENVMOTION_THROW(invalid_argument, "build_dataset: no BVH files given");
    if (!(o.crouch_fraction >= 0.0 && o.crouch_fraction <= 1.0))
        ENVMOTION_THROW(invalid_argument, "build_dataset: crouch_fraction must be in [0, 1], found " + std::to_string(o.crouch_fraction));
    if (!(o.dev_fraction >= 0.0 && o.dev_fraction < 1.0))
        ENVMOTION_THROW(invalid_argument, "build_dataset: dev_fraction must be in [0, 1), found " + std::to_string(o.dev_fraction));
    if (!(o.delay_min_ms >= 0.0 && o.delay_max_ms >= o.delay_min_ms))
        ENVMOTION_THROW(invalid_argument, "build_dataset: expected 0 <= delay_min_ms <= delay_max_ms");
    if (o.threads == 0) ENVMOTION_THROW(invalid_argument, "build_dataset: threads: expected at least 1, found 0");
    for (const double w : o.time_warps)
        if (!is_time_warp_factor(w))
            ENVMOTION_THROW(invalid_argument, "build_dataset: time_warps: expected factors in [0.5, 2] other than 1, found " + std::to_string(w));
    if (!(o.crouch_ceiling_margin >= 0.0 && o.crouch_ceiling_margin <= 0.2))
        ENVMOTION_THROW(invalid_argument, "build_dataset: crouch_ceiling_margin: expected metres in [0, 0.2], found " + std::to_string(o.crouch_ceiling_margin));
    const std::size_t n = files.size();
    const std::size_t threads = std::min(o.threads, n);
    std::mutex mutex;

    // Pass 1: load every clip; the standing head top calibrates the sensor layers.
    std::vector<skeleton::Clip<T>> cache(n);
    std::vector<char> cached(n, 0);
    std::vector<std::vector<T>> heads(n);
    std::vector<std::shared_ptr<const skeleton::Skeleton<T>>> skeletons(n);
    std::atomic<std::size_t> cache_left{o.clip_cache_bytes};
    {
        // The largest files first, so that no thread is left loading a long file at the end of
        // the pass while the others wait (the file size stands for the parse time; results go to
        // their file's index, so the order changes nothing else).
        std::vector<std::size_t> order(n);
        std::iota(order.begin(), order.end(), 0);
        if (threads > 1) {
            std::vector<std::uintmax_t> size(n, 0);
            for (std::size_t i = 0; i < n; ++i) {
                std::error_code ec;
                const auto b = std::filesystem::file_size(files[i], ec);
                size[i] = ec ? 0 : b;
            }
            std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return size[a] > size[b]; });
        }
        detail::FirstError err;
        detail::parallel_for(n, threads, [&](std::size_t k) {
            const std::size_t i = order[k];
            err.run(i, mutex, [&] {
                auto clip = load_source(files[i], o);
                heads[i] = head_top_above_feet(clip);
                skeletons[i] = clip.skeleton_ptr();
                const std::size_t bytes = detail::clip_bytes(clip);
                std::size_t left = cache_left.load();
                while (left >= bytes && !cache_left.compare_exchange_weak(left, left - bytes)) {
                }
                if (left >= bytes) {
                    cache[i] = std::move(clip);
                    cached[i] = 1;
                }
            });
        });
        for (std::size_t i = 0; i < n; ++i) {
            if (i == err.index) err.rethrow();
            if (i > 0 && !skeletons[i]->same_hierarchy(*skeletons[0]))
                ENVMOTION_THROW(dimension_error, files[i].string() + ": its joint hierarchy differs from " + files.front().string() +
                                                     " (a dataset needs one skeleton layout)");
        }
    }
    std::vector<T> head_samples;
    for (auto& h : heads) {
        head_samples.insert(head_samples.end(), h.begin(), h.end());
        std::vector<T>().swap(h);
    }
    std::nth_element(head_samples.begin(), head_samples.begin() + static_cast<long>(head_samples.size() / 2), head_samples.end());
    // The median over every frame: most frames are upright; the low postures of 01_05 / 01_13
    // and bent-over frames are a minority.
    const T head_top = head_samples[head_samples.size() / 2];
    std::vector<T>().swap(head_samples);

    // `frame` is read by the threads making rows; `ds` (its copy) gets the takes as they are written.
    const Dataset frame = dataset_frame(*skeletons[0], head_top, o);
    Dataset ds = frame;
    skeletons.clear();

    // Splits by source file (all copies of a take stay together).
    std::mt19937_64 rng(o.seed);
    const std::vector<std::string> split = detail::assign_splits(n, o.dev_fraction, rng);
    std::vector<char> crouch_take(n, 0);
    {
        std::vector<std::size_t> c_order(n);
        std::iota(c_order.begin(), c_order.end(), 0);
        std::shuffle(c_order.begin(), c_order.end(), rng);
        const auto n_c = static_cast<std::size_t>(std::lround(o.crouch_fraction * static_cast<double>(n)));
        for (std::size_t i = 0; i < n_c; ++i) crouch_take[c_order[i]] = 1;
    }

    // Pass 2: a pipeline over the files (see the comment above load_source).
    enum class Stage : unsigned char { waiting, preparing, prepared, planning, planned, making, made, written };
    std::vector<Stage> stage(n, Stage::waiting);
    std::vector<std::vector<TakeSource>> prepared(n);
    std::vector<std::vector<TakePlan>> plans(n);
    // Stage 2c's unit of work is one variant (upright or crouch copy of the clip or its mirror),
    // so that the variants of a long file are made on all threads; parts[i] holds file i's
    // variants' rows in plan and variant order until the last one is made.
    std::vector<std::vector<std::pair<std::size_t, std::size_t>>> units(n);
    std::vector<std::vector<PlanRows>> parts(n);
    std::vector<std::size_t> units_handed(n, 0), units_made(n, 0);
    std::vector<PlanRows> made(n);
    std::size_t next_prepare = 0, next_plan = 0, next_make = 0, next_write = 0, rows_written = 0;
    bool planning = false, writing = false;
    const std::size_t in_flight = 2 * threads;
    std::condition_variable cv;
    detail::FirstError err;
    nlohmann::ordered_json notes = nlohmann::ordered_json::array();
    detail::RunningStats in_stats(ds.input_dim), target_stats(ds.target_dim);

    auto write_ready = [&](std::unique_lock<std::mutex>& lk) {
        // One thread at a time hands finished sources to the sink, in file order.
        if (writing) return;
        writing = true;
        while (next_write < n && next_write < err.index && stage[next_write] == Stage::made) {
            const std::size_t i = next_write;
            PlanRows r = std::move(made[i]);
            lk.unlock();
            const bool ok = err.run(i, mutex, [&] {
                for (auto& t : r.takes) {
                    t.info.first = rows_written;
                    if (t.info.split == "train") {
                        in_stats.add(t.inputs.data(), t.info.frames);
                        target_stats.add(t.targets.data(), t.info.frames);
                    }
                    sink(t);
                    rows_written += t.info.frames;
                    ds.takes.push_back(t.info);
                }
                for (auto& note : r.notes) notes.push_back(std::move(note));
            });
            lk.lock();
            if (!ok) break;
            stage[i] = Stage::written;
            ++next_write;
        }
        writing = false;
        cv.notify_all();
    };
    auto worker = [&] {
        std::unique_lock<std::mutex> lk(mutex);
        for (;;) {
            const std::size_t limit = std::min(n, err.index);
            if (next_write >= limit) break;
            if (!planning && next_plan < limit && stage[next_plan] == Stage::prepared) {
                // The one chain through the generator: file after file.
                const std::size_t i = next_plan++;
                planning = true;
                stage[i] = Stage::planning;
                auto sources = std::move(prepared[i]);
                lk.unlock();
                std::vector<TakePlan> p;
                const bool ok = err.run(i, mutex, [&] {
                    for (auto& s : sources) p.push_back(plan_take(std::move(s), crouch_take[i] != 0, head_top, o, rng));
                });
                lk.lock();
                planning = false;
                if (ok) {
                    plans[i] = std::move(p);
                    stage[i] = Stage::planned;
                }
                cv.notify_all();
            } else if (next_make < limit && (stage[next_make] == Stage::planned || stage[next_make] == Stage::making)) {
                const std::size_t i = next_make;
                if (stage[i] == Stage::planned) {
                    stage[i] = Stage::making;
                    for (std::size_t p = 0; p < plans[i].size(); ++p)
                        for (std::size_t k = 0; k < plans[i][p].variants.size(); ++k) units[i].emplace_back(p, k);
                    parts[i].resize(units[i].size());
                }
                auto file_made = [&] {
                    // Every variant of file i is made: its rows and notes in the one-thread order.
                    PlanRows r;
                    for (std::size_t p = 0, u = 0; p < plans[i].size(); ++p) {
                        for (auto& note : plans[i][p].notes) r.notes.push_back(std::move(note));
                        for (; u < units[i].size() && units[i][u].first == p; ++u) r.append(std::move(parts[i][u]));
                    }
                    std::vector<TakePlan>().swap(plans[i]);
                    std::vector<PlanRows>().swap(parts[i]);
                    made[i] = std::move(r);
                    stage[i] = Stage::made;
                    write_ready(lk);
                };
                if (units[i].empty()) {
                    ++next_make;
                    file_made();
                    cv.notify_all();
                    continue;
                }
                const std::size_t u = units_handed[i]++;
                if (units_handed[i] == units[i].size()) ++next_make;
                const std::size_t variant = units[i][u].second;
                const TakePlan& plan = plans[i][units[i][u].first];  // not moved or freed while a variant of it is made
                lk.unlock();
                PlanRows r;
                const bool ok = err.run(i, mutex, [&] { r = make_variant_rows(plan, variant, frame, files, split, o); });
                lk.lock();
                if (ok) {
                    parts[i][u] = std::move(r);
                    if (++units_made[i] == units[i].size()) file_made();
                }
                cv.notify_all();
            } else if (next_prepare < limit && next_prepare < next_write + in_flight) {
                const std::size_t i = next_prepare++;
                stage[i] = Stage::preparing;
                skeleton::Clip<T> clip;
                if (cached[i]) clip = std::move(cache[i]);
                lk.unlock();
                std::vector<TakeSource> s;
                const bool ok = err.run(i, mutex, [&] {
                    if (!cached[i]) clip = load_source(files[i], o);
                    s = prepare_takes(std::move(clip), detail::file_stem(files[i]), i, head_top, o);
                });
                lk.lock();
                if (ok) {
                    prepared[i] = std::move(s);
                    stage[i] = Stage::prepared;
                }
                cv.notify_all();
            } else {
                cv.wait(lk);
            }
        }
        cv.notify_all();
    };
    {
        std::vector<std::thread> pool;
        for (std::size_t t = 1; t < threads; ++t) pool.emplace_back(worker);
        worker();
        for (auto& t : pool) t.join();
    }
    err.rethrow();

    in_stats.finish(ds.input_mean, ds.input_std);
    target_stats.finish(ds.target_mean, ds.target_std);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    ds.build_info = {{"seed", o.seed},
                     {"scale", o.scale},
                     {"crouch_fraction", o.crouch_fraction},
                     {"mirror", o.mirror},
                     {"time_warps", o.time_warps},
                     {"locomotion", o.locomotion},
                     {"ceiling_behind", o.ceiling_behind},
                     {"ceiling_drop", o.ceiling_drop},
                     {"crouch_for_lowest_ceiling", o.crouch_for_lowest_ceiling},
                     {"crouch_ceiling_margin_m", o.crouch_ceiling_margin},
                     {"contacts", o.contacts},
                     {"contact_thresholds", {{"height_m", o.contact_height}, {"speed_m_s", o.contact_speed}, {"smooth_radius_frames", o.contact_smooth_radius}}},
                     {"spine", o.spine == SeatedSpine::upright ? "upright" : "follow"},
                     {"delay_ms_range", {o.delay_min_ms, o.delay_max_ms}},
                     {"files", files.size()},
                     {"build_seconds", seconds},
                     {"notes", notes}};
    return ds;
}

/// The options a dataset's build record (Dataset::build_info, or what a model file copies of it
/// as metadata `training.dataset`) says its frames were made with, over `base`: mirror,
/// time_warps, crouch_fraction, crouch_for_lowest_ceiling, crouch_ceiling_margin_m, spine,
/// delay_ms_range and contact_thresholds, each where the record has it (older records lack the
/// newer fields). Split, seed, scale, fps and the input / output layout stay `base`'s: the caller
/// decides which clips are held out and what the model takes. `what` names the record in errors
/// (a field of the wrong type or out of range: invalid_argument naming it and what was found).
inline DatasetOptions options_from_build_record(const nlohmann::json& build, DatasetOptions base, const std::string& what) {
    if (!build.is_object()) ENVMOTION_THROW(invalid_argument, what + ": expected an object, found " + build.dump());
    const auto bad = [&](const char* field, const char* expected) -> std::string {
        return what + ": field '" + field + "': expected " + expected + ", found " + build.at(field).dump();
    };
    const auto number = [&](const nlohmann::json& v) { return v.is_number() && std::isfinite(v.get<double>()); };
    const auto boolean = [&](const char* field, bool& out) {
        if (!build.contains(field)) return;
        if (!build[field].is_boolean()) ENVMOTION_THROW(invalid_argument, bad(field, "true or false"));
        out = build[field].get<bool>();
    };
    const auto ranged = [&](const char* field, double lo, double hi, const char* expected, double& out) {
        if (!build.contains(field)) return;
        const auto& v = build[field];
        if (!number(v) || v.get<double>() < lo || v.get<double>() > hi) ENVMOTION_THROW(invalid_argument, bad(field, expected));
        out = v.get<double>();
    };
    boolean("mirror", base.mirror);
    if (build.contains("time_warps")) {
        const auto& w = build["time_warps"];
        if (!w.is_array()) ENVMOTION_THROW(invalid_argument, bad("time_warps", "an array of factors"));
        base.time_warps.clear();
        for (const auto& f : w) {
            if (!number(f) || !is_time_warp_factor(f.get<double>()))
                ENVMOTION_THROW(invalid_argument, bad("time_warps", "factors in [0.5, 2] other than 1"));
            base.time_warps.push_back(f.get<double>());
        }
    }
    ranged("crouch_fraction", 0.0, 1.0, "a share in [0, 1]", base.crouch_fraction);
    boolean("crouch_for_lowest_ceiling", base.crouch_for_lowest_ceiling);
    ranged("crouch_ceiling_margin_m", 0.0, 0.2, "metres in [0, 0.2]", base.crouch_ceiling_margin);
    if (build.contains("spine")) {
        const auto& v = build["spine"];
        if (v == "upright") base.spine = SeatedSpine::upright;
        else if (v == "follow") base.spine = SeatedSpine::follow;
        else ENVMOTION_THROW(invalid_argument, bad("spine", "\"upright\" or \"follow\""));
    }
    if (build.contains("delay_ms_range")) {
        const auto& v = build["delay_ms_range"];
        if (!v.is_array() || v.size() != 2 || !number(v[0]) || !number(v[1]) || v[0].get<double>() < 0.0 || v[1].get<double>() < v[0].get<double>())
            ENVMOTION_THROW(invalid_argument, bad("delay_ms_range", "[min, max] milliseconds, 0 <= min <= max"));
        base.delay_min_ms = v[0].get<double>();
        base.delay_max_ms = v[1].get<double>();
    }
    if (build.contains("contact_thresholds")) {
        const auto& v = build["contact_thresholds"];
        if (!v.is_object()) ENVMOTION_THROW(invalid_argument, bad("contact_thresholds", "an object"));
        const auto field = [&](const char* key, double& out) {
            if (!v.contains(key)) return;
            if (!number(v[key]) || v[key].get<double>() < 0.0)
                ENVMOTION_THROW(invalid_argument, what + ": field 'contact_thresholds." + key + "': expected a non-negative number, found " + v[key].dump());
            out = v[key].get<double>();
        };
        field("height_m", base.contact_height);
        field("speed_m_s", base.contact_speed);
        if (v.contains("smooth_radius_frames")) {
            const auto& r = v["smooth_radius_frames"];
            if (!r.is_number_unsigned()) ENVMOTION_THROW(invalid_argument, what + ": field 'contact_thresholds.smooth_radius_frames': expected a non-negative integer, found " + r.dump());
            base.contact_smooth_radius = r.get<std::size_t>();
        }
    }
    return base;
}

/// Builds the training data from BVH files (see DatasetOptions; README/docs explain each stage):
/// clean + scale + resample -> align the path with +Z -> [mirror] -> [crouch copy with a ceiling
/// over its walking middle] -> virtual seated operator (upright spine by default, imitating the
/// uncrouched motion: a seated user cannot crouch) with a random reaction delay -> delay
/// estimate and correction (shift + trim) -> scene along the path (ceilings over crouch
/// segments, walls / clutter / shelves beside it) -> sensor values -> targets in the heading frame.
/// Deterministic for a seed, the same for any DatasetOptions::threads. Offline: allocates and
/// throws (errors name the file). Holds the whole dataset: build_dataset_files streams to disk.
inline Dataset build_dataset(const std::vector<std::filesystem::path>& files, const DatasetOptions& o) {
    std::vector<float> inputs, targets;
    Dataset ds = build_dataset_streamed(files, o, [&](const TakeRows& t) {
        inputs.insert(inputs.end(), t.inputs.begin(), t.inputs.end());
        targets.insert(targets.end(), t.targets.begin(), t.targets.end());
    });
    ds.inputs = std::move(inputs);
    ds.targets = std::move(targets);
    return ds;
}

/// The build report: frames, minutes, crouch share, per-take delays, dimensions.
inline nlohmann::ordered_json dataset_report(const Dataset& ds, const RowTotals& totals) {
    std::size_t crouch = 0, ceiling = 0, train = 0, dev = 0, within = 0, measured = 0;
    nlohmann::ordered_json takes = nlohmann::ordered_json::array();
    for (const auto& t : ds.takes) {
        crouch += t.crouch_frames;
        ceiling += t.ceiling_frames;
        (t.split == "train" ? train : dev) += t.frames;
        const double err_frames = std::abs(t.estimated_delay_ms - t.injected_delay_ms) * ds.fps / 1000.0;
        if (t.estimated_delay_ms != 0.0 || t.injected_delay_ms != 0.0) {
            ++measured;
            within += err_frames <= 1.0 ? 1 : 0;
        }
        takes.push_back({{"name", t.name}, {"source", t.source}, {"variant", t.variant}, {"mirrored", t.mirrored}, {"split", t.split},
                         {"frames", t.frames}, {"crouch_frames", t.crouch_frames}, {"sensor_on_frames", t.ceiling_frames},
                         {"injected_delay_ms", t.injected_delay_ms}, {"estimated_delay_ms", t.estimated_delay_ms},
                         {"delay_correlation", t.delay_correlation}});
    }
    const double frames = static_cast<double>(totals.frames);
    nlohmann::ordered_json r;
    r["frames"] = totals.frames;
    r["minutes"] = frames / ds.fps / 60.0;
    r["train_frames"] = train;
    r["dev_frames"] = dev;
    r["crouch_share"] = frames > 0 ? static_cast<double>(crouch) / frames : 0.0;
    r["sensor_on_share"] = frames > 0 ? static_cast<double>(ceiling) / frames : 0.0;
    r["delay_recovered_within_one_frame"] = measured ? static_cast<double>(within) / static_cast<double>(measured) : 1.0;
    r["input_dim"] = ds.input_dim;
    r["target_dim"] = ds.target_dim;
    r["locomotion_inputs"] = ds.locomotion_inputs;
    r["contact_targets"] = ds.contact_targets;
    if (ds.contact_targets.size() == 2 && totals.frames > 0) r["contact_share"] = {totals.contact_sum[0] / frames, totals.contact_sum[1] / frames};
    r["encoding"] = std::string(math::to_string(ds.encoding));
    r["standing_head_top_m"] = ds.standing_head_top;
    r["sensor"] = ds.sensor;
    r["build"] = ds.build_info;
    r["takes"] = takes;
    return r;
}

/// The build report of a dataset in memory.
inline nlohmann::ordered_json dataset_report(const Dataset& ds) {
    RowTotals totals;
    totals.frames = ds.frames();
    if (ds.contact_targets.size() == 2)
        for (std::size_t f = 0; f < ds.frames(); ++f) {
            totals.contact_sum[0] += ds.targets[f * ds.target_dim + ds.target_dim - 2];
            totals.contact_sum[1] += ds.targets[f * ds.target_dim + ds.target_dim - 1];
        }
    return dataset_report(ds, totals);
}

// ---- .emds file --------------------------------------------------------------------------------
// Layout (little-endian): "EMDS" | uint32 version (1) | uint64 header bytes | header (UTF-8 JSON)
// | float32 inputs [frames][input_dim] | float32 targets [frames][target_dim]. The header holds
// every field of Dataset except the two arrays, and their sizes.

inline constexpr std::uint32_t emds_version = 1;

/// The header of `ds` holding `frames` rows (its arrays are not looked at).
inline nlohmann::ordered_json dataset_header(const Dataset& ds, std::size_t frames) {
    nlohmann::ordered_json h;
    h["format"] = "envmotion-dataset";
    h["version"] = emds_version;
    h["fps"] = ds.fps;
    h["frames"] = frames;
    h["input_dim"] = ds.input_dim;
    h["target_dim"] = ds.target_dim;
    h["encoding"] = std::string(math::to_string(ds.encoding));
    h["with_sensor"] = ds.with_sensor;
    h["input_names"] = ds.input_names;
    h["target_names"] = ds.target_names;
    h["target_joints"] = ds.target_joints;
    h["locomotion_inputs"] = ds.locomotion_inputs;
    h["contact_targets"] = ds.contact_targets;
    h["target_parents"] = ds.target_parents;
    h["target_offsets"] = ds.target_offsets;
    h["sensor"] = ds.sensor;
    h["standing_head_top"] = ds.standing_head_top;
    h["normalisation"] = {{"input_mean", ds.input_mean}, {"input_std", ds.input_std}, {"target_mean", ds.target_mean}, {"target_std", ds.target_std}};
    h["build"] = ds.build_info;
    auto takes = nlohmann::ordered_json::array();
    for (const auto& t : ds.takes)
        takes.push_back({{"name", t.name}, {"source", t.source}, {"variant", t.variant}, {"mirrored", t.mirrored}, {"split", t.split},
                         {"first", t.first}, {"frames", t.frames}, {"crouch_frames", t.crouch_frames}, {"sensor_on_frames", t.ceiling_frames},
                         {"injected_delay_ms", t.injected_delay_ms}, {"estimated_delay_ms", t.estimated_delay_ms},
                         {"delay_correlation", t.delay_correlation}});
    h["takes"] = takes;
    return h;
}

inline nlohmann::ordered_json dataset_header(const Dataset& ds) { return dataset_header(ds, ds.frames()); }

namespace detail {
inline void write_emds_prefix(std::ostream& f, const std::string& header) {
    const std::uint32_t version = emds_version;
    const std::uint64_t hsize = header.size();
    f.write("EMDS", 4);
    f.write(reinterpret_cast<const char*>(&version), 4);
    f.write(reinterpret_cast<const char*>(&hsize), 8);
    f.write(header.data(), static_cast<std::streamsize>(header.size()));
}
}  // namespace detail

inline void write_dataset(const Dataset& ds, const std::filesystem::path& path) {
    std::ofstream f(path, std::ios::binary);
    if (!f) ENVMOTION_THROW(io_error, path.string() + ": cannot open for writing");
    auto put = [&](const void* p, std::size_t n) { f.write(static_cast<const char*>(p), static_cast<std::streamsize>(n)); };
    detail::write_emds_prefix(f, dataset_header(ds).dump());
    put(ds.inputs.data(), ds.inputs.size() * sizeof(float));
    put(ds.targets.data(), ds.targets.size() * sizeof(float));
    if (!f) ENVMOTION_THROW(io_error, path.string() + ": write failed");
}

/// Parses an .emds image; errors name `source`, the field or byte offset, expected and found.
inline Dataset parse_dataset(std::string_view bytes, const std::string& source) {
    auto fail = [&](const std::string& what) { ENVMOTION_THROW(parse_error, source + ": " + what); };
    if (bytes.size() < 16) fail("expected at least 16 bytes (magic, version, header size), found " + std::to_string(bytes.size()));
    if (bytes.substr(0, 4) != "EMDS") fail("bytes 0-3: expected magic 'EMDS', found " + io::detail::quoted(bytes.substr(0, 4)));
    std::uint32_t version = 0;
    std::uint64_t hsize = 0;
    std::memcpy(&version, bytes.data() + 4, 4);
    std::memcpy(&hsize, bytes.data() + 8, 8);
    if (version != emds_version) fail("bytes 4-7: expected version " + std::to_string(emds_version) + ", found " + std::to_string(version));
    if (hsize > bytes.size() - 16) fail("header size " + std::to_string(hsize) + " exceeds the file (" + std::to_string(bytes.size()) + " bytes)");
    const auto h = nlohmann::json::parse(bytes.substr(16, hsize), nullptr, false);
    if (h.is_discarded() || !h.is_object()) fail("header (bytes 16-" + std::to_string(16 + hsize) + "): expected a JSON object");
    auto need = [&](const char* key) -> const nlohmann::json& {
        if (!h.contains(key)) fail("header: missing field '" + std::string(key) + "'");
        return h.at(key);
    };
    Dataset ds;
    std::size_t frames = 0;
    // nlohmann's own type errors (a string where a number belongs, ...) become parse_error here.
    auto read_header = [&] {
        auto get_size = [&](const char* key) {
            const auto& x = need(key);
            if (!x.is_number_unsigned()) fail("header field '" + std::string(key) + "': expected a non-negative integer, found " + x.dump());
            return x.get<std::size_t>();
        };
        if (need("format") != "envmotion-dataset") fail("header field 'format': expected \"envmotion-dataset\", found " + need("format").dump());
        frames = get_size("frames");
        ds.input_dim = get_size("input_dim");
        ds.target_dim = get_size("target_dim");
        if (ds.input_dim == 0 || ds.target_dim == 0) fail("header: expected input_dim and target_dim > 0");
        const auto enc = math::parse_rotation_encoding(need("encoding").get<std::string>());
        if (!enc) fail("header field 'encoding': expected expmap, euler or rot6d, found " + need("encoding").dump());
        ds.encoding = *enc;
        ds.fps = need("fps").get<double>();
        ds.with_sensor = need("with_sensor").get<bool>();
        ds.input_names = need("input_names").get<std::vector<std::string>>();
        ds.target_names = need("target_names").get<std::vector<std::string>>();
        if (ds.input_names.size() != ds.input_dim || ds.target_names.size() != ds.target_dim)
            fail("header: expected one name per input and target value (" + std::to_string(ds.input_dim) + ", " + std::to_string(ds.target_dim) +
                 "), found " + std::to_string(ds.input_names.size()) + " and " + std::to_string(ds.target_names.size()));
        ds.target_joints = need("target_joints").get<std::vector<std::string>>();
        // Optional (files from before locomotion / contacts have neither): names that must be
        // the last inputs / follow the root height.
        if (h.contains("locomotion_inputs")) ds.locomotion_inputs = h.at("locomotion_inputs").get<std::vector<std::string>>();
        if (h.contains("contact_targets")) ds.contact_targets = h.at("contact_targets").get<std::vector<std::string>>();
        if (ds.locomotion_inputs.size() > ds.input_names.size() ||
            !std::equal(ds.locomotion_inputs.begin(), ds.locomotion_inputs.end(), ds.input_names.end() - static_cast<long>(ds.locomotion_inputs.size())))
            fail("header field 'locomotion_inputs': expected the last " + std::to_string(ds.locomotion_inputs.size()) + " entries of 'input_names'");
        for (const auto& n : ds.locomotion_inputs)
            if (!runtime::parse_locomotion_feature(n)) fail("header field 'locomotion_inputs': unknown feature '" + n + "'");
        if (!ds.contact_targets.empty() &&
            (ds.contact_targets.size() != 2 || ds.target_dim != ds.target_joints.size() * math::values_per_joint(ds.encoding) + 3 ||
             ds.target_names[ds.target_dim - 2] != ds.contact_targets[0] || ds.target_names[ds.target_dim - 1] != ds.contact_targets[1]))
            fail("header field 'contact_targets': expected 2 names equal to the last 2 'target_names' (after root_height)");
        // Parents are checked here (nlohmann's get<int> of 1e30 is undefined behaviour, and a
        // parent outside [-1, joint) would send a consumer's forward kinematics out of bounds).
        const auto& parents = need("target_parents");
        if (!parents.is_array() || parents.size() != ds.target_joints.size())
            fail("header field 'target_parents': expected an array of " + std::to_string(ds.target_joints.size()) +
                 " parent indices (one per target joint), found " + (parents.is_array() ? std::to_string(parents.size()) + " values" : parents.dump()));
        for (std::size_t j = 0; j < parents.size(); ++j) {
            const auto& p = parents[j];
            if (!p.is_number_integer() || p.get<std::int64_t>() < -1 || p.get<std::int64_t>() >= static_cast<std::int64_t>(j))
                fail("header field 'target_parents[" + std::to_string(j) + "]': expected -1 (root) or a joint index below " +
                     std::to_string(j) + ", found " + p.dump());
            ds.target_parents.push_back(static_cast<int>(p.get<std::int64_t>()));
        }
        ds.target_offsets = need("target_offsets").get<std::vector<std::array<double, 3>>>();
        ds.sensor = need("sensor");
        ds.standing_head_top = need("standing_head_top").get<double>();
        const auto& n = need("normalisation");
        ds.input_mean = n.at("input_mean").get<std::vector<float>>();
        ds.input_std = n.at("input_std").get<std::vector<float>>();
        ds.target_mean = n.at("target_mean").get<std::vector<float>>();
        ds.target_std = n.at("target_std").get<std::vector<float>>();
        if (ds.input_mean.size() != ds.input_dim || ds.input_std.size() != ds.input_dim || ds.target_mean.size() != ds.target_dim ||
            ds.target_std.size() != ds.target_dim)
            fail("header field 'normalisation': expected statistics of input_dim / target_dim entries");
        ds.build_info = need("build");
        for (const auto& t : need("takes")) {
            TakeInfo ti;
            ti.name = t.at("name").get<std::string>();
            ti.source = t.at("source").get<std::string>();
            ti.variant = t.at("variant").get<std::string>();
            ti.mirrored = t.at("mirrored").get<bool>();
            ti.split = t.at("split").get<std::string>();
            // Counts must be JSON unsigned integers: get<std::size_t> of 1e300 is undefined behaviour.
            auto take_size = [&](const char* key) {
                const auto& x = t.at(key);
                if (!x.is_number_unsigned())
                    fail("take '" + ti.name + "' field '" + key + "': expected a non-negative integer, found " + x.dump());
                return x.get<std::size_t>();
            };
            ti.first = take_size("first");
            ti.frames = take_size("frames");
            ti.crouch_frames = take_size("crouch_frames");
            ti.ceiling_frames = take_size("sensor_on_frames");
            ti.injected_delay_ms = t.at("injected_delay_ms").get<double>();
            ti.estimated_delay_ms = t.at("estimated_delay_ms").get<double>();
            ti.delay_correlation = t.at("delay_correlation").get<double>();
            if (ti.first > frames || ti.frames > frames - ti.first)  // (first + frames could wrap around)
                fail("take '" + ti.name + "': rows [" + std::to_string(ti.first) + ", first + " + std::to_string(ti.frames) +
                     ") outside the " + std::to_string(frames) + " frames");
            ds.takes.push_back(ti);
        }
    };
#if ENVMOTION_HAS_EXCEPTIONS
    try {
        read_header();
    } catch (const nlohmann::json::exception& e) {
        fail(std::string("header: ") + e.what());
    }
#else
    read_header();
#endif
    // frames comes from the header unchecked: compare it with what the bytes can hold before
    // multiplying (frames = 2^62 wrapped the product to 0 and the arrays were then sized from it).
    // The dims are bounded by the header's name arrays, so a row's size cannot overflow.
    const std::uint64_t row_bytes = static_cast<std::uint64_t>(ds.input_dim + ds.target_dim) * sizeof(float);
    const std::uint64_t data_bytes = bytes.size() - 16 - hsize;
    if (frames > data_bytes / row_bytes)
        fail("expected more than the " + std::to_string(data_bytes) + " bytes after the header for " + std::to_string(frames) +
             " frames of " + std::to_string(ds.input_dim) + " + " + std::to_string(ds.target_dim) +
             " floats (header field 'frames' too large for the file)");
    const std::uint64_t expect = 16 + hsize + static_cast<std::uint64_t>(frames) * row_bytes;
    if (bytes.size() != expect)
        fail("expected " + std::to_string(expect) + " bytes for " + std::to_string(frames) + " frames of " + std::to_string(ds.input_dim) +
             " + " + std::to_string(ds.target_dim) + " floats, found " + std::to_string(bytes.size()));
    ds.inputs.resize(frames * ds.input_dim);
    ds.targets.resize(frames * ds.target_dim);
    const char* p = bytes.data() + 16 + hsize;
    std::memcpy(ds.inputs.data(), p, ds.inputs.size() * sizeof(float));
    std::memcpy(ds.targets.data(), p + ds.inputs.size() * sizeof(float), ds.targets.size() * sizeof(float));
    for (std::size_t i = 0; i < ds.inputs.size(); ++i)
        if (!std::isfinite(ds.inputs[i]))
            fail("input row " + std::to_string(i / ds.input_dim) + ", column '" + ds.input_names[i % ds.input_dim] + "': expected a finite value");
    for (std::size_t i = 0; i < ds.targets.size(); ++i)
        if (!std::isfinite(ds.targets[i]))
            fail("target row " + std::to_string(i / ds.target_dim) + ", column '" + ds.target_names[i % ds.target_dim] + "': expected a finite value");
    return ds;
}

inline Dataset read_dataset(const std::filesystem::path& path) {
    return parse_dataset(io::detail::read_file(path), path.string());
}

/// What build_dataset_files wrote.
struct DatasetFiles {
    Dataset header;                        ///< every field of the dataset but the two arrays (takes with rows of the whole dataset)
    RowTotals totals;                      ///< frames and contact sums of the whole dataset (dataset_report)
    std::vector<std::filesystem::path> files;  ///< the .emds files, in row order (one without shards)
    std::filesystem::path manifest;        ///< the shard manifest (empty without shards)
};

/// Shard k of a sharded output `out`: "<stem>-<k, 5 digits>.emds" beside it (data.emds ->
/// data-00000.emds, data-00001.emds, ...). The manifest is "<stem>.shards.json".
inline std::filesystem::path shard_path(const std::filesystem::path& out, std::size_t k) {
    std::string digits = std::to_string(k);
    if (digits.size() < 5) digits.insert(0, 5 - digits.size(), '0');
    return out.parent_path() / (out.stem().string() + "-" + digits + ".emds");
}
inline std::filesystem::path shard_manifest_path(const std::filesystem::path& out) {
    return out.parent_path() / (out.stem().string() + ".shards.json");
}

namespace detail {
/// Streams takes into one or more .emds files: each file's rows go to two part files (inputs,
/// targets) as they come; finish() writes every file's header, which needs the totals and the
/// statistics, then copies its two parts after it. The parts are removed in the end (also when
/// the build fails).
class EmdsStreamWriter {
public:
    EmdsStreamWriter(std::filesystem::path out, std::size_t shard_frames) : out_(std::move(out)), shard_frames_(shard_frames) {}
    EmdsStreamWriter(const EmdsStreamWriter&) = delete;
    EmdsStreamWriter& operator=(const EmdsStreamWriter&) = delete;
    ~EmdsStreamWriter() {
        std::error_code ec;
        for (auto& p : parts_) std::filesystem::remove(p, ec);
    }

    void add(const TakeRows& t) {
        if (shards_.empty() || (shard_frames_ > 0 && shards_.back().frames >= shard_frames_)) open_next();
        auto& s = shards_.back();
        TakeInfo info = t.info;
        info.first = s.frames;
        s.takes.push_back(info);
        s.frames += t.info.frames;
        put(in_, t.inputs, parts_[parts_.size() - 2]);
        put(tg_, t.targets, parts_.back());
        totals_.frames += t.info.frames;
        if (t.targets.size() >= 2 && t.info.frames > 0) {
            const std::size_t td = t.targets.size() / t.info.frames;
            if (has_contacts_)
                for (std::size_t f = 0; f < t.info.frames; ++f) {
                    totals_.contact_sum[0] += t.targets[f * td + td - 2];
                    totals_.contact_sum[1] += t.targets[f * td + td - 1];
                }
        }
    }
    void set_contacts(bool on) { has_contacts_ = on; }

    /// Writes every file (header from `ds`, whose takes and arrays are not written) and the manifest.
    DatasetFiles finish(const Dataset& ds) {
        if (shards_.empty()) open_next();
        close_parts();
        DatasetFiles result;
        result.totals = totals_;
        std::size_t first_frame = 0;
        auto manifest = nlohmann::ordered_json::array();
        for (std::size_t k = 0; k < shards_.size(); ++k) {
            const auto& s = shards_[k];
            Dataset h = ds;  // the header fields (a streamed build's arrays are empty)
            h.takes = s.takes;
            if (shard_frames_ > 0)
                h.build_info["shard"] = {{"index", k}, {"count", shards_.size()}, {"first_frame", first_frame}, {"dataset_frames", totals_.frames},
                                         {"shard_frames", shard_frames_}};
            write_file(s.path, dataset_header(h, s.frames).dump(), parts_[2 * k], parts_[2 * k + 1]);
            manifest.push_back({{"file", s.path.filename().string()}, {"frames", s.frames}, {"first_frame", first_frame}, {"takes", s.takes.size()}});
            first_frame += s.frames;
            result.files.push_back(s.path);
        }
        std::error_code ec;
        for (auto& p : parts_) std::filesystem::remove(p, ec);
        parts_.clear();
        if (shard_frames_ > 0) {
            result.manifest = shard_manifest_path(out_);
            nlohmann::ordered_json m;
            m["format"] = "envmotion-dataset-shards";
            m["version"] = 1;
            m["frames"] = totals_.frames;
            m["shard_frames"] = shard_frames_;
            m["shards"] = manifest;
            std::ofstream f(result.manifest);
            if (!f) ENVMOTION_THROW(io_error, result.manifest.string() + ": cannot open for writing");
            f << m.dump(2) << "\n";
            if (!f) ENVMOTION_THROW(io_error, result.manifest.string() + ": write failed");
        }
        result.header = ds;
        return result;
    }

private:
    struct Shard {
        std::filesystem::path path;
        std::size_t frames = 0;
        std::vector<TakeInfo> takes;
    };
    void open_next() {
        close_parts();
        Shard s;
        s.path = shard_frames_ > 0 ? shard_path(out_, shards_.size()) : out_;
        parts_.push_back(s.path.string() + ".inputs.part");
        parts_.push_back(s.path.string() + ".targets.part");
        in_.open(parts_[parts_.size() - 2], std::ios::binary | std::ios::trunc);
        tg_.open(parts_.back(), std::ios::binary | std::ios::trunc);
        if (!in_ || !tg_) ENVMOTION_THROW(io_error, s.path.string() + ": cannot open its part files (" + parts_.back().string() + ") for writing");
        shards_.push_back(std::move(s));
    }
    void close_parts() {
        if (in_.is_open()) in_.close();
        if (tg_.is_open()) tg_.close();
    }
    static void put(std::ofstream& f, const std::vector<float>& v, const std::filesystem::path& p) {
        f.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(float)));
        if (!f) ENVMOTION_THROW(io_error, p.string() + ": write failed");
    }
    static void write_file(const std::filesystem::path& path, const std::string& header, const std::filesystem::path& in_part,
                           const std::filesystem::path& tg_part) {
        std::ofstream f(path, std::ios::binary | std::ios::trunc);
        if (!f) ENVMOTION_THROW(io_error, path.string() + ": cannot open for writing");
        write_emds_prefix(f, header);
        std::vector<char> buf(1 << 20);
        for (const auto& part : {in_part, tg_part}) {
            std::ifstream in(part, std::ios::binary);
            if (!in) ENVMOTION_THROW(io_error, part.string() + ": cannot open for reading");
            while (in) {
                in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
                f.write(buf.data(), in.gcount());
            }
        }
        if (!f) ENVMOTION_THROW(io_error, path.string() + ": write failed");
    }

    std::filesystem::path out_;
    std::size_t shard_frames_;
    std::vector<Shard> shards_;
    std::vector<std::filesystem::path> parts_;  ///< inputs, targets part of each shard
    std::ofstream in_, tg_;
    RowTotals totals_;
    bool has_contacts_ = false;
};
}  // namespace detail

/// build_dataset streamed to disk: takes are written as they are made (file order), so memory
/// stays bounded (build_dataset_streamed) whatever the dataset's size. The header, which needs the
/// totals and statistics, is written last and the rows copied after it from two part files
/// ("<file>.inputs.part", "<file>.targets.part" beside it, removed afterwards). The same bytes as
/// write_dataset(build_dataset(files, o), out) for any thread count (but the header's
/// build.build_seconds, the wall time).
/// shard_frames > 0: shards instead, shard_path(out, k) for k = 0, 1, ...: takes stay whole, a new
/// shard starts once one holds >= shard_frames frames; every shard is a valid .emds with its own
/// takes (first relative to the shard) and the statistics and build info of the whole dataset
/// (plus build.shard: index, count, first_frame, dataset_frames, shard_frames), and
/// shard_manifest_path(out) lists them: {"format": "envmotion-dataset-shards", "version": 1,
/// "frames", "shard_frames", "shards": [{"file", "frames", "first_frame", "takes"}]}.
inline DatasetFiles build_dataset_files(const std::vector<std::filesystem::path>& files, const DatasetOptions& o,
                                        const std::filesystem::path& out, std::size_t shard_frames = 0) {
    detail::EmdsStreamWriter writer(out, shard_frames);
    writer.set_contacts(o.contacts);
    const Dataset ds = build_dataset_streamed(files, o, [&](const TakeRows& t) { writer.add(t); });
    return writer.finish(ds);
}

/// The shard files a manifest (shard_manifest_path) lists, in row order, beside it.
inline std::vector<std::filesystem::path> read_shard_manifest(const std::filesystem::path& manifest) {
    const auto text = io::detail::read_file(manifest);
    const auto m = nlohmann::json::parse(text, nullptr, false);
    auto fail = [&](const std::string& what) { ENVMOTION_THROW(parse_error, manifest.string() + ": " + what); };
    if (m.is_discarded() || !m.is_object()) fail("expected a JSON object (a shard manifest)");
    if (!m.contains("format") || m.at("format") != "envmotion-dataset-shards")
        fail("field 'format': expected \"envmotion-dataset-shards\", found " + (m.contains("format") ? m.at("format").dump() : std::string("nothing")));
    if (!m.contains("shards") || !m.at("shards").is_array() || m.at("shards").empty()) fail("field 'shards': expected a non-empty array");
    std::vector<std::filesystem::path> out;
    for (const auto& s : m.at("shards")) {
        if (!s.is_object() || !s.contains("file") || !s.at("file").is_string()) fail("field 'shards': expected objects with a 'file' name");
        out.push_back(manifest.parent_path() / s.at("file").get<std::string>());
    }
    return out;
}

/// One dataset from several .emds files read in order: the shards of one build (a path ending in
/// ".json" is read as a shard manifest and stands for its shards). Rows are concatenated and the
/// takes' first rows offset; every file must have the header of the first but for frames, takes
/// and build.shard (a clear error names the file and field otherwise). One path: read_dataset.
inline Dataset read_datasets(const std::vector<std::filesystem::path>& given) {
    std::vector<std::filesystem::path> paths;
    for (const auto& p : given) {
        if (p.extension() == ".json") {
            const auto s = read_shard_manifest(p);
            paths.insert(paths.end(), s.begin(), s.end());
        } else {
            paths.push_back(p);
        }
    }
    if (paths.empty()) ENVMOTION_THROW(invalid_argument, "read_datasets: no files given");
    Dataset all = read_dataset(paths.front());
    if (all.build_info.is_object()) all.build_info.erase("shard");
    for (std::size_t k = 1; k < paths.size(); ++k) {
        Dataset d = read_dataset(paths[k]);
        auto differs = [&](const char* field) {
            ENVMOTION_THROW(dimension_error, paths[k].string() + ": header field '" + field + "': expected the same as in " +
                                                 paths.front().string() + " (shards of one dataset)");
        };
        const auto ha = dataset_header(all, 0), hd = dataset_header(d, 0);
        for (const char* f : {"fps", "input_dim", "target_dim", "encoding", "with_sensor", "input_names", "target_names", "target_joints",
                              "locomotion_inputs", "contact_targets", "target_parents", "target_offsets", "sensor", "standing_head_top",
                              "normalisation"})
            if (ha[f] != hd[f]) differs(f);
        const std::size_t offset = all.frames();
        for (auto t : d.takes) {
            t.first += offset;
            all.takes.push_back(t);
        }
        all.inputs.insert(all.inputs.end(), d.inputs.begin(), d.inputs.end());
        all.targets.insert(all.targets.end(), d.targets.begin(), d.targets.end());
    }
    return all;
}

/// The build report of a dataset written by build_dataset_files.
inline nlohmann::ordered_json dataset_report(const DatasetFiles& f) { return dataset_report(f.header, f.totals); }

}  // namespace envmotion::dataset

#endif
