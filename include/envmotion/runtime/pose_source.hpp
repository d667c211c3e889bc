// runtime::PoseSource: where the driver's upper-body input comes from — a recorded upper-body
// CSV, a Kinect v2 recording (KinectReader CSV / NTU .skeleton), a BVH clip imitated by the
// virtual seated operator, or a live source behind the same interface.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_POSE_SOURCE_HPP
#define ENVMOTION_RUNTIME_POSE_SOURCE_HPP

#include <envmotion/dataset/clip_prep.hpp>
#include <envmotion/dataset/operator_sim.hpp>
#include <envmotion/error.hpp>
#include <envmotion/input/camera_to_avatar.hpp>
#include <envmotion/input/kinect_adapter.hpp>
#include <envmotion/io/csv.hpp>
#include <envmotion/io/kinect_csv.hpp>
#include <envmotion/io/ntu_skeleton.hpp>
#include <envmotion/math/encoding.hpp>
#include <envmotion/math/quat.hpp>
#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/runtime/root_path.hpp>
#include <envmotion/skeleton/joint_map.hpp>

#include <cmath>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace envmotion::runtime {

namespace detail {
inline std::string short_number(double v) {
    std::ostringstream o;
    o << v;
    return o.str();
}
}  // namespace detail

/// A stream of upper-body frames. next() is noexcept (a live source returns false when no
/// frame came); recorded sources are loaded up front (offline) and then only index memory.
class PoseSource {
public:
    virtual ~PoseSource() = default;
    /// The next frame; false at the end of a recording (or when a live source has none).
    virtual bool next(UpperBodyFrame& out) noexcept = 0;
    virtual double fps() const noexcept = 0;
    /// Frames of a recording; nullopt for a live source.
    virtual std::optional<std::size_t> frames() const noexcept { return std::nullopt; }
    /// The root trajectory the input brings (a BVH clip's), else nullptr.
    virtual const RootPath* root_path() const noexcept { return nullptr; }
    virtual std::string describe() const = 0;
};

/// A recorded sequence of upper-body frames (any of the file inputs below).
class RecordedPoseSource final : public PoseSource {
public:
    RecordedPoseSource(std::vector<UpperBodyFrame> frames, double fps, std::string description)
        : frames_(std::move(frames)), fps_(fps), description_(std::move(description)) {
        if (frames_.empty()) ENVMOTION_THROW(invalid_argument, description_ + ": no frames");
        if (!(fps_ > 0.0) || !std::isfinite(fps_)) ENVMOTION_THROW(invalid_argument, description_ + ": fps must be > 0");
    }
    bool next(UpperBodyFrame& out) noexcept override {
        if (cursor_ >= frames_.size()) return false;
        out = frames_[cursor_++];
        return true;
    }
    double fps() const noexcept override { return fps_; }
    std::optional<std::size_t> frames() const noexcept override { return frames_.size(); }
    const RootPath* root_path() const noexcept override { return path_ ? &*path_ : nullptr; }
    std::string describe() const override { return description_; }

    void rewind() noexcept { cursor_ = 0; }
    const std::vector<UpperBodyFrame>& data() const noexcept { return frames_; }
    void set_root_path(RootPath p) { path_ = std::move(p); }
    /// The clip the input was made from (BVH input: the aligned, resampled target, metres).
    const std::optional<skeleton::Clip<double>>& source_clip() const noexcept { return clip_; }
    void set_source_clip(skeleton::Clip<double> c) { clip_ = std::move(c); }

    /// Frame times in seconds from the first frame when the recording is not uniformly spaced
    /// (dropped frames); empty = frame i at i / fps.
    const std::vector<double>& times() const noexcept { return times_; }
    void set_times(std::vector<double> t) {
        if (!t.empty() && t.size() != frames_.size())
            ENVMOTION_THROW(dimension_error, description_ + ": expected one time per frame");
        times_ = std::move(t);
    }

    /// The same motion sampled uniformly at `fps` (slerp between the neighbouring recorded
    /// frames by their times; confidence the minimum of the two). Used when a recording's rate
    /// differs from the model's or frames were dropped.
    RecordedPoseSource resampled(double fps) const {
        if (!(fps > 0.0)) ENVMOTION_THROW(invalid_argument, "RecordedPoseSource::resampled: fps must be > 0");
        auto time_of = [&](std::size_t i) { return times_.empty() ? static_cast<double>(i) / fps_ : times_[i]; };
        const double duration = time_of(frames_.size() - 1);
        const auto n = static_cast<std::size_t>(std::floor(duration * fps + 1e-9)) + 1;
        std::vector<UpperBodyFrame> out(n);
        std::size_t i0 = 0;
        for (std::size_t i = 0; i < n; ++i) {
            const double t = static_cast<double>(i) / fps;
            while (i0 + 1 < frames_.size() && time_of(i0 + 1) <= t) ++i0;
            const std::size_t i1 = std::min(frames_.size() - 1, i0 + 1);
            const double span = time_of(i1) - time_of(i0);
            const float a = span > 0.0 ? static_cast<float>(std::clamp((t - time_of(i0)) / span, 0.0, 1.0)) : 0.0f;
            for (std::size_t j = 0; j < upper_joint_count; ++j) {
                out[i].rotations[j] = frames_[i0].rotations[j].slerp(a, frames_[i1].rotations[j]);
                out[i].confidence[j] = std::min(frames_[i0].confidence[j], frames_[i1].confidence[j]);
            }
        }
        RecordedPoseSource r(std::move(out), fps, description_);
        r.path_ = path_;
        r.clip_ = clip_;
        return r;
    }

private:
    std::vector<UpperBodyFrame> frames_;
    double fps_;
    std::string description_;
    std::size_t cursor_ = 0;
    std::optional<RootPath> path_;
    std::optional<skeleton::Clip<double>> clip_;
    std::vector<double> times_;
};

/// Recorded upper-body CSV (what `envmotion kinect convert` writes; docs: README "Recorded input"):
///   frame,time,<Joint>_r0,<Joint>_r1,<Joint>_r2,...  for the 17 joints of
///   joint_sets::kinect_v2_upper, in any column order, then optional <Joint>_conf columns
///   (0..1; missing = 1). Rotation values in `encoding` (expmap: axis * angle in radians;
///   rot6d: _r0.._r5). `time` in seconds, increasing; the frame rate is 1 / the median step and
///   longer steps (dropped frames) keep their times (load_pose_source resamples uniformly).
/// Errors name the file, line and column.
inline RecordedPoseSource read_upper_body_csv(const std::filesystem::path& path,
                                              math::RotationEncoding encoding = math::RotationEncoding::expmap) {
    const auto t = io::read_csv_table(path);
    const std::string file = path.string();
    const std::size_t v = math::values_per_joint(encoding);
    auto col = [&](const std::string& name, bool required) -> std::optional<std::size_t> {
        for (std::size_t c = 0; c < t.columns.size(); ++c)
            if (t.columns[c] == name) return c;
        if (required)
            ENVMOTION_THROW(parse_error, file + ":1: expected a column '" + name + "' (recorded upper-body CSV, " +
                                             std::string(math::to_string(encoding)) + " rotations of the 17 kinect_v2_upper joints)");
        return std::nullopt;
    };
    const std::size_t time_col = *col("time", true);
    std::vector<std::array<std::size_t, 6>> rc(upper_joint_count);
    std::vector<std::optional<std::size_t>> cc(upper_joint_count);
    for (std::size_t j = 0; j < upper_joint_count; ++j) {
        const std::string name(skeleton::joint_sets::kinect_v2_upper.names[j]);
        for (std::size_t k = 0; k < v; ++k) rc[j][k] = *col(name + "_r" + std::to_string(k), true);
        cc[j] = col(name + "_conf", false);
    }
    if (t.rows.empty()) ENVMOTION_THROW(parse_error, file + ": expected at least 1 data row, found none");
    // Times must increase; dropped frames (longer steps) are fine: the source keeps every
    // frame's time and resampling puts the frames where they were recorded.
    double fps = 30.0;
    std::vector<double> times(t.rows.size());
    bool uniform = true;
    if (t.rows.size() >= 2) {
        std::vector<double> steps;
        for (std::size_t r = 1; r < t.rows.size(); ++r) {
            const double d = t.rows[r][time_col] - t.rows[r - 1][time_col];
            if (!(d > 0.0))
                ENVMOTION_THROW(parse_error, file + ":" + std::to_string(r + 2) + ": column 'time': expected a time after the previous row's " +
                                                 detail::short_number(t.rows[r - 1][time_col]) + " s, found " + detail::short_number(t.rows[r][time_col]) + " s");
            steps.push_back(d);
        }
        std::vector<double> sorted = steps;
        std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
        const double median = sorted[sorted.size() / 2];
        fps = 1.0 / median;
        for (double d : steps) uniform = uniform && std::abs(d - median) <= 0.25 * median;
        for (std::size_t r = 0; r < t.rows.size(); ++r) times[r] = t.rows[r][time_col] - t.rows[0][time_col];
    }
    std::vector<UpperBodyFrame> frames(t.rows.size());
    std::array<double, 6> vals{};
    for (std::size_t r = 0; r < t.rows.size(); ++r) {
        for (std::size_t j = 0; j < upper_joint_count; ++j) {
            for (std::size_t k = 0; k < v; ++k) vals[k] = t.rows[r][rc[j][k]];
            const auto q = math::decode_rotation<double>(std::span<const double>(vals.data(), v), encoding);
            frames[r].rotations[j] = q.template cast<float>();
            float c = 1.0f;
            if (cc[j]) {
                c = static_cast<float>(t.rows[r][*cc[j]]);
                if (!(c >= 0.0f && c <= 1.0f))
                    ENVMOTION_THROW(parse_error, file + ":" + std::to_string(r + 2) + ": column '" + t.columns[*cc[j]] +
                                                     "': expected a confidence in [0, 1], found " + detail::short_number(t.rows[r][*cc[j]]));
            }
            frames[r].confidence[j] = c;
        }
    }
    RecordedPoseSource src(std::move(frames), fps, file + " (recorded upper-body CSV)");
    if (!uniform) src.set_times(std::move(times));
    return src;
}

/// A Kinect v2 recording (camera space) through the Kinect adapter: the same path as live input.
/// `pitch_rad`: the sensor's downward tilt (0 = level), as `envmotion kinect convert --sensor-pitch`.
inline RecordedPoseSource upper_body_from_kinect(const io::KinectRecording<double>& rec, double pitch_rad = 0.0) {
    if (rec.frames() == 0) ENVMOTION_THROW(invalid_argument, rec.source + ": the recording has no frames");
    input::KinectAdapter<double> adapter;
    const auto cam = input::CameraToAvatar<double>::from_sensor_pose(pitch_rad, math::Vec3<double>::Zero());
    skeleton::KinectBody<double> scratch;
    input::UpperBodyPose<double> pose;
    std::vector<UpperBodyFrame> frames(rec.frames());
    for (std::size_t f = 0; f < rec.frames(); ++f) {
        adapter.solve_camera(cam, rec.bodies[f], scratch, pose);
        for (std::size_t j = 0; j < upper_joint_count; ++j) {
            frames[f].rotations[j] = pose.rotations[j].template cast<float>();
            frames[f].confidence[j] = static_cast<float>(pose.confidence[j]);
        }
    }
    const auto timing = io::kinect_timing(rec.timestamps);
    RecordedPoseSource src(std::move(frames), timing.fps > 0 ? timing.fps : 30.0, rec.source + " (Kinect v2 recording)");
    if (timing.dropped_frames > 0 && rec.timestamps.size() == rec.frames()) {
        std::vector<double> t(rec.frames());
        for (std::size_t f = 0; f < t.size(); ++f) t[f] = static_cast<double>(rec.timestamps[f] - rec.timestamps[0]) * 1e-7;
        src.set_times(std::move(t));
    }
    return src;
}

/// How a BVH clip becomes driver input.
struct BvhInputOptions {
    double scale = 0.056444;  ///< BVH units -> metres (CMU)
    double fps = 30.0;        ///< the model's frame rate
    dataset::OperatorOptions op;  ///< the virtual seated operator (spine upright by default)
    bool align_to_z = true;   ///< turn the clip so its path runs along +Z from the origin
};

/// A clip's root trajectory as a path: its root (x, z) per frame (on the floor plane) and its
/// smoothed hip heading (dataset::hip_headings), at the clip's frame rate.
inline RootPath clip_root_path(const skeleton::Clip<double>& clip) {
    const auto headings = dataset::hip_headings(clip);
    std::vector<RootMotion> path(clip.frames());
    for (std::size_t f = 0; f < clip.frames(); ++f) {
        const auto p = clip.root_position(f);
        path[f].position = math::Vec3<float>(static_cast<float>(p.x()), 0.0f, static_cast<float>(p.z()));
        path[f].heading = static_cast<float>(headings[f]);
    }
    return RootPath::samples(std::move(path), clip.fps());
}

/// A clip already in metres at the model's rate, imitated by the virtual seated operator
/// (see upper_body_from_bvh).
inline RecordedPoseSource upper_body_from_clip(const skeleton::Clip<double>& clip, const BvhInputOptions& o, std::string description) {
    const auto rec = dataset::simulate_operator(clip, o.op);
    input::KinectAdapter<double> adapter;
    input::UpperBodyPose<double> pose;
    std::array<skeleton::TrackingState, 25> states{};
    std::vector<UpperBodyFrame> frames(rec.frames);
    for (std::size_t f = 0; f < rec.frames; ++f) {
        for (std::size_t k = 0; k < 25; ++k) states[k] = static_cast<skeleton::TrackingState>(rec.states[f * 25 + k]);
        adapter.solve(rec.frame_positions(f), std::span<const skeleton::TrackingState, 25>(states), {}, pose);
        for (std::size_t j = 0; j < upper_joint_count; ++j) {
            frames[f].rotations[j] = pose.rotations[j].template cast<float>();
            frames[f].confidence[j] = static_cast<float>(pose.confidence[j]);
        }
    }
    RecordedPoseSource src(std::move(frames), clip.fps(), std::move(description));
    src.set_root_path(clip_root_path(clip));
    src.set_source_clip(clip);
    return src;
}

/// A BVH clip imitated by the virtual seated operator (spine upright by default: a seated user
/// cannot crouch, so only the sensor can make the avatar crouch). The source's root path is the
/// clip's root trajectory (x, z) with its smoothed hip heading; source_clip() is the clip the
/// operator imitated (ground truth for evaluation).
inline RecordedPoseSource upper_body_from_bvh(const std::filesystem::path& bvh, const BvhInputOptions& o = {}) {
    auto clip = dataset::prepare_clip<double>(bvh, o.scale, o.fps);
    if (o.align_to_z) clip = dataset::align_path_to_z(clip);
    return upper_body_from_clip(clip, o, bvh.string() + " (BVH through the virtual seated operator)");
}

/// What kind of file `path` is: "bvh", "upper_csv" (header starts with frame,time and has
/// <Joint>_r0 columns), "kinect_csv" (KinectReader: timestamp + 25 x (x, y, z, state)), "ntu".
inline std::string detect_input_kind(const std::filesystem::path& path) {
    const auto ext = path.extension().string();
    if (ext == ".bvh" || ext == ".BVH") return "bvh";
    if (ext == ".skeleton") return "ntu";
    std::ifstream in(path);
    if (!in) ENVMOTION_THROW(io_error, path.string() + ": cannot open for reading");
    std::string line;
    while (std::getline(in, line) && line.find_first_not_of(" \t\r") == std::string::npos) {}
    if (line.rfind("frame,", 0) == 0 && line.find("_r0") != std::string::npos) return "upper_csv";
    return "kinect_csv";
}

/// Any file input by its kind (detect_input_kind), resampled to `fps` when its rate differs by
/// more than 1 %.
inline RecordedPoseSource load_pose_source(const std::filesystem::path& path, const BvhInputOptions& o = {},
                                           math::RotationEncoding csv_encoding = math::RotationEncoding::expmap, double kinect_pitch_rad = 0.0) {
    const auto kind = detect_input_kind(path);
    std::optional<RecordedPoseSource> s;
    if (kind == "bvh") s.emplace(upper_body_from_bvh(path, o));
    else if (kind == "ntu") s.emplace(upper_body_from_kinect(io::read_ntu_skeleton<double>(path), kinect_pitch_rad));
    else if (kind == "upper_csv") s.emplace(read_upper_body_csv(path, csv_encoding));
    else s.emplace(upper_body_from_kinect(io::read_kinect_csv<double>(path), kinect_pitch_rad));
    if (std::abs(s->fps() - o.fps) > 0.01 * o.fps || !s->times().empty()) return s->resampled(o.fps);
    return std::move(*s);
}

}  // namespace envmotion::runtime

#endif
