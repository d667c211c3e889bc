// runtime::Network: the model's LSTM + Dense behind one interface, compile-time sized where a
// shape is known at build time, run-time sized otherwise; weights shared by every avatar.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_NETWORK_HPP
#define ENVMOTION_RUNTIME_NETWORK_HPP

#include <envmotion/error.hpp>
#include <envmotion/io/weights.hpp>
#include <envmotion/nn/dynamic_lstm_dense.hpp>
#include <envmotion/nn/dynamic_simd_lstm_dense.hpp>
#include <envmotion/nn/lstm_dense.hpp>
#include <envmotion/nn/parallel_lstm_dense.hpp>
#if ENVMOTION_RUNTIME_DISPATCH
#include <envmotion/nn/dispatch.hpp>
#endif

#include <algorithm>
#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <tuple>
#include <type_traits>
#include <vector>

namespace envmotion::runtime {

/// One avatar's recurrent state on shared weights. step() is noexcept and allocation-free.
class NetworkState {
public:
    virtual ~NetworkState() = default;
    /// Clears the LSTM state (start of a new sequence).
    virtual void reset() noexcept = 0;
    /// One frame: x holds input() values (normalised); returns output() values, valid until the next step.
    virtual std::span<const float> step(std::span<const float> x) noexcept = 0;
    /// Threads one step runs on (Network::make_threaded_state).
    virtual std::size_t threads() const noexcept { return 1; }
};

/// N avatars' recurrent states on shared weights, stepped together: one pass over the weights
/// for all of them (the batched kernels, nn::Sequential::step_batch), each avatar's values equal
/// to its own NetworkState's bit for bit. Disjoint avatar ranges may be stepped by different
/// threads at once. step() is noexcept and allocation-free.
class NetworkBatch {
public:
    virtual ~NetworkBatch() = default;
    virtual std::size_t size() const noexcept = 0;
    /// Clears avatar b's LSTM state.
    virtual void reset(std::size_t b) noexcept = 0;
    /// One frame of avatars [first, first + count): x[i] holds avatar first + i's input() values.
    virtual void step(std::size_t first, std::size_t count, const float* const* x) noexcept = 0;
    /// Avatar b's output() values of its last step.
    virtual std::span<const float> output(std::size_t b) const noexcept = 0;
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
    /// An avatar state whose step is split over `threads` threads (nn::ParallelLstmDense: the
    /// hidden units split, values equal to make_state()'s bit for bit). Implementations without a
    /// threaded path (the dynamic network) return make_state(); threads <= 1 does too.
    virtual std::unique_ptr<NetworkState> make_threaded_state(std::size_t threads) const {
        (void)threads;
        return make_state();
    }
    /// States for n avatars stepped together (offline: allocates). This default steps n
    /// make_state() states one after another; compiled shapes run the batched kernels.
    virtual std::unique_ptr<NetworkBatch> make_batch(std::size_t n) const;
};

namespace detail {
/// NetworkBatch over n independent NetworkStates (for networks without batched kernels).
class SerialBatch final : public NetworkBatch {
public:
    SerialBatch(const Network& net, std::size_t n) {
        for (std::size_t b = 0; b < n; ++b) states_.push_back(net.make_state());
        out_.resize(n);
    }
    std::size_t size() const noexcept override { return states_.size(); }
    void reset(std::size_t b) noexcept override { states_[b]->reset(); }
    void step(std::size_t first, std::size_t count, const float* const* x) noexcept override {
        const std::size_t in = in_size_;
        for (std::size_t i = 0; i < count; ++i) out_[first + i] = states_[first + i]->step(std::span<const float>(x[i], in));
    }
    std::span<const float> output(std::size_t b) const noexcept override { return out_[b]; }
    void set_input_size(std::size_t n) noexcept { in_size_ = n; }

private:
    std::vector<std::unique_ptr<NetworkState>> states_;
    std::vector<std::span<const float>> out_;
    std::size_t in_size_ = 0;
};
}  // namespace detail

inline std::unique_ptr<NetworkBatch> Network::make_batch(std::size_t n) const {
    auto b = std::make_unique<detail::SerialBatch>(*this, n);
    b->set_input_size(input());
    return b;
}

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
    std::unique_ptr<NetworkState> make_threaded_state(std::size_t threads) const override {
        if constexpr (std::is_same_v<typename Tr::backend_type, nn::backend::Simd>) {
            if (threads > 1) return std::make_unique<ThreadedState>(prototype_.weights(), threads);
        }
        (void)threads;
        return make_state();
    }
    std::unique_ptr<NetworkBatch> make_batch(std::size_t n) const override { return std::make_unique<Batch>(prototype_, n); }

private:
    class ThreadedState final : public NetworkState {
    public:
        ThreadedState(const typename Model::Weights& w, std::size_t threads) : net_(w, threads) {}
        void reset() noexcept override { net_.reset(); }
        std::span<const float> step(std::span<const float> x) noexcept override {
            ENVMOTION_ASSERT(x.size() == Tr::input, "runtime::Network::step: wrong input size");
            return net_.step(std::span<const float, Tr::input>(x.data(), Tr::input));
        }
        std::size_t threads() const noexcept override { return net_.threads(); }

    private:
        std::conditional_t<std::is_same_v<typename Tr::backend_type, nn::backend::Simd>, nn::ParallelLstmDense<Model>, Model> net_;
    };

    class Batch final : public NetworkBatch {
    public:
        Batch(const Model& prototype, std::size_t n) {
            models_.reserve(n);
            for (std::size_t b = 0; b < n; ++b) models_.emplace_back(prototype.weights());
        }
        std::size_t size() const noexcept override { return models_.size(); }
        void reset(std::size_t b) noexcept override { models_[b].reset(); }
        void step(std::size_t first, std::size_t count, const float* const* x) noexcept override {
            Model* m = models_.data() + first;
            Model::step_batch(
                count, [m](std::size_t b) -> Model& { return m[b]; }, [x](std::size_t b) -> const float* { return x[b]; });
        }
        std::span<const float> output(std::size_t b) const noexcept override { return models_[b].output(); }

    private:
        std::vector<Model> models_;
    };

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

/// Any shape on the Simd kernels (nn::DynamicSimdLstmDense, padded at load): the kernels of this
/// translation unit's flags, or the run-time dispatched ones (nn::dispatch) in the compiled parts.
template <nn::WeightType W = float>
class SimdNetwork final : public Network {
public:
    explicit SimdNetwork(const nn::LstmDenseParams& p,
                         const nn::detail::KernelTable& kernels = nn::detail::simd::kernel_table())
        : weights_(std::make_shared<const nn::DynamicSimdWeights<W>>(p, kernels)) {}
    std::size_t input() const noexcept override { return weights_->input(); }
    std::size_t hidden() const noexcept override { return weights_->hidden(); }
    std::size_t output() const noexcept override { return weights_->output(); }
    std::string kernel() const override {
        return "dynamic " + std::to_string(input()) + "x" + std::to_string(hidden()) + "x" + std::to_string(output()) +
               " simd " + weights_->kernels().isa + " " + nn::weight_type_name<W>();
    }
    std::unique_ptr<NetworkState> make_state() const override { return std::make_unique<State>(weights_); }
    /// n avatars through the batched kernels (one pass over the weights per layer for all of
    /// them), each bit-identical to its own make_state() (the kernels' summation order does not
    /// depend on the batch). Two-thread states (make_threaded_state) are not on this path yet.
    std::unique_ptr<NetworkBatch> make_batch(std::size_t n) const override { return std::make_unique<Batch>(weights_, n); }
    const nn::DynamicSimdWeights<W>& weights() const noexcept { return *weights_; }

private:
    class Batch final : public NetworkBatch {
    public:
        Batch(std::shared_ptr<const nn::DynamicSimdWeights<W>> w, std::size_t n) : w_(std::move(w)) {
            for (std::size_t b = 0; b < n; ++b) {
                h_.emplace_back(w_->gate_stride());
                c_.emplace_back(w_->gate_stride());
                g_.emplace_back(4 * w_->gate_stride());
                y_.emplace_back(w_->out_stride());
            }
            for (std::size_t b = 0; b < n; ++b) {
                hp_.push_back(h_[b].data());
                gp_.push_back(g_[b].data());
                yp_.push_back(y_[b].data());
            }
        }
        std::size_t size() const noexcept override { return h_.size(); }
        void reset(std::size_t b) noexcept override {
            h_[b].fill_zero();
            c_[b].fill_zero();
        }
        void step(std::size_t first, std::size_t count, const float* const* x) noexcept override {
            const auto& w = *w_;
            const auto& k = w.kernels();
            const nn::detail::GemvFn gemv = k.template gemv<W>();
            gemv(w.input_weights().ref(), count, x, w.gate_bias(), gp_.data() + first, false);
            gemv(w.recurrent_weights().ref(), count, hp_.data() + first, nullptr, gp_.data() + first, true);
            for (std::size_t b = first; b < first + count; ++b) k.lstm_cell(g_[b].data(), w.gate_stride(), c_[b].data(), h_[b].data());
            gemv(w.dense_weights().ref(), count, hp_.data() + first, w.dense_bias(), yp_.data() + first, false);
        }
        std::span<const float> output(std::size_t b) const noexcept override { return {y_[b].data(), w_->output()}; }

    private:
        std::shared_ptr<const nn::DynamicSimdWeights<W>> w_;
        std::vector<nn::detail::AlignedBuffer<float>> h_, c_, g_, y_;
        std::vector<const float*> hp_;
        std::vector<float*> gp_, yp_;
    };

    class State final : public NetworkState {
    public:
        explicit State(std::shared_ptr<const nn::DynamicSimdWeights<W>> w) : net_(std::move(w)) {}
        void reset() noexcept override { net_.reset(); }
        std::span<const float> step(std::span<const float> x) noexcept override { return net_.step(x); }

    private:
        nn::DynamicSimdLstmDense<W> net_;
    };

    std::shared_ptr<const nn::DynamicSimdWeights<W>> weights_;
};

/// The members of a block-diagonal LSTM + Dense: the models `python3 -m envmotion.ensemble` writes
/// (K trained models as one LSTM of K*H units whose output is their mean: gate q of member m on
/// rows q*K*H + m*H ... + H, member m's hidden units feeding only member m's gates, the dense layer
/// [W_1 ... W_K] / K). Returns K parameter sets of hidden H each whose dense outputs sum to the
/// merged model's (member 0 carries the dense bias, the others none), for the largest K > 1 with
/// members of at least `min_member_hidden` units whose recurrent matrix is exactly zero outside
/// the K diagonal blocks; an empty vector when there is no such K. Offline: allocates.
inline std::vector<nn::LstmDenseParams> split_block_diagonal(const nn::LstmDenseParams& p, std::size_t min_member_hidden = 16) {
    const std::size_t kh = p.hidden(), in = p.input(), out = p.output();
    const auto& whh = p.lstm.weight_hh;
    auto is_block_diagonal = [&](std::size_t h) {
        for (std::size_t r = 0; r < 4 * kh; ++r) {
            const std::size_t m = (r % kh) / h;  // the member whose gate row this is
            const float* row = whh.data() + r * kh;
            for (std::size_t c = 0; c < m * h; ++c)
                if (row[c] != 0.0f) return false;
            for (std::size_t c = (m + 1) * h; c < kh; ++c)
                if (row[c] != 0.0f) return false;
        }
        return true;
    };
    std::size_t k = 0;
    for (std::size_t cand = kh / std::max<std::size_t>(min_member_hidden, 1); cand > 1; --cand)
        if (kh % cand == 0 && is_block_diagonal(kh / cand)) {
            k = cand;
            break;
        }
    std::vector<nn::LstmDenseParams> members;
    if (k == 0) return members;
    const std::size_t h = kh / k;
    for (std::size_t m = 0; m < k; ++m) {
        nn::LstmDenseParams q;
        q.lstm.input = in;
        q.lstm.hidden = h;
        q.dense.input = h;
        q.dense.output = out;
        for (std::size_t g = 0; g < 4; ++g)
            for (std::size_t u = 0; u < h; ++u) {
                const std::size_t r = g * kh + m * h + u;
                q.lstm.weight_ih.insert(q.lstm.weight_ih.end(), p.lstm.weight_ih.begin() + static_cast<std::ptrdiff_t>(r * in),
                                        p.lstm.weight_ih.begin() + static_cast<std::ptrdiff_t>((r + 1) * in));
                q.lstm.weight_hh.insert(q.lstm.weight_hh.end(), whh.begin() + static_cast<std::ptrdiff_t>(r * kh + m * h),
                                        whh.begin() + static_cast<std::ptrdiff_t>(r * kh + (m + 1) * h));
                q.lstm.bias_ih.push_back(p.lstm.bias_ih[r]);
                q.lstm.bias_hh.push_back(p.lstm.bias_hh[r]);
            }
        for (std::size_t o = 0; o < out; ++o)
            q.dense.weight.insert(q.dense.weight.end(), p.dense.weight.begin() + static_cast<std::ptrdiff_t>(o * kh + m * h),
                                  p.dense.weight.begin() + static_cast<std::ptrdiff_t>(o * kh + (m + 1) * h));
        q.dense.bias = m == 0 ? p.dense.bias : std::vector<float>(out, 0.0f);
        members.push_back(std::move(q));
    }
    return members;
}

/// K networks on one input whose outputs add up (the members split_block_diagonal finds): a
/// block-diagonal LSTM of K*H units without its zero blocks, K times fewer recurrent weights to
/// read per step. Output = member 0's + member 1's + ... in that order, so a state and a batch
/// avatar give the same values bit for bit; against the merged network the sums are reordered
/// (float rounding only). The members' kernels are make_network's for their shape.
class EnsembleNetwork final : public Network {
public:
    explicit EnsembleNetwork(std::vector<std::shared_ptr<const Network>> members) : members_(std::move(members)) {
        if (members_.empty()) ENVMOTION_THROW(invalid_argument, "EnsembleNetwork: expected at least one member network, found none");
        for (std::size_t m = 1; m < members_.size(); ++m)
            if (members_[m]->input() != members_[0]->input() || members_[m]->output() != members_[0]->output())
                ENVMOTION_THROW(dimension_error, "EnsembleNetwork: member " + std::to_string(m) + " is " +
                                                     std::to_string(members_[m]->input()) + " -> " + std::to_string(members_[m]->output()) +
                                                     ", member 0 is " + std::to_string(members_[0]->input()) + " -> " +
                                                     std::to_string(members_[0]->output()));
    }
    std::size_t input() const noexcept override { return members_[0]->input(); }
    std::size_t hidden() const noexcept override {
        std::size_t h = 0;
        for (const auto& m : members_) h += m->hidden();
        return h;
    }
    std::size_t output() const noexcept override { return members_[0]->output(); }
    std::string kernel() const override { return "ensemble " + std::to_string(members_.size()) + " x " + members_[0]->kernel(); }
    std::unique_ptr<NetworkState> make_state() const override { return std::make_unique<State>(*this); }
    std::unique_ptr<NetworkBatch> make_batch(std::size_t n) const override { return std::make_unique<Batch>(*this, n); }

private:
    /// y = output(0) + output(1) + ... in member order (the one summation state and batch share).
    template <class Output>
    static void sum_members(std::span<float> y, std::size_t members, Output&& output) noexcept {
        const auto y0 = output(0);
        std::copy(y0.begin(), y0.end(), y.begin());
        for (std::size_t m = 1; m < members; ++m) {
            const auto ym = output(m);
            for (std::size_t o = 0; o < y.size(); ++o) y[o] += ym[o];
        }
    }

    class State final : public NetworkState {
    public:
        explicit State(const EnsembleNetwork& e) : y_(e.output()) {
            for (const auto& m : e.members_) states_.push_back(m->make_state());
        }
        void reset() noexcept override {
            for (auto& s : states_) s->reset();
        }
        std::span<const float> step(std::span<const float> x) noexcept override {
            sum_members(y_, states_.size(), [&](std::size_t m) { return states_[m]->step(x); });
            return y_;
        }

    private:
        std::vector<std::unique_ptr<NetworkState>> states_;
        std::vector<float> y_;
    };

    class Batch final : public NetworkBatch {
    public:
        Batch(const EnsembleNetwork& e, std::size_t n) : y_(n, std::vector<float>(e.output())) {
            for (const auto& m : e.members_) batches_.push_back(m->make_batch(n));
        }
        std::size_t size() const noexcept override { return y_.size(); }
        void reset(std::size_t b) noexcept override {
            for (auto& m : batches_) m->reset(b);
        }
        void step(std::size_t first, std::size_t count, const float* const* x) noexcept override {
            for (auto& m : batches_) m->step(first, count, x);
            for (std::size_t b = first; b < first + count; ++b)
                sum_members(y_[b], batches_.size(), [&](std::size_t m) { return batches_[m]->output(b); });
        }
        std::span<const float> output(std::size_t b) const noexcept override { return y_[b]; }

    private:
        std::vector<std::unique_ptr<NetworkBatch>> batches_;
        std::vector<std::vector<float>> y_;
    };

    std::vector<std::shared_ptr<const Network>> members_;
};

/// A shape compiled into make_network: In -> Hidden -> Out.
template <std::size_t In, std::size_t Hidden, std::size_t Out>
struct Shape {
    static constexpr std::size_t input = In, hidden = Hidden, output = Out;
};

/// The shapes make_network runs with compile-time sized SIMD kernels in header-only code: the
/// shipped single-LSTM models and ensemble members (fast.emw: 113 inputs = 51 pose values + 50
/// sensor cells + 12 locomotion inputs, LSTM 256 -> 31 CMU joints x 3 + root height + 2 contacts =
/// 96; default.emw's four members: 117 = the same + 4 ceiling-drop inputs -> 256 -> 96;
/// nosensor.emw: 51 -> 256 -> 94; paper.emw: 101 -> 1000 -> 94). Every shape listed costs each translation unit
/// that calls make_network two more instantiations (f32 and bf16 storage: about 1.7 s of g++ -O3
/// per shape), so the list holds what ships and nothing else. Other shapes run on SimdNetwork (the same
/// kernels, sizes padded at load: tests/nn/test_dynamic_simd.cpp checks it equals the compiled
/// type); compile yours in with make_network<YourShapes>. The compiled parts
/// (ENVMOTION_RUNTIME_DISPATCH) run every shape on SimdNetwork with the kernels chosen from CPUID.
using DefaultShapes = std::tuple<Shape<117, 256, 96>, Shape<113, 256, 96>, Shape<51, 256, 94>, Shape<101, 1000, 94>>;

/// How make_network chooses.
enum class NetworkKernel {
    automatic,  ///< the Simd kernels: an ensemble split into its members, a compiled shape from the list, else SimdNetwork (dispatched in the compiled parts)
    reference,  ///< always the run-time sized reference loops (for checks)
    merged,     ///< as automatic, but an ensemble runs as one K*H-unit LSTM (zero blocks included; for comparisons)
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
/// SimdNetwork for a model file on the given kernels (bf16 files on bf16 storage).
inline std::shared_ptr<const Network> make_simd_network(const io::ModelFile& mf, const nn::detail::KernelTable& kernels) {
    if (mf.dtype == io::WeightDtype::bf16) return std::make_shared<const SimdNetwork<nn::bf16>>(mf.params, kernels);
    return std::make_shared<const SimdNetwork<float>>(mf.params, kernels);
}

namespace detail {
/// make_network for a model that is not split into ensemble members.
template <class Shapes>
std::shared_ptr<const Network> make_single_network(const io::ModelFile& mf) {
#if ENVMOTION_RUNTIME_DISPATCH
    // A compiled shape whose kernels are already the chosen level's (a -march=native build on its
    // own machine) keeps its compiled type: the same kernels, plus the two-thread step.
    const auto& k = nn::dispatch::active();
    if (std::string_view(k.isa) == nn::detail::simd::kernel_table().isa)
        if (auto n = compiled_network<Shapes>(mf)) return n;
    return make_simd_network(mf, k);
#else
    if (auto n = compiled_network<Shapes>(mf)) return n;
    return make_simd_network(mf, nn::detail::simd::kernel_table());
#endif
}
}  // namespace detail

/// The network of a model file (offline: allocates, validates). automatic: a block-diagonal model
/// (an ensemble, split_block_diagonal) runs as an EnsembleNetwork of its members, each chosen as
/// below; otherwise, in the compiled parts (ENVMOTION_RUNTIME_DISPATCH=1, linked with
/// envmotion::dispatch) SimdNetwork on nn::dispatch::active() for every shape, except a compiled
/// shape when this translation unit's flags already give the chosen level (then the compiled type,
/// which also has the two-thread step); in header-only code a compiled shape of Shapes, else
/// SimdNetwork on this translation unit's kernels. merged: the same without the ensemble split
/// (the whole K*H-unit LSTM, zero blocks included: for comparisons). reference: the plain loops.
template <class Shapes = DefaultShapes>
std::shared_ptr<const Network> make_network(const io::ModelFile& mf, NetworkKernel kernel = NetworkKernel::automatic) {
    mf.params.validate("make_network");
    if (kernel == NetworkKernel::reference) return std::make_shared<const DynamicNetwork>(mf.params);
    if (kernel == NetworkKernel::automatic) {
        auto parts = split_block_diagonal(mf.params);
        if (!parts.empty()) {
            std::vector<std::shared_ptr<const Network>> members;
            for (auto& q : parts) {
                io::ModelFile m;
                m.dtype = mf.dtype;
                m.params = std::move(q);
                members.push_back(detail::make_single_network<Shapes>(m));
            }
            return std::make_shared<const EnsembleNetwork>(std::move(members));
        }
    }
    return detail::make_single_network<Shapes>(mf);
}

}  // namespace envmotion::runtime

#endif
