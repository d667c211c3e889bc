// The run-time dispatched kernels (nn/dispatch.hpp): the machine's FMA peak and streaming read
// bandwidth at the chosen level (the roofline of the per-frame step), the run-time shaped network
// against the compiled shape (default model), and the paper model on the dispatched kernels (the
// numbers a README build without -march gets; compare paper_*_simd of a -march=native build).
// SPDX-License-Identifier: MIT
#include <envmotion/io/weights.hpp>
#include <envmotion/nn/dispatch.hpp>
#include <envmotion/nn/dynamic_simd_lstm_dense.hpp>
#include <envmotion/nn/lstm_dense.hpp>
#include <envmotion/runtime/network.hpp>

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace nn = envmotion::nn;
namespace rt = envmotion::runtime;

namespace {

const nn::detail::KernelTable& kernels() { return nn::dispatch::active(); }

// FP32 FMA peak of one core at the dispatched level: 16 independent FMA chains per round.
void fma_peak(benchmark::State& state) {
    const auto& k = kernels();
    constexpr std::size_t rounds = 1 << 16;
    for (auto _ : state) benchmark::DoNotOptimize(k.fma_loop(rounds));
    state.counters["GFLOP/s"] = benchmark::Counter(2.0 * 16.0 * static_cast<double>(k.lanes * rounds) * 1e-9,
                                                   benchmark::Counter::kIsIterationInvariantRate);
    state.SetLabel(k.isa);
}

// Streaming read of an Arg MiB buffer (one pass per iteration, SIMD adds): the bandwidth the
// single-avatar step is bound by once its weights (17.6 MB at paper size, fp32) leave the caches.
void read_bandwidth(benchmark::State& state) {
    const auto& k = kernels();
    const std::size_t n = static_cast<std::size_t>(state.range(0)) * (std::size_t(1) << 20) / sizeof(float);
    nn::detail::AlignedBuffer<float> buf(n);
    for (std::size_t i = 0; i < n; ++i) buf[i] = static_cast<float>(i % 7) * 0.25f;
    for (auto _ : state) benchmark::DoNotOptimize(k.read_sum(buf.data(), n));
    state.counters["GB/s"] = benchmark::Counter(static_cast<double>(n * sizeof(float)) * 1e-9,
                                                benchmark::Counter::kIsIterationInvariantRate);
    state.SetLabel(k.isa);
}

const envmotion::io::ModelFile& default_model_file() {
    static const auto mf = envmotion::io::read_model_file(std::filesystem::path(ENVMOTION_BENCH_SOURCE_DIR) /
                                                          "examples/models/fast.emw");
    return mf;
}

void step_network(benchmark::State& state, const rt::Network& net) {
    auto st = net.make_state();
    std::vector<float> x(net.input(), 0.1f);
    int t = 0;
    for (auto _ : state) {
        x[static_cast<std::size_t>(t) % x.size()] = 0.01f * static_cast<float>(t % 13);
        ++t;
        benchmark::DoNotOptimize(st->step(x).data());
    }
    state.SetItemsProcessed(state.iterations());
    state.SetLabel(net.kernel());
}

// The shipped default model's shape through the run-time shaped path on the dispatched kernels
// (what the CLI, the C ABI and the driver run) ...
void dynamic_default_simd(benchmark::State& state) {
    const auto net = rt::make_simd_network(default_model_file(), kernels());
    step_network(state, *net);
}

// ... and through the compile-time sized model at this build's flags (header-only users).
void compiled_default_simd(benchmark::State& state) {
    const auto net = rt::detail::compiled_network<rt::DefaultShapes>(default_model_file());
    if (!net) {
        state.SkipWithError("the default model's shape is not in DefaultShapes");
        return;
    }
    step_network(state, *net);
}

// The paper model (101 -> 1000 -> 153) on the dispatched kernels, one avatar per step.
template <nn::WeightType W>
void paper_dispatch(benchmark::State& state) {
    const auto p = nn::random_lstm_dense(101, 1000, 153, 42, nn::RandomInit::trained_like);
    nn::DynamicSimdLstmDense<W> m(p, kernels());
    std::vector<float> x(101);
    std::size_t t = 0;
    for (auto _ : state) {
        for (std::size_t k = 0; k < x.size(); ++k)
            x[k] = static_cast<float>(std::sin(0.1 * static_cast<double>(t) + 0.37 * static_cast<double>(k)));
        ++t;
        benchmark::DoNotOptimize(m.step(x).data());
        benchmark::ClobberMemory();
    }
    const double bytes = static_cast<double>(m.weights()->bytes());
    state.counters["weight_GB/s"] = benchmark::Counter(bytes * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
    state.SetLabel(std::string(kernels().isa) + " " + nn::weight_type_name<W>());
}

}  // namespace

BENCHMARK(fma_peak);
BENCHMARK(read_bandwidth)->Arg(18)->Unit(benchmark::kMicrosecond);
BENCHMARK(dynamic_default_simd);
BENCHMARK(compiled_default_simd);
BENCHMARK_TEMPLATE(paper_dispatch, float)->Name("paper_fp32_dispatch")->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(paper_dispatch, nn::bf16)->Name("paper_bf16_dispatch")->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(paper_dispatch, std::int8_t)->Name("paper_int8_dispatch")->Unit(benchmark::kMicrosecond);
