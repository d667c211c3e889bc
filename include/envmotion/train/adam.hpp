// train::Adam (PyTorch's update rule), gradient-norm clipping and the learning-rate schedule.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TRAIN_ADAM_HPP
#define ENVMOTION_TRAIN_ADAM_HPP

#include <envmotion/error.hpp>
#include <envmotion/train/detail/worker_pool.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace envmotion::train {

struct AdamOptions {
    double beta1 = 0.9;
    double beta2 = 0.999;
    double eps = 1e-8;
    /// Decoupled weight decay (torch.optim.AdamW's): every parameter is first shrunk by
    /// lr * weight_decay, p *= 1 - lr * weight_decay, then takes the Adam step. 0 = plain Adam.
    double weight_decay = 0.0;
};

/// Adam over a flat parameter vector, the update of torch.optim.Adam (no amsgrad): m = b1 m +
/// (1 - b1) g; v = b2 v + (1 - b2) g^2; with bias corrections c1 = 1 - b1^t, c2 = 1 - b2^t:
/// p -= (lr / c1) * m / (sqrt(v) / sqrt(c2) + eps). With AdamOptions::weight_decay > 0 the
/// update of torch.optim.AdamW: p *= 1 - lr * weight_decay before that step.
template <class T>
class Adam {
public:
    explicit Adam(std::size_t n = 0, AdamOptions o = {}) : o_(o), m_(n, T(0)), v_(n, T(0)) {}

    std::size_t size() const noexcept { return m_.size(); }
    std::uint64_t steps() const noexcept { return t_; }
    std::vector<T>& first_moment() noexcept { return m_; }
    std::vector<T>& second_moment() noexcept { return v_; }
    const std::vector<T>& first_moment() const noexcept { return m_; }
    const std::vector<T>& second_moment() const noexcept { return v_; }
    void set_steps(std::uint64_t t) noexcept { t_ = t; }
    const AdamOptions& options() const noexcept { return o_; }

    /// One update of params (size() scalars) with grads at learning rate lr; the range is
    /// split over the pool's threads when one is given.
    void step(T* params, const T* grads, double lr, detail::WorkerPool* pool = nullptr) {
        ++t_;
        const double c1 = 1.0 - std::pow(o_.beta1, static_cast<double>(t_));
        const double c2 = 1.0 - std::pow(o_.beta2, static_cast<double>(t_));
        const T step_size = static_cast<T>(lr / c1), c2s = static_cast<T>(std::sqrt(c2));
        const T b1 = static_cast<T>(o_.beta1), b2 = static_cast<T>(o_.beta2), eps = static_cast<T>(o_.eps);
        const bool decay = o_.weight_decay != 0.0;
        const T shrink = static_cast<T>(1.0 - lr * o_.weight_decay);
        auto part = [&](std::size_t p, std::size_t parts) {
            const auto [a, e] = detail::split_range(m_.size(), parts, p, 16);
            T* m = m_.data();
            T* v = v_.data();
            for (std::size_t i = a; i < e; ++i) {
                const T g = grads[i];
                m[i] = b1 * m[i] + (T(1) - b1) * g;
                v[i] = b2 * v[i] + (T(1) - b2) * g * g;
                if (decay) params[i] *= shrink;
                params[i] -= step_size * m[i] / (std::sqrt(v[i]) / c2s + eps);
            }
        };
        if (pool && pool->size() > 1) pool->run([&](std::size_t p) { part(p, pool->size()); });
        else part(0, 1);
    }

private:
    AdamOptions o_;
    std::vector<T> m_, v_;
    std::uint64_t t_ = 0;
};

/// L2 norm of n gradient values (accumulated in double, in a fixed order for a thread count).
template <class T>
double grad_norm(const T* g, std::size_t n, detail::WorkerPool* pool = nullptr) {
    const std::size_t parts = pool ? pool->size() : 1;
    std::vector<double> partial(parts, 0.0);
    auto part = [&](std::size_t p) {
        const auto [a, e] = detail::split_range(n, parts, p, 16);
        double s = 0.0;
        for (std::size_t i = a; i < e; ++i) s += static_cast<double>(g[i]) * static_cast<double>(g[i]);
        partial[p] = s;
    };
    if (parts > 1) pool->run(part);
    else part(0);
    double s = 0.0;
    for (double v : partial) s += v;
    return std::sqrt(s);
}

/// torch.nn.utils.clip_grad_norm_: when the total norm exceeds max_norm, scales every gradient by
/// max_norm / (norm + 1e-6). Returns the norm before clipping. max_norm <= 0 only measures.
template <class T>
double clip_grad_norm(T* g, std::size_t n, double max_norm, detail::WorkerPool* pool = nullptr) {
    const double norm = grad_norm(g, n, pool);
    if (max_norm > 0.0 && norm > max_norm) {
        const T s = static_cast<T>(max_norm / (norm + 1e-6));
        for (std::size_t i = 0; i < n; ++i) g[i] *= s;
    }
    return norm;
}

/// Learning rate over training: `constant`; `cosine` from lr down to lr * final_fraction over all
/// steps; `exponential`: lr * gamma^epoch. A linear warm-up over the first warmup_steps steps
/// multiplies any of them.
enum class LrSchedule { constant, cosine, exponential };

inline std::string_view to_string(LrSchedule s) noexcept {
    switch (s) {
        case LrSchedule::constant: return "constant";
        case LrSchedule::cosine: return "cosine";
        case LrSchedule::exponential: return "exponential";
    }
    return "?";
}

inline std::optional<LrSchedule> parse_lr_schedule(std::string_view s) noexcept {
    if (s == "constant") return LrSchedule::constant;
    if (s == "cosine") return LrSchedule::cosine;
    if (s == "exponential") return LrSchedule::exponential;
    return std::nullopt;
}

struct LrOptions {
    double lr = 1e-3;
    LrSchedule schedule = LrSchedule::cosine;
    double final_fraction = 0.1;  ///< cosine: the last step's lr / lr
    double gamma = 0.9;           ///< exponential: factor per epoch
    std::size_t warmup_steps = 0;
};

/// The learning rate of global step `step` (0-based) in epoch `epoch` (0-based) when the fraction
/// `progress` in [0, 1] of the run is done (cosine follows progress, so runs whose epochs differ
/// slightly in length still end at lr * final_fraction).
inline double learning_rate(const LrOptions& o, std::size_t step, std::size_t epoch, double progress) noexcept {
    double lr = o.lr;
    switch (o.schedule) {
        case LrSchedule::constant: break;
        case LrSchedule::cosine: {
            const double x = std::clamp(progress, 0.0, 1.0);
            lr = o.lr * (o.final_fraction + (1.0 - o.final_fraction) * 0.5 * (1.0 + std::cos(3.141592653589793 * x)));
            break;
        }
        case LrSchedule::exponential: lr = o.lr * std::pow(o.gamma, static_cast<double>(epoch)); break;
    }
    if (o.warmup_steps > 0 && step < o.warmup_steps) lr *= static_cast<double>(step + 1) / static_cast<double>(o.warmup_steps);
    return lr;
}

}  // namespace envmotion::train

#endif
