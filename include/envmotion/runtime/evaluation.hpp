// runtime evaluation: evaluation takes (a clip, its crouched copy under a ceiling, the scenes),
// the methods compared (models through the driver, nearest neighbour over training frames, mean
// lower body) and the metrics per take — what `envmotion eval` reports. Offline code.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_EVALUATION_HPP
#define ENVMOTION_RUNTIME_EVALUATION_HPP

#include <envmotion/dataset/crouch.hpp>
#include <envmotion/dataset/dataset.hpp>
#include <envmotion/dataset/scene_gen.hpp>
#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/runtime/drive.hpp>
#include <envmotion/runtime/metrics.hpp>
#include <envmotion/runtime/pose_source.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

namespace envmotion::runtime {

/// The same skeleton in another scalar type (offsets, End Sites and channel layout kept).
template <class To, class From>
skeleton::Skeleton<To> skeleton_cast(const skeleton::Skeleton<From>& s) {
    skeleton::SkeletonBuilder<To> b;
    for (std::size_t j = 0; j < s.size(); ++j) {
        const auto ch = s.channels(j);
        b.add_joint(s.name(j), s.parent(j) < 0 ? std::nullopt : std::optional<std::size_t>(static_cast<std::size_t>(s.parent(j))),
                    s.offset(j).template cast<To>(), std::vector<skeleton::Channel>(ch.begin(), ch.end()));
        if (s.has_end_site(j)) b.set_end_site(j, s.end_site(j).template cast<To>());
    }
    return b.build();
}

/// Nearest neighbour over training frames as a Network: step(x) returns the (normalised)
/// target row of the training frame whose (normalised) input is closest to x (Euclidean).
/// Stateless; brute force (rows x input per frame).
class NearestNeighbourNetwork final : public Network {
public:
    /// inputs: rows x in, targets: rows x out, both already normalised like the model's.
    NearestNeighbourNetwork(std::vector<float> inputs, std::vector<float> targets, std::size_t in, std::size_t out)
        : inputs_(std::move(inputs)), targets_(std::move(targets)), in_(in), out_(out) {
        if (in_ == 0 || out_ == 0 || inputs_.empty() || inputs_.size() % in_ != 0 || targets_.size() != inputs_.size() / in_ * out_)
            ENVMOTION_THROW(dimension_error, "NearestNeighbourNetwork: expected rows x " + std::to_string(in_) + " inputs and rows x " +
                                                 std::to_string(out_) + " targets");
    }
    std::size_t input() const noexcept override { return in_; }
    std::size_t hidden() const noexcept override { return 0; }
    std::size_t output() const noexcept override { return out_; }
    std::size_t rows() const noexcept { return inputs_.size() / in_; }
    std::string kernel() const override { return "nearest neighbour over " + std::to_string(rows()) + " training frames"; }
    std::unique_ptr<NetworkState> make_state() const override { return std::make_unique<State>(*this); }

private:
    class State final : public NetworkState {
    public:
        explicit State(const NearestNeighbourNetwork& n) : n_(n) {}
        void reset() noexcept override {}
        std::span<const float> step(std::span<const float> x) noexcept override {
            std::size_t best = 0;
            float best_d = std::numeric_limits<float>::infinity();
            for (std::size_t r = 0; r < n_.rows(); ++r) {
                const float* row = n_.inputs_.data() + r * n_.in_;
                float d = 0.0f;
                for (std::size_t k = 0; k < n_.in_; ++k) {
                    const float e = row[k] - x[k];
                    d += e * e;
                }
                if (d < best_d) {
                    best_d = d;
                    best = r;
                }
            }
            return {n_.targets_.data() + best * n_.out_, n_.out_};
        }

    private:
        const NearestNeighbourNetwork& n_;
    };

    std::vector<float> inputs_, targets_;
    std::size_t in_, out_;
};

/// The nearest-neighbour baseline of `model` over the train rows of `ds` (built with the model's
/// dataset options), normalised with the model's statistics.
inline std::shared_ptr<const Network> nearest_neighbour_network(const DriverModel& model, const dataset::Dataset& ds) {
    if (ds.input_dim != model.input_size() || ds.target_dim != model.output_size())
        ENVMOTION_THROW(dimension_error, "nearest_neighbour_network: the dataset has " + std::to_string(ds.input_dim) + " -> " +
                                             std::to_string(ds.target_dim) + " values, the model " + std::to_string(model.input_size()) +
                                             " -> " + std::to_string(model.output_size()));
    std::vector<float> in, out;
    for (const auto& t : ds.takes) {
        if (t.split != "train") continue;
        for (std::size_t r = t.first; r < t.first + t.frames; ++r) {
            for (std::size_t k = 0; k < ds.input_dim; ++k) in.push_back((ds.inputs[r * ds.input_dim + k] - model.input_mean[k]) * model.input_inv_std[k]);
            for (std::size_t k = 0; k < ds.target_dim; ++k)
                out.push_back((ds.targets[r * ds.target_dim + k] - model.output_mean[k]) / model.output_std[k]);
        }
    }
    return std::make_shared<const NearestNeighbourNetwork>(std::move(in), std::move(out), ds.input_dim, ds.target_dim);
}

/// One evaluated sequence: the operator imitates `source`; the avatar should do `target`
/// (= source, or its crouched copy) in `scene`.
struct EvalTake {
    std::string name;     ///< e.g. "07_03" or "07_03/crouch"
    std::string variant;  ///< "upright" or "crouch"
    skeleton::Clip<double> source, target;
    sensor::Scene<double> scene;
    std::vector<unsigned char> expected_crouch;  ///< per frame
    std::vector<double> ceiling;                 ///< per frame, underside height (world y), NaN = none
};

struct EvalTakeOptions {
    double standing_head_top = 1.43;  ///< the model's (metres above the floor)
    /// Crouched copy: segment from 30 % to 75 % of the longest walking run (>= 1.5 s), ceiling
    /// underside at standing head top - ceiling_below_head, depth as the dataset chooses it.
    double ceiling_below_head = 0.18;
    double walk_speed_min = 0.3, walk_speed_max = 2.2;
    bool crouch_copies = true;
    std::uint64_t seed = 1;  ///< scene clutter
    dataset::SceneGenOptions<double> scene;
};

/// Ceiling underside over (x, z): the lowest box bottom among boxes covering the point whose
/// bottom is between 0.5 m and 3 m above the floor; NaN when none.
inline double overhead_ceiling(const sensor::Scene<double>& scene, double x, double z) {
    const double floor = scene.floor_height().value_or(0.0);
    double best = std::numeric_limits<double>::quiet_NaN();
    for (const auto& b : scene.boxes())
        if (x >= b.min.x() && x <= b.max.x() && z >= b.min.z() && z <= b.max.z() && b.min.y() > floor + 0.5 && b.min.y() < floor + 3.0)
            best = std::isnan(best) ? b.min.y() : std::min(best, b.min.y());
    return best;
}

/// The takes of one clip (metres, the model's rate, path along +Z): upright in a generated scene
/// (walls, clutter, shelves; ceilings only over real low postures) and, when it walks long
/// enough, a crouched copy under a ceiling over its walking middle (as the dataset makes them) —
/// unless its crouched target cannot clear that ceiling (uneven ground) or the path comes within
/// 1.2 m of that ceiling more than 1.5 s outside the crouch segment
/// (an upright target under the ceiling would contradict the crouch one).
/// With `given_scene`, one take in that scene whose target is the clip itself.
inline std::vector<EvalTake> make_eval_takes(const skeleton::Clip<double>& clip, const std::string& name, const EvalTakeOptions& o,
                                             const sensor::Scene<double>* given_scene = nullptr) {
    std::vector<EvalTake> out;
    const std::size_t F = clip.frames();
    const auto headings = dataset::hip_headings(clip);
    std::vector<math::Vec3<double>> path(F);
    for (std::size_t f = 0; f < F; ++f) path[f] = math::Vec3<double>(clip.root_position(f).x(), o.scene.floor_height, clip.root_position(f).z());
    std::mt19937_64 rng(o.seed);
    if (given_scene) {
        EvalTake t{name, "given scene", clip, clip, *given_scene, std::vector<unsigned char>(F, 0), std::vector<double>(F)};
        for (std::size_t f = 0; f < F; ++f) {
            t.ceiling[f] = overhead_ceiling(*given_scene, path[f].x(), path[f].z());
            t.expected_crouch[f] = !std::isnan(t.ceiling[f]) && t.ceiling[f] < given_scene->floor_height().value_or(0.0) + o.standing_head_top ? 1 : 0;
        }
        out.push_back(std::move(t));
        return out;
    }
    auto add = [&](const std::string& variant, const skeleton::Clip<double>& target, const std::vector<double>& weights,
                   const std::vector<dataset::CeilingSpan<double>>& spans) {
        auto gen = dataset::generate_scene<double>(path, headings, spans, o.scene, rng);
        EvalTake t{variant == "crouch" ? name + "/crouch" : name, variant, clip, target, std::move(gen.scene),
                   std::vector<unsigned char>(F, 0), std::vector<double>(F, std::numeric_limits<double>::quiet_NaN())};
        for (const auto& s : spans)
            for (std::size_t f = s.first; f < s.end && f < F; ++f) t.ceiling[f] = o.scene.floor_height + s.height;
        for (std::size_t f = 0; f < F; ++f) t.expected_crouch[f] = weights[f] > 0.0 ? 1 : 0;
        out.push_back(std::move(t));
    };
    add("upright", clip, std::vector<double>(F, 0.0), {});
    if (o.crouch_copies) {
        const auto [wa, wb] = dataset::detail::longest_walking_run(clip, o.walk_speed_min, o.walk_speed_max);
        const std::size_t run = wb - wa;
        if (static_cast<double>(run) >= 1.5 * clip.fps()) {
            const auto first = wa + static_cast<std::size_t>(0.30 * static_cast<double>(run));
            const auto end = wa + static_cast<std::size_t>(0.75 * static_cast<double>(run));
            const double ceiling = o.standing_head_top - o.ceiling_below_head;
            dataset::CrouchOptions<double> co;
            co.depth = std::clamp(o.standing_head_top - ceiling + 0.05 + 0.035, 0.15, 0.40);
            co.segments = {dataset::CrouchSegment{first, end}};
            co.ceiling = ceiling;
            auto cr = dataset::crouch_clip(clip, co);
            // A target that cannot clear its own ceiling (uneven ground: CMU 03_01) measures
            // nothing about the method: no take, as build_dataset makes no such copy.
            if (cr.report.ceiling_unmet_frames > 0) return out;
            const auto blend = static_cast<std::size_t>(std::lround(co.blend_in_seconds * clip.fps()));
            const std::size_t c_first = first > blend / 2 ? first - blend / 2 : 0;
            add("crouch", cr.clip, cr.weights, {dataset::CeilingSpan<double>{c_first, end, ceiling}});
            // A path that comes back under the ceiling outside the crouch segment (long wandering
            // takes) would put an upright ground truth under it: no consistent target, no take.
            const auto& sc = out.back().scene;
            const std::size_t guard = static_cast<std::size_t>(std::lround(1.5 * clip.fps()));
            for (std::size_t f = 0; f < F && !out.back().name.empty(); ++f) {
                if (f + guard >= c_first && f < end + guard) continue;
                const double x = path[f].x(), z = path[f].z();
                for (std::size_t b = 0; b < sc.size(); ++b)
                    if (sc.name(b).rfind("ceiling", 0) == 0 && x > sc.box(b).min.x() - 1.2 && x < sc.box(b).max.x() + 1.2 &&
                        z > sc.box(b).min.z() - 1.2 && z < sc.box(b).max.z() + 1.2) {
                        out.back().name.clear();
                        break;
                    }
            }
            if (out.back().name.empty()) out.pop_back();
        }
    }
    return out;
}

/// A motion (local rotations + world positions, double) from a driven result.
inline Motion<double> motion_from_drive(const DriveResult& r) {
    Motion<double> m;
    m.frames = r.frame_count();
    m.joints = r.motion.joints();
    m.rotations.reserve(m.frames * m.joints);
    for (std::size_t f = 0; f < m.frames; ++f)
        for (const auto& q : r.motion.rotations(f)) m.rotations.push_back(q.cast<double>());
    for (const auto& p : r.positions) m.positions.push_back(p.cast<double>());
    return m;
}

/// Drives `model` (retargeted onto the take's skeleton, so errors measure pose, not body size)
/// through the take: the virtual seated operator imitates the source (spine upright), the path
/// is the target's root trajectory. sensor_off: the counterfactual with every cell forced to 0.
inline Motion<double> run_model_on_take(const DriverModel& model, const EvalTake& take, const BvhInputOptions& op, bool sensor_off = false,
                                        DriverOptions dopt = {}) {
    auto src = upper_body_from_clip(take.source, op, take.name);
    const auto retargeted = model.with_skeleton(skeleton_cast<float>(take.target.skeleton()));
    AvatarDriver d(retargeted, dopt);
    d.set_scene(std::make_shared<const SceneIndex>(take.scene));
    if (sensor_off) d.force_sensor(0.0f);
    const auto r = drive(d, src, clip_root_path(take.target));
    return motion_from_drive(r);
}

/// The "mean lower body" baseline: the upper body from the ground truth (an oracle: what a
/// perfect upper-body mapping gives), the lower-body joints, the root's rotation in the heading
/// frame and the root height from the training mean (the model's output_mean), on the target's
/// path and heading.
inline Motion<double> mean_lower_body_on_take(const DriverModel& model, const EvalTake& take) {
    const auto& s = take.target.skeleton();
    const auto groups = cmu31_joint_groups(s);
    std::vector<char> lower(s.size(), 0);
    for (auto j : groups.lower) lower[j] = 1;
    for (auto j : groups.root) lower[j] = 1;
    const std::size_t v = model.values_per_joint;
    std::vector<math::Quat<double>> mean_rot(s.size());
    for (std::size_t j = 0; j < s.size(); ++j) {
        std::vector<double> e(v);
        for (std::size_t k = 0; k < v; ++k) e[k] = model.output_mean[j * v + k];
        mean_rot[j] = math::decode_rotation<double>(std::span<const double>(e), model.encoding);
    }
    const double root_h = model.output_mean[model.root_height_channel];
    const auto headings = dataset::hip_headings(take.target);
    skeleton::Clip<double> c = take.target;
    for (std::size_t f = 0; f < c.frames(); ++f) {
        for (std::size_t j = 0; j < s.size(); ++j)
            if (lower[j]) c.rotations(f)[j] = mean_rot[j];
        c.rotations(f)[0] = math::Quat<double>(Eigen::AngleAxis<double>(headings[f], math::Vec3<double>::UnitY())) * mean_rot[0];
        c.translations(f)[0].y() = take.scene.floor_height().value_or(0.0) + root_h;
    }
    return motion_from_clip(c);
}

/// A recorded-input take (no ground truth): a recorded upper body (Kinect v2 recording, recorded
/// upper-body CSV) driven along a path of one's choosing through a scene. Per frame: the path's
/// root position, the ceiling underside over it (overhead_ceiling; NaN = none) and the expected
/// posture (crouch where that ceiling is below the floor + the standing head top).
struct RecordedTake {
    std::string name;
    std::string input, scene_file, path_spec;  ///< as given (for reports)
    RecordedPoseSource source;                 ///< at the model's rate
    sensor::Scene<double> scene;
    RootPath path;
    double fps = 30;
    std::vector<math::Vec3<double>> root;        ///< the path at frame f / fps, metres (y = 0)
    std::vector<double> ceiling;                 ///< per frame, underside height (world y), NaN = none
    std::vector<unsigned char> expected_crouch;  ///< per frame
    std::optional<std::size_t> stop_frame;       ///< path_stop_frame of `root`
    std::size_t frames() const noexcept { return root.size(); }
};

/// Samples `path` at the source's frames (t = f / fps) and labels them against `scene`.
/// invalid_argument when the source has no frames.
inline RecordedTake make_recorded_take(std::string name, RecordedPoseSource source, sensor::Scene<double> scene, RootPath path,
                                       double standing_head_top) {
    const auto n = source.frames().value_or(0);
    if (n == 0) ENVMOTION_THROW(invalid_argument, "recorded take '" + name + "': " + source.describe() + " has no frames");
    RecordedTake t{std::move(name), {}, {}, {}, std::move(source), std::move(scene), std::move(path), 30.0, {}, {}, {}, {}};
    t.fps = t.source.fps();
    const double floor = t.scene.floor_height().value_or(0.0);
    for (std::size_t f = 0; f < n; ++f) {
        const auto r = t.path.at(static_cast<double>(f) / t.fps);
        t.root.emplace_back(double(r.position.x()), 0.0, double(r.position.z()));
        t.ceiling.push_back(overhead_ceiling(t.scene, t.root.back().x(), t.root.back().z()));
        t.expected_crouch.push_back(std::isfinite(t.ceiling.back()) && t.ceiling.back() < floor + standing_head_top ? 1 : 0);
    }
    t.stop_frame = path_stop_frame(std::span<const math::Vec3<double>>(t.root), t.fps);
    return t;
}

/// Drives `model` (its own skeleton) through a recorded take with driver options `dopt`.
inline Motion<double> run_model_on_recorded(const DriverModel& model, const RecordedTake& take, DriverOptions dopt = {}) {
    auto src = take.source;
    src.rewind();
    AvatarDriver d(std::make_shared<const DriverModel>(model), dopt);
    d.set_scene(std::make_shared<const SceneIndex>(take.scene));
    const auto r = drive(d, src, take.path);
    return motion_from_drive(r);
}

/// The model's skeleton in double with a head-top End Site `head_top_offset` above the head joint
/// (the model files carry no End Sites; DriverModel's standing head height uses the same offset),
/// so head-top measures of driven recorded takes match those of the BVH takes.
inline skeleton::Skeleton<double> model_skeleton_with_head_top(const DriverModel& model, double head_top_offset = 0.086) {
    auto s = skeleton_cast<double>(*model.skeleton);
    skeleton::SkeletonBuilder<double> b;
    for (std::size_t j = 0; j < s.size(); ++j) {
        const auto ch = s.channels(j);
        b.add_joint(s.name(j), s.parent(j) < 0 ? std::nullopt : std::optional<std::size_t>(static_cast<std::size_t>(s.parent(j))), s.offset(j),
                    std::vector<skeleton::Channel>(ch.begin(), ch.end()));
        if (s.has_end_site(j)) b.set_end_site(j, s.end_site(j));
    }
    b.set_end_site(model.head_joint, math::Vec3<double>(0.0, head_top_offset, 0.0));
    return b.build();
}

}  // namespace envmotion::runtime

#endif
