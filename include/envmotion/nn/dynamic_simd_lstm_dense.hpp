// nn::DynamicSimdLstmDense: LSTM + Dense with sizes chosen at run time on the Simd kernels (padded at load).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_DYNAMIC_SIMD_LSTM_DENSE_HPP
#define ENVMOTION_NN_DYNAMIC_SIMD_LSTM_DENSE_HPP

#include <envmotion/config.hpp>
#include <envmotion/error.hpp>
#include <envmotion/nn/detail/aligned_buffer.hpp>
#include <envmotion/nn/detail/kernel_table.hpp>
#include <envmotion/nn/detail/packed_matrix.hpp>
#include <envmotion/nn/detail/simd/kernel_table_impl.hpp>
#include <envmotion/nn/params.hpp>
#include <envmotion/nn/weight_storage.hpp>

#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace envmotion::nn {

/// Immutable packed weights of an In -> LSTM(Hidden) -> Dense(Out) model whose sizes are known only
/// at run time, for one set of Simd kernels (detail::KernelTable: this translation unit's by
/// default, or the one nn::dispatch chose from CPUID). Every gate block and the output are padded
/// to a multiple of the kernels' width at load, so any shape runs the same kernels as the
/// compile-time sized LstmDense<..., backend::Simd, W> (and, on the same kernels, gives the same
/// results bit for bit). Share between avatars as std::shared_ptr<const DynamicSimdWeights>.
template <WeightType W = float>
class DynamicSimdWeights {
public:
    using matrix_type = detail::PackedMatrix<W, detail::Layout::panels>;

    explicit DynamicSimdWeights(const LstmDenseParams& p,
                                const detail::KernelTable& kernels = detail::simd::kernel_table())
        : kernels_(&kernels),
          in_(p.input()),
          hidden_(p.hidden()),
          out_(p.output()),
          gate_stride_(detail::pad_rows(p.hidden(), kernels.lanes)),
          out_stride_(detail::pad_rows(p.output(), kernels.lanes)) {
        p.validate("DynamicSimdWeights");
        if (kernels.gemv<W>() == nullptr || kernels.lstm_cell == nullptr)
            ENVMOTION_THROW(invalid_argument, std::string("DynamicSimdWeights: kernel table '") + kernels.isa +
                                                  "' has no " + weight_type_name<W>() + " kernels");
        const std::size_t rows = 4 * gate_stride_;
        std::vector<float> ih(rows * in_, 0.0f), hh(rows * hidden_, 0.0f);
        bias_ = detail::AlignedBuffer<float>(rows);
        for (std::size_t g = 0; g < 4; ++g)
            for (std::size_t k = 0; k < hidden_; ++k) {
                const std::size_t src = g * hidden_ + k, dst = g * gate_stride_ + k;
                for (std::size_t c = 0; c < in_; ++c) ih[dst * in_ + c] = p.lstm.weight_ih[src * in_ + c];
                for (std::size_t c = 0; c < hidden_; ++c) hh[dst * hidden_ + c] = p.lstm.weight_hh[src * hidden_ + c];
                bias_[dst] = p.lstm.bias_ih[src] + p.lstm.bias_hh[src];
            }
        ih_ = matrix_type(ih.data(), rows, in_, kernels.lanes);
        hh_ = matrix_type(hh.data(), rows, hidden_, kernels.lanes);
        dense_ = matrix_type(p.dense.weight.data(), out_, hidden_, kernels.lanes);
        dense_bias_ = detail::AlignedBuffer<float>(out_stride_);
        for (std::size_t r = 0; r < out_; ++r) dense_bias_[r] = p.dense.bias[r];
    }

    std::size_t input() const noexcept { return in_; }
    std::size_t hidden() const noexcept { return hidden_; }
    std::size_t output() const noexcept { return out_; }
    /// Rows per gate block (hidden rounded up to the kernels' width) and the padded output size.
    std::size_t gate_stride() const noexcept { return gate_stride_; }
    std::size_t out_stride() const noexcept { return out_stride_; }
    const detail::KernelTable& kernels() const noexcept { return *kernels_; }
    const matrix_type& input_weights() const noexcept { return ih_; }
    const matrix_type& recurrent_weights() const noexcept { return hh_; }
    const matrix_type& dense_weights() const noexcept { return dense_; }
    const float* gate_bias() const noexcept { return bias_.data(); }
    const float* dense_bias() const noexcept { return dense_bias_.data(); }
    /// Heap bytes held (weights, scales, biases).
    std::size_t bytes() const noexcept {
        return ih_.bytes() + hh_.bytes() + dense_.bytes() + (bias_.size() + dense_bias_.size()) * sizeof(float);
    }

private:
    const detail::KernelTable* kernels_;
    std::size_t in_, hidden_, out_, gate_stride_, out_stride_;
    matrix_type ih_, hh_, dense_;
    detail::AlignedBuffer<float> bias_, dense_bias_;
};

/// One avatar of a run-time sized LSTM -> Dense (identity output) model on the Simd kernels. The
/// state (h, c, gates, output) is allocated in the constructor; step() is noexcept and allocates
/// nothing. Copying shares the weights and copies the state.
template <WeightType W = float>
class DynamicSimdLstmDense {
public:
    using Weights = DynamicSimdWeights<W>;

    explicit DynamicSimdLstmDense(std::shared_ptr<const Weights> w)
        : w_(std::move(w)),
          h_(w_ ? w_->gate_stride() : 0),
          c_(w_ ? w_->gate_stride() : 0),
          gates_(w_ ? 4 * w_->gate_stride() : 0),
          y_(w_ ? w_->out_stride() : 0) {
        if (!w_) ENVMOTION_THROW(invalid_argument, "DynamicSimdLstmDense: null weights");
    }
    /// Packs p for `kernels` (this translation unit's by default).
    explicit DynamicSimdLstmDense(const LstmDenseParams& p,
                                  const detail::KernelTable& kernels = detail::simd::kernel_table())
        : DynamicSimdLstmDense(std::make_shared<const Weights>(p, kernels)) {}

    std::size_t input() const noexcept { return w_->input(); }
    std::size_t hidden() const noexcept { return w_->hidden(); }
    std::size_t output() const noexcept { return w_->output(); }
    const std::shared_ptr<const Weights>& weights() const noexcept { return w_; }

    void reset() noexcept {
        h_.fill_zero();
        c_.fill_zero();
    }

    /// One frame: x holds input() values; returns output() values (valid until the next step).
    std::span<const float> step(std::span<const float> x) noexcept {
        ENVMOTION_ASSERT(x.size() == input(), "DynamicSimdLstmDense::step: wrong input size");
        const Weights& w = *w_;
        const detail::KernelTable& k = w.kernels();
        const detail::GemvFn gemv = k.gemv<W>();
        const float* xp = x.data();
        const float* hp = h_.data();
        float* gp = gates_.data();
        float* yp = y_.data();
        gemv(w.input_weights().ref(), 1, &xp, w.gate_bias(), &gp, false);
        gemv(w.recurrent_weights().ref(), 1, &hp, nullptr, &gp, true);
        k.lstm_cell(gp, w.gate_stride(), c_.data(), h_.data());
        gemv(w.dense_weights().ref(), 1, &hp, w.dense_bias(), &yp, false);
        return std::span<const float>(y_.data(), output());
    }

    /// Hidden and cell state after the last step (hidden() values each).
    std::span<const float> hidden_state() const noexcept { return {h_.data(), hidden()}; }
    std::span<const float> cell_state() const noexcept { return {c_.data(), hidden()}; }

    /// Runs statefully from reset over inputs.size() / input() frames (row-major); returns
    /// frames x output() values (offline: allocates).
    std::vector<float> run(std::span<const float> inputs) {
        reset();
        const std::size_t steps = inputs.size() / input();
        std::vector<float> ys;
        ys.reserve(steps * output());
        for (std::size_t t = 0; t < steps; ++t) {
            const auto y = step(inputs.subspan(t * input(), input()));
            ys.insert(ys.end(), y.begin(), y.end());
        }
        return ys;
    }

private:
    std::shared_ptr<const Weights> w_;
    detail::AlignedBuffer<float> h_, c_, gates_, y_;
};

}  // namespace envmotion::nn

#endif
