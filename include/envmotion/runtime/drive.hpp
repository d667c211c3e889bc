// runtime::drive: runs an AvatarDriver over a whole PoseSource along a RootPath and keeps the
// motion (a clip of the model's skeleton) plus per-frame records — what `envmotion drive` and
// `envmotion eval` write and measure.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_DRIVE_HPP
#define ENVMOTION_RUNTIME_DRIVE_HPP

#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/runtime/pose_source.hpp>
#include <envmotion/runtime/root_path.hpp>
#include <envmotion/skeleton/pose.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstddef>
#include <functional>
#include <limits>
#include <vector>

namespace envmotion::runtime {

/// What happened in one driven frame.
struct DriveFrame {
    double time = 0.0;
    RootMotion root;
    float network_root_height = 0.0f;
    float ground_offset = 0.0f;
    float head_height = 0.0f;
    bool crouched = false;
    bool sensor_on = false;
    std::uint32_t flags = 0;
    std::uint32_t held_inputs = 0;
    double step_seconds = 0.0;  ///< wall time of AvatarDriver::step
    /// Post-network stages (FullBodyPose): lock weights per foot, the network's own ceiling
    /// penetration and the safety net's drop (metres), so one run reports both.
    std::array<float, 2> foot_lock_weight{};
    float clearance_need = 0.0f;
    float clearance_drop = 0.0f;
};

/// A driven sequence: the motion (model skeleton, metres, the root's rotation and translation in
/// world space), the world joint positions (frames x joints) and one record per frame.
struct DriveResult {
    skeleton::Clip<float> motion;
    std::vector<math::Vec3<float>> positions;
    std::vector<DriveFrame> frames;
    std::vector<std::array<float, Sensor::cell_count>> sensor;
    std::string kernel;
    DriverOptions options;  ///< the driver's options as it ran (its smoothing: the filter that ran)

    std::size_t frame_count() const noexcept { return frames.size(); }
    std::span<const math::Vec3<float>> frame_positions(std::size_t f) const noexcept {
        const std::size_t J = motion.joints();
        return {positions.data() + f * J, J};
    }
};

struct DriveOptions {
    std::size_t max_frames = std::numeric_limits<std::size_t>::max();
    bool reset = true;  ///< reset the driver first (a new sequence)
    /// Give the driver the path's own look-ahead (RootPath::at_with_lookahead) for models with
    /// locomotion inputs; false = the driver extrapolates from velocity and turn rate.
    bool lookahead = true;
    /// Called after every frame's step with the frame index and the driver (e.g. to record
    /// AvatarDriver::network_input() / output(): `envmotion drive --network-csv`). Offline only.
    std::function<void(std::size_t, const AvatarDriver&)> after_step;
};

/// Drives `driver` frame by frame from `source` along `path` (t = frame / source fps) through the
/// driver's scene. Offline wrapper (allocates the result); the per-frame step is the real-time one.
inline DriveResult drive(AvatarDriver& driver, PoseSource& source, const RootPath& path, const DriveOptions& o = {}) {
    const auto& m = driver.model();
    const double fps = source.fps();
    std::vector<UpperBodyFrame> in;
    {
        UpperBodyFrame f;
        while (in.size() < o.max_frames && source.next(f)) in.push_back(f);
    }
    if (in.empty()) ENVMOTION_THROW(invalid_argument, source.describe() + ": no frames to drive");
    if (o.reset) driver.reset();
    DriveResult r;
    r.kernel = m.network->kernel();
    r.options = driver.options();
    r.motion = skeleton::Clip<float>(m.skeleton, static_cast<float>(1.0 / fps), in.size());
    const std::size_t J = m.joints();
    r.positions.resize(in.size() * J);
    r.frames.resize(in.size());
    r.sensor.resize(in.size());
    for (std::size_t f = 0; f < in.size(); ++f) {
        const double t = static_cast<double>(f) / fps;
        const RootMotion root = o.lookahead ? path.at_with_lookahead(t) : path.at(t);
        const auto t0 = std::chrono::steady_clock::now();
        const FullBodyPose& p = driver.step(in[f], root);
        const auto t1 = std::chrono::steady_clock::now();
        std::copy(p.local_rotations.begin(), p.local_rotations.end(), r.motion.rotations(f).begin());
        std::copy(p.local_translations.begin(), p.local_translations.end(), r.motion.translations(f).begin());
        for (std::size_t j = 0; j < J; ++j) r.positions[f * J + j] = p.world[j].translation;
        auto& d = r.frames[f];
        d.time = t;
        d.root = root;
        d.network_root_height = p.network_root_height;
        d.ground_offset = p.ground_offset;
        d.head_height = p.head_height;
        d.crouched = p.crouched;
        d.sensor_on = (p.flags & sensor_on) != 0;
        d.flags = p.flags;
        d.held_inputs = p.held_inputs;
        d.foot_lock_weight = p.foot_lock_weight;
        d.clearance_need = p.clearance_need;
        d.clearance_drop = p.clearance_drop;
        d.step_seconds = std::chrono::duration<double>(t1 - t0).count();
        r.sensor[f] = p.sensor;
        if (o.after_step) o.after_step(f, driver);
    }
    return r;
}

/// summary.json of a driven sequence: frames, fps, kernel, the post-network stages that ran and
/// the output filter (the model's declared one, metadata extra.smoothing, or the options'), the
/// foot-lock settings (with the model's declared ones, extra.foot_lock),
/// per-frame head height, posture label, sensor state, step time, status flags (every DriverFlag,
/// named in flag_bits) and the foot lock's weights [left, right], and their aggregates.
inline nlohmann::ordered_json drive_summary(const DriveResult& r, const DriverModel& m) {
    nlohmann::ordered_json j;
    const std::size_t n = r.frames.size();
    j["frames"] = n;
    j["fps"] = r.motion.fps();
    j["model"] = m.name;
    j["kernel"] = r.kernel;
    j["standing_head_height_m"] = m.standing_head_height;
    j["stages"] = {{"smoothing", r.options.smoothing.enabled}, {"foot_lock", r.options.foot_lock.enabled}, {"clearance", r.options.clearance.enabled}};
    j["smoothing"] = {{"model_declares_filter", m.smoothing.has_value()},
                      {"use_model_filter", r.options.smoothing.use_model_filter},
                      {"filter", detail::smoothing_to_json(r.options.smoothing)}};
    j["foot_lock"] = {{"model_declares", m.foot_lock ? detail::foot_lock_to_json(*m.foot_lock) : nlohmann::json(nullptr)},
                      {"use_model_settings", r.options.foot_lock.use_model_settings},
                      {"settings", detail::foot_lock_to_json(r.options.foot_lock)}};
    std::size_t crouched = 0, sensor_frames = 0, held = 0;
    std::vector<double> us;
    us.reserve(n);
    nlohmann::ordered_json head = nlohmann::ordered_json::array(), posture = nlohmann::ordered_json::array(),
                           sensor = nlohmann::ordered_json::array(), timing = nlohmann::ordered_json::array(),
                           flags = nlohmann::ordered_json::array(), lock = nlohmann::ordered_json::array();
    const auto four_digits = [](double v) { return std::round(v * 1e4) / 1e4; };
    for (const auto& f : r.frames) {
        crouched += f.crouched ? 1 : 0;
        sensor_frames += f.sensor_on ? 1 : 0;
        held += f.flags & (input_held | root_held | output_held) ? 1 : 0;
        head.push_back(four_digits(f.head_height));
        posture.push_back(f.crouched ? "crouch" : "upright");
        sensor.push_back(f.sensor_on);
        timing.push_back(std::round(f.step_seconds * 1e8) / 1e2);
        flags.push_back(f.flags);
        lock.push_back({four_digits(f.foot_lock_weight[0]), four_digits(f.foot_lock_weight[1])});
        us.push_back(f.step_seconds * 1e6);
    }
    std::sort(us.begin(), us.end());
    j["crouch_frames"] = crouched;
    j["sensor_on_frames"] = sensor_frames;
    j["frames_with_held_values"] = held;
    j["step_us"] = {{"median", us[us.size() / 2]}, {"p99", us[std::min(us.size() - 1, us.size() * 99 / 100)]}, {"max", us.back()}};
    j["per_frame"] = {{"head_height_m", head}, {"posture", posture}, {"sensor_on", sensor}, {"step_us", timing}, {"flags", flags}, {"foot_lock_weight", lock}};
    j["flag_bits"] = {{"input_held", input_held},
                      {"root_held", root_held},
                      {"output_held", output_held},
                      {"sensor_on", sensor_on},
                      {"ground_adjusted", ground_adjusted},
                      {"smoothed", smoothed},
                      {"foot_locked_left", foot_locked_left},
                      {"foot_locked_right", foot_locked_right},
                      {"foot_lock_released", foot_lock_released},
                      {"clearance_active", clearance_active},
                      {"clearance_limited", clearance_limited}};
    return j;
}

}  // namespace envmotion::runtime

#endif
