// nn::DynamicSimdLstmDense: any shape on the Simd kernels, against the compiled shape (bit for bit)
// and the reference loops (tolerance), and runtime::make_network's choice for shapes not compiled in.
// SPDX-License-Identifier: MIT
#include "nn_test_util.hpp"

#include <envmotion/io/weights.hpp>
#include <envmotion/nn/dynamic_lstm_dense.hpp>
#include <envmotion/nn/dynamic_simd_lstm_dense.hpp>
#include <envmotion/nn/lstm_dense.hpp>
#include <envmotion/runtime/network.hpp>

#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

namespace nn = envmotion::nn;

namespace {

template <nn::WeightType W, std::size_t In, std::size_t H, std::size_t Out>
void check_same_as_compiled() {
    const auto p = nn::random_lstm_dense(In, H, Out, 7, nn::RandomInit::trained_like);
    auto compiled = nn::make_model<nn::LstmDense<float, In, H, Out, nn::backend::Simd, W>>(p);
    nn::DynamicSimdLstmDense<W> dynamic(p);
    const auto x = nn_test::input_sequence(24, In, 3);
    const auto yc = nn_test::run(compiled, x);
    const auto yd = dynamic.run(x);
    REQUIRE(yc.size() == yd.size());
    // The same kernels and summation order: identical bits, not merely close.
    CHECK(std::memcmp(yc.data(), yd.data(), yc.size() * sizeof(float)) == 0);
    // And the hidden state after the last frame.
    const auto hc = compiled.template layer<0>().output();
    const auto hd = dynamic.hidden_state();
    CHECK(std::memcmp(hc.data(), hd.data(), H * sizeof(float)) == 0);
}

}  // namespace

TEST_CASE("DynamicSimdLstmDense equals the compiled Simd model bit for bit (f32, bf16, int8)") {
    check_same_as_compiled<float, 101, 256, 94>();  // the shipped default model's shape
    check_same_as_compiled<nn::bf16, 101, 256, 94>();
    check_same_as_compiled<std::int8_t, 101, 256, 94>();
    check_same_as_compiled<float, 7, 13, 5>();  // nothing a multiple of any SIMD width
    check_same_as_compiled<float, 51, 1000, 94>();
}

TEST_CASE("DynamicSimdLstmDense runs shapes no binary compiles, close to the reference loops") {
    for (const auto& shape : {std::array<std::size_t, 3>{3, 1, 1}, {64, 64, 94}, {33, 17, 65}, {101, 130, 153}}) {
        const auto p = nn::random_lstm_dense(shape[0], shape[1], shape[2], 11, nn::RandomInit::trained_like);
        nn::DynamicLstmDense ref(p);
        nn::DynamicSimdLstmDense<float> simd(p);
        CHECK(simd.input() == shape[0]);
        CHECK(simd.weights()->gate_stride() % nn::detail::lanes == 0);
        CHECK(simd.weights()->gate_stride() >= shape[1]);
        const auto x = nn_test::input_sequence(30, shape[0], 5);
        const auto yr = ref.run(x), ys = simd.run(x);
        REQUIRE(yr.size() == ys.size());
        float worst = 0.0f, scale = 0.0f;
        for (std::size_t i = 0; i < yr.size(); ++i) {
            worst = std::max(worst, std::fabs(yr[i] - ys[i]));
            scale = std::max(scale, std::fabs(yr[i]));
        }
        INFO("shape " << shape[0] << "x" << shape[1] << "x" << shape[2] << ": max |simd - reference| " << worst);
        CHECK(scale > 0.05f);                          // the outputs are not all ~0 (the comparison means something)
        CHECK(worst < 1e-4f * std::max(1.0f, scale));  // float reordering and FMA over 30 recurrent steps
    }
}

TEST_CASE("make_network: compiled shapes stay compiled in header-only code, any other shape runs on SimdNetwork") {
    namespace rt = envmotion::runtime;
    envmotion::io::ModelFile mf;
    mf.params = nn::random_lstm_dense(64, 64, 94, 3);
    const auto odd = rt::make_network(mf);
    CHECK(odd->kernel() == std::string("dynamic 64x64x94 simd ") + nn::detail::simd::kernel_table().isa + " f32");
    CHECK(rt::make_network(mf, rt::NetworkKernel::reference)->kernel() == "dynamic 64x64x94 reference f32");
    mf.params = nn::random_lstm_dense(113, 256, 96, 3);  // fast.emw's shape, one of DefaultShapes
    CHECK(rt::make_network(mf)->kernel() == "compiled 113x256x96 simd f32");
    mf.params = nn::random_lstm_dense(117, 256, 96, 3);  // default.emw's members' shape
    CHECK(rt::make_network(mf)->kernel() == "compiled 117x256x96 simd f32");
    mf.params = nn::random_lstm_dense(101, 256, 94, 3);  // not shipped, so not compiled in
    CHECK(rt::make_network(mf)->kernel() == std::string("dynamic 101x256x94 simd ") + nn::detail::simd::kernel_table().isa + " f32");
    mf.dtype = envmotion::io::WeightDtype::bf16;
    mf.params = nn::random_lstm_dense(33, 17, 65, 3);
    CHECK(rt::make_network(mf)->kernel().find(" bf16") != std::string::npos);
    // A state of the odd network steps and returns its output size.
    mf.dtype = envmotion::io::WeightDtype::f32;
    mf.params = nn::random_lstm_dense(64, 64, 94, 3);
    const auto net = rt::make_network(mf);
    auto st = net->make_state();
    std::vector<float> x(64, 0.5f);
    CHECK(st->step(x).size() == 94);
}
