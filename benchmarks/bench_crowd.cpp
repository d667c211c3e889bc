// runtime::Crowd: one step of N avatars (N = 1, 8, 32, 128) on the shipped default model (default.emw,
// the ensemble of four LSTM 256), on fast.emw (one of them) and on the paper-size model, against one
// AvatarDriver step on the same model (driver_step_default / driver_step / driver_step_paper: the
// goal is per-avatar cost <= 0.5x of it on the default model at N = 32, 0.35x on the paper model); the crowd on two threads; and the
// paper network's step split over two threads (paper_fp32_simd_2threads against paper_fp32_simd,
// goal >= 1.6x).
// SPDX-License-Identifier: MIT
#include <envmotion/nn/lstm_dense.hpp>
#include <envmotion/nn/parallel_lstm_dense.hpp>
#include <envmotion/runtime/crowd.hpp>

#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <vector>

namespace bench_crowd {

namespace em = envmotion;
namespace rt = envmotion::runtime;

std::shared_ptr<const rt::DriverModel> model(const char* file) {
    return rt::DriverModel::load(std::filesystem::path(ENVMOTION_BENCH_SOURCE_DIR) / "examples/models" / file);
}
// default.emw: the shipped default, an ensemble of four LSTM 256 (stepped as its members, each
// member's batch through the batched kernels).
const std::shared_ptr<const rt::DriverModel>& default_model() {
    static const auto m = model("default.emw");
    return m;
}
// fast.emw: one LSTM 256 (the default until stop 21; the crowd_default rows before stop 22).
const std::shared_ptr<const rt::DriverModel>& fast_model() {
    static const auto m = model("fast.emw");
    return m;
}
const std::shared_ptr<const rt::DriverModel>& paper_model() {
    static const auto m = model("paper.emw");
    return m;
}

/// The corridor of driver_step (bench_driver.cpp): two walls, 100 ceilings, 102 boxes.
std::shared_ptr<const rt::SceneIndex> corridor() {
    static const auto s = [] {
        em::sensor::Scene<double> sc;
        sc.add("wall_left", em::math::Aabb<double>::from_min_max({1.6, 0, -1}, {1.8, 2.6, 400}));
        sc.add("wall_right", em::math::Aabb<double>::from_min_max({-1.8, 0, -1}, {-1.6, 2.6, 400}));
        for (int i = 0; i < 100; ++i)
            sc.add("ceiling_" + std::to_string(i), em::math::Aabb<double>::from_min_max({-1.6, 1.25, 4.0 * i + 1.6}, {1.6, 2.6, 4.0 * i + 3.2}));
        return std::make_shared<const rt::SceneIndex>(sc);
    }();
    return s;
}

/// Avatar a's frame t: the arm swing of driver_step with a per-avatar phase; the avatars walk
/// the corridor 1 m apart.
void frame(std::size_t a, int t, rt::UpperBodyFrame& f, rt::RootMotion& root) {
    const float ph = 0.2f * static_cast<float>(t) + 0.37f * static_cast<float>(a);
    f.rotations[5] = em::math::Quat<float>(Eigen::AngleAxis<float>(0.5f * std::sin(ph), em::math::Vec3<float>::UnitX()));
    f.rotations[9] = em::math::Quat<float>(Eigen::AngleAxis<float>(0.5f * std::cos(ph), em::math::Vec3<float>::UnitX()));
    root.position = em::math::Vec3<float>(0, 0, 0.04f * static_cast<float>(t % 9000) + static_cast<float>(a % 64));
}

void single(benchmark::State& state, const std::shared_ptr<const rt::DriverModel>& m) {
    rt::AvatarDriver d(m);
    d.set_scene(corridor());
    rt::UpperBodyFrame f;
    rt::RootMotion root;
    int t = 0;
    for (auto _ : state) {
        frame(0, t++, f, root);
        benchmark::DoNotOptimize(d.step(f, root).head_height);
    }
    state.SetItemsProcessed(state.iterations());
    state.SetLabel(m->network->kernel());
}

void crowd(benchmark::State& state, const std::shared_ptr<const rt::DriverModel>& m, std::size_t threads) {
    const auto n = static_cast<std::size_t>(state.range(0));
    rt::CrowdOptions o;
    o.threads = threads;
    rt::Crowd c(m, n, o);
    c.set_scene(corridor());
    std::vector<rt::UpperBodyFrame> in(n);
    std::vector<rt::RootMotion> root(n);
    int t = 0;
    for (auto _ : state) {
        for (std::size_t a = 0; a < n; ++a) frame(a, t, in[a], root[a]);
        ++t;
        c.step(in, root);
        benchmark::DoNotOptimize(c.pose(n - 1).head_height);
    }
    // items = avatar steps: items_per_second / 1e6 is avatars per microsecond; the per-avatar cost
    // is the time / N (counter us_per_avatar).
    state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(n));
    state.counters["us_per_avatar"] = benchmark::Counter(1e-6 * static_cast<double>(n),
                                                         benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
    state.SetLabel(m->network->kernel() + ", " + std::to_string(c.threads()) + " thread(s)");
}

void driver_step_paper(benchmark::State& state) { single(state, paper_model()); }
void crowd_default(benchmark::State& state) { crowd(state, default_model(), 1); }
void crowd_fast(benchmark::State& state) { crowd(state, fast_model(), 1); }
void crowd_paper(benchmark::State& state) { crowd(state, paper_model(), 1); }
void crowd_default_2threads(benchmark::State& state) { crowd(state, default_model(), 2); }
void crowd_fast_2threads(benchmark::State& state) { crowd(state, fast_model(), 2); }
void crowd_paper_2threads(benchmark::State& state) { crowd(state, paper_model(), 2); }

/// The paper network (101 -> 1000 -> 153, fp32, as paper_fp32_simd) with its step on two threads.
void paper_fp32_simd_2threads(benchmark::State& state) {
    using Model = em::nn::PaperModel<em::nn::backend::Simd>;
    const auto p = em::nn::random_lstm_dense(101, 1000, 153, 42, em::nn::RandomInit::trained_like);
    const Model one = em::nn::make_model<Model>(p);
    em::nn::ParallelLstmDense<Model> net(one.weights(), 2);
    constexpr std::size_t frames = 64;
    std::vector<float> x(frames * 101);
    for (std::size_t t = 0; t < frames; ++t)
        for (std::size_t k = 0; k < 101; ++k)
            x[t * 101 + k] = static_cast<float>(std::sin(0.1 * static_cast<double>(t) + 0.37 * static_cast<double>(k)));
    std::size_t t = 0;
    for (auto _ : state) {
        const auto y = net.step(std::span<const float, 101>(x.data() + (t++ % frames) * 101, 101));
        benchmark::DoNotOptimize(y.data());
    }
    state.counters["weight_GB/s"] = benchmark::Counter(static_cast<double>(std::get<0>(one.weights())->bytes() + std::get<1>(one.weights())->bytes()) * 1e-9,
                                                       benchmark::Counter::kIsIterationInvariantRate);
    state.SetLabel(std::to_string(net.threads()) + " threads");
}

BENCHMARK(driver_step_paper)->Unit(benchmark::kMicrosecond);
BENCHMARK(crowd_default)->Arg(1)->Arg(8)->Arg(32)->Arg(128)->Unit(benchmark::kMicrosecond);
BENCHMARK(crowd_fast)->Arg(1)->Arg(8)->Arg(32)->Arg(128)->Unit(benchmark::kMicrosecond);
BENCHMARK(crowd_paper)->Arg(1)->Arg(8)->Arg(32)->Arg(128)->Unit(benchmark::kMicrosecond);
BENCHMARK(crowd_default_2threads)->Arg(32)->Arg(128)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(crowd_fast_2threads)->Arg(32)->Arg(128)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(crowd_paper_2threads)->Arg(32)->Arg(128)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(paper_fp32_simd_2threads)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace bench_crowd
