// nn::ParallelLstmDense: one avatar's LSTM -> Dense step split over several threads by hidden units.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_PARALLEL_LSTM_DENSE_HPP
#define ENVMOTION_NN_PARALLEL_LSTM_DENSE_HPP

#include <envmotion/config.hpp>
#include <envmotion/detail/worker_pool.hpp>
#include <envmotion/error.hpp>
#include <envmotion/nn/backend.hpp>
#include <envmotion/nn/detail/aligned_buffer.hpp>
#include <envmotion/nn/detail/packed_matrix.hpp>
#include <envmotion/nn/detail/simd/gemv.hpp>
#include <envmotion/nn/lstm_dense.hpp>

#include <cstddef>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

// GCC 12 false positives inside its AVX-512 intrinsics, as in gemv.hpp (GCC bug 105593).
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ == 12
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace envmotion::nn {

namespace detail::simd {
inline namespace ENVMOTION_SIMD_ISA {  // instruction-set dependent code (see detail/xsimd_compat.hpp)
/// Rows [r0, r1) (multiples of the SIMD width) of y = (accumulate ? y : bias) + W x for one
/// avatar, through the same per-panel kernel as gemv(): every row gets the same summation order,
/// so the values equal a whole-matrix gemv bit for bit.
template <WeightType W>
inline void gemv_rows(const PackedMatrix<W, Layout::panels>& m, std::size_t r0, std::size_t r1, const float* x, const float* bias,
                      float* y, bool accumulate) noexcept {
    const float* xs[1] = {x};
    float* ys[1] = {y};
    for (std::size_t r = r0; r < r1;) {
        const std::size_t p = r / panel_rows, v0 = (r % panel_rows) / lanes;
        const std::size_t left = m.panel_batches(p) - v0, want = (r1 - r) / lanes;
        const std::size_t v = left < want ? left : want;
        const PanelsRef ref = m.ref();
        switch (v) {
            case 4: run_panel<W, 4, 1>(ref, p, v0, xs, bias, ys, accumulate); break;
            case 3: run_panel<W, 3, 1>(ref, p, v0, xs, bias, ys, accumulate); break;
            case 2: run_panel<W, 2, 1>(ref, p, v0, xs, bias, ys, accumulate); break;
            default: run_panel<W, 1, 1>(ref, p, v0, xs, bias, ys, accumulate); break;
        }
        r += (v == 0 ? 1 : v) * lanes;
    }
}
}  // namespace ENVMOTION_SIMD_ISA
}  // namespace detail::simd

/// One avatar of an LstmDense model (Simd backend, any weight type) whose step runs on
/// `threads` threads: the caller's and threads - 1 owned ones. The hidden units are split into
/// contiguous ranges (multiples of the SIMD width), as the trainer splits them; thread p computes
/// the four gate rows of its units from the input and the previous h (kept in two buffers, so no
/// thread overwrites what another still reads), then their cell update; after the threads meet,
/// the caller runs the dense layer (2 % of the paper model's weights). The values equal the
/// one-thread model's bit for bit (the same kernels, the same summation order per row).
///
/// The threads are started in the constructor and live as long as the object; step() is
/// noexcept and allocates nothing. Between steps the owned threads spin briefly, then block (no
/// core is burnt between frames). Not copyable; one object per avatar.
template <LstmDenseModel Model>
class ParallelLstmDense {
    using Tr = lstm_dense_traits<Model>;
    static_assert(std::is_same_v<typename Tr::backend_type, backend::Simd>, "ParallelLstmDense runs the Simd backend");
    using LstmLayer = typename Model::template layer_type<0>;
    using DenseLayer = typename Model::template layer_type<1>;
    using LW = typename LstmLayer::Weights;
    using DW = typename DenseLayer::Weights;
    using Act = typename Tr::activation_type;

public:
    static constexpr std::size_t in_size = Tr::input, hidden_size = Tr::hidden, out_size = Tr::output;
    static constexpr std::size_t gate_stride = LW::gate_stride;

    /// The model's shared weights (Model::weights()) on `threads` threads (at least 1; more than
    /// hidden / SIMD width is capped there). Starts the threads.
    explicit ParallelLstmDense(const typename Model::Weights& w, std::size_t threads = 2)
        : lstm_(std::get<0>(w)), dense_(std::get<1>(w)), c_(gate_stride), gates_(4 * gate_stride), out_(DW::out_stride) {
        if (!lstm_ || !dense_) ENVMOTION_THROW(invalid_argument, "ParallelLstmDense: the model's weights are missing");
        if (threads == 0) ENVMOTION_THROW(invalid_argument, "ParallelLstmDense: threads must be at least 1");
        const std::size_t max_parts = gate_stride / detail::lanes;
        const std::size_t parts = threads < max_parts ? threads : max_parts;
        for (std::size_t p = 0; p < parts; ++p) {
            auto r = envmotion::detail::split_range(hidden_size, parts, p, detail::lanes);
            if (p + 1 == parts) r.second = gate_stride;  // the padding units too, as Lstm::step
            ranges_.push_back(r);
        }
        h_[0] = detail::AlignedBuffer<float>(gate_stride);
        h_[1] = detail::AlignedBuffer<float>(gate_stride);
        reset();
        job_ = [this](std::size_t p) { part(p); };
        pool_ = std::make_unique<envmotion::detail::WorkerPool>(parts);
    }
    /// The same weights as a one-thread model (`model.weights()`).
    explicit ParallelLstmDense(const Model& model, std::size_t threads = 2) : ParallelLstmDense(model.weights(), threads) {}
    ParallelLstmDense(const ParallelLstmDense&) = delete;
    ParallelLstmDense& operator=(const ParallelLstmDense&) = delete;

    std::size_t threads() const noexcept { return pool_->size(); }
    /// Hidden units [first, second) of thread p.
    std::pair<std::size_t, std::size_t> units(std::size_t p) const noexcept { return ranges_[p]; }

    /// h = c = 0 (start of a new sequence). Not while step() runs.
    void reset() noexcept {
        h_[0].fill_zero();
        h_[1].fill_zero();
        c_.fill_zero();
        cur_ = 0;
    }

    /// One frame; the returned span stays valid until the next step. noexcept, no allocation.
    std::span<const float, out_size> step(std::span<const float, in_size> x) noexcept {
        x_ = x.data();
        pool_->run(job_);  // allocation-free: job_ is built once
        cur_ ^= 1u;
        detail::simd::gemv<typename lstm_dense_traits<Model>::weight_type>(
            dense_->weights().ref(), 1, [this](std::size_t) -> const float* { return h_[cur_].data(); },
            [this](std::size_t) -> float* { return out_.data(); }, dense_->bias(), false);
        if constexpr (!std::is_same_v<Act, activation::Identity>) detail::simd::apply_activation<Act>(out_.data(), DW::out_stride);
        return output();
    }

    std::span<const float, out_size> output() const noexcept { return std::span<const float, out_size>(out_.data(), out_size); }
    /// The LSTM's hidden and cell state after the last step.
    std::span<const float, hidden_size> hidden() const noexcept { return std::span<const float, hidden_size>(h_[cur_].data(), hidden_size); }
    std::span<const float, hidden_size> cell() const noexcept { return std::span<const float, hidden_size>(c_.data(), hidden_size); }

private:
    void part(std::size_t p) noexcept {
        const auto [k0, k1] = ranges_[p];
        const float* h_prev = h_[cur_].data();
        float* h_next = h_[cur_ ^ 1u].data();
        float* g = gates_.data();
        for (std::size_t q = 0; q < 4; ++q) {
            const std::size_t r0 = q * gate_stride + k0, r1 = q * gate_stride + k1;
            detail::simd::gemv_rows(lstm_->input_weights(), r0, r1, x_, lstm_->bias(), g, false);
            detail::simd::gemv_rows(lstm_->recurrent_weights(), r0, r1, h_prev, nullptr, g, true);
        }
        detail::simd::lstm_cell_range(g, gate_stride, k0, k1, c_.data(), h_next);
    }

    std::shared_ptr<const LW> lstm_;
    std::shared_ptr<const DW> dense_;
    detail::AlignedBuffer<float> h_[2], c_, gates_, out_;
    unsigned cur_ = 0;
    const float* x_ = nullptr;
    std::vector<std::pair<std::size_t, std::size_t>> ranges_;
    std::function<void(std::size_t)> job_;
    std::unique_ptr<envmotion::detail::WorkerPool> pool_;  // last: its threads stop before the buffers go
};

}  // namespace envmotion::nn

#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ == 12
#pragma GCC diagnostic pop
#endif

#endif
