// nn::Dense: a fully connected layer y = Act(W x + b) with sizes in the type and shared weights.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_DENSE_HPP
#define ENVMOTION_NN_DENSE_HPP

#include <envmotion/config.hpp>
#include <envmotion/error.hpp>
#include <envmotion/nn/activations.hpp>
#include <envmotion/nn/backend.hpp>
#include <envmotion/nn/detail/aligned_buffer.hpp>
#include <envmotion/nn/detail/packed_matrix.hpp>
#include <envmotion/nn/detail/reference/kernels.hpp>
#include <envmotion/nn/detail/simd/gemv.hpp>
#include <envmotion/nn/params.hpp>
#include <envmotion/nn/weight_storage.hpp>

#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <type_traits>

namespace envmotion::nn {

/// Immutable dense weights (PyTorch nn.Linear layout: W is Out x In row-major), packed for one
/// backend and storage type, heap, 64-byte aligned; share as std::shared_ptr<const DenseWeights>.
template <class T, std::size_t In, std::size_t Out, Backend B = backend::Simd, WeightType W = T>
class DenseWeights {
    static_assert(std::is_same_v<T, float>, "nn::Dense computes in float");
    static_assert(In > 0 && Out > 0);

public:
    static constexpr detail::Layout layout =
        std::is_same_v<B, backend::Reference> ? detail::Layout::row_major : detail::Layout::panels;
    static constexpr std::size_t out_stride = layout == detail::Layout::panels ? detail::pad_rows(Out) : Out;
    using matrix_type = detail::PackedMatrix<W, layout>;

    explicit DenseWeights(const DenseParams& p) {
        if (p.input != In || p.output != Out)
            ENVMOTION_THROW(dimension_error,
                            "Dense<In=" + std::to_string(In) + ", Out=" + std::to_string(Out) +
                                "> cannot take dense weights of shape [out=" + std::to_string(p.output) +
                                ", in=" + std::to_string(p.input) + "]");
        p.validate("DenseWeights");
        m_ = matrix_type(p.weight.data(), Out, In);
        bias_ = detail::AlignedBuffer<float>(out_stride);
        for (std::size_t r = 0; r < Out; ++r) bias_[r] = p.bias[r];
    }

    const matrix_type& weights() const noexcept { return m_; }
    const float* bias() const noexcept { return bias_.data(); }
    std::size_t bytes() const noexcept { return m_.bytes() + bias_.size() * sizeof(float); }

private:
    matrix_type m_;
    detail::AlignedBuffer<float> bias_;
};

/// y = Act(W x + b) for one avatar. Stateless apart from its output buffer; step() is noexcept
/// and allocates nothing.
template <class T, std::size_t In, std::size_t Out, class Act = activation::Identity,
          Backend B = backend::Simd, WeightType W = T>
class Dense {
public:
    using value_type = T;
    using backend_type = B;
    using weight_type = W;
    using activation_type = Act;
    using Weights = DenseWeights<T, In, Out, B, W>;
    using Params = DenseParams;
    static constexpr std::size_t in_size = In;
    static constexpr std::size_t out_size = Out;

    static std::shared_ptr<const Weights> make_weights(const DenseParams& p) {
        return std::make_shared<const Weights>(p);
    }

    explicit Dense(std::shared_ptr<const Weights> w) : weights_(std::move(w)), out_(Weights::out_stride) {
        ENVMOTION_ASSERT(weights_ != nullptr, "Dense needs weights");
    }

    /// No state to clear (present so every layer can be reset alike).
    void reset() noexcept {}

    std::span<const T, Out> step(std::span<const T, In> x) noexcept {
        Dense* self = this;
        step_batch(1, [self](std::size_t) -> Dense& { return *self; },
                   [&x](std::size_t) -> const T* { return x.data(); });
        return output();
    }

    /// n avatars sharing these weights in one pass over the weights (see Lstm::step_batch).
    template <class GetLayer, class GetInput>
    static void step_batch(std::size_t n, GetLayer&& layer, GetInput&& input) noexcept {
        if (n == 0) return;
        const Weights& w = *layer(0).weights_;
        for (std::size_t b = 1; b < n; ++b)
            ENVMOTION_ASSERT(layer(b).weights_.get() == &w, "batched avatars must share weights");
        if constexpr (std::is_same_v<B, backend::Reference>) {
            for (std::size_t b = 0; b < n; ++b) {
                Dense& l = layer(b);
                detail::reference::gemv(w.weights(), input(b), w.bias(), l.out_.data(), false);
                if constexpr (!std::is_same_v<Act, activation::Identity>)
                    for (std::size_t r = 0; r < Out; ++r) l.out_[r] = Act::apply(l.out_[r]);
            }
        } else {
            detail::simd::gemv<W>(w.weights().ref(), n, input,
                               [&layer](std::size_t b) -> float* { return layer(b).out_.data(); }, w.bias(), false);
            if constexpr (!std::is_same_v<Act, activation::Identity>)
                for (std::size_t b = 0; b < n; ++b)
                    detail::simd::apply_activation<Act>(layer(b).out_.data(), Weights::out_stride);
        }
    }

    std::span<const T, Out> output() const noexcept { return std::span<const T, Out>(out_.data(), Out); }
    const std::shared_ptr<const Weights>& weights() const noexcept { return weights_; }

private:
    std::shared_ptr<const Weights> weights_;
    detail::AlignedBuffer<float> out_;
};

}  // namespace envmotion::nn

#endif
