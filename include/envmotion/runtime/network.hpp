// runtime::Network: the model's LSTM + Dense behind one interface, compile-time sized where a
// shape is known at build time, run-time sized otherwise; weights shared by every avatar.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_NETWORK_HPP
#define ENVMOTION_RUNTIME_NETWORK_HPP

#include <envmotion/error.hpp>
#include <envmotion/io/weights.hpp>
#include <envmotion/nn/dynamic_lstm_dense.hpp>
#include <envmotion/nn/lstm_dense.hpp>

#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <tuple>
#include <type_traits>

namespace envmotion::runtime {

/// One avatar's recurrent state on shared weights. step() is noexcept and allocation-free.
class NetworkState {
public:
    virtual ~NetworkState() = default;
    /// Clears the LSTM state (start of a new sequence).
    virtual void reset() noexcept = 0;
    /// One frame: x holds input() values (normalised); returns output() values, valid until the next step.
    virtual std::span<const float> step(std::span<const float> x) noexcept = 0;
};

/// Immutable weights, shared (std::shared_ptr<const Network>) by every avatar that runs them.
class Network {
public:
    virtual ~Network() = default;
    virtual std::size_t input() const noexcept = 0;
    virtual std::size_t hidden() const noexcept = 0;
    virtual std::size_t output() const noexcept = 0;
    /// Which implementation runs: e.g. "compiled 101x256x94 simd bf16" or "dynamic 64x128x94 reference f32".
    virtual std::string kernel() const = 0;
    /// A new avatar state (offline: allocates).
    virtual std::unique_ptr<NetworkState> make_state() const = 0;
};

/// A compile-time sized nn::LstmDense model type behind the Network interface.
template <nn::LstmDenseModel Model>
class StaticNetwork final : public Network {
    using Tr = nn::lstm_dense_traits<Model>;

public:
    explicit StaticNetwork(const nn::LstmDenseParams& p) : prototype_(nn::make_model<Model>(p)) {}

    std::size_t input() const noexcept override { return Tr::input; }
    std::size_t hidden() const noexcept override { return Tr::hidden; }
    std::size_t output() const noexcept override { return Tr::output; }
    std::string kernel() const override {
        return "compiled " + std::to_string(Tr::input) + "x" + std::to_string(Tr::hidden) + "x" + std::to_string(Tr::output) +
               (std::is_same_v<typename Tr::backend_type, nn::backend::Reference> ? " reference " : " simd ") +
               nn::weight_type_name<typename Tr::weight_type>();
    }
    std::unique_ptr<NetworkState> make_state() const override { return std::make_unique<State>(prototype_.weights()); }

private:
    class State final : public NetworkState {
    public:
        explicit State(const typename Model::Weights& w) : model_(w) {}
        void reset() noexcept override { model_.reset(); }
        std::span<const float> step(std::span<const float> x) noexcept override {
            ENVMOTION_ASSERT(x.size() == Tr::input, "runtime::Network::step: wrong input size");
            return model_.step(std::span<const float, Tr::input>(x.data(), Tr::input));
        }

    private:
        Model model_;
    };

    Model prototype_;
};

/// Any shape, run-time sized (plain loops, nn::DynamicLstmDense): the fallback for shapes that
/// are not compiled in. Parameters shared by every state.
class DynamicNetwork final : public Network {
public:
    explicit DynamicNetwork(nn::LstmDenseParams p) : params_(std::make_shared<const nn::LstmDenseParams>(std::move(p))) {
        params_->validate("DynamicNetwork");
    }
    std::size_t input() const noexcept override { return params_->input(); }
    std::size_t hidden() const noexcept override { return params_->hidden(); }
    std::size_t output() const noexcept override { return params_->output(); }
    std::string kernel() const override {
        return "dynamic " + std::to_string(input()) + "x" + std::to_string(hidden()) + "x" + std::to_string(output()) +
               " reference f32";
    }
    std::unique_ptr<NetworkState> make_state() const override { return std::make_unique<State>(params_); }

private:
    class State final : public NetworkState {
    public:
        explicit State(std::shared_ptr<const nn::LstmDenseParams> p) : net_(std::move(p)) {}
        void reset() noexcept override { net_.reset(); }
        std::span<const float> step(std::span<const float> x) noexcept override { return net_.step(x); }

    private:
        nn::DynamicLstmDense net_;
    };

    std::shared_ptr<const nn::LstmDenseParams> params_;
};

/// A shape compiled into make_network: In -> Hidden -> Out.
template <std::size_t In, std::size_t Hidden, std::size_t Out>
struct Shape {
    static constexpr std::size_t input = In, hidden = Hidden, output = Out;
};

/// The shapes make_network runs with compile-time sized SIMD kernels: the shipped models
/// (51 pose values + 50 sensor cells, or 51 without the sensor, LSTM 256 -> 31 CMU joints x 3
/// + root height), the paper's LSTM width 1000 on the same outputs, and the locomotion models
/// (+ 12 locomotion inputs = 113, with or without the 2 contact outputs = 96 / 94). Other shapes
/// run on DynamicNetwork (correct, several times slower); compile yours in with make_network<YourShapes>.
using DefaultShapes = std::tuple<Shape<101, 256, 94>, Shape<51, 256, 94>, Shape<101, 1000, 94>, Shape<51, 1000, 94>, Shape<113, 256, 96>,
                                 Shape<113, 256, 94>>;

/// How make_network chooses.
enum class NetworkKernel {
    automatic,  ///< a compiled SIMD shape when the file's shape is in the list, else dynamic
    reference,  ///< always the run-time sized reference loops (for checks)
};

namespace detail {
template <class Shapes, std::size_t I = 0>
std::shared_ptr<const Network> compiled_network(const io::ModelFile& mf) {
    if constexpr (I == std::tuple_size_v<Shapes>) {
        return nullptr;
    } else {
        using S = std::tuple_element_t<I, Shapes>;
        if (mf.params.input() == S::input && mf.params.hidden() == S::hidden && mf.params.output() == S::output) {
            // bf16 files hold bf16-exact values: bf16 storage loses nothing and halves the traffic.
            if (mf.dtype == io::WeightDtype::bf16)
                return std::make_shared<const StaticNetwork<nn::LstmDense<float, S::input, S::hidden, S::output, nn::backend::Simd, nn::bf16>>>(mf.params);
            return std::make_shared<const StaticNetwork<nn::LstmDense<float, S::input, S::hidden, S::output, nn::backend::Simd, float>>>(mf.params);
        }
        return compiled_network<Shapes, I + 1>(mf);
    }
}
}  // namespace detail

/// The network of a model file (offline: allocates, validates).
template <class Shapes = DefaultShapes>
std::shared_ptr<const Network> make_network(const io::ModelFile& mf, NetworkKernel kernel = NetworkKernel::automatic) {
    mf.params.validate("make_network");
    if (kernel == NetworkKernel::automatic)
        if (auto n = detail::compiled_network<Shapes>(mf)) return n;
    return std::make_shared<const DynamicNetwork>(mf.params);
}

}  // namespace envmotion::runtime

#endif
