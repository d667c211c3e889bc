// nn::dispatch: the kernel levels this CPU has, the same inputs under each (compared with each other
// and with the reference loops), the ENVMOTION_SIMD override, and the level the CLI reports.
// SPDX-License-Identifier: MIT
#include "cli_runner.hpp"
#include "test_support.hpp"

#include <envmotion/io/weights.hpp>
#include <envmotion/nn/dispatch.hpp>
#include <envmotion/nn/dynamic_lstm_dense.hpp>
#include <envmotion/nn/dynamic_simd_lstm_dense.hpp>
#include <envmotion/runtime/network.hpp>

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace nn = envmotion::nn;
namespace dispatch = envmotion::nn::dispatch;

namespace {

std::vector<float> inputs(std::size_t steps, std::size_t n) {
    std::vector<float> x(steps * n);
    for (std::size_t t = 0; t < steps; ++t)
        for (std::size_t k = 0; k < n; ++k)
            x[t * n + k] = static_cast<float>(std::sin(0.13 * static_cast<double>(t) + 0.71 * static_cast<double>(k)));
    return x;
}

template <nn::WeightType W>
std::vector<float> run_on(const nn::detail::KernelTable& k, const nn::LstmDenseParams& p, const std::vector<float>& x) {
    nn::DynamicSimdLstmDense<W> m(p, k);
    return m.run(x);
}

float max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
    float worst = 0.0f;
    for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::fabs(a[i] - b[i]));
    return worst;
}

}  // namespace

TEST_CASE("the levels this CPU has: baseline first, each packed for its own width") {
    const auto avail = dispatch::available();
    const auto all = dispatch::compiled();
    REQUIRE(!avail.empty());
    REQUIRE(avail.size() <= all.size());
#if defined(__x86_64__)
    CHECK(std::string(all.front()->isa) == "sse2");
    CHECK(std::string(avail.front()->isa) == "sse2");
    CHECK(all.size() == 3);
    // What this test binary's own flags enable, the CPU has: those levels must be found.
#if defined(__AVX2__) && defined(__FMA__)
    CHECK(dispatch::find("avx2") != nullptr);
#endif
#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512DQ__) && defined(__AVX512VL__)
    CHECK(dispatch::find("avx512") != nullptr);
#endif
#endif
    std::size_t prev = 0;
    for (const auto* k : avail) {
        MESSAGE("level " << std::string(k->isa) << ": " << k->lanes << " floats");
        CHECK(dispatch::find(k->isa) == k);
        CHECK(k->lanes >= prev);  // baseline first, widest last
        prev = k->lanes;
        CHECK((k->gemv_f32 != nullptr));
        CHECK((k->gemv_bf16 != nullptr));
        CHECK((k->gemv_i8 != nullptr));
        CHECK((k->lstm_cell != nullptr));
    }
    CHECK(dispatch::find("no-such-level") == nullptr);
    if (!std::getenv("ENVMOTION_SIMD")) CHECK(&dispatch::active() == avail.back());
}

TEST_CASE("every level this CPU has runs the same inputs to the same outputs (any shape, f32 / bf16 / int8)") {
    const auto avail = dispatch::available();
    for (const auto& shape : {std::array<std::size_t, 3>{101, 256, 94}, {7, 13, 5}, {64, 64, 94}}) {
        const auto p = nn::random_lstm_dense(shape[0], shape[1], shape[2], 21, nn::RandomInit::trained_like);
        const auto x = inputs(20, shape[0]);
        const auto ref = nn::DynamicLstmDense(p).run(x);
        const auto base32 = run_on<float>(*avail.front(), p, x);
        const auto base16 = run_on<nn::bf16>(*avail.front(), p, x);
        const auto base8 = run_on<std::int8_t>(*avail.front(), p, x);
        for (const auto* k : avail) {
            INFO("level " << std::string(k->isa) << ", shape " << shape[0] << "x" << shape[1] << "x" << shape[2]);
            const auto y32 = run_on<float>(*k, p, x);
            const auto y16 = run_on<nn::bf16>(*k, p, x);
            const auto y8 = run_on<std::int8_t>(*k, p, x);
            // Against the reference loops: float reordering and FMA rounding only (f32).
            CHECK(max_abs_diff(y32, ref) < 1e-4f);
            // Between levels: the summation order is the same on every width (even / odd columns,
            // in column order), so the only differences are FMA versus multiply + add (SSE2 has no
            // FMA) and the last bits of exp / tanh: a few float ulps, far below the storage's own
            // error (bf16 ~ 1e-2, int8 ~ 1e-2 of these outputs).
            CHECK(max_abs_diff(y32, base32) < 5e-6f);
            CHECK(max_abs_diff(y16, base16) < 5e-6f);
            CHECK(max_abs_diff(y8, base8) < 5e-6f);
            MESSAGE("level " << std::string(k->isa) << " vs " << std::string(avail.front()->isa) << ": f32 " << max_abs_diff(y32, base32)
                             << ", bf16 " << max_abs_diff(y16, base16) << ", int8 " << max_abs_diff(y8, base8)
                             << "; f32 vs reference " << max_abs_diff(y32, ref));
        }
        // AVX2 and AVX-512 are not compared bit for bit: both fuse the kernels' multiply-adds
        // explicitly, yet they differ in the last bits once GCC's implicit FMA contraction is off
        // (the project builds with -ffp-contract=off) and always with clang 14 - where exactly is not
        // traced (likely xsimd's per-instruction-set exp / tanh). Both are held to the tolerance above.
    }
}

TEST_CASE("the dispatched level equals this translation unit's own kernels when both are the same instruction set") {
    const auto& native = nn::detail::simd::kernel_table();
    const auto* k = dispatch::find(native.isa);
    if (!k) {
        MESSAGE("this test binary's flags (" << std::string(native.isa) << ") are not a dispatch level: nothing to compare");
        return;
    }
    const auto p = nn::random_lstm_dense(51, 100, 94, 5, nn::RandomInit::trained_like);
    const auto x = inputs(12, 51);
    CHECK(run_on<float>(native, p, x).size() == 12 * 94);
    // Same source, same instruction set; only the tuning flags differ (-mtune=generic there).
    CHECK(max_abs_diff(run_on<float>(native, p, x), run_on<float>(*k, p, x)) < 2e-6f);
}

TEST_CASE("ENVMOTION_SIMD chooses the level of the CLI; the CLI reports it; bad values fail naming the variable") {
    namespace et = envmotion::test;
    const auto avail = dispatch::available();
    for (const auto* k : avail) {
        ::setenv("ENVMOTION_SIMD", k->isa, 1);
        const auto r = et::run_cli("nn info");
        ::unsetenv("ENVMOTION_SIMD");
        INFO(r.out << r.err);
        CHECK(r.exit_code == 0);
        CHECK(r.out.find(std::string("simd ") + k->isa + " (") != std::string::npos);
    }
    const auto r0 = et::run_cli("nn info");
    CHECK(r0.out.find(std::string("simd ") + avail.back()->isa + " (") != std::string::npos);
    ::setenv("ENVMOTION_SIMD", "avx1024", 1);
    const auto bad = et::run_cli("nn info");
    ::unsetenv("ENVMOTION_SIMD");
    CHECK(bad.exit_code != 0);
    CHECK(bad.err.find("ENVMOTION_SIMD='avx1024'") != std::string::npos);
    CHECK(bad.err.find("expected one of: sse2") != std::string::npos);
}
