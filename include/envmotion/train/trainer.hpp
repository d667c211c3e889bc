// train::Trainer: epochs of truncated BPTT over a dataset's takes, dev loss, early stopping, checkpoints, model file.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TRAIN_TRAINER_HPP
#define ENVMOTION_TRAIN_TRAINER_HPP

#include <envmotion/detail/gcc12_avx512_guard.hpp>
ENVMOTION_GCC12_AVX512_GUARD_BEGIN
#include <Eigen/Core>  // first, inside the guard (see detail/gcc12_avx512_guard.hpp)
ENVMOTION_GCC12_AVX512_GUARD_END
#include <envmotion/dataset/dataset.hpp>
#include <envmotion/error.hpp>
#include <envmotion/io/weights.hpp>
#include <envmotion/math/encoding.hpp>
#include <envmotion/nn/params.hpp>
#include <envmotion/train/adam.hpp>
#include <envmotion/train/detail/worker_pool.hpp>
#include <envmotion/train/loss.hpp>
#include <envmotion/train/lstm_dense_net.hpp>
#include <envmotion/train/reports.hpp>
#include <envmotion/train/tbptt.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace envmotion::train {

/// How an epoch's sequences are laid on the streams. `even` (default): end to end over all
/// streams in the shuffled order, a sequence that reaches a stream's end continuing (from zero
/// state) on the next, so every stream but the last holds ceil(train frames / batch) frames and
/// the padding after the last window is under one window per stream (97-99 % of the computed frames are
/// data on the shared CMU build, batch 16-128). `least_loaded`: each sequence whole to the
/// least-loaded stream (the plan before stop 31: the streams end unevenly and 21-27 % of the
/// computed frames are padding there; the shipped models were trained with it).
enum class Packing { even, least_loaded };

inline std::string_view to_string(Packing p) noexcept { return p == Packing::even ? "even" : "least-loaded"; }

inline std::optional<Packing> parse_packing(std::string_view s) noexcept {
    if (s == "even") return Packing::even;
    if (s == "least-loaded") return Packing::least_loaded;
    return std::nullopt;
}

namespace detail {

/// A uniform in (0, 1) from a 64-bit hash of (seed, update, a stream of draws, index): the
/// regularisers' draws depend on nothing else (not on threads, order or earlier draws).
inline double hashed_uniform(std::uint64_t seed, std::uint64_t update, std::uint64_t stream, std::uint64_t index) noexcept {
    nn::detail::SplitMix64 h{seed * 0x9E3779B97F4A7C15ull ^ (update + 1) * 0xD1B54A32D192ED03ull ^ (stream + 1) * 0x8CB92BA72F3D8DD7ull ^
                             index * 0xA24BAED4963EE407ull};
    return (static_cast<double>(h.next() >> 11) + 0.5) * 0x1.0p-53;
}

/// Adds sigma * N(0, 1) to rows [0, pose) of every column j of X whose mask is non-zero
/// (Box-Muller, two normals per pair of hashed draws of (seed, update, j, row)).
template <class Matrix, class Vector>
void add_pose_noise(Matrix& X, const Vector& mask, std::size_t pose, double sigma, std::uint64_t seed, std::uint64_t update) noexcept {
    constexpr double two_pi = 6.283185307179586;
    using Scalar = typename Matrix::Scalar;
    const auto P = static_cast<Eigen::Index>(std::min<std::size_t>(pose, static_cast<std::size_t>(X.rows())));
    for (Eigen::Index j = 0; j < X.cols(); ++j) {
        if (mask[j] == 0) continue;
        for (Eigen::Index k = 0; k < P; k += 2) {
            const auto i = static_cast<std::uint64_t>(j * P + k);
            const double r = sigma * std::sqrt(-2.0 * std::log(hashed_uniform(seed, update, 0, i)));
            const double a = two_pi * hashed_uniform(seed, update, 1, i);
            X(k, j) += static_cast<Scalar>(r * std::cos(a));
            if (k + 1 < P) X(k + 1, j) += static_cast<Scalar>(r * std::sin(a));
        }
    }
}

/// Inverted dropout mask: each entry 0 with probability p, else 1 / (1 - p) (hashed draws of
/// (seed, update, position)).
template <class Matrix>
void fill_dropout_mask(Matrix& D, double p, std::uint64_t seed, std::uint64_t update) noexcept {
    using Scalar = typename Matrix::Scalar;
    const auto keep = static_cast<Scalar>(1.0 / (1.0 - p));
    for (Eigen::Index j = 0; j < D.cols(); ++j)
        for (Eigen::Index k = 0; k < D.rows(); ++k)
            D(k, j) = hashed_uniform(seed, update, 2, static_cast<std::uint64_t>(j * D.rows() + k)) < p ? Scalar(0) : keep;
}

}  // namespace detail

/// Everything a training run is configured by (the CLI's options map onto these).
struct TrainOptions {
    std::size_t hidden = 256;   ///< LSTM units
    std::size_t epochs = 10;    ///< total epochs (a resumed run continues up to this)
    std::size_t window = 30;    ///< truncated-BPTT window (frames per update and stream)
    std::size_t batch = 32;     ///< parallel streams per update
    std::size_t threads = 2;    ///< worker threads (1 = the calling thread only)
    std::uint64_t seed = 1;     ///< initial weights and every shuffle
    LrOptions lr;
    AdamOptions adam;
    double clip_norm = 1.0;     ///< gradient-norm clipping threshold (0 = off)
    LossOptions loss;
    /// Early stopping: stop after this many epochs without a dev-loss improvement of at least
    /// min_delta (relative); 0 = never stop early.
    std::size_t patience = 0;
    double min_delta = 0.0;
    /// The exported model holds the parameters of the best dev epoch (else the last epoch's).
    bool keep_best = true;
    /// Takes are cut into sequences of at most this many windows (each starts from zero state);
    /// 0 = automatic (about train frames / (2 * batch), so the streams stay balanced).
    std::size_t sequence_windows = 0;
    /// How the sequences are laid on the streams (see Packing).
    Packing packing = Packing::even;
    /// Stop after this many updates in total (0 = no cap; tests and benchmarks).
    std::size_t max_steps = 0;
    nn::RandomInit init = nn::RandomInit::pytorch_default;
    /// Regularisers (training updates only; the dev loss and the exported model see neither).
    /// pose_noise: standard deviation, in normalised units (input_std), of Gaussian noise added
    /// to each upper-body pose input (the first input::upper_body_value_count channels, not the
    /// sensor cells or locomotion inputs) of every train frame, drawn afresh for every update.
    /// dropout: probability that an LSTM unit's output is dropped before the dense layer, per
    /// unit and frame of every update (kept ones scaled by 1 / (1 - p); the carried state is not
    /// masked). 0 = off for both. Both draws are a function of seed, update and position only.
    double pose_noise = 0.0;
    double dropout = 0.0;
};

/// Trains an LSTM + Dense on a dataset::Dataset: inputs and targets are normalised with the
/// dataset's train-split statistics; each epoch shuffles the train takes (seeded by seed and
/// epoch), cuts them into sequences, lays the sequences end to end on `batch` streams and runs
/// truncated BPTT over windows of `window` frames (state carried within a sequence, zeroed at
/// its start), one Adam update per window after gradient-norm clipping. The dev takes are run
/// whole (stateful, forward only) after each epoch. Deterministic for a seed and thread count.
/// The trainer keeps a reference to the dataset, which must outlive it. Offline code: it
/// allocates, and errors (bad options, a diverging loss, bad checkpoints) go through ENVMOTION_THROW.
class Trainer {
public:
    Trainer(const dataset::Dataset& ds, TrainOptions o) : ds_(ds), o_(std::move(o)) {
        validate();
        In_ = ds_.input_dim;
        Out_ = ds_.target_dim;
        pool_ = std::make_unique<detail::WorkerPool>(std::min(o_.threads, o_.hidden));
        net_ = std::make_unique<LstmDenseNet<float>>(nn::random_lstm_dense(In_, o_.hidden, Out_, o_.seed, o_.init), pool_->size());
        grads_.assign(net_->size(), 0.0f);
        adam_ = Adam<float>(net_->size(), o_.adam);
        best_ = net_->values();
        engine_ = std::make_unique<TbpttEngine<float>>(net_->layout(), o_.batch, o_.window, *pool_);
        if (o_.dropout > 0.0) engine_->set_dropout(true);
        const auto w = channel_weights(ds_.target_joints, math::values_per_joint(ds_.encoding), Out_, ds_.target_std, o_.loss,
                                       ds_.contact_targets.size());
        for (std::size_t k = 0; k < Out_; ++k) engine_->channel_weights()[static_cast<Eigen::Index>(k)] = static_cast<float>(w[k]);
        weights_ = w;
        const auto u = velocity_channel_weights(w, o_.loss, ds_.contact_targets.size());
        engine_->set_velocity_weights(Eigen::Map<const Eigen::VectorXd>(u.data(), static_cast<Eigen::Index>(u.size())).cast<float>());
        if (position_term_requested()) {
            position_ = std::make_unique<PositionTerm>(ds_.target_joints, ds_.target_parents, ds_.target_offsets, ds_.target_mean, ds_.target_std,
                                     o_.loss.position_weight,
                                     o_.loss.position_joints.empty() ? default_position_joints() : o_.loss.position_joints,
                                     o_.loss.position_velocity_weight);
            engine_->set_position_term(position_.get());
        }
        // Normalised copies of the data (network units).
        xn_.resize(ds_.inputs.size());
        tn_.resize(ds_.targets.size());
        for (std::size_t r = 0; r < ds_.frames(); ++r) {
            for (std::size_t k = 0; k < In_; ++k)
                xn_[r * In_ + k] = (ds_.inputs[r * In_ + k] - ds_.input_mean[k]) / ds_.input_std[k];
            for (std::size_t k = 0; k < Out_; ++k)
                tn_[r * Out_ + k] = (ds_.targets[r * Out_ + k] - ds_.target_mean[k]) / ds_.target_std[k];
        }
        for (std::size_t i = 0; i < ds_.takes.size(); ++i) (ds_.takes[i].split == "dev" ? dev_takes_ : train_takes_).push_back(i);
        if (train_takes_.empty()) ENVMOTION_THROW(invalid_argument, "train::Trainer: the dataset has no takes in the train split");
        for (auto i : train_takes_) train_frames_ += ds_.takes[i].frames;
    }

    /// Called after every update / every epoch (e.g. a ProgressDisplay).
    std::function<void(const StepReport&)> on_step;
    std::function<void(const EpochReport&)> on_epoch;
    /// Called after every epoch's report; e.g. to write a checkpoint.
    std::function<void(const Trainer&)> after_epoch;

    const TrainOptions& options() const noexcept { return o_; }
    const dataset::Dataset& data() const noexcept { return ds_; }
    std::size_t threads() const noexcept { return pool_->size(); }
    const std::vector<EpochReport>& history() const noexcept { return history_; }
    std::size_t epochs_done() const noexcept { return epochs_done_; }
    std::size_t steps_done() const noexcept { return step_; }
    bool stopped_early() const noexcept { return stopped_; }
    double best_dev_loss() const noexcept { return best_dev_; }
    std::size_t train_frames() const noexcept { return train_frames_; }
    /// Per-output-channel loss weights (see LossOptions).
    const std::vector<double>& channel_loss_weights() const noexcept { return weights_; }

    /// Parameters now (PyTorch layout).
    nn::LstmDenseParams params() const { return net_->params(); }
    /// Whether best_params (and so model_file) holds the best dev epoch's parameters: keep_best, a
    /// dev split and at least one epoch; otherwise they are the current (last epoch's) ones.
    bool exports_best_epoch() const noexcept { return o_.keep_best && !dev_takes_.empty() && !history_.empty(); }
    /// Parameters of the best dev epoch (the current ones without a dev split or keep_best).
    nn::LstmDenseParams best_params() const {
        if (!exports_best_epoch()) return params();
        LstmDenseNet<float> tmp(*net_);
        tmp.values() = best_;
        return tmp.params();
    }
    /// Replaces the parameters (e.g. to start from given weights); Adam state is kept.
    void set_params(const nn::LstmDenseParams& p) {
        net_->set_params(p);
        best_ = net_->values();
    }

    /// Runs epochs until options().epochs are done, max_steps is reached or early stopping
    /// triggers. Can be called again after raising the epoch count.
    void train() {
        stopped_ = false;
        const auto run_start = std::chrono::steady_clock::now();
        std::size_t frames_run = 0;
        while (epochs_done_ < o_.epochs && !(o_.max_steps && step_ >= o_.max_steps)) {
            const std::size_t epoch = epochs_done_;
            const auto plan = plan_epoch(epoch);
            const auto t0 = std::chrono::steady_clock::now();
            LossSum epoch_loss;
            std::size_t frames = 0, steps = 0;
            double lr = 0.0;
            Cursor cur(plan.streams.size());
            engine_->reset_state();
            for (std::size_t s = 0; s < plan.steps; ++s) {
                if (o_.max_steps && step_ >= o_.max_steps) break;
                const std::size_t f = fill(*engine_, plan.streams, cur, xn_, tn_);
                regularise(*engine_, step_);
                const double progress = (static_cast<double>(epoch) + static_cast<double>(s) / static_cast<double>(plan.steps)) /
                                        static_cast<double>(o_.epochs);
                lr = learning_rate(o_.lr, step_, epoch, progress);
                const LossSum ls = engine_->run(net_->data(), grads_.data());
                const double gn = clip_grad_norm(grads_.data(), grads_.size(), o_.clip_norm, pool_.get());
                if (!std::isfinite(ls.sum) || !std::isfinite(gn))
                    ENVMOTION_THROW(invalid_argument, "train::Trainer: the loss became " + std::to_string(ls.value()) + " at step " +
                                                          std::to_string(step_ + 1) + " (epoch " + std::to_string(epoch + 1) +
                                                          "); lower the learning rate (now " + std::to_string(lr) + ") or clip norm");
                adam_.step(net_->data(), grads_.data(), lr, pool_.get());
                ++step_;
                ++steps;
                frames += f;
                frames_run += f;
                epoch_loss.sum += ls.sum;
                epoch_loss.weight += ls.weight;
                if (on_step) {
                    StepReport r;
                    r.epoch = epoch;
                    r.epochs = o_.epochs;
                    r.step = step_;
                    r.step_in_epoch = s + 1;
                    r.steps_in_epoch = plan.steps;
                    r.loss = ls.value();
                    r.epoch_loss = epoch_loss.value();
                    r.dev_loss = history_.empty() ? std::numeric_limits<double>::quiet_NaN() : history_.back().dev_loss;
                    r.lr = lr;
                    r.grad_norm = gn;
                    const double el = seconds_since(t0), total = seconds_since(run_start);
                    r.frames_per_second = el > 0 ? static_cast<double>(frames) / el : 0.0;
                    const double per_frame = frames_run > 0 ? total / static_cast<double>(frames_run) : 0.0;
                    const double left = static_cast<double>(plan.frames - std::min(plan.frames, frames)) +
                                        static_cast<double>(o_.epochs - epoch - 1) * static_cast<double>(train_frames_);
                    r.eta_seconds = per_frame * left;
                    on_step(r);
                }
            }
            EpochReport er;
            er.epoch = epoch;
            er.train_loss = epoch_loss.value();
            er.lr = lr;
            er.frames = frames;
            er.steps = steps;
            if (!dev_takes_.empty()) {
                er.dev_loss = dev_loss();
                if (!(best_dev_ < std::numeric_limits<double>::infinity()) || er.dev_loss < best_dev_ * (1.0 - o_.min_delta)) {
                    best_dev_ = er.dev_loss;
                    best_epoch_ = epoch;
                    since_best_ = 0;
                    best_ = net_->values();
                    er.best = true;
                } else {
                    ++since_best_;
                }
            }
            er.seconds = seconds_since(t0);
            history_.push_back(er);
            ++epochs_done_;
            if (on_epoch) on_epoch(er);
            if (o_.patience > 0 && since_best_ >= o_.patience) stopped_ = true;
            if (after_epoch) after_epoch(*this);
            if (stopped_) break;
        }
    }

    /// Loss of the current parameters on the dev takes (each run whole from zero state), in
    /// the training loss's units; NaN without dev takes.
    double dev_loss() { return evaluate(dev_takes_).value(); }
    /// The same over the train takes (whole, stateful).
    double train_set_loss() { return evaluate(train_takes_).value(); }

    /// Mean over the given takes' frames of the raw-unit squared error per output channel
    /// (de-normalised), for reports: value k is mean (y_k - t_k)^2 in the target's units.
    std::vector<double> channel_mse(bool dev = true) {
        std::vector<double> acc;
        evaluate(dev ? dev_takes_ : train_takes_, &acc);
        return acc;
    }

    // ---- checkpoints ---------------------------------------------------------------------

    /// Writes everything needed to continue: parameters, Adam moments and step, best-dev
    /// parameters, history, counters (a small JSON header + float arrays in PyTorch order).
    void save_checkpoint(const std::filesystem::path& path) const {
        nlohmann::ordered_json h;
        h["format"] = "envmotion-train-checkpoint";
        h["version"] = 1;
        h["input"] = In_;
        h["hidden"] = o_.hidden;
        h["output"] = Out_;
        h["seed"] = o_.seed;
        h["epochs_done"] = epochs_done_;
        h["steps_done"] = step_;
        h["adam_steps"] = adam_.steps();
        h["best_dev"] = std::isfinite(best_dev_) ? nlohmann::ordered_json(best_dev_) : nlohmann::ordered_json(nullptr);
        h["best_epoch"] = best_epoch_;
        h["since_best"] = since_best_;
        h["dataset_frames"] = ds_.frames();
        h["history"] = history_json();
        const std::string header = h.dump();
        const std::size_t P = net_->size();
        std::vector<float> blob(4 * P);
        const auto& L = net_->layout();
        L.to_torch(net_->data(), blob.data());
        L.to_torch(adam_.first_moment().data(), blob.data() + P);
        L.to_torch(adam_.second_moment().data(), blob.data() + 2 * P);
        L.to_torch(best_.data(), blob.data() + 3 * P);
        const auto tmp = path.string() + ".tmp";
        {
            std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
            if (!f) ENVMOTION_THROW(io_error, "cannot open '" + tmp + "' for writing");
            const std::uint64_t hl = header.size(), n = blob.size();
            f.write(checkpoint_magic, 8);
            f.write(reinterpret_cast<const char*>(&hl), 8);
            f.write(header.data(), static_cast<std::streamsize>(hl));
            f.write(reinterpret_cast<const char*>(&n), 8);
            f.write(reinterpret_cast<const char*>(blob.data()), static_cast<std::streamsize>(n * sizeof(float)));
            if (!f) ENVMOTION_THROW(io_error, "error writing '" + tmp + "'");
        }
        std::filesystem::rename(tmp, path);
    }

    /// Restores a checkpoint written by save_checkpoint for the same shape and dataset size;
    /// train() then continues with the next epoch (same results as an uninterrupted run with
    /// the same options and thread count). Errors name the file and the field.
    void load_checkpoint(const std::filesystem::path& path) {
        std::ifstream f(path, std::ios::binary);
        if (!f) ENVMOTION_THROW(io_error, "cannot open checkpoint '" + path.string() + "' for reading");
        const std::string name = path.string();
        char magic[8] = {};
        std::uint64_t hl = 0, n = 0;
        f.read(magic, 8);
        if (!f || std::memcmp(magic, checkpoint_magic, 8) != 0)
            ENVMOTION_THROW(parse_error, name + ": not a training checkpoint (magic at offset 0 should be 'EMTRAIN1')");
        f.read(reinterpret_cast<char*>(&hl), 8);
        if (!f || hl > (std::uint64_t(1) << 30)) ENVMOTION_THROW(parse_error, name + ": bad header length at offset 8");
        std::string header(static_cast<std::size_t>(hl), '\0');
        f.read(header.data(), static_cast<std::streamsize>(hl));
        if (!f) ENVMOTION_THROW(parse_error, name + ": truncated in the JSON header (offset 16, " + std::to_string(hl) + " bytes)");
        const auto h = nlohmann::json::parse(header, nullptr, false);
        if (h.is_discarded() || !h.is_object() || !h.contains("format") || h["format"] != "envmotion-train-checkpoint")
            ENVMOTION_THROW(parse_error, name + ": the header at offset 16 is not an envmotion-train-checkpoint JSON object");
        auto size_field = [&](const char* key) -> std::size_t {
            if (!h.contains(key) || !h[key].is_number_unsigned())
                ENVMOTION_THROW(parse_error, name + ": header field '" + key + "': expected a non-negative integer");
            return h[key].get<std::size_t>();
        };
        if (size_field("input") != In_ || size_field("hidden") != o_.hidden || size_field("output") != Out_)
            ENVMOTION_THROW(dimension_error, name + ": the checkpoint is of shape [in=" + std::to_string(size_field("input")) +
                                                 ", hidden=" + std::to_string(size_field("hidden")) + ", out=" +
                                                 std::to_string(size_field("output")) + "], this run is [in=" + std::to_string(In_) +
                                                 ", hidden=" + std::to_string(o_.hidden) + ", out=" + std::to_string(Out_) + "]");
        if (size_field("dataset_frames") != ds_.frames())
            ENVMOTION_THROW(invalid_argument, name + ": the checkpoint was trained on a dataset of " +
                                                  std::to_string(size_field("dataset_frames")) + " frames, this one has " +
                                                  std::to_string(ds_.frames()));
        const std::size_t P = net_->size();
        f.read(reinterpret_cast<char*>(&n), 8);
        if (!f || n != 4 * P)
            ENVMOTION_THROW(parse_error, name + ": expected " + std::to_string(4 * P) + " float values after the header, found " +
                                             std::to_string(n));
        std::vector<float> blob(4 * P);
        f.read(reinterpret_cast<char*>(blob.data()), static_cast<std::streamsize>(blob.size() * sizeof(float)));
        if (!f) ENVMOTION_THROW(parse_error, name + ": truncated in the parameter arrays");
        const auto& L = net_->layout();
        L.from_torch(blob.data(), net_->data());
        L.from_torch(blob.data() + P, adam_.first_moment().data());
        L.from_torch(blob.data() + 2 * P, adam_.second_moment().data());
        L.from_torch(blob.data() + 3 * P, best_.data());
        adam_.set_steps(h.value("adam_steps", std::uint64_t(0)));
        epochs_done_ = size_field("epochs_done");
        step_ = size_field("steps_done");
        best_epoch_ = size_field("best_epoch");
        since_best_ = size_field("since_best");
        best_dev_ = h.contains("best_dev") && h["best_dev"].is_number() ? h["best_dev"].get<double>()
                                                                        : std::numeric_limits<double>::infinity();
        history_.clear();
        if (h.contains("history") && h["history"].is_array())
            for (const auto& e : h["history"]) {
                EpochReport r;
                r.epoch = e.value("epoch", std::size_t(0));
                r.train_loss = e.value("train_loss", 0.0);
                r.dev_loss = e.contains("dev_loss") && e["dev_loss"].is_number() ? e["dev_loss"].get<double>()
                                                                                 : std::numeric_limits<double>::quiet_NaN();
                r.lr = e.value("lr", 0.0);
                r.seconds = e.value("seconds", 0.0);
                r.frames = e.value("frames", std::size_t(0));
                r.steps = e.value("steps", std::size_t(0));
                r.best = e.value("best", false);
                history_.push_back(r);
            }
    }

    nlohmann::ordered_json history_json() const {
        auto a = nlohmann::ordered_json::array();
        for (const auto& e : history_) {
            nlohmann::ordered_json j;
            j["epoch"] = e.epoch;
            j["train_loss"] = e.train_loss;
            j["dev_loss"] = std::isfinite(e.dev_loss) ? nlohmann::ordered_json(e.dev_loss) : nlohmann::ordered_json(nullptr);
            j["lr"] = e.lr;
            j["seconds"] = e.seconds;
            j["frames"] = e.frames;
            j["steps"] = e.steps;
            j["best"] = e.best;
            a.push_back(j);
        }
        return a;
    }

    // ---- the model file ------------------------------------------------------------------

    /// The model file for the runtime: best parameters (rounded to bf16 first when dtype is
    /// bf16, so the self-test matches the stored weights), dims, encoding, joint names,
    /// normalisation (input: the dataset's; output: target mean / std, the network predicts
    /// normalised targets), sensor layout, and a self-test of `self_test_steps` frames.
    /// Metadata "extra" carries what io::ModelMetadata has no field for: channel names, the
    /// target skeleton (parents, offsets in metres), fps, standing head top and the training record.
    io::ModelFile model_file(io::WeightDtype dtype = io::WeightDtype::f32, std::size_t self_test_steps = 8) const {
        io::ModelFile mf;
        mf.dtype = dtype;
        mf.params = best_params();
        if (dtype == io::WeightDtype::bf16)
            for (auto* t : {&mf.params.lstm.weight_ih, &mf.params.lstm.weight_hh, &mf.params.lstm.bias_ih, &mf.params.lstm.bias_hh,
                            &mf.params.dense.weight, &mf.params.dense.bias})
                for (auto& v : *t) v = nn::to_float(nn::to_bf16(v));
        auto& m = mf.metadata;
        m.rotation_encoding = ds_.encoding;
        for (std::size_t i = 0; i + ds_.locomotion_inputs.size() < ds_.input_names.size(); ++i) {
            const auto& n = ds_.input_names[i];
            if (n.rfind("cell_", 0) == 0) continue;
            const auto cut = n.rfind("_r");
            const std::string joint = cut == std::string::npos ? n : n.substr(0, cut);
            if (m.input_joints.empty() || m.input_joints.back() != joint) m.input_joints.push_back(joint);
        }
        m.output_joints = ds_.target_joints;
        m.input_mean = ds_.input_mean;
        m.input_std = ds_.input_std;
        m.output_mean = ds_.target_mean;
        m.output_std = ds_.target_std;
        m.sensor = ds_.sensor.is_object() ? nlohmann::json::parse(ds_.sensor.dump()) : nlohmann::json::object();
        nlohmann::json x = nlohmann::json::object();
        x["producer"] = "envmotion train";
        x["with_sensor"] = ds_.with_sensor;
        x["fps"] = ds_.fps;
        x["input_channels"] = ds_.input_names;
        x["output_channels"] = ds_.target_names;
        const std::size_t root_channel = Out_ - 1 - ds_.contact_targets.size();
        x["root_height_channel"] = root_channel;
        // Optional inputs / outputs beyond the paper's (absent in paper models): the names of the
        // locomotion inputs in input order (after pose and sensor), and the [left, right] output
        // channels of the foot contacts (after the root height).
        if (!ds_.locomotion_inputs.empty()) x["locomotion_inputs"] = ds_.locomotion_inputs;
        if (ds_.contact_targets.size() == 2) x["contact_channels"] = {root_channel + 1, root_channel + 2};
        x["target_parents"] = ds_.target_parents;
        x["target_offsets"] = ds_.target_offsets;
        x["standing_head_top"] = ds_.standing_head_top;
        nlohmann::json t;
        t["seed"] = o_.seed;
        t["hidden"] = o_.hidden;
        t["epochs"] = epochs_done_;
        t["steps"] = step_;
        t["window"] = o_.window;
        t["batch"] = o_.batch;
        t["packing"] = std::string(to_string(o_.packing));
        t["lr"] = o_.lr.lr;
        t["lr_schedule"] = std::string(to_string(o_.lr.schedule));
        t["clip_norm"] = o_.clip_norm;
        t["root_height_weight"] = o_.loss.root_height_weight;
        if (!ds_.contact_targets.empty()) t["contact_weight"] = o_.loss.contact_weight;
        if (o_.loss.velocity_weight > 0.0) t["velocity_weight"] = o_.loss.velocity_weight;
        if (o_.loss.position_weight > 0.0 || o_.loss.position_velocity_weight > 0.0) {
            if (o_.loss.position_weight > 0.0) t["position_weight"] = o_.loss.position_weight;
            if (o_.loss.position_velocity_weight > 0.0) t["position_velocity_weight"] = o_.loss.position_velocity_weight;
            t["position_joints"] = o_.loss.position_joints.empty() ? default_position_joints() : o_.loss.position_joints;
        }
        if (o_.pose_noise > 0.0) t["pose_noise"] = o_.pose_noise;
        if (o_.dropout > 0.0) t["dropout"] = o_.dropout;
        if (o_.adam.weight_decay > 0.0) t["weight_decay"] = o_.adam.weight_decay;
        t["loss_units"] = o_.loss.normalised_units ? "normalised" : "encoding";
        t["best_epoch"] = best_epoch_;
        t["best_dev_loss"] = std::isfinite(best_dev_) ? nlohmann::json(best_dev_) : nlohmann::json(nullptr);
        // Which epoch's parameters the file holds (best_params): the best dev epoch's, or the last's
        // (keep_best off, `train --keep-last`, or no dev split); best_epoch alone does not say.
        const bool exports_best = exports_best_epoch();
        t["exported"] = exports_best ? "best_dev_epoch" : "last_epoch";
        if (!history_.empty()) t["exported_epoch"] = exports_best ? best_epoch_ : history_.back().epoch;
        t["stopped_early"] = stopped_;
        t["train_frames"] = train_frames_;
        // The options the training frames were built with (the dataset's build record without its
        // timing, notes and shard fields): what `envmotion eval` rebuilds a nearest neighbour from.
        if (ds_.build_info.is_object()) {
            auto b = nlohmann::json::parse(ds_.build_info.dump());
            for (const char* k : {"build_seconds", "notes", "shard"}) b.erase(k);
            t["dataset"] = std::move(b);
        }
        t["history"] = nlohmann::json::parse(history_json().dump());
        x["training"] = t;
        m.extra = x;
        mf.self_test = io::make_self_test(mf.params, self_test_steps, o_.seed);
        return mf;
    }

private:
    static constexpr char checkpoint_magic[8] = {'E', 'M', 'T', 'R', 'A', 'I', 'N', '1'};

    struct Sequence {
        std::size_t first = 0, frames = 0;
    };
    struct Plan {
        std::vector<std::vector<Sequence>> streams;
        std::size_t steps = 0, frames = 0;
    };
    struct Cursor {
        explicit Cursor(std::size_t n) : seq(n, 0), off(n, 0) {}
        std::vector<std::size_t> seq, off;
    };

    static double seconds_since(std::chrono::steady_clock::time_point t) {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
    }

    bool position_term_requested() const noexcept {
        return o_.loss.position_weight != 0.0 || o_.loss.position_velocity_weight != 0.0 || !o_.loss.position_joints.empty();
    }

    void validate() const {
        auto bad = [](const std::string& what) { ENVMOTION_THROW(invalid_argument, "train::Trainer: " + what); };
        if (o_.hidden == 0) bad("hidden must be positive");
        if (o_.window == 0) bad("window must be positive");
        if (o_.batch == 0) bad("batch must be positive");
        if (o_.threads == 0) bad("threads must be at least 1");
        if (!(o_.lr.lr > 0.0) || !std::isfinite(o_.lr.lr)) bad("learning rate must be a positive number, found " + std::to_string(o_.lr.lr));
        if (!(o_.clip_norm >= 0.0)) bad("clip norm must be >= 0");
        if (!(o_.pose_noise >= 0.0) || !std::isfinite(o_.pose_noise))
            bad("pose_noise must be a finite number >= 0, found " + std::to_string(o_.pose_noise));
        if (!(o_.dropout >= 0.0 && o_.dropout < 1.0)) bad("dropout must be in [0, 1), found " + std::to_string(o_.dropout));
        if (!(o_.adam.weight_decay >= 0.0) || !std::isfinite(o_.adam.weight_decay))
            bad("weight_decay must be a finite number >= 0, found " + std::to_string(o_.adam.weight_decay));
        if (o_.pose_noise > 0.0 && input::upper_body_value_count(ds_.encoding) > ds_.input_dim)
            bad("pose_noise needs the " + std::to_string(input::upper_body_value_count(ds_.encoding)) +
                " upper-body pose inputs, the dataset has " + std::to_string(ds_.input_dim) + " inputs");
        // The weight, the joints and the skeleton are PositionTerm's to check (constructed below).
        if (position_term_requested() && ds_.encoding != math::RotationEncoding::expmap)
            bad("position_weight needs expmap outputs, the dataset's encoding is " + std::string(math::to_string(ds_.encoding)));
        if (ds_.input_dim == 0 || ds_.target_dim == 0 || ds_.frames() == 0) bad("the dataset is empty");
        if (ds_.input_mean.size() != ds_.input_dim || ds_.input_std.size() != ds_.input_dim ||
            ds_.target_mean.size() != ds_.target_dim || ds_.target_std.size() != ds_.target_dim)
            ENVMOTION_THROW(dimension_error, "train::Trainer: the dataset's normalisation statistics do not match its dims");
        for (std::size_t k = 0; k < ds_.input_dim; ++k)
            if (!(ds_.input_std[k] > 0.0f)) bad("input_std[" + std::to_string(k) + "] must be positive");
        for (std::size_t k = 0; k < ds_.target_dim; ++k)
            if (!(ds_.target_std[k] > 0.0f)) bad("target_std[" + std::to_string(k) + "] must be positive");
    }

    /// Train takes shuffled (seed, epoch), cut into sequences with a random first cut, and laid
    /// on the streams in that order (see Packing).
    Plan plan_epoch(std::size_t epoch) const {
        nn::detail::SplitMix64 rng{o_.seed * 0x9E3779B97F4A7C15ull + 0x632BE59BD9B4E019ull * (epoch + 1)};
        std::vector<std::size_t> order = train_takes_;
        for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[static_cast<std::size_t>(rng.next() % i)]);
        std::size_t seq_len = o_.sequence_windows * o_.window;
        if (seq_len == 0) {
            const std::size_t per = (train_frames_ + 2 * o_.batch - 1) / (2 * o_.batch);
            seq_len = std::max<std::size_t>(o_.window, (per + o_.window - 1) / o_.window * o_.window);
        }
        std::vector<Sequence> seqs;
        for (auto ti : order) {
            const auto& t = ds_.takes[ti];
            std::size_t a = 0;
            if (t.frames > seq_len) {
                const std::size_t first_cut = 1 + static_cast<std::size_t>(rng.next() % seq_len);
                seqs.push_back({t.first, first_cut});
                a = first_cut;
            }
            for (; a < t.frames; a += seq_len) seqs.push_back({t.first + a, std::min(seq_len, t.frames - a)});
        }
        Plan plan;
        const std::size_t B = o_.batch;
        plan.streams.resize(B);
        if (o_.packing == Packing::even) {
            std::size_t total = 0;
            for (const auto& q : seqs) total += q.frames;
            const std::size_t per = std::max<std::size_t>(1, (total + B - 1) / B);
            std::size_t b = 0, fill = 0;
            for (auto q : seqs) {
                while (q.frames > 0) {
                    const std::size_t k = std::min(q.frames, per - fill);
                    plan.streams[b].push_back({q.first, k});
                    q.first += k;
                    q.frames -= k;
                    fill += k;
                    plan.frames += k;
                    if (fill == per) {
                        ++b;  // per * B >= total: b reaches B only after the last frame
                        fill = 0;
                    }
                }
            }
            plan.steps = (per + o_.window - 1) / o_.window;
            return plan;
        }
        std::vector<std::size_t> load(B, 0);
        for (const auto& s : seqs) {
            const auto b = static_cast<std::size_t>(std::min_element(load.begin(), load.end()) - load.begin());
            plan.streams[b].push_back(s);
            load[b] += s.frames;
            plan.frames += s.frames;
        }
        const std::size_t longest = *std::max_element(load.begin(), load.end());
        plan.steps = (longest + o_.window - 1) / o_.window;
        return plan;
    }

    /// Fills one window from the streams at the cursor; returns the frames with mask 1.
    std::size_t fill(TbpttEngine<float>& e, const std::vector<std::vector<Sequence>>& streams, Cursor& cur,
                     const std::vector<float>& xs, const std::vector<float>& ts) const {
        const std::size_t B = e.batch(), S = e.steps();
        std::size_t frames = 0;
        float* X = e.inputs().data();
        float* Tg = e.targets().data();
        auto& resets = e.resets();
        auto& mask = e.mask();
        for (std::size_t b = 0; b < B; ++b) {
            for (std::size_t t = 0; t < S; ++t) {
                const std::size_t j = t * B + b;
                if (b < streams.size() && cur.seq[b] < streams[b].size()) {
                    const Sequence& q = streams[b][cur.seq[b]];
                    const std::size_t row = q.first + cur.off[b];
                    std::memcpy(X + j * In_, xs.data() + row * In_, In_ * sizeof(float));
                    std::memcpy(Tg + j * Out_, ts.data() + row * Out_, Out_ * sizeof(float));
                    mask[static_cast<Eigen::Index>(j)] = 1.0f;
                    resets[j] = cur.off[b] == 0 ? 1 : 0;
                    ++frames;
                    if (++cur.off[b] == q.frames) {
                        ++cur.seq[b];
                        cur.off[b] = 0;
                    }
                } else {
                    std::memset(X + j * In_, 0, In_ * sizeof(float));
                    std::memset(Tg + j * Out_, 0, Out_ * sizeof(float));
                    mask[static_cast<Eigen::Index>(j)] = 0.0f;
                    resets[j] = 1;
                }
            }
        }
        return frames;
    }

    /// TrainOptions::pose_noise and ::dropout for the window `e` holds (update number u).
    void regularise(TbpttEngine<float>& e, std::size_t u) const noexcept {
        if (o_.pose_noise > 0.0)
            detail::add_pose_noise(e.inputs(), e.mask(), input::upper_body_value_count(ds_.encoding), o_.pose_noise, o_.seed, u);
        if (e.dropout()) detail::fill_dropout_mask(e.dropout_mask(), o_.dropout, o_.seed, u);
    }

    /// Forward-only over whole takes on up to `batch` streams (longest first to the least
    /// loaded); mse, when given, receives the per-channel mean raw squared error.
    LossSum evaluate(const std::vector<std::size_t>& takes, std::vector<double>* mse = nullptr) {
        LossSum total;
        if (takes.empty()) {
            total.sum = std::numeric_limits<double>::quiet_NaN();
            total.weight = 1.0;
            return total;
        }
        const std::size_t B = std::min(o_.batch, takes.size());
        if (!eval_ || eval_->batch() != B)
            eval_ = std::make_unique<TbpttEngine<float>>(net_->layout(), B, o_.window, *pool_);
        eval_->channel_weights() = engine_->channel_weights();
        eval_->set_velocity_weights(engine_->velocity_weights());
        eval_->set_position_term(engine_->position_term());
        std::vector<std::size_t> order = takes;
        std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return ds_.takes[a].frames > ds_.takes[b].frames; });
        std::vector<std::vector<Sequence>> streams(B);
        std::vector<std::size_t> load(B, 0);
        for (auto ti : order) {
            const auto b = static_cast<std::size_t>(std::min_element(load.begin(), load.end()) - load.begin());
            streams[b].push_back({ds_.takes[ti].first, ds_.takes[ti].frames});
            load[b] += ds_.takes[ti].frames;
        }
        const std::size_t steps = (*std::max_element(load.begin(), load.end()) + o_.window - 1) / o_.window;
        Cursor cur(B);
        eval_->reset_state();
        if (mse) mse->assign(Out_, 0.0);
        std::size_t frames = 0;
        for (std::size_t s = 0; s < steps; ++s) {
            fill(*eval_, streams, cur, xn_, tn_);
            const LossSum ls = eval_->run(net_->data(), nullptr);
            total.sum += ls.sum;
            total.weight += ls.weight;
            if (mse) {
                const auto& Y = eval_->outputs();
                const auto& Tg = eval_->targets();
                for (Eigen::Index j = 0; j < Y.cols(); ++j) {
                    if (eval_->mask()[j] == 0.0f) continue;
                    ++frames;
                    for (std::size_t k = 0; k < Out_; ++k) {
                        const double d = (static_cast<double>(Y(static_cast<Eigen::Index>(k), j)) - Tg(static_cast<Eigen::Index>(k), j)) *
                                         ds_.target_std[k];
                        (*mse)[k] += d * d;
                    }
                }
            }
        }
        if (mse && frames)
            for (auto& v : *mse) v /= static_cast<double>(frames);
        return total;
    }

    const dataset::Dataset& ds_;
    TrainOptions o_;
    std::size_t In_ = 0, Out_ = 0;
    std::unique_ptr<detail::WorkerPool> pool_;
    std::unique_ptr<LstmDenseNet<float>> net_;
    std::vector<float> grads_, best_;
    Adam<float> adam_;
    std::unique_ptr<PositionTerm> position_;  // before the engines, which point at it
    std::unique_ptr<TbpttEngine<float>> engine_, eval_;
    std::vector<double> weights_;
    std::vector<float> xn_, tn_;
    std::vector<std::size_t> train_takes_, dev_takes_;
    std::size_t train_frames_ = 0;
    std::vector<EpochReport> history_;
    std::size_t epochs_done_ = 0, step_ = 0, best_epoch_ = 0, since_best_ = 0;
    double best_dev_ = std::numeric_limits<double>::infinity();
    bool stopped_ = false;
};

}  // namespace envmotion::train

#endif
