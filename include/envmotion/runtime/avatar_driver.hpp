// runtime::AvatarDriver: per frame, upper-body input + root path + scene -> sensor -> network ->
// decoding -> forward kinematics -> the avatar's full-body pose. noexcept, allocation-free.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_AVATAR_DRIVER_HPP
#define ENVMOTION_RUNTIME_AVATAR_DRIVER_HPP

#include <envmotion/error.hpp>
#include <envmotion/input/kinect_adapter.hpp>
#include <envmotion/io/weights.hpp>
#include <envmotion/math/encoding.hpp>
#include <envmotion/runtime/clearance.hpp>
#include <envmotion/runtime/foot_lock.hpp>
#include <envmotion/runtime/locomotion.hpp>
#include <envmotion/runtime/network.hpp>
#include <envmotion/runtime/root_motion.hpp>
#include <envmotion/runtime/smoothing.hpp>
#include <envmotion/sensor/broad_phase.hpp>
#include <envmotion/sensor/cube_grid.hpp>
#include <envmotion/sensor/scene.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>
#include <envmotion/skeleton/joint_map.hpp>
#include <envmotion/skeleton/skeleton_builder.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <atomic>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace envmotion::runtime {

/// The sensor every envmotion model is trained with: the paper's 5 x 5 x 2 = 50 cubes.
using Sensor = sensor::CubeGrid<5, 5, 2, float>;
inline constexpr std::size_t upper_joint_count = 17;

/// One frame of upper-body input in the Kinect adapter's convention (input::UpperBodyPose:
/// joint_sets::kinect_v2_upper order; rotations[0] the pelvis frame in avatar space, the others
/// local bone rotations). confidence 0 = missing.
struct UpperBodyFrame {
    std::array<math::Quat<float>, upper_joint_count> rotations;
    std::array<float, upper_joint_count> confidence;
    UpperBodyFrame() noexcept {
        rotations.fill(math::Quat<float>::Identity());
        confidence.fill(1.0f);
    }
};

/// The scene as the sensor queries it: boxes in a bounding-volume hierarchy plus the floor
/// height. Built once (offline), shared read-only by any number of drivers and threads.
class SceneIndex {
public:
    SceneIndex() : bvh_(std::span<const math::Aabb<float>>{}) {}
    template <class T>
    explicit SceneIndex(const sensor::Scene<T>& scene) : SceneIndex(to_float(scene.boxes()), scene.floor_height().value_or(T(0))) {}
    SceneIndex(std::vector<math::Aabb<float>> boxes, double floor_height)
        : boxes_(std::move(boxes)), bvh_(std::span<const math::Aabb<float>>(boxes_)), floor_(static_cast<float>(floor_height)) {
        if (!std::isfinite(floor_)) ENVMOTION_THROW(invalid_argument, "SceneIndex: floor_height: expected a finite height");
        for (std::size_t i = 0; i < boxes_.size(); ++i)
            if (!boxes_[i].valid() || !boxes_[i].min.allFinite() || !boxes_[i].max.allFinite())
                ENVMOTION_THROW(invalid_argument, "SceneIndex: box " + std::to_string(i) + ": expected finite min < max on every axis");
    }
    const sensor::BoxBvh<float>& bvh() const noexcept { return bvh_; }
    std::span<const math::Aabb<float>> boxes() const noexcept { return boxes_; }
    float floor_height() const noexcept { return floor_; }
    bool empty() const noexcept { return boxes_.empty(); }

private:
    template <class T>
    static std::vector<math::Aabb<float>> to_float(std::span<const math::Aabb<T>> b) {
        std::vector<math::Aabb<float>> out;
        out.reserve(b.size());
        for (const auto& x : b) out.push_back(math::Aabb<float>::from_min_max(x.min.template cast<float>(), x.max.template cast<float>()));
        return out;
    }
    std::vector<math::Aabb<float>> boxes_;
    sensor::BoxBvh<float> bvh_;
    float floor_ = 0.0f;
};

/// Everything a model file says that the driver needs, validated once; immutable and shared by
/// every avatar (std::shared_ptr<const DriverModel>).
struct DriverModel {
    std::string name;                        ///< file name or a caller's label
    std::shared_ptr<const Network> network;  ///< shared weights
    math::RotationEncoding encoding = math::RotationEncoding::expmap;
    std::size_t values_per_joint = 3;
    std::shared_ptr<const skeleton::Skeleton<float>> skeleton;  ///< output skeleton, metres
    std::vector<float> input_mean, input_inv_std;                ///< network input = (x - mean) * inv_std
    std::vector<float> output_mean, output_std;                  ///< model output = y * std + mean
    bool with_sensor = false;
    Sensor::Layout sensor_layout;
    sensor::ValueMode sensor_mode = sensor::ValueMode::binary;
    std::size_t root_height_channel = 0;
    double fps = 30.0;
    /// Head joint height above the floor when standing (metres): standing head top from the
    /// training data minus the head-top offset, else from the rest pose.
    float standing_head_height = 1.34f;
    std::size_t head_joint = 0;
    std::vector<std::size_t> foot_joints;  ///< LeftFoot, RightFoot, LeftToeBase, RightToeBase (those present)
    /// Locomotion inputs (metadata `extra.locomotion_inputs`, runtime::locomotion_feature_names),
    /// in input order after the pose values and sensor cells; empty for paper models.
    std::vector<std::string> locomotion_inputs;
    std::vector<LocomotionFeature> locomotion_features;  ///< the same, parsed
    std::size_t locomotion_offset = 0;                   ///< input index of the first one
    bool uses_ceiling_behind = false;                    ///< any of the ceiling_behind_* features
    bool uses_ceiling_drop = false;                      ///< any of the ceiling_drop_* features
    /// Standing head top above the floor (metres; `extra.standing_head_top`, else the standing
    /// head height + head-top offset): the ceiling-ahead columns are placed relative to it.
    float standing_head_top = 1.43f;
    /// Foot-contact outputs (metadata `extra.contact_channels` = [left, right] output channels,
    /// right after the root height); FullBodyPose::contact holds them.
    bool has_contacts = false;
    std::array<std::size_t, 2> contact_channels{};
    /// The output filter the model was tuned with (metadata `extra.smoothing`: "rotations" and / or
    /// "root_height", each with any of min_cutoff, beta, d_cutoff, lag_compensation, two_tap over
    /// SmoothingOptions' defaults; `envmotion nn smoothing` writes it). Empty: the library's
    /// defaults suit the model. Drivers run it while SmoothingOptions::use_model_filter is on.
    std::optional<SmoothingOptions> smoothing;
    /// The foot-lock settings the model was tuned with (metadata `extra.foot_lock`: any of
    /// foot_lock_fields by name, e.g. {"blend_out_frames": 3}; `envmotion nn foot-lock` writes
    /// it). Empty: the library's defaults suit the model. Drivers run the declared fields while
    /// FootLockOptions::use_model_settings is on.
    std::optional<DeclaredFootLock> foot_lock;
    /// The options its training frames were built with: metadata `training.dataset` (what
    /// `envmotion train` copies of the dataset's build record since stop 41; an ensemble's is its
    /// first member's), null for files without it. dataset::options_from_build_record reads it;
    /// `envmotion eval` rebuilds its nearest neighbour's frames with it.
    nlohmann::json training_dataset;

    /// `o.smoothing`'s two filters as a driver of this model runs them: the model's where it
    /// declares one and `o.smoothing.use_model_filter` is on, else `o.smoothing`'s. `enabled` and
    /// `use_model_filter` are kept.
    SmoothingOptions effective_smoothing(const SmoothingOptions& o) const noexcept {
        SmoothingOptions s = o;
        if (o.use_model_filter && smoothing) {
            s.rotations = smoothing->rotations;
            s.root_height = smoothing->root_height;
        }
        return s;
    }
    /// `o` as a driver of this model runs it: the model's declared fields in place of `o`'s where
    /// it declares any and `o.use_model_settings` is on. `enabled` and `use_model_settings` are kept.
    FootLockOptions effective_foot_lock(const FootLockOptions& o) const noexcept {
        return o.use_model_settings && foot_lock ? foot_lock->applied_to(o) : o;
    }
    /// `o` with the filter this model runs spelt out and use_model_filter off: the options a
    /// driver of this model runs with by default, for callers that change filter values from
    /// there. with_model_settings does the same for the filter and the foot lock.
    template <class Options>
    Options with_model_filter(Options o) const noexcept {
        o.smoothing = effective_smoothing(o.smoothing);
        o.smoothing.use_model_filter = false;
        return o;
    }
    /// `o` with the filter and the foot-lock settings this model runs spelt out, use_model_filter
    /// and use_model_settings off (envmotion eval's rows apply their options from there).
    template <class Options>
    Options with_model_settings(Options o) const noexcept {
        o = with_model_filter(o);
        o.foot_lock = effective_foot_lock(o.foot_lock);
        o.foot_lock.use_model_settings = false;
        return o;
    }

    std::size_t input_size() const noexcept { return network ? network->input() : 0; }
    std::size_t output_size() const noexcept { return network ? network->output() : 0; }
    std::size_t joints() const noexcept { return skeleton ? skeleton->size() : 0; }

    /// From a model file written by `envmotion train` (metadata: output_joints, normalisation,
    /// sensor layout, extra.target_parents / target_offsets / root_height_channel / fps /
    /// standing_head_top). Errors name the file and the field.
    static std::shared_ptr<const DriverModel> from_file(const io::ModelFile& mf, const std::string& name,
                                                        NetworkKernel kernel = NetworkKernel::automatic,
                                                        float head_top_offset = 0.086f);
    static std::shared_ptr<const DriverModel> load(const std::filesystem::path& path, NetworkKernel kernel = NetworkKernel::automatic) {
        return from_file(io::read_model_file(path), path.string(), kernel);
    }

    /// The same model driving another body of the same joint layout (e.g. the avatar's own
    /// proportions, or a CMU subject's skeleton): local rotations transfer, bone offsets and End
    /// Sites come from `s`. invalid_argument unless the joint names and parents match in order.
    std::shared_ptr<const DriverModel> with_skeleton(const skeleton::Skeleton<float>& s) const {
        if (s.size() != joints())
            ENVMOTION_THROW(invalid_argument, name + ": with_skeleton: expected " + std::to_string(joints()) + " joints, found " + std::to_string(s.size()));
        for (std::size_t j = 0; j < s.size(); ++j)
            if (s.name(j) != skeleton->name(j) || s.parent(j) != skeleton->parent(j))
                ENVMOTION_THROW(invalid_argument, name + ": with_skeleton: joint " + std::to_string(j) + " is '" + s.name(j) +
                                                      "' (parent " + std::to_string(s.parent(j)) + "), the model's is '" + skeleton->name(j) +
                                                      "' (parent " + std::to_string(skeleton->parent(j)) + ")");
        auto m = std::make_shared<DriverModel>(*this);
        m->skeleton = std::make_shared<const skeleton::Skeleton<float>>(s);
        return m;
    }

    /// The same model with another network of the same input and output sizes (baselines,
    /// other kernels).
    std::shared_ptr<const DriverModel> with_network(std::shared_ptr<const Network> n, std::string new_name) const {
        if (!n || n->input() != input_size() || n->output() != output_size())
            ENVMOTION_THROW(invalid_argument, name + ": with_network: expected a network " + std::to_string(input_size()) + " -> " +
                                                  std::to_string(output_size()));
        auto m = std::make_shared<DriverModel>(*this);
        m->network = std::move(n);
        m->name = std::move(new_name);
        return m;
    }
};

/// How the root height is finalised after forward kinematics.
enum class GroundContact {
    none,   ///< the network's root-height channel alone
    clamp,  ///< then shift the body so the lowest foot joint is between min and max foot height
};

struct DriverOptions {
    GroundContact ground = GroundContact::clamp;
    /// Lowest foot joint (ankles, toe joints) height range above the floor kept by clamp. The
    /// shared CMU walks keep their lowest foot joint 0.7 - 7.7 cm above the floor (median 4.5 cm).
    float min_foot_height = 0.0f;
    float max_foot_height = 0.10f;
    /// Input rotations with confidence below this (or non-finite, or not unit) are replaced by
    /// the last good value of that joint (identity before the first).
    float min_confidence = 0.25f;
    /// Posture label: crouched when the head joint is this far below its standing height.
    float crouch_below = 0.15f;
    /// Post-network stages, in this order after decoding (each on by default, each switchable
    /// with its `enabled`): output smoothing (before forward kinematics), then after ground
    /// contact the foot lock and the ceiling clearance safety net. See docs/runtime.md.
    SmoothingOptions smoothing{};
    FootLockOptions foot_lock{};
    ClearanceOptions clearance{};
    /// Threads the network step runs on (opt-in; 1 = the caller's thread only). 2 splits the
    /// LSTM's hidden units over the caller and one owned thread (nn::ParallelLstmDense; the
    /// values are the same bit for bit): worth it for the paper-size LSTM (1000 units), not for the
    /// shipped 256-unit models. Compiled shapes only (others run on one thread). Read when the
    /// driver is constructed (AvatarDriver::set_network_threads changes it later); set_options
    /// ignores it. A Crowd ignores it (its threads are CrowdOptions::threads).
    std::size_t network_threads = 1;
};

/// Status bits of a frame (FullBodyPose::flags).
enum DriverFlag : std::uint32_t {
    input_held = 1u << 0,     ///< some upper-body rotations were held (see held_inputs)
    root_held = 1u << 1,      ///< the root motion was not finite: the last good one was used
    output_held = 1u << 2,    ///< the network output was not finite: last pose held, network reset
    sensor_on = 1u << 3,      ///< at least one sensor cell is on
    ground_adjusted = 1u << 4, ///< ground contact moved the body
    // Bits 8-15: the post-network stages (DriverOptions::smoothing / foot_lock / clearance).
    smoothed = 1u << 8,            ///< the output smoothing ran
    foot_locked_left = 1u << 9,    ///< the left foot was locked (lock weight > 0, see FullBodyPose::foot_lock_weight)
    foot_locked_right = 1u << 10,  ///< the right foot was locked
    foot_lock_released = 1u << 11, ///< a lock was released early (over-stretched leg or root too far away)
    clearance_active = 1u << 12,   ///< the clearance safety net lowered the body (FullBodyPose::clearance_drop > 0)
    clearance_limited = 1u << 13   ///< the safety net reached its limits: a sphere still penetrates by > 1 mm
};

/// The driver's output for one frame (owned by the driver, valid until the next step).
struct FullBodyPose {
    std::uint64_t frame = 0;
    std::vector<math::Quat<float>> local_rotations;  ///< per joint; the root's in world space
    std::vector<math::Vec3<float>> local_translations;  ///< per joint; the root's = world root position
    std::vector<math::Transform<float>> world;        ///< world transform of every joint
    float network_root_height = 0.0f;  ///< the network's root-height channel (metres above the floor)
    float ground_offset = 0.0f;        ///< vertical shift applied by ground contact (metres)
    float head_height = 0.0f;          ///< head joint above the floor (metres)
    bool crouched = false;             ///< head_height < standing - crouch_below
    std::array<float, Sensor::cell_count> sensor{};  ///< the sensor values fed to the network
    std::uint32_t held_inputs = 0;     ///< bit j: upper joint j was held this frame
    std::uint32_t flags = 0;           ///< DriverFlag bits
    /// The model's foot contacts (left, right), de-normalised and clamped to [0, 1]; 0 when the
    /// model has none (DriverModel::has_contacts).
    std::array<float, 2> contact{};
    /// The locomotion features this frame (index = runtime::LocomotionFeature; the first 12
    /// computed when the model takes any, the ceiling-behind and the ceiling-drop ones when it
    /// takes one of that group, zero otherwise), before normalisation.
    std::array<float, locomotion_feature_count> locomotion{};
    /// Foot lock, per foot (0 left, 1 right): the contact value it used (the model's contact
    /// output, or its kinematic estimate 0 / 1) and the lock weight applied (0 = the network's
    /// foot, 1 = locked where it landed). Zero when the foot lock is off.
    std::array<float, 2> foot_contact{};
    std::array<float, 2> foot_lock_weight{};
    /// Clearance safety net: how far the incoming pose (the network's, after ground contact and
    /// foot lock) would penetrate an overhead box (head joint + 0.10 m or a body sphere above the
    /// underside, metres; the network alone), and how far the safety net lowered it (metres; of
    /// which pelvis drop, and the spine flexion added in radians). Zero when it is off.
    float clearance_need = 0.0f;
    float clearance_drop = 0.0f;
    float clearance_pelvis_drop = 0.0f;
    float clearance_flexion = 0.0f;
    math::Vec3<float> position(std::size_t j) const noexcept { return world[j].translation; }
};

class Crowd;

namespace detail {
/// The scene a driver's sensor sees, replaceable from any thread while another steps: set()
/// stores the new scene as pending under a mutex; the stepping thread adopts it at the start of
/// its next step (current() is then stable for the whole step: no torn reads). The scene a step
/// replaces is released by the next set() (or with the slot), never inside a step.
class SceneSlot {
public:
    explicit SceneSlot(std::shared_ptr<const SceneIndex> s) : current_(std::move(s)) {}
    SceneSlot(const SceneSlot&) = delete;
    SceneSlot& operator=(const SceneSlot&) = delete;

    /// Any thread. noexcept (the mutex never throws on a correct program).
    void set(std::shared_ptr<const SceneIndex> s) noexcept {
        {
            std::lock_guard<std::mutex> lock(m_);
            std::swap(next_, s);
            dirty_.store(true, std::memory_order_release);
        }
        // s (the previous pending scene, or the one the last step replaced) is released here.
    }
    /// The stepping thread, at the start of a step.
    void adopt() noexcept {
        if (!dirty_.load(std::memory_order_acquire)) return;
        std::lock_guard<std::mutex> lock(m_);
        if (dirty_.load(std::memory_order_relaxed)) {
            std::swap(current_, next_);
            dirty_.store(false, std::memory_order_relaxed);
        }
    }
    /// The stepping thread: the scene of this step.
    const SceneIndex& current() const noexcept { return *current_; }
    /// Any thread: the newest scene (pending, else current).
    std::shared_ptr<const SceneIndex> latest() const {
        std::lock_guard<std::mutex> lock(m_);
        return dirty_.load(std::memory_order_relaxed) ? next_ : current_;
    }

private:
    mutable std::mutex m_;
    std::shared_ptr<const SceneIndex> current_, next_;
    std::atomic<bool> dirty_{false};
};

/// The model's contact outputs (left, right foot, in [0, 1]) when it has them
/// (DriverModel::has_contacts, filled into FullBodyPose::contact by the decoding); false otherwise.
template <class Model, class Pose>
bool model_contacts(const Model& m, const Pose& p, std::array<float, 2>& out) noexcept {
    if constexpr (requires { bool(m.has_contacts); p.contact[0]; p.contact[1]; }) {
        if (m.has_contacts) {
            out = {static_cast<float>(p.contact[0]), static_cast<float>(p.contact[1])};
            return true;
        }
    }
    (void)m;
    (void)p;
    (void)out;
    return false;
}
}  // namespace detail

/// Drives one avatar. Construct from a shared DriverModel (allocates every buffer); then per
/// frame step() is noexcept and allocates nothing. Many drivers may share one model and one
/// scene; a driver is stepped by one thread at a time, and set_scene() may be called from any
/// thread meanwhile (the other members: the stepping thread only).
class AvatarDriver {
public:
    explicit AvatarDriver(std::shared_ptr<const DriverModel> model, DriverOptions options = {}) : AvatarDriver(std::move(model), options, true) {}

private:
    friend class Crowd;
    /// own_network = false: a Crowd's avatar, whose network state lives in the crowd's batch.
    AvatarDriver(std::shared_ptr<const DriverModel> model, DriverOptions options, bool own_network)
        : model_(std::move(model)), options_(options), scene_(empty_scene()) {
        if (!model_ || !model_->network || !model_->skeleton) ENVMOTION_THROW(invalid_argument, "AvatarDriver: model is incomplete");
        options_.smoothing = model_->effective_smoothing(options_.smoothing);
        options_.foot_lock = model_->effective_foot_lock(options_.foot_lock);
        if (own_network)
            state_ = options_.network_threads > 1 ? model_->network->make_threaded_state(options_.network_threads) : model_->network->make_state();
        sensor_.emplace(model_->sensor_layout);
        const std::size_t J = model_->joints();
        x_.assign(model_->input_size(), 0.0f);
        out_.assign(model_->output_size(), 0.0f);
        last_good_out_.assign(model_->output_size(), 0.0f);
        pose_.local_rotations.assign(J, math::Quat<float>::Identity());
        pose_.local_translations.resize(J);
        for (std::size_t j = 0; j < J; ++j) pose_.local_translations[j] = model_->skeleton->offset(j);
        pose_.world.assign(J, math::Transform<float>{});
        smoother_ = PoseSmoother(J);
        foot_lock_ = FootLock(*model_->skeleton);
        clearance_ = Clearance(*model_->skeleton);
        tracker_.set_fps(model_->fps);
        reset();
    }

public:
    const DriverModel& model() const noexcept { return *model_; }
    const std::shared_ptr<const DriverModel>& model_ptr() const noexcept { return model_; }
    const DriverOptions& options() const noexcept { return options_; }
    /// New options; a stage switched off forgets its state (locks, drop, filter history).
    /// network_threads is kept (see set_network_threads); the smoothing runs the model's filter
    /// while o.smoothing.use_model_filter is on (DriverModel::effective_smoothing), the foot lock
    /// the model's settings while o.foot_lock.use_model_settings is on (effective_foot_lock).
    void set_options(const DriverOptions& o) noexcept {
        if (!o.smoothing.enabled) smoother_.reset();
        if (!o.foot_lock.enabled) foot_lock_.reset();
        if (!o.clearance.enabled) clearance_.reset();
        const std::size_t threads = options_.network_threads;
        options_ = o;
        options_.smoothing = model_->effective_smoothing(o.smoothing);
        options_.foot_lock = model_->effective_foot_lock(o.foot_lock);
        options_.network_threads = threads;
    }
    /// The network step on `threads` threads from now on (DriverOptions::network_threads).
    /// Offline: allocates, starts or stops threads, and starts a new sequence (reset()).
    void set_network_threads(std::size_t threads) {
        if (!state_) ENVMOTION_THROW(invalid_argument, "AvatarDriver::set_network_threads: a Crowd's avatar steps on the crowd's threads");
        if (threads == 0) ENVMOTION_THROW(invalid_argument, "AvatarDriver::set_network_threads: expected at least 1 thread, found 0");
        state_ = threads > 1 ? model_->network->make_threaded_state(threads) : model_->network->make_state();
        options_.network_threads = threads;
        reset();
    }
    /// Threads the network step runs on (1 when the shape has no threaded path).
    std::size_t network_threads() const noexcept { return state_ ? state_->threads() : 1; }
    const FullBodyPose& pose() const noexcept { return pose_; }
    /// The newest scene given to set_scene() (the one the next step uses). Any thread.
    std::shared_ptr<const SceneIndex> scene() const { return scene_.latest(); }

    /// The scene the sensor sees (shared; may change between frames). Null = empty scene. Any
    /// thread, also while another thread steps this driver: the next step starts with it (a step
    /// sees one scene throughout; the replaced one is released by a later set_scene, never inside
    /// a step). noexcept, no allocation.
    void set_scene(std::shared_ptr<const SceneIndex> scene) noexcept { scene_.set(scene ? std::move(scene) : empty_scene()); }
    /// Forces every sensor cell to a value (counterfactuals: 0 = "nothing around"), or back to
    /// the scene with nullopt.
    void force_sensor(std::optional<float> value) noexcept { forced_sensor_ = value; }

    /// Start of a new sequence: network state, held values and the frame counter.
    void reset() noexcept {
        if (state_) state_->reset();
        held_.fill(math::Quat<float>::Identity());
        last_root_ = RootMotion{};
        have_output_ = false;
        pose_.frame = 0;
        smoother_.reset();
        foot_lock_.reset();
        clearance_.reset();
        tracker_.reset();
    }

    /// One frame. noexcept, no allocation.
    const FullBodyPose& step(const UpperBodyFrame& in, const RootMotion& root_in) noexcept {
        ENVMOTION_ASSERT(state_ != nullptr, "AvatarDriver::step: a Crowd's avatar is stepped by its crowd");
        prepare(in, root_in);
        if (finish(state_->step(x_))) state_->reset();
        return pose_;
    }

private:
    /// Steps 1-3 of a frame: held inputs and root, the network input x_ (normalised).
    void prepare(const UpperBodyFrame& in, const RootMotion& root_in) noexcept {
        scene_.adopt();
        const SceneIndex& scene = scene_.current();
        const DriverModel& m = *model_;
        pose_.flags = 0;
        pose_.held_inputs = 0;
        // 1. Upper body: hold joints that are missing or not finite.
        std::array<math::Quat<float>, upper_joint_count> rot;
        for (std::size_t j = 0; j < upper_joint_count; ++j) {
            const math::Quat<float>& q = in.rotations[j];
            const float n2 = q.coeffs().squaredNorm();
            const bool good = std::isfinite(n2) && std::abs(n2 - 1.0f) < 0.02f && in.confidence[j] >= options_.min_confidence &&
                              std::isfinite(in.confidence[j]);
            if (good) {
                held_[j] = q.normalized();
            } else {
                pose_.held_inputs |= 1u << j;
            }
            rot[j] = held_[j];
        }
        if (pose_.held_inputs) pose_.flags |= input_held;
        // 2. Root: hold when not finite.
        RootMotion root = root_in;
        if (!std::isfinite(root.position.x()) || !std::isfinite(root.position.z()) || !std::isfinite(root.heading)) {
            root = last_root_;
            pose_.flags |= root_held;
        }
        last_root_ = root;
        const float floor = scene.floor_height();
        // 3. Network input: encoded rotations, then the sensor cells.
        const std::size_t pose_dim = upper_joint_count * m.values_per_joint;
        input::encode_upper_body<float>(std::span<const math::Quat<float>, 17>(rot), std::span<float>(x_.data(), pose_dim), m.encoding);
        if (m.with_sensor) {
            if (forced_sensor_) {
                pose_.sensor.fill(*forced_sensor_);
            } else {
                sensor_->place(sensor::Placement<float>::from_heading(math::Vec3<float>(root.position.x(), floor, root.position.z()), root.heading));
                sensor_->update(scene.bvh(), std::span<float, Sensor::cell_count>(pose_.sensor), m.sensor_mode);
            }
            std::copy(pose_.sensor.begin(), pose_.sensor.end(), x_.begin() + static_cast<std::ptrdiff_t>(pose_dim));
        } else {
            pose_.sensor.fill(0.0f);
        }
        for (float c : pose_.sensor)
            if (c > 0.0f) {
                pose_.flags |= sensor_on;
                break;
            }
        // 3b. Locomotion inputs (models with extra.locomotion_inputs), heading frame of this frame.
        if (!m.locomotion_features.empty()) {
            tracker_.push(root.position.x(), root.position.z(), root.heading);
            compute_locomotion(root, floor, m.uses_ceiling_behind, m.uses_ceiling_drop);
            for (std::size_t i = 0; i < m.locomotion_features.size(); ++i)
                x_[m.locomotion_offset + i] = pose_.locomotion[static_cast<std::size_t>(m.locomotion_features[i])];
        }
        for (std::size_t k = 0; k < x_.size(); ++k) x_[k] = (x_[k] - m.input_mean[k]) * m.input_inv_std[k];
    }

    /// Steps 4-6 from the network's output y: de-normalised, decoded, post-network stages.
    /// Returns true when the output was not finite (the caller then resets the network state).
    bool finish(std::span<const float> y) noexcept {
        const SceneIndex& scene = scene_.current();
        const DriverModel& m = *model_;
        const RootMotion& root = last_root_;
        const float floor = scene.floor_height();
        // 4. Network, de-normalised; a non-finite output holds the last good one.
        bool finite = true;
        for (std::size_t k = 0; k < y.size(); ++k) {
            out_[k] = y[k] * m.output_std[k] + m.output_mean[k];
            finite = finite && std::isfinite(out_[k]);
        }
        if (!finite) {
            std::copy(last_good_out_.begin(), last_good_out_.end(), out_.begin());
            pose_.flags |= output_held;
        } else {
            std::copy(out_.begin(), out_.end(), last_good_out_.begin());
        }
        have_output_ = true;
        // 5. Decode: local rotations, the root's from the heading frame to the world.
        const std::size_t J = m.joints(), v = m.values_per_joint;
        for (std::size_t j = 0; j < J; ++j)
            pose_.local_rotations[j] = math::decode_rotation<float>(std::span<const float>(out_.data() + j * v, v), m.encoding);
        const math::Quat<float> yaw(Eigen::AngleAxis<float>(root.heading, math::Vec3<float>::UnitY()));
        pose_.local_rotations[0] = (yaw * pose_.local_rotations[0]).normalized();
        pose_.network_root_height = out_[m.root_height_channel];
        for (std::size_t s = 0; s < 2; ++s) pose_.contact[s] = m.has_contacts ? std::clamp(out_[m.contact_channels[s]], 0.0f, 1.0f) : 0.0f;
        pose_.local_translations[0] = math::Vec3<float>(root.position.x(), floor + pose_.network_root_height, root.position.z());
        // 6. Post-network stage: smoothing (decoded rotations and root height), forward kinematics,
        // ground contact, foot lock, clearance safety net (each recomputes the world transforms it
        // changes). DriverOptions::smoothing / foot_lock / clearance switch the three.
        const float fps = static_cast<float>(m.fps);
        if (options_.smoothing.enabled) {
            // The root is filtered in the heading frame: turning along the path is not delayed.
            const math::Quat<float> heading(Eigen::AngleAxis<float>(root.heading, math::Vec3<float>::UnitY()));
            pose_.local_rotations[0] = heading.conjugate() * pose_.local_rotations[0];
            const float h = smoother_.filter(std::span<math::Quat<float>>(pose_.local_rotations), pose_.local_translations[0].y() - floor, fps,
                                             options_.smoothing);
            pose_.local_rotations[0] = (heading * pose_.local_rotations[0]).normalized();
            pose_.local_translations[0].y() = floor + h;
            pose_.flags |= smoothed;
        }
        skeleton::forward_kinematics(*m.skeleton, std::span<const math::Quat<float>>(pose_.local_rotations),
                                     std::span<const math::Vec3<float>>(pose_.local_translations), std::span<math::Transform<float>>(pose_.world));
        pose_.ground_offset = 0.0f;
        if (options_.ground == GroundContact::clamp && !m.foot_joints.empty()) {
            float low = std::numeric_limits<float>::infinity();
            for (std::size_t f : m.foot_joints) low = std::min(low, pose_.world[f].translation.y() - floor);
            float shift = 0.0f;
            if (low < options_.min_foot_height) shift = options_.min_foot_height - low;
            else if (low > options_.max_foot_height) shift = options_.max_foot_height - low;
            if (shift != 0.0f && std::isfinite(shift)) {
                pose_.ground_offset = shift;
                pose_.local_translations[0].y() += shift;
                for (auto& w : pose_.world) w.translation.y() += shift;
                pose_.flags |= ground_adjusted;
            }
        }
        pose_.foot_contact = {};
        pose_.foot_lock_weight = {};
        if (options_.foot_lock.enabled) {
            std::array<float, 2> contact{};
            const bool has_contact = detail::model_contacts(m, pose_, contact);
            const FootLockFrame fl = foot_lock_.apply(*m.skeleton, std::span<math::Quat<float>>(pose_.local_rotations),
                                                      std::span<const math::Vec3<float>>(pose_.local_translations),
                                                      std::span<math::Transform<float>>(pose_.world), floor,
                                                      has_contact ? std::span<const float>(contact) : std::span<const float>(), fps,
                                                      options_.foot_lock);
            pose_.foot_contact = fl.contact;
            pose_.foot_lock_weight = fl.weight;
            if (fl.locked & 1u) pose_.flags |= foot_locked_left;
            if (fl.locked & 2u) pose_.flags |= foot_locked_right;
            if (fl.released) pose_.flags |= foot_lock_released;
        }
        pose_.clearance_need = pose_.clearance_drop = pose_.clearance_pelvis_drop = pose_.clearance_flexion = 0.0f;
        if (options_.clearance.enabled) {
            const ClearanceFrame c = clearance_.apply(*m.skeleton, std::span<math::Quat<float>>(pose_.local_rotations),
                                                      std::span<math::Vec3<float>>(pose_.local_translations),
                                                      std::span<math::Transform<float>>(pose_.world), scene.bvh(), root.position, fps,
                                                      options_.clearance);
            pose_.clearance_need = c.need;
            pose_.clearance_drop = c.drop;
            pose_.clearance_pelvis_drop = c.pelvis_drop;
            pose_.clearance_flexion = c.flexion;
            if (c.active) pose_.flags |= clearance_active;
            if (c.limited) pose_.flags |= clearance_limited;
        }
        pose_.head_height = pose_.world[m.head_joint].translation.y() - floor;
        pose_.crouched = pose_.head_height < m.standing_head_height - options_.crouch_below;
        ++pose_.frame;
        return !finite;
    }

public:

    /// Live Kinect v2 input: 25 joint positions in avatar space (metres; see input::CameraToAvatar)
    /// and tracking states, solved by the driver's own KinectAdapter, then step(). noexcept, no allocation.
    const FullBodyPose& step_kinect(std::span<const math::Vec3<float>, 25> positions, std::span<const skeleton::TrackingState, 25> states,
                                    const RootMotion& root) noexcept {
        adapter_.solve(positions, states, {}, kinect_pose_);
        UpperBodyFrame f;
        f.rotations = kinect_pose_.rotations;
        f.confidence = kinect_pose_.confidence;
        return step(f, root);
    }
    input::KinectAdapter<float>& kinect_adapter() noexcept { return adapter_; }

    /// The last network output, de-normalised (model output channels).
    std::span<const float> output() const noexcept { return out_; }
    /// The last network input, normalised.
    std::span<const float> network_input() const noexcept { return x_; }

private:
    /// The 12 locomotion features into pose_.locomotion (see RootMotion for the optional fields),
    /// with `behind` the ceiling-behind ones, with `drop` the ceiling-drop ones (0 otherwise).
    void compute_locomotion(const RootMotion& root, float floor, bool behind, bool drop) noexcept {
        auto& L = pose_.locomotion;
        const auto fin = [](const math::Vec3<float>& p) { return std::isfinite(p.x()) && std::isfinite(p.z()); };
        std::array<float, 2> vw = tracker_.velocity();
        if (root.velocity && fin(*root.velocity)) vw = {root.velocity->x(), root.velocity->z()};
        const float w = root.turn_rate && std::isfinite(*root.turn_rate) ? *root.turn_rate : tracker_.turn_rate();
        const float h = root.heading, c = std::cos(h), s = std::sin(h);
        const auto vl = heading_frame(vw[0], vw[1], h);
        L[static_cast<std::size_t>(LocomotionFeature::speed_forward)] = vl[1];
        L[static_cast<std::size_t>(LocomotionFeature::speed_sideways)] = vl[0];
        L[static_cast<std::size_t>(LocomotionFeature::turn_rate)] = w;
        const bool given = root.ahead && fin((*root.ahead)[0]) && fin((*root.ahead)[1]) && fin((*root.ahead)[2]);
        for (std::size_t i = 0; i < 3; ++i) {
            std::array<float, 2> local, world;
            if (given) {
                const auto& a = (*root.ahead)[i];
                world = {a.x(), a.z()};
                local = heading_frame(a.x() - root.position.x(), a.z() - root.position.z(), h);
            } else {
                local = extrapolate_arc(vl[0], vl[1], w, lookahead_seconds[i]);
                world = {root.position.x() + local[0] * c + local[1] * s, root.position.z() - local[0] * s + local[1] * c};
            }
            L[static_cast<std::size_t>(LocomotionFeature::ahead_0_x) + 2 * i] = local[0];
            L[static_cast<std::size_t>(LocomotionFeature::ahead_0_z) + 2 * i] = local[1];
            // One query of the column when the model takes both of its values (ceiling_probe).
            const CeilingProbe probe = drop ? ceiling_probe(scene_.current().bvh(), world[0], world[1], floor, model_->standing_head_top)
                                            : CeilingProbe{ceiling_ahead(scene_.current().bvh(), world[0], world[1], floor, model_->standing_head_top), 0.0f};
            L[static_cast<std::size_t>(LocomotionFeature::ceiling_0) + i] = probe.ahead;
            L[static_cast<std::size_t>(LocomotionFeature::ceiling_drop_0) + i] = probe.drop;
        }
        L[static_cast<std::size_t>(LocomotionFeature::ceiling_drop_now)] =
            drop ? ceiling_drop(scene_.current().bvh(), root.position.x(), root.position.z(), floor, model_->standing_head_top) : 0.0f;
        for (std::size_t i = 0; i < ceiling_behind_count; ++i) {
            float v = 0.0f;
            if (behind) {
                const auto p = tracker_.point_behind(behind_metres[i]);
                v = ceiling_ahead(scene_.current().bvh(), p[0], p[1], floor, model_->standing_head_top);
            }
            L[static_cast<std::size_t>(LocomotionFeature::ceiling_behind_0) + i] = v;
        }
    }

    static std::shared_ptr<const SceneIndex> empty_scene() {
        static const auto s = std::make_shared<const SceneIndex>();
        return s;
    }

    std::shared_ptr<const DriverModel> model_;
    DriverOptions options_;
    std::unique_ptr<NetworkState> state_;
    std::optional<Sensor> sensor_;
    detail::SceneSlot scene_;
    std::optional<float> forced_sensor_;
    std::vector<float> x_, out_, last_good_out_;
    std::array<math::Quat<float>, upper_joint_count> held_{};
    RootMotion last_root_;
    bool have_output_ = false;
    FullBodyPose pose_;
    PoseSmoother smoother_;
    FootLock foot_lock_;
    Clearance clearance_;
    input::KinectAdapter<float> adapter_;
    input::UpperBodyPose<float> kinect_pose_;
    LocomotionTracker tracker_;
};

// ---- DriverModel::from_file ----------------------------------------------------------------

namespace detail {
inline const nlohmann::json& require_field(const nlohmann::json& j, const char* key, const std::string& name) {
    if (!j.is_object() || !j.contains(key))
        ENVMOTION_THROW(parse_error, name + ": metadata field 'extra." + std::string(key) +
                                         "' is missing (expected a model written by `envmotion train`)");
    return j[key];
}
inline Sensor::Layout sensor_layout_from_json(const nlohmann::json& s, const std::string& name) {
    auto field = [&](const char* k) -> const nlohmann::json& {
        if (!s.contains(k)) ENVMOTION_THROW(parse_error, name + ": metadata field 'sensor." + std::string(k) + "' is missing");
        return s[k];
    };
    auto number = [&](const nlohmann::json& v, const std::string& what) {
        if (!v.is_number()) ENVMOTION_THROW(parse_error, name + ": metadata field 'sensor." + what + "': expected a number, found " + v.type_name());
        return v.get<float>();
    };
    for (const char* k : {"columns", "rows", "layers"}) {
        const auto& v = field(k);
        const int want = std::string(k) == "layers" ? 2 : 5;
        if (!v.is_number_integer() || v.get<int>() != want)
            ENVMOTION_THROW(dimension_error, name + ": metadata field 'sensor." + std::string(k) + "': expected " + std::to_string(want) +
                                                 " (the 5 x 5 x 2 sensor), found " + v.dump());
    }
    Sensor::Layout l;
    l.cell_edge = number(field("cell_edge"), "cell_edge");
    const auto& c = field("center_offset");
    if (!c.is_array() || c.size() != 3) ENVMOTION_THROW(parse_error, name + ": metadata field 'sensor.center_offset': expected 3 numbers");
    for (int k = 0; k < 3; ++k) l.center_offset[k] = number(c[static_cast<std::size_t>(k)], "center_offset[" + std::to_string(k) + "]");
    const auto& r = field("layer_ranges");
    if (!r.is_array() || r.size() != 2) ENVMOTION_THROW(parse_error, name + ": metadata field 'sensor.layer_ranges': expected 2 [bottom, top] pairs");
    for (std::size_t i = 0; i < 2; ++i) {
        if (!r[i].is_array() || r[i].size() != 2)
            ENVMOTION_THROW(parse_error, name + ": metadata field 'sensor.layer_ranges[" + std::to_string(i) + "]': expected [bottom, top]");
        l.layers[i] = {number(r[i][0], "layer_ranges[" + std::to_string(i) + "][0]"), number(r[i][1], "layer_ranges[" + std::to_string(i) + "][1]")};
    }
    l.validate();
    return l;
}

/// The names of OneEuroOptions' fields in metadata `extra.smoothing` (and `envmotion nn smoothing`).
inline constexpr const char* one_euro_fields[] = {"min_cutoff", "beta", "d_cutoff", "lag_compensation", "two_tap"};

/// The names of a field table for messages, comma-separated ("min_cutoff, beta, ...").
template <class Fields, class Name>
std::string field_list(const Fields& fields, Name name) {
    std::string out;
    for (const auto& f : fields) out += (out.empty() ? "" : ", ") + std::string(name(f));
    return out;
}

/// one_euro_fields for messages: "min_cutoff, beta, d_cutoff, lag_compensation, two_tap".
inline std::string one_euro_field_list() {
    return field_list(one_euro_fields, [](const char* k) { return k; });
}

/// `v` to 6 significant digits as a double, for metadata and reports: 0.3, not the float's
/// 0.30000001192092896.
inline double six_digits(float v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.6g", static_cast<double>(v));
    return std::strtod(b, nullptr);
}

/// Sets `field` (one of one_euro_fields) of `f` from `v`; returns an error text ("expected ...,
/// found ...") or an empty string. The ranges are those the filter is defined for.
inline std::string set_one_euro_field(OneEuroOptions& f, const std::string& field, const nlohmann::json& v) {
    if (std::find_if(std::begin(one_euro_fields), std::end(one_euro_fields), [&](const char* k) { return field == k; }) == std::end(one_euro_fields))
        return "unknown field (expected one of " + one_euro_field_list() + ")";
    if (field == "two_tap") {
        if (!v.is_boolean()) return "expected true or false, found " + v.dump();
        f.two_tap = v.get<bool>();
        return {};
    }
    const double x = v.is_number() ? v.get<double>() : std::numeric_limits<double>::quiet_NaN();
    const bool positive = field == "min_cutoff" || field == "d_cutoff";
    const bool ok = field == "lag_compensation" ? (x >= 0.0 && x <= 1.0) : positive ? (x > 0.0 && x <= 1e3) : (x >= 0.0 && x <= 1e3);
    if (!ok)
        return std::string("expected a number in ") + (field == "lag_compensation" ? "[0, 1]" : positive ? "(0, 1000] (Hz)" : "[0, 1000]") +
               ", found " + v.dump();
    const float fx = static_cast<float>(x);
    if (field == "min_cutoff") f.min_cutoff = fx;
    else if (field == "beta") f.beta = fx;
    else if (field == "d_cutoff") f.d_cutoff = fx;
    else f.lag_compensation = fx;
    return {};
}

/// Metadata `extra.smoothing` -> the filters (over SmoothingOptions' defaults). Errors name the
/// file and the field.
inline SmoothingOptions smoothing_from_json(const nlohmann::json& j, const std::string& name) {
    const std::string field = "extra.smoothing";
    if (!j.is_object() || j.empty())
        ENVMOTION_THROW(parse_error, name + ": metadata field '" + field + "': expected an object with \"rotations\" and / or \"root_height\", found " + j.dump());
    SmoothingOptions s;
    for (auto it = j.begin(); it != j.end(); ++it) {
        OneEuroOptions* f = it.key() == "rotations" ? &s.rotations : it.key() == "root_height" ? &s.root_height : nullptr;
        if (!f)
            ENVMOTION_THROW(parse_error, name + ": metadata field '" + field + "." + it.key() + "': unknown (expected \"rotations\" or \"root_height\")");
        if (!it.value().is_object())
            ENVMOTION_THROW(parse_error, name + ": metadata field '" + field + "." + it.key() + "': expected an object of filter fields, found " + it.value().dump());
        for (auto kv = it.value().begin(); kv != it.value().end(); ++kv) {
            const std::string error = set_one_euro_field(*f, kv.key(), kv.value());
            if (!error.empty()) ENVMOTION_THROW(parse_error, name + ": metadata field '" + field + "." + it.key() + "." + kv.key() + "': " + error);
        }
    }
    return s;
}

/// The two filters of `s` as metadata `extra.smoothing` (every field).
inline nlohmann::json smoothing_to_json(const SmoothingOptions& s) {
    auto filter = [](const OneEuroOptions& f) {
        return nlohmann::json{{"min_cutoff", six_digits(f.min_cutoff)}, {"beta", six_digits(f.beta)}, {"d_cutoff", six_digits(f.d_cutoff)},
                              {"lag_compensation", six_digits(f.lag_compensation)}, {"two_tap", f.two_tap}};
    };
    return nlohmann::json{{"rotations", filter(s.rotations)}, {"root_height", filter(s.root_height)}};
}

/// foot_lock_fields for messages: "contact_on, contact_off, ...".
inline std::string foot_lock_field_list() {
    return field_list(foot_lock_fields, [](const FootLockField& f) { return f.name; });
}

/// Sets the foot_lock_fields entry named `field` of `d` (values and the declared bit) from `v`;
/// returns an error text ("expected ..., found ...") or an empty string.
inline std::string set_foot_lock_field(DeclaredFootLock& d, const std::string& field, const nlohmann::json& v) {
    for (std::size_t k = 0; k < std::size(foot_lock_fields); ++k) {
        const auto& f = foot_lock_fields[k];
        if (field != f.name) continue;
        const auto text = [](double y) {
            char b[32];
            std::snprintf(b, sizeof b, "%g", y);
            return std::string(b);
        };
        double x = 0.0;
        if (f.kind == FootLockField::Kind::boolean) {
            if (!v.is_boolean()) return "expected true or false, found " + v.dump();
            x = v.get<bool>() ? 1.0 : 0.0;
        } else {
            x = v.is_number() ? v.get<double>() : std::numeric_limits<double>::quiet_NaN();
            const bool integral = f.kind == FootLockField::Kind::integer;
            if (!(x >= f.lo && x <= f.hi) || (integral && x != std::floor(x)))
                return std::string("expected ") + (integral ? "an integer" : "a number") + " in [" + text(f.lo) + ", " + text(f.hi) + "], found " + v.dump();
        }
        f.set(d.values, x);
        d.fields |= 1u << k;
        return {};
    }
    return "unknown field (expected one of " + foot_lock_field_list() + ")";
}

/// Metadata `extra.foot_lock` -> the declared settings. Errors name the file and the field.
inline DeclaredFootLock foot_lock_from_json(const nlohmann::json& j, const std::string& name) {
    const std::string field = "extra.foot_lock";
    if (!j.is_object() || j.empty())
        ENVMOTION_THROW(parse_error, name + ": metadata field '" + field + "': expected an object of foot-lock fields (" + foot_lock_field_list() + "), found " + j.dump());
    DeclaredFootLock d;
    for (auto it = j.begin(); it != j.end(); ++it) {
        const std::string error = set_foot_lock_field(d, it.key(), it.value());
        if (!error.empty()) ENVMOTION_THROW(parse_error, name + ": metadata field '" + field + "." + it.key() + "': " + error);
    }
    return d;
}

/// The fields of `o` as JSON (6 significant digits, integers and booleans as such): those
/// `d` declares, or every field when `d` is null.
inline nlohmann::json foot_lock_to_json(const FootLockOptions& o, const DeclaredFootLock* d = nullptr) {
    nlohmann::json j = nlohmann::json::object();
    for (std::size_t k = 0; k < std::size(foot_lock_fields); ++k) {
        const auto& f = foot_lock_fields[k];
        if (d && !d->declares(k)) continue;
        if (f.kind == FootLockField::Kind::boolean) j[f.name] = o.*f.boolean;
        else if (f.kind == FootLockField::Kind::integer) j[f.name] = o.*f.integer;
        else j[f.name] = six_digits(o.*f.real);
    }
    return j;
}

/// What a model declares as metadata `extra.foot_lock`: the declared fields only.
inline nlohmann::json foot_lock_to_json(const DeclaredFootLock& d) { return foot_lock_to_json(d.values, &d); }
}  // namespace detail

inline std::shared_ptr<const DriverModel> DriverModel::from_file(const io::ModelFile& mf, const std::string& name, NetworkKernel kernel,
                                                                 float head_top_offset) {
    auto m = std::make_shared<DriverModel>();
    const auto& md = mf.metadata;
    m->name = name;
    m->network = make_network(mf, kernel);
    m->encoding = md.rotation_encoding;
    m->values_per_joint = math::values_per_joint(md.rotation_encoding);
    const std::size_t in = m->network->input(), out = m->network->output(), v = m->values_per_joint;
    const auto& x = md.extra;
    // Output skeleton.
    const auto& joints = md.output_joints;
    const auto parents = detail::require_field(x, "target_parents", name);
    const auto offsets = detail::require_field(x, "target_offsets", name);
    if (joints.empty()) ENVMOTION_THROW(parse_error, name + ": metadata field 'output_joints' is empty");
    if (!parents.is_array() || parents.size() != joints.size() || !offsets.is_array() || offsets.size() != joints.size())
        ENVMOTION_THROW(dimension_error, name + ": metadata fields 'extra.target_parents' / 'extra.target_offsets': expected " +
                                             std::to_string(joints.size()) + " entries (one per output joint)");
    // Optional foot-contact outputs: extra.contact_channels = [left, right], right after the root height.
    if (x.contains("contact_channels")) {
        const auto& cc = x["contact_channels"];
        const std::size_t want = joints.size() * v + 1;
        auto index = [](const nlohmann::json& jv) { return jv.is_number_integer() ? jv.get<std::int64_t>() : std::int64_t(-1); };
        if (!cc.is_array() || cc.size() != 2 || index(cc[0]) != static_cast<std::int64_t>(want) || index(cc[1]) != static_cast<std::int64_t>(want + 1))
            ENVMOTION_THROW(parse_error, name + ": metadata field 'extra.contact_channels': expected [" + std::to_string(want) + ", " +
                                             std::to_string(want + 1) + "] (left, right foot, after the root height), found " + cc.dump());
        m->has_contacts = true;
        m->contact_channels = {want, want + 1};
    }
    const std::size_t extra_out = m->has_contacts ? 2 : 0;
    if (joints.size() * v + 1 + extra_out != out)
        ENVMOTION_THROW(dimension_error, name + ": the network has " + std::to_string(out) + " outputs, expected " +
                                             std::to_string(joints.size()) + " joints x " + std::to_string(v) + " values + root height" +
                                             (m->has_contacts ? " + 2 contacts" : "") + " = " + std::to_string(joints.size() * v + 1 + extra_out));
    skeleton::SkeletonBuilder<float> b;
    for (std::size_t j = 0; j < joints.size(); ++j) {
        const auto& p = parents[j];
        const auto& o = offsets[j];
        if (!p.is_number_integer() || p.get<long>() >= static_cast<long>(j) || (j > 0 && p.get<long>() < 0) || (j == 0 && p.get<long>() != -1))
            ENVMOTION_THROW(parse_error, name + ": metadata field 'extra.target_parents[" + std::to_string(j) +
                                             "]': expected the index of an earlier joint (-1 for the root), found " + p.dump());
        if (!o.is_array() || o.size() != 3 || !o[0].is_number() || !o[1].is_number() || !o[2].is_number())
            ENVMOTION_THROW(parse_error, name + ": metadata field 'extra.target_offsets[" + std::to_string(j) + "]': expected 3 numbers, found " + o.dump());
        const math::Vec3<float> off(o[0].get<float>(), o[1].get<float>(), o[2].get<float>());
        b.add_joint(joints[j], j == 0 ? std::nullopt : std::optional<std::size_t>(static_cast<std::size_t>(p.get<long>())), off,
                    skeleton::SkeletonBuilder<float>::bvh_default_channels(j == 0));
    }
    std::vector<std::size_t> order;
    auto skel = b.build(&order);
    for (std::size_t j = 0; j < order.size(); ++j)
        if (order[j] != j)
            ENVMOTION_THROW(parse_error, name + ": metadata 'output_joints' are not in depth-first order (joint '" + joints[j] + "')");
    m->skeleton = std::make_shared<const skeleton::Skeleton<float>>(std::move(skel));
    const auto head = m->skeleton->find("Head");
    if (!head) ENVMOTION_THROW(parse_error, name + ": the output skeleton has no joint 'Head'");
    m->head_joint = *head;
    for (const char* f : {"LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"})
        if (auto j = m->skeleton->find(f)) m->foot_joints.push_back(*j);
    const std::size_t root_channel = joints.size() * v;
    m->root_height_channel = x.contains("root_height_channel") && x["root_height_channel"].is_number_integer()
                                 ? x["root_height_channel"].get<std::size_t>()
                                 : root_channel;
    if (m->root_height_channel != root_channel)
        ENVMOTION_THROW(parse_error, name + ": metadata field 'extra.root_height_channel': expected " + std::to_string(root_channel) +
                                         (m->has_contacts ? " (after the rotations, before the contacts)" : " (the last output)"));
    if (x.contains("fps") && x["fps"].is_number()) m->fps = x["fps"].get<double>();
    if (x.contains("smoothing")) m->smoothing = detail::smoothing_from_json(x["smoothing"], name);
    if (x.contains("foot_lock")) m->foot_lock = detail::foot_lock_from_json(x["foot_lock"], name);
    if (x.contains("training") && x["training"].is_object()) {
        const auto& t = x["training"];
        if (t.contains("dataset")) {
            m->training_dataset = t["dataset"];
        } else if (t.contains("members") && t["members"].is_array() && !t["members"].empty()) {
            const auto& first = t["members"][0];
            if (first.is_object() && first.contains("training") && first["training"].is_object() && first["training"].contains("dataset"))
                m->training_dataset = first["training"]["dataset"];
        }
    }
    // Normalisation (empty = identity).
    auto norm = [&](const std::vector<float>& src, std::size_t n, float identity, const char* field) {
        if (src.empty()) return std::vector<float>(n, identity);
        if (src.size() != n)
            ENVMOTION_THROW(dimension_error, name + ": metadata field 'normalisation." + std::string(field) + "': expected " + std::to_string(n) +
                                                 " values, found " + std::to_string(src.size()));
        return src;
    };
    m->input_mean = norm(md.input_mean, in, 0.0f, "input_mean");
    m->input_inv_std = norm(md.input_std, in, 1.0f, "input_std");
    for (std::size_t k = 0; k < in; ++k) {
        if (!(m->input_inv_std[k] > 0.0f) || !std::isfinite(m->input_inv_std[k]))
            ENVMOTION_THROW(parse_error, name + ": metadata field 'normalisation.input_std[" + std::to_string(k) + "]': expected > 0");
        m->input_inv_std[k] = 1.0f / m->input_inv_std[k];
    }
    m->output_mean = norm(md.output_mean, out, 0.0f, "output_mean");
    m->output_std = norm(md.output_std, out, 1.0f, "output_std");
    // Inputs: 17 rotations, then (optionally) the 50 sensor cells, then (optionally) the locomotion inputs.
    if (x.contains("locomotion_inputs")) {
        const auto& li = x["locomotion_inputs"];
        if (!li.is_array() || li.empty())
            ENVMOTION_THROW(parse_error, name + ": metadata field 'extra.locomotion_inputs': expected a non-empty array of feature names, found " + li.dump());
        for (std::size_t i = 0; i < li.size(); ++i) {
            const auto f = li[i].is_string() ? parse_locomotion_feature(li[i].get<std::string>()) : std::nullopt;
            if (!f) {
                std::string known;
                for (auto n : locomotion_feature_names) known += (known.empty() ? "" : ", ") + std::string(n);
                ENVMOTION_THROW(parse_error, name + ": metadata field 'extra.locomotion_inputs[" + std::to_string(i) + "]': expected one of " + known +
                                                 ", found " + li[i].dump());
            }
            if (std::find(m->locomotion_features.begin(), m->locomotion_features.end(), *f) != m->locomotion_features.end())
                ENVMOTION_THROW(parse_error, name + ": metadata field 'extra.locomotion_inputs[" + std::to_string(i) + "]': " + li[i].dump() + " is listed twice");
            m->locomotion_features.push_back(*f);
            m->locomotion_inputs.push_back(li[i].get<std::string>());
            m->uses_ceiling_behind = m->uses_ceiling_behind || locomotion_group(*f) == LocomotionGroup::ceiling_behind;
            m->uses_ceiling_drop = m->uses_ceiling_drop || locomotion_group(*f) == LocomotionGroup::ceiling_drop;
        }
        if (m->locomotion_features.size() > in)
            ENVMOTION_THROW(dimension_error, name + ": metadata field 'extra.locomotion_inputs': " + std::to_string(m->locomotion_features.size()) +
                                                 " features, but the network takes only " + std::to_string(in) + " inputs");
    }
    const std::size_t pose_dim = upper_joint_count * v;
    const std::size_t n_loco = m->locomotion_features.size();
    m->locomotion_offset = in - n_loco;
    if (in - n_loco == pose_dim + Sensor::cell_count) {
        m->with_sensor = true;
        if (!md.sensor.is_object() || md.sensor.empty())
            ENVMOTION_THROW(parse_error, name + ": the model takes sensor inputs but its metadata field 'sensor' is empty");
        m->sensor_layout = detail::sensor_layout_from_json(md.sensor, name);
        if (md.sensor.contains("mode") && md.sensor["mode"] == "graded") m->sensor_mode = sensor::ValueMode::graded;
    } else if (in - n_loco != pose_dim) {
        const std::string loco = n_loco ? " + " + std::to_string(n_loco) + " locomotion inputs" : "";
        ENVMOTION_THROW(dimension_error, name + ": the network takes " + std::to_string(in) + " inputs, expected " + std::to_string(pose_dim + n_loco) +
                                             " (17 rotations" + loco + ") or " + std::to_string(pose_dim + Sensor::cell_count + n_loco) +
                                             " (+ 50 sensor cells" + loco + ")");
    }
    // Standing head height (posture label).
    if (x.contains("standing_head_top") && x["standing_head_top"].is_number() && x["standing_head_top"].get<double>() > 0.5) {
        m->standing_head_height = static_cast<float>(x["standing_head_top"].get<double>()) - head_top_offset;
    } else {
        std::vector<math::Transform<float>> w(m->skeleton->size());
        std::vector<math::Quat<float>> r(m->skeleton->size(), math::Quat<float>::Identity());
        std::vector<math::Vec3<float>> t(m->skeleton->size());
        for (std::size_t j = 0; j < t.size(); ++j) t[j] = m->skeleton->offset(j);
        skeleton::forward_kinematics(*m->skeleton, std::span<const math::Quat<float>>(r), std::span<const math::Vec3<float>>(t), std::span(w));
        float low = std::numeric_limits<float>::infinity();
        for (auto f : m->foot_joints) low = std::min(low, w[f].translation.y());
        m->standing_head_height = w[m->head_joint].translation.y() - (std::isfinite(low) ? low : 0.0f);
    }
    m->standing_head_top = x.contains("standing_head_top") && x["standing_head_top"].is_number() && x["standing_head_top"].get<double>() > 0.5
                               ? static_cast<float>(x["standing_head_top"].get<double>())
                               : m->standing_head_height + head_top_offset;
    return m;
}

}  // namespace envmotion::runtime

#endif
