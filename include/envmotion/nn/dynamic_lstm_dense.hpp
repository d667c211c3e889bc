// nn::DynamicLstmDense: LSTM + Dense with sizes chosen at run time (plain loops, for tools).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_DYNAMIC_LSTM_DENSE_HPP
#define ENVMOTION_NN_DYNAMIC_LSTM_DENSE_HPP

#include <envmotion/config.hpp>
#include <envmotion/error.hpp>
#include <envmotion/nn/activations.hpp>
#include <envmotion/nn/params.hpp>

#include <cmath>
#include <cstddef>
#include <memory>
#include <span>
#include <vector>

namespace envmotion::nn {

/// The same computation as LstmDense<float, In, H, Out, backend::Reference> (identity output
/// activation, same loops and summation order) for shapes only known at run time: used by the
/// model-file tools to compute self-test outputs and to run files of any shape. It allocates its
/// state in the constructor and is not vectorised; step() is noexcept and allocation-free.
/// Several instances (avatars) may share one parameter set.
class DynamicLstmDense {
public:
    explicit DynamicLstmDense(LstmDenseParams p)
        : DynamicLstmDense(std::make_shared<const LstmDenseParams>(std::move(p))) {}
    explicit DynamicLstmDense(std::shared_ptr<const LstmDenseParams> p) : p_(std::move(p)) {
        if (!p_) ENVMOTION_THROW(invalid_argument, "DynamicLstmDense: null parameters");
        p_->validate("DynamicLstmDense");
        const std::size_t h = p_->hidden();
        bias_.resize(4 * h);
        for (std::size_t r = 0; r < 4 * h; ++r) bias_[r] = p_->lstm.bias_ih[r] + p_->lstm.bias_hh[r];
        h_.assign(h, 0.0f);
        c_.assign(h, 0.0f);
        gates_.assign(4 * h, 0.0f);
        y_.assign(p_->output(), 0.0f);
    }

    std::size_t input() const noexcept { return p_->input(); }
    std::size_t hidden() const noexcept { return p_->hidden(); }
    std::size_t output() const noexcept { return p_->output(); }
    const LstmDenseParams& params() const noexcept { return *p_; }

    void reset() noexcept {
        std::fill(h_.begin(), h_.end(), 0.0f);
        std::fill(c_.begin(), c_.end(), 0.0f);
    }

    /// One frame: x holds input() values; returns output() values.
    std::span<const float> step(std::span<const float> x) noexcept {
        const LstmDenseParams& p = *p_;
        ENVMOTION_ASSERT(x.size() == input(), "DynamicLstmDense::step: wrong input size");
        const std::size_t in = input(), h = hidden(), out = output();
        for (std::size_t r = 0; r < 4 * h; ++r) {
            float a = bias_[r];
            for (std::size_t c = 0; c < in; ++c) a += p.lstm.weight_ih[r * in + c] * x[c];
            gates_[r] = a;
        }
        for (std::size_t r = 0; r < 4 * h; ++r) {
            float a = gates_[r];
            for (std::size_t c = 0; c < h; ++c) a += p.lstm.weight_hh[r * h + c] * h_[c];
            gates_[r] = a;
        }
        for (std::size_t k = 0; k < h; ++k) {
            const float i = sigmoid(gates_[k]);
            const float f = sigmoid(gates_[h + k]);
            const float g = std::tanh(gates_[2 * h + k]);
            const float o = sigmoid(gates_[3 * h + k]);
            c_[k] = f * c_[k] + i * g;
            h_[k] = o * std::tanh(c_[k]);
        }
        for (std::size_t r = 0; r < out; ++r) {
            float a = p.dense.bias[r];
            for (std::size_t c = 0; c < h; ++c) a += p.dense.weight[r * h + c] * h_[c];
            y_[r] = a;
        }
        return y_;
    }

    /// Runs statefully from reset over steps = inputs.size() / input() frames (row-major) and
    /// returns steps x output() values.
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
    std::shared_ptr<const LstmDenseParams> p_;
    std::vector<float> bias_, h_, c_, gates_, y_;
};

}  // namespace envmotion::nn

#endif
