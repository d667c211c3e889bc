// nn::Lstm: one LSTM layer with sizes in the type, shared heap weights and per-avatar state.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_LSTM_HPP
#define ENVMOTION_NN_LSTM_HPP

#include <envmotion/config.hpp>
#include <envmotion/error.hpp>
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

/// Immutable LSTM weights for one backend and storage type, 64-byte aligned on the heap
/// (Lstm<float, 101, 1000> holds 17.6 MB: never inline). Build once, share between avatars as
/// std::shared_ptr<const LstmWeights>.
///
/// Gate order and layout follow PyTorch (i, f, g, o; see LstmParams). Reference keeps the
/// row-major PyTorch matrices; Simd pads every gate block to gate_stride rows (a multiple of the
/// SIMD width) and packs the rows into panels (detail::PackedMatrix). The two biases are summed
/// into one vector (b_ih + b_hh) at construction.
template <class T, std::size_t In, std::size_t Hidden, Backend B = backend::Simd, WeightType W = T>
class LstmWeights {
    static_assert(std::is_same_v<T, float>, "nn::Lstm computes in float");
    static_assert(In > 0 && Hidden > 0);

public:
    static constexpr detail::Layout layout =
        std::is_same_v<B, backend::Reference> ? detail::Layout::row_major : detail::Layout::panels;
    /// Rows per gate block in the packed matrices and in the gate scratch.
    static constexpr std::size_t gate_stride =
        layout == detail::Layout::panels ? detail::pad_rows(Hidden) : Hidden;
    using matrix_type = detail::PackedMatrix<W, layout>;

    /// Packs PyTorch-layout parameters; dimension_error (naming both shapes) when they are not
    /// In x Hidden.
    explicit LstmWeights(const LstmParams& p) {
        if (p.input != In || p.hidden != Hidden)
            ENVMOTION_THROW(dimension_error,
                            "Lstm<In=" + std::to_string(In) + ", Hidden=" + std::to_string(Hidden) +
                                "> cannot take LSTM weights of shape [in=" + std::to_string(p.input) +
                                ", hidden=" + std::to_string(p.hidden) + "]");
        p.validate("LstmWeights");
        const std::size_t rows = 4 * gate_stride;
        std::vector<float> ih(rows * In, 0.0f), hh(rows * Hidden, 0.0f);
        bias_ = detail::AlignedBuffer<float>(rows);
        for (std::size_t g = 0; g < 4; ++g)
            for (std::size_t k = 0; k < Hidden; ++k) {
                const std::size_t src = g * Hidden + k, dst = g * gate_stride + k;
                for (std::size_t c = 0; c < In; ++c) ih[dst * In + c] = p.weight_ih[src * In + c];
                for (std::size_t c = 0; c < Hidden; ++c) hh[dst * Hidden + c] = p.weight_hh[src * Hidden + c];
                bias_[dst] = p.bias_ih[src] + p.bias_hh[src];
            }
        ih_ = matrix_type(ih.data(), rows, In);
        hh_ = matrix_type(hh.data(), rows, Hidden);
    }

    const matrix_type& input_weights() const noexcept { return ih_; }
    const matrix_type& recurrent_weights() const noexcept { return hh_; }
    const float* bias() const noexcept { return bias_.data(); }
    /// Heap bytes held (weights, scales, bias).
    std::size_t bytes() const noexcept { return ih_.bytes() + hh_.bytes() + bias_.size() * sizeof(float); }

private:
    matrix_type ih_, hh_;
    detail::AlignedBuffer<float> bias_;
};

/// One LSTM layer (PyTorch semantics, gate order i, f, g, o) for one avatar.
///
/// Sizes are template arguments (In inputs, Hidden units = outputs); weights are shared,
/// immutable and on the heap; the object owns only its state h, c and the gate scratch, all
/// allocated in the constructor. step() is noexcept and allocates nothing. Copying an Lstm copies
/// the state and shares the weights (a new avatar from an existing one).
template <class T, std::size_t In, std::size_t Hidden, Backend B = backend::Simd, WeightType W = T>
class Lstm {
public:
    using value_type = T;
    using backend_type = B;
    using weight_type = W;
    using Weights = LstmWeights<T, In, Hidden, B, W>;
    using Params = LstmParams;
    static constexpr std::size_t in_size = In;
    static constexpr std::size_t hidden_size = Hidden;
    static constexpr std::size_t out_size = Hidden;

    /// Weights for this layer type from PyTorch-layout parameters (throws on a shape mismatch).
    static std::shared_ptr<const Weights> make_weights(const LstmParams& p) {
        return std::make_shared<const Weights>(p);
    }

    explicit Lstm(std::shared_ptr<const Weights> w)
        : weights_(std::move(w)),
          h_(Weights::gate_stride),
          c_(Weights::gate_stride),
          gates_(4 * Weights::gate_stride) {
        ENVMOTION_ASSERT(weights_ != nullptr, "Lstm needs weights");
    }

    /// h = c = 0 (start of a new sequence).
    void reset() noexcept {
        h_.fill_zero();
        c_.fill_zero();
    }

    /// Advances one frame with input x and returns the new hidden state h (valid until the next
    /// step or reset).
    std::span<const T, Hidden> step(std::span<const T, In> x) noexcept {
        Lstm* self = this;
        step_batch(1, [self](std::size_t) -> Lstm& { return *self; },
                   [&x](std::size_t) -> const T* { return x.data(); });
        return output();
    }

    /// Advances n avatars that share these weights by one frame in one pass over the weights:
    /// layer(b) returns avatar b's Lstm&, input(b) a pointer to its In inputs. Results equal n
    /// single steps (the same kernels, the same summation order).
    template <class GetLayer, class GetInput>
    static void step_batch(std::size_t n, GetLayer&& layer, GetInput&& input) noexcept {
        if (n == 0) return;
        const Weights& w = *layer(0).weights_;
        for (std::size_t b = 1; b < n; ++b)
            ENVMOTION_ASSERT(layer(b).weights_.get() == &w, "batched avatars must share weights");
        if constexpr (std::is_same_v<B, backend::Reference>) {
            for (std::size_t b = 0; b < n; ++b) {
                Lstm& l = layer(b);
                detail::reference::gemv(w.input_weights(), input(b), w.bias(), l.gates_.data(), false);
                detail::reference::gemv(w.recurrent_weights(), l.h_.data(), nullptr, l.gates_.data(), true);
                detail::reference::lstm_cell(l.gates_.data(), Hidden, l.c_.data(), l.h_.data());
            }
        } else {
            auto gates = [&layer](std::size_t b) -> float* { return layer(b).gates_.data(); };
            detail::simd::gemv<W>(w.input_weights().ref(), n, input, gates, w.bias(), false);
            detail::simd::gemv<W>(
                w.recurrent_weights().ref(), n, [&layer](std::size_t b) -> const float* { return layer(b).h_.data(); },
                gates, nullptr, true);
            for (std::size_t b = 0; b < n; ++b) {
                Lstm& l = layer(b);
                detail::simd::lstm_cell(l.gates_.data(), Weights::gate_stride, l.c_.data(), l.h_.data());
            }
        }
    }

    /// Hidden state h after the last step.
    std::span<const T, Hidden> output() const noexcept { return std::span<const T, Hidden>(h_.data(), Hidden); }
    /// Cell state c after the last step.
    std::span<const T, Hidden> cell() const noexcept { return std::span<const T, Hidden>(c_.data(), Hidden); }
    /// Sets the state (e.g. to resume a sequence); both spans hold Hidden values.
    void set_state(std::span<const T, Hidden> h, std::span<const T, Hidden> c) noexcept {
        for (std::size_t k = 0; k < Hidden; ++k) {
            h_[k] = h[k];
            c_[k] = c[k];
        }
    }
    const std::shared_ptr<const Weights>& weights() const noexcept { return weights_; }

private:
    std::shared_ptr<const Weights> weights_;
    detail::AlignedBuffer<float> h_, c_, gates_;
};

}  // namespace envmotion::nn

#endif
