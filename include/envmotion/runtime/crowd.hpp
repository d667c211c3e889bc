// runtime::Crowd: N avatars on one model stepped together through the batched network kernels.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_CROWD_HPP
#define ENVMOTION_RUNTIME_CROWD_HPP

#include <envmotion/config.hpp>
#include <envmotion/detail/worker_pool.hpp>
#include <envmotion/error.hpp>
#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/runtime/network.hpp>

#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace envmotion::runtime {

struct CrowdOptions {
    /// Every avatar's options to start with (Crowd::set_options changes one avatar's);
    /// network_threads is ignored (the crowd's threads are `threads`).
    DriverOptions driver{};
    /// Threads one step runs on: the caller's and threads - 1 owned ones, each stepping a
    /// contiguous range of avatars (its pre-network stages, one batched network pass over its
    /// avatars, its post-network stages). 1 = the caller's thread only.
    std::size_t threads = 1;
};

/// N avatars driven by one shared model, stepped together: per frame, every avatar's sensor,
/// inputs and normalisation, then ONE batched network pass (nn::Sequential::step_batch: the
/// weights are read once for all avatars instead of once per avatar), then every avatar's
/// decoding and post-network stages (smoothing, forward kinematics, ground contact, foot lock,
/// clearance). Each avatar has its own input, root motion, scene, options and state, and its
/// pose equals that of its own AvatarDriver with the same options and inputs bit for bit.
///
/// Construction allocates (and starts the threads); step() is noexcept and allocates nothing.
/// set_scene() may be called from any thread, also while another thread steps the crowd; every
/// other member is for the stepping thread (or between steps).
class Crowd {
public:
    Crowd(std::shared_ptr<const DriverModel> model, std::size_t avatars, CrowdOptions options = {}) : model_(std::move(model)) {
        if (!model_ || !model_->network || !model_->skeleton) ENVMOTION_THROW(invalid_argument, "Crowd: model is incomplete");
        if (avatars == 0) ENVMOTION_THROW(invalid_argument, "Crowd: expected at least 1 avatar, found 0");
        if (options.threads == 0) ENVMOTION_THROW(invalid_argument, "Crowd: threads must be at least 1, found 0");
        DriverOptions d = options.driver;
        d.network_threads = 1;
        avatars_.reserve(avatars);
        for (std::size_t i = 0; i < avatars; ++i) avatars_.push_back(std::unique_ptr<AvatarDriver>(new AvatarDriver(model_, d, false)));
        batch_ = model_->network->make_batch(avatars);
        x_.resize(avatars, nullptr);
        for (std::size_t i = 0; i < avatars; ++i) x_[i] = avatars_[i]->x_.data();  // x_ is never resized after construction
        const std::size_t parts = options.threads < avatars ? options.threads : avatars;
        for (std::size_t p = 0; p < parts; ++p) ranges_.push_back(envmotion::detail::split_range(avatars, parts, p));
        job_ = [this](std::size_t p) { part(p); };
        pool_ = std::make_unique<envmotion::detail::WorkerPool>(parts);
    }
    Crowd(const Crowd&) = delete;
    Crowd& operator=(const Crowd&) = delete;

    std::size_t size() const noexcept { return avatars_.size(); }
    /// Threads a step runs on (at most one per avatar).
    std::size_t threads() const noexcept { return pool_->size(); }
    const DriverModel& model() const noexcept { return *model_; }
    const std::shared_ptr<const DriverModel>& model_ptr() const noexcept { return model_; }

    /// One frame of every avatar: in[i] and root[i] are avatar i's upper body and root motion
    /// (both spans hold size() entries). noexcept, no allocation.
    void step(std::span<const UpperBodyFrame> in, std::span<const RootMotion> root) noexcept {
        ENVMOTION_ASSERT(in.size() == size() && root.size() == size(), "Crowd::step: expected one input and one root per avatar");
        in_ = in.data();
        root_ = root.data();
        pool_->run(job_);  // allocation-free: job_ is built once
    }

    /// Avatar i (pose, output, network input, options, scene, Kinect adapter), read-only.
    const AvatarDriver& avatar(std::size_t i) const noexcept { return *avatars_[i]; }
    /// Avatar i's pose of the last step (valid until the next step).
    const FullBodyPose& pose(std::size_t i) const noexcept { return avatars_[i]->pose(); }

    /// Avatar i's scene (null = empty). Any thread, also during step(): avatar i's next step
    /// starts with it. noexcept, no allocation.
    void set_scene(std::size_t i, std::shared_ptr<const SceneIndex> scene) noexcept { avatars_[i]->set_scene(std::move(scene)); }
    /// One scene for every avatar (shared). Any thread, as set_scene(i, ...).
    void set_scene(const std::shared_ptr<const SceneIndex>& scene) noexcept {
        for (auto& a : avatars_) a->set_scene(scene);
    }
    /// Avatar i's options (as AvatarDriver::set_options). Between steps.
    void set_options(std::size_t i, const DriverOptions& o) noexcept { avatars_[i]->set_options(o); }
    /// Forces avatar i's sensor cells (as AvatarDriver::force_sensor). Between steps.
    void force_sensor(std::size_t i, std::optional<float> value) noexcept { avatars_[i]->force_sensor(value); }
    /// Starts a new sequence for avatar i (network state, held values, frame counter). Between steps.
    void reset(std::size_t i) noexcept {
        avatars_[i]->reset();
        batch_->reset(i);
    }
    /// reset(i) for every avatar.
    void reset() noexcept {
        for (std::size_t i = 0; i < size(); ++i) reset(i);
    }

private:
    void part(std::size_t p) noexcept {
        const auto [b0, b1] = ranges_[p];
        for (std::size_t i = b0; i < b1; ++i) avatars_[i]->prepare(in_[i], root_[i]);
        batch_->step(b0, b1 - b0, x_.data() + b0);
        for (std::size_t i = b0; i < b1; ++i)
            if (avatars_[i]->finish(batch_->output(i))) batch_->reset(i);
    }

    std::shared_ptr<const DriverModel> model_;
    std::vector<std::unique_ptr<AvatarDriver>> avatars_;
    std::unique_ptr<NetworkBatch> batch_;
    std::vector<const float*> x_;
    std::vector<std::pair<std::size_t, std::size_t>> ranges_;
    const UpperBodyFrame* in_ = nullptr;
    const RootMotion* root_ = nullptr;
    std::function<void(std::size_t)> job_;
    std::unique_ptr<envmotion::detail::WorkerPool> pool_;  // last: its threads stop first
};

}  // namespace envmotion::runtime

#endif
