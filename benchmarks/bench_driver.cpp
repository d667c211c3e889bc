// runtime::AvatarDriver per frame (sensor + network + decoding + smoothing + FK + ground contact
// + foot lock + clearance) on the shipped model, against the network step alone (the baseline:
// what the driver adds is the ratio); each post-network stage on and off, and alone; and the
// worst frame of a 10,000-frame run (real-time guarantee, issue 8).
// SPDX-License-Identifier: MIT
#include <envmotion/runtime/avatar_driver.hpp>

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <filesystem>
#include <vector>

using namespace envmotion;

namespace {

#if ENVMOTION_BENCH_BUILD_ONLY
// ENVMOTION_BENCHMARKS_BUILD_ONLY (benchmarks/CMakeLists.txt): say so in the output's context block.
[[maybe_unused]] const int envmotion_bench_build_only_note =
    (benchmark::AddCustomContext("envmotion_build", "-O0, ENVMOTION_BENCHMARKS_BUILD_ONLY: compiled to check the build, timings mean nothing"), 0);
#endif

// fast.emw: one LSTM 256 (the shipped default until stop 21; every benchmark below but the two
// *_default ones). default.emw: four of them as one LSTM 1024 (examples/models/README.md).
std::shared_ptr<const runtime::DriverModel> shipped_model() {
    static const auto m = runtime::DriverModel::load(std::filesystem::path(ENVMOTION_BENCH_SOURCE_DIR) / "examples/models/fast.emw");
    return m;
}

std::shared_ptr<const runtime::DriverModel> ensemble_model() {
    static const auto m = runtime::DriverModel::load(std::filesystem::path(ENVMOTION_BENCH_SOURCE_DIR) / "examples/models/default.emw");
    return m;
}

std::shared_ptr<const runtime::SceneIndex> corridor() {
    static const auto s = [] {
        sensor::Scene<double> sc;
        sc.add("wall_left", math::Aabb<double>::from_min_max({1.6, 0, -1}, {1.8, 2.6, 400}));
        sc.add("wall_right", math::Aabb<double>::from_min_max({-1.8, 0, -1}, {-1.6, 2.6, 400}));
        for (int i = 0; i < 100; ++i)
            sc.add("ceiling_" + std::to_string(i), math::Aabb<double>::from_min_max({-1.6, 1.25, 4.0 * i + 1.6}, {1.6, 2.6, 4.0 * i + 3.2}));
        return std::make_shared<const runtime::SceneIndex>(sc);
    }();
    return s;
}

runtime::UpperBodyFrame arm_swing(int t) {
    runtime::UpperBodyFrame f;
    const float ph = 0.2f * static_cast<float>(t);
    f.rotations[5] = math::Quat<float>(Eigen::AngleAxis<float>(0.5f * std::sin(ph), math::Vec3<float>::UnitX()));
    f.rotations[9] = math::Quat<float>(Eigen::AngleAxis<float>(0.5f * std::cos(ph), math::Vec3<float>::UnitX()));
    return f;
}

// Baseline: the shipped network's step alone (same model, same kernel).
void network_only(benchmark::State& state, const std::shared_ptr<const runtime::DriverModel>& m) {
    auto net = m->network->make_state();
    std::vector<float> x(m->input_size(), 0.1f);
    int t = 0;
    for (auto _ : state) {
        x[static_cast<std::size_t>(t) % x.size()] = 0.01f * static_cast<float>(t % 13);
        ++t;
        benchmark::DoNotOptimize(net->step(x).data());
    }
    state.SetItemsProcessed(state.iterations());
    state.SetLabel(m->network->kernel());
}
void driver_network_only_baseline(benchmark::State& state) { network_only(state, shipped_model()); }
void driver_network_only_default(benchmark::State& state) { network_only(state, ensemble_model()); }
// The same default.emw as one LSTM of 1024 units, zero blocks included (NetworkKernel::merged: how
// it ran before make_network split ensembles into their members); driver_network_only_default's
// baseline.
void driver_network_only_default_merged(benchmark::State& state) {
    static const auto m = runtime::DriverModel::load(std::filesystem::path(ENVMOTION_BENCH_SOURCE_DIR) / "examples/models/default.emw",
                                                     runtime::NetworkKernel::merged);
    network_only(state, m);
}

void whole_step(benchmark::State& state, const std::shared_ptr<const runtime::DriverModel>& m) {
    runtime::AvatarDriver d(m);
    d.set_scene(corridor());
    int t = 0;
    for (auto _ : state) {
        const auto in = arm_swing(t);
        runtime::RootMotion root;
        root.position = math::Vec3<float>(0, 0, 0.04f * static_cast<float>(t % 10000));
        ++t;
        benchmark::DoNotOptimize(d.step(in, root).head_height);
    }
    state.SetItemsProcessed(state.iterations());
}
void driver_step(benchmark::State& state) { whole_step(state, shipped_model()); }
// The shipped default.emw with everything on; its baseline is driver_network_only_default.
void driver_step_default(benchmark::State& state) { whole_step(state, ensemble_model()); }

// The post-network stages (issue 13): the whole step with each stage switched on alone, all off
// and all on (the default), same corridor walk. Arg: bit 0 smoothing, bit 1 foot lock, bit 2
// clearance. The goal: all on (7) <= 1.5x driver_network_only_baseline.
void driver_step_stages(benchmark::State& state) {
    const auto bits = state.range(0);
    runtime::DriverOptions o;
    o.smoothing.enabled = (bits & 1) != 0;
    o.foot_lock.enabled = (bits & 2) != 0;
    o.clearance.enabled = (bits & 4) != 0;
    runtime::AvatarDriver d(shipped_model(), o);
    d.set_scene(corridor());
    int t = 0;
    std::size_t locked = 0, cleared = 0;
    for (auto _ : state) {
        const auto in = arm_swing(t);
        runtime::RootMotion root;
        root.position = math::Vec3<float>(0, 0, 0.04f * static_cast<float>(t % 10000));
        ++t;
        const auto& p = d.step(in, root);
        locked += (p.flags & (runtime::foot_locked_left | runtime::foot_locked_right)) ? 1 : 0;
        cleared += (p.flags & runtime::clearance_active) ? 1 : 0;
        benchmark::DoNotOptimize(p.head_height);
    }
    state.counters["locked_frac"] = static_cast<double>(locked) / static_cast<double>(std::max(1, t));
    state.counters["clearance_frac"] = static_cast<double>(cleared) / static_cast<double>(std::max(1, t));
    state.SetLabel(bits == 0 ? "stages off" : bits == 7 ? "all on (default)" : bits == 1 ? "smoothing" : bits == 2 ? "foot lock" : bits == 4 ? "clearance" : "mixed");
    state.SetItemsProcessed(state.iterations());
}

// Each stage alone on a driven pose (the shipped skeleton, 31 joints): smoothing of every local
// rotation + root height; the foot lock with both feet locked; the clearance net under a ceiling.
void stage_smoothing(benchmark::State& state) {
    const auto m = shipped_model();
    runtime::PoseSmoother sm(m->joints());
    runtime::SmoothingOptions o;
    std::vector<math::Quat<float>> q(m->joints());
    int t = 0;
    for (auto _ : state) {
        for (std::size_t j = 0; j < q.size(); ++j)
            q[j] = math::Quat<float>(Eigen::AngleAxis<float>(0.3f * std::sin(0.1f * static_cast<float>(t + static_cast<int>(j))), math::Vec3<float>::UnitX()));
        ++t;
        benchmark::DoNotOptimize(sm.filter(std::span<math::Quat<float>>(q), 0.9f, 30.0f, o));
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(state.iterations());
}

struct DrivenPose {
    std::vector<math::Quat<float>> rot;
    std::vector<math::Vec3<float>> trans;
    std::vector<math::Transform<float>> world;
};
DrivenPose driven_pose() {
    runtime::DriverOptions o;
    o.foot_lock.enabled = o.clearance.enabled = false;
    runtime::AvatarDriver d(shipped_model(), o);
    const runtime::FullBodyPose* p = nullptr;
    for (int t = 0; t < 30; ++t) p = &d.step(arm_swing(t), {});
    return {p->local_rotations, p->local_translations, p->world};
}

void stage_foot_lock(benchmark::State& state) {
    const auto m = shipped_model();
    const DrivenPose base = driven_pose();
    DrivenPose p = base;
    runtime::FootLock lock(*m->skeleton);
    runtime::FootLockOptions o;
    o.height_on = o.height_off = 10.0f;  // always in contact: both legs solved every frame
    o.max_stretch = o.max_root_distance = 100.0f;
    int t = 0;
    for (auto _ : state) {
        p.rot = base.rot;
        p.world = base.world;
        const float dz = 0.002f * static_cast<float>(t++ % 50);
        for (auto& w : p.world) w.translation.z() += dz;
        benchmark::DoNotOptimize(lock.apply(*m->skeleton, std::span(p.rot), std::span<const math::Vec3<float>>(p.trans), std::span(p.world), 0.0f, {},
                                            30.0f, o).locked);
    }
    state.SetItemsProcessed(state.iterations());
}

void stage_clearance(benchmark::State& state) {
    const auto m = shipped_model();
    sensor::Scene<double> sc;
    sc.add("ceiling", math::Aabb<double>::from_min_max({-2, 1.2, -2}, {2, 2.6, 2}));
    const runtime::SceneIndex scene(sc);
    const DrivenPose base = driven_pose();
    DrivenPose p = base;
    runtime::Clearance c(*m->skeleton);
    runtime::ClearanceOptions o;
    std::size_t active = 0;
    for (auto _ : state) {
        p.rot = base.rot;
        p.trans = base.trans;
        p.world = base.world;
        active += c.apply(*m->skeleton, std::span(p.rot), std::span(p.trans), std::span(p.world), scene.bvh(), {0, 0, 0}, 30.0f, o).active ? 1 : 0;
    }
    state.counters["active_frac"] = static_cast<double>(active) / static_cast<double>(std::max<std::size_t>(1, state.iterations()));
    state.SetItemsProcessed(state.iterations());
}

double thread_cpu_us() noexcept {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

// 10,000 frames per iteration; counters: median, p99 and worst single frame in wall time (what a
// render loop sees, including preemption on a shared machine) and in thread CPU time (the
// driver's own work), microseconds.
void driver_10000_frames_worst_case(benchmark::State& state) {
    runtime::AvatarDriver d(shipped_model());
    d.set_scene(corridor());
    std::vector<double> us(10000), cpu(10000);
    double worst = 0, p99 = 0, median = 0, worst_cpu = 0, p99_cpu = 0;
    for (auto _ : state) {
        d.reset();
        for (int t = 0; t < 10000; ++t) {
            const auto in = arm_swing(t);
            runtime::RootMotion root;
            root.position = math::Vec3<float>(0, 0, 0.04f * static_cast<float>(t));
            const double c0 = thread_cpu_us();
            const auto a = std::chrono::steady_clock::now();
            benchmark::DoNotOptimize(d.step(in, root).head_height);
            const auto b = std::chrono::steady_clock::now();
            cpu[static_cast<std::size_t>(t)] = thread_cpu_us() - c0;
            us[static_cast<std::size_t>(t)] = std::chrono::duration<double, std::micro>(b - a).count();
        }
        std::vector<double> s = us, c = cpu;
        std::sort(s.begin(), s.end());
        std::sort(c.begin(), c.end());
        worst = std::max(worst, s.back());
        p99 = std::max(p99, s[9899]);
        median = s[5000];
        worst_cpu = std::max(worst_cpu, c.back());
        p99_cpu = std::max(p99_cpu, c[9899]);
    }
    state.counters["median_us"] = median;
    state.counters["p99_us"] = p99;
    state.counters["worst_us"] = worst;
    state.counters["p99_cpu_us"] = p99_cpu;
    state.counters["worst_cpu_us"] = worst_cpu;
    state.counters["budget_90Hz_us"] = 1e6 / 90.0;
    state.SetItemsProcessed(state.iterations() * 10000);
}

}  // namespace

BENCHMARK(driver_network_only_baseline);
BENCHMARK(driver_step);
BENCHMARK(driver_network_only_default_merged);
BENCHMARK(driver_network_only_default);
BENCHMARK(driver_step_default);
BENCHMARK(driver_step_stages)->Arg(0)->Arg(1)->Arg(2)->Arg(4)->Arg(7);
BENCHMARK(stage_smoothing);
BENCHMARK(stage_foot_lock);
BENCHMARK(stage_clearance);
BENCHMARK(driver_10000_frames_worst_case)->Unit(benchmark::kMillisecond)->Iterations(3);
