// train::LstmDenseNet: the trainable LSTM + Dense parameters in one flat vector, and conversion to/from PyTorch layout.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TRAIN_LSTM_DENSE_NET_HPP
#define ENVMOTION_TRAIN_LSTM_DENSE_NET_HPP

#include <envmotion/detail/gcc12_avx512_guard.hpp>
ENVMOTION_GCC12_AVX512_GUARD_BEGIN
#include <Eigen/Core>  // first, inside the guard (see detail/gcc12_avx512_guard.hpp)
ENVMOTION_GCC12_AVX512_GUARD_END
#include <envmotion/error.hpp>
#include <envmotion/nn/params.hpp>
#include <envmotion/train/detail/worker_pool.hpp>

#include <cstddef>
#include <string>
#include <vector>

namespace envmotion::train {

/// Where every parameter of an LSTM(input -> hidden) + Dense(hidden -> output) network lives in
/// one flat vector of scalars (parameters, gradients and Adam moments all share it):
///
///     wx  [4H x In]  col-major     wh [4H x H] col-major     b_ih [4H]     b_hh [4H]
///     wd  [Out x H]  col-major     bd [Out]
///
/// The 4H gate rows are permuted for the threads: the hidden units are split into `parts`
/// contiguous ranges [k0, k1) (one per thread) and part p's rows are contiguous, gate-major:
/// rows 4*k0 .. 4*k1 hold i[k0..k1), f[k0..k1), g[k0..k1), o[k0..k1). Gate order and the
/// meaning of every tensor are PyTorch's (see nn::LstmParams); to_torch / from_torch convert.
struct ParamLayout {
    std::size_t input = 0, hidden = 0, output = 0, parts = 1;
    std::vector<std::size_t> unit_edges;  ///< parts + 1 edges of the unit ranges

    ParamLayout() = default;
    ParamLayout(std::size_t in, std::size_t h, std::size_t out, std::size_t p)
        : input(in), hidden(h), output(out), parts(p == 0 ? 1 : p) {
        if (in == 0 || h == 0 || out == 0)
            ENVMOTION_THROW(invalid_argument, "train::ParamLayout: sizes must be positive, found [in=" + std::to_string(in) +
                                                  ", hidden=" + std::to_string(h) + ", out=" + std::to_string(out) + "]");
        if (parts > h) parts = h;
        unit_edges.resize(parts + 1);
        for (std::size_t q = 0; q <= parts; ++q) unit_edges[q] = detail::split_range(h, parts, q, 16).first;
        unit_edges[parts] = h;
    }

    std::size_t gates() const noexcept { return 4 * hidden; }
    std::size_t off_wx() const noexcept { return 0; }
    std::size_t off_wh() const noexcept { return gates() * input; }
    std::size_t off_bih() const noexcept { return off_wh() + gates() * hidden; }
    std::size_t off_bhh() const noexcept { return off_bih() + gates(); }
    std::size_t off_wd() const noexcept { return off_bhh() + gates(); }
    std::size_t off_bd() const noexcept { return off_wd() + output * hidden; }
    /// Number of scalars.
    std::size_t size() const noexcept { return off_bd() + output; }

    std::size_t unit_begin(std::size_t p) const noexcept { return unit_edges[p]; }
    std::size_t unit_end(std::size_t p) const noexcept { return unit_edges[p + 1]; }
    /// Internal row of gate g (0 = i, 1 = f, 2 = g, 3 = o) of hidden unit k.
    std::size_t row(std::size_t g, std::size_t k) const noexcept {
        std::size_t p = 0;
        while (k >= unit_edges[p + 1]) ++p;
        const std::size_t k0 = unit_edges[p], n = unit_edges[p + 1] - k0;
        return 4 * k0 + g * n + (k - k0);
    }

    /// The PyTorch state_dict order and shapes, flattened row-major:
    /// weight_ih [4H, In], weight_hh [4H, H], bias_ih [4H], bias_hh [4H], linear.weight [Out, H],
    /// linear.bias [Out]; the same number of scalars as size().
    template <class T, class U>
    void to_torch(const T* internal, U* torch) const {
        const std::size_t G = gates(), H = hidden, In = input, Out = output;
        std::size_t o = 0;
        for (std::size_t g = 0; g < 4; ++g)
            for (std::size_t k = 0; k < H; ++k) {
                const std::size_t r = row(g, k);
                for (std::size_t c = 0; c < In; ++c) torch[o + (g * H + k) * In + c] = static_cast<U>(internal[off_wx() + c * G + r]);
            }
        o += G * In;
        for (std::size_t g = 0; g < 4; ++g)
            for (std::size_t k = 0; k < H; ++k) {
                const std::size_t r = row(g, k);
                for (std::size_t c = 0; c < H; ++c) torch[o + (g * H + k) * H + c] = static_cast<U>(internal[off_wh() + c * G + r]);
            }
        o += G * H;
        for (std::size_t which = 0; which < 2; ++which) {
            const std::size_t base = which == 0 ? off_bih() : off_bhh();
            for (std::size_t g = 0; g < 4; ++g)
                for (std::size_t k = 0; k < H; ++k) torch[o + g * H + k] = static_cast<U>(internal[base + row(g, k)]);
            o += G;
        }
        for (std::size_t r = 0; r < Out; ++r)
            for (std::size_t c = 0; c < H; ++c) torch[o + r * H + c] = static_cast<U>(internal[off_wd() + c * Out + r]);
        o += Out * H;
        for (std::size_t r = 0; r < Out; ++r) torch[o + r] = static_cast<U>(internal[off_bd() + r]);
    }

    template <class U, class T>
    void from_torch(const U* torch, T* internal) const {
        const std::size_t G = gates(), H = hidden, In = input, Out = output;
        std::size_t o = 0;
        for (std::size_t g = 0; g < 4; ++g)
            for (std::size_t k = 0; k < H; ++k) {
                const std::size_t r = row(g, k);
                for (std::size_t c = 0; c < In; ++c) internal[off_wx() + c * G + r] = static_cast<T>(torch[o + (g * H + k) * In + c]);
            }
        o += G * In;
        for (std::size_t g = 0; g < 4; ++g)
            for (std::size_t k = 0; k < H; ++k) {
                const std::size_t r = row(g, k);
                for (std::size_t c = 0; c < H; ++c) internal[off_wh() + c * G + r] = static_cast<T>(torch[o + (g * H + k) * H + c]);
            }
        o += G * H;
        for (std::size_t which = 0; which < 2; ++which) {
            const std::size_t base = which == 0 ? off_bih() : off_bhh();
            for (std::size_t g = 0; g < 4; ++g)
                for (std::size_t k = 0; k < H; ++k) internal[base + row(g, k)] = static_cast<T>(torch[o + g * H + k]);
            o += G;
        }
        for (std::size_t r = 0; r < Out; ++r)
            for (std::size_t c = 0; c < H; ++c) internal[off_wd() + c * Out + r] = static_cast<T>(torch[o + r * H + c]);
        o += Out * H;
        for (std::size_t r = 0; r < Out; ++r) internal[off_bd() + r] = static_cast<T>(torch[o + r]);
    }
};

/// PyTorch-order flat vector (see ParamLayout::to_torch) of a parameter set.
inline std::vector<float> flatten_torch(const nn::LstmDenseParams& p) {
    std::vector<float> v;
    v.reserve(p.lstm.weight_ih.size() + p.lstm.weight_hh.size() + 8 * p.hidden() + p.dense.weight.size() + p.output());
    for (const auto* t : {&p.lstm.weight_ih, &p.lstm.weight_hh, &p.lstm.bias_ih, &p.lstm.bias_hh, &p.dense.weight, &p.dense.bias})
        v.insert(v.end(), t->begin(), t->end());
    return v;
}

/// The inverse of flatten_torch for shape [in, hidden, out].
inline nn::LstmDenseParams unflatten_torch(const std::vector<float>& v, std::size_t in, std::size_t h, std::size_t out) {
    nn::LstmDenseParams p;
    p.lstm.input = in;
    p.lstm.hidden = h;
    p.dense.input = h;
    p.dense.output = out;
    std::size_t o = 0;
    auto take = [&](std::vector<float>& dst, std::size_t n) {
        if (o + n > v.size())
            ENVMOTION_THROW(dimension_error, "train::unflatten_torch: " + std::to_string(v.size()) +
                                                 " values are too few for shape [in=" + std::to_string(in) + ", hidden=" +
                                                 std::to_string(h) + ", out=" + std::to_string(out) + "]");
        dst.assign(v.begin() + static_cast<std::ptrdiff_t>(o), v.begin() + static_cast<std::ptrdiff_t>(o + n));
        o += n;
    };
    take(p.lstm.weight_ih, 4 * h * in);
    take(p.lstm.weight_hh, 4 * h * h);
    take(p.lstm.bias_ih, 4 * h);
    take(p.lstm.bias_hh, 4 * h);
    take(p.dense.weight, out * h);
    take(p.dense.bias, out);
    if (o != v.size())
        ENVMOTION_THROW(dimension_error, "train::unflatten_torch: " + std::to_string(v.size()) + " values, shape [in=" +
                                             std::to_string(in) + ", hidden=" + std::to_string(h) + ", out=" +
                                             std::to_string(out) + "] needs " + std::to_string(o));
    return p;
}

/// Trainable parameters (scalar type T: float for training, double for gradient checks).
template <class T>
class LstmDenseNet {
public:
    using Scalar = T;
    using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
    using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;

    LstmDenseNet(const nn::LstmDenseParams& p, std::size_t parts)
        : layout_(p.input(), p.hidden(), p.output(), parts), values_(layout_.size()) {
        set_params(p);
    }

    const ParamLayout& layout() const noexcept { return layout_; }
    std::size_t size() const noexcept { return values_.size(); }
    T* data() noexcept { return values_.data(); }
    const T* data() const noexcept { return values_.data(); }
    std::vector<T>& values() noexcept { return values_; }
    const std::vector<T>& values() const noexcept { return values_; }

    /// Replaces every parameter (dimension_error when the shape differs).
    void set_params(const nn::LstmDenseParams& p) {
        p.validate("train::LstmDenseNet");
        if (p.input() != layout_.input || p.hidden() != layout_.hidden || p.output() != layout_.output)
            ENVMOTION_THROW(dimension_error, "train::LstmDenseNet of shape [in=" + std::to_string(layout_.input) + ", hidden=" +
                                                 std::to_string(layout_.hidden) + ", out=" + std::to_string(layout_.output) +
                                                 "] cannot take parameters of shape " + p.shape_string());
        const auto flat = flatten_torch(p);
        layout_.from_torch(flat.data(), values_.data());
    }
    /// The parameters in PyTorch layout (rounded to float when T is double).
    nn::LstmDenseParams params() const {
        std::vector<float> flat(values_.size());
        layout_.to_torch(values_.data(), flat.data());
        return unflatten_torch(flat, layout_.input, layout_.hidden, layout_.output);
    }

private:
    ParamLayout layout_;
    std::vector<T> values_;
};

}  // namespace envmotion::train

#endif
