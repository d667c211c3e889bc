// Dataset build: source seconds processed per second with 1 and 2 threads over 16 real CMU files (with mirror copies).
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/dataset.hpp>

#include <benchmark/benchmark.h>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <vector>

using namespace envmotion;

namespace {

// 16 files of 6 subjects: walks, runs, the low postures of 01_13; ~4 min of source motion.
const std::vector<std::filesystem::path>& bench_files() {
    static const std::vector<std::filesystem::path> files = [] {
        std::vector<std::filesystem::path> out;
        for (const char* n : {"01_13", "02_01", "02_02", "02_05", "02_09", "03_03", "05_01", "06_01", "06_04", "06_08", "07_01", "07_03",
                              "07_06", "07_09", "09_01", "09_05"})
            out.push_back(std::filesystem::path(ENVMOTION_BENCH_DATA_DIR) / "mocap/cmu" / (std::string(n) + ".bvh"));
        return out;
    }();
    return files;
}

dataset::DatasetOptions bench_options(std::size_t threads) {
    dataset::DatasetOptions o;
    o.mirror = true;
    o.threads = threads;
    return o;
}

// Seconds of source motion (after the T-pose frame is dropped) in the bench files.
double source_seconds() {
    static const double s = [] {
        double t = 0;
        for (const auto& f : bench_files()) t += dataset::load_source(f, bench_options(1)).duration();
        return t;
    }();
    return s;
}

std::size_t build_rows(std::size_t threads) {
    std::size_t rows = 0;
    dataset::build_dataset_streamed(bench_files(), bench_options(threads), [&](const dataset::TakeRows& t) { rows += t.info.frames; });
    return rows;
}

double process_cpu_seconds() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Time = wall time of one build (UseRealTime), CPU = the process's CPU time over all threads.
void dataset_build(benchmark::State& state) {
    const auto threads = static_cast<std::size_t>(state.range(0));
    if (!std::filesystem::exists(bench_files().front())) {
        state.SkipWithError("the shared CMU data is missing (ENVMOTION_DATA_DIR)");
        return;
    }
    const double src = source_seconds();
    std::size_t rows = 0;
    for (auto _ : state) rows = build_rows(threads);
    state.counters["source_s_per_s"] = benchmark::Counter(src, benchmark::Counter::kIsIterationInvariantRate);
    state.counters["rows"] = static_cast<double>(rows);
}
BENCHMARK(dataset_build)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);

// The ratio in one run: each iteration builds with 1 thread, then with 2, back to back, so load from
// elsewhere on the machine falls on both alike. speedup = wall(1) / wall(2); cpu_ratio = CPU(2) / CPU(1)
// (the threads' overhead: 1.0 = none).
void dataset_build_speedup(benchmark::State& state) {
    if (!std::filesystem::exists(bench_files().front())) {
        state.SkipWithError("the shared CMU data is missing (ENVMOTION_DATA_DIR)");
        return;
    }
    const double src = source_seconds();
    double wall[2] = {0, 0}, cpu[2] = {0, 0};
    for (auto _ : state) {
        for (std::size_t k = 0; k < 2; ++k) {
            const auto w0 = std::chrono::steady_clock::now();
            const double c0 = process_cpu_seconds();
            benchmark::DoNotOptimize(build_rows(k + 1));
            cpu[k] += process_cpu_seconds() - c0;
            wall[k] += std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
        }
    }
    const auto n = static_cast<double>(state.iterations());
    state.counters["speedup"] = wall[0] / wall[1];
    state.counters["cpu_ratio"] = cpu[1] / cpu[0];
    state.counters["src_s_per_s_t1"] = src * n / wall[0];
    state.counters["src_s_per_s_t2"] = src * n / wall[1];
    state.counters["cpu_ms_t1"] = 1e3 * cpu[0] / n;
    state.counters["cpu_ms_t2"] = 1e3 * cpu[1] / n;
}
BENCHMARK(dataset_build_speedup)->UseRealTime()->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace
