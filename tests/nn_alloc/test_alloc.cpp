// step() and batched steps allocate nothing after warm-up: global operator new is counted.
// SPDX-License-Identifier: MIT
#include <envmotion/io/weights.hpp>
#include <envmotion/nn/lstm_dense.hpp>
#include <envmotion/runtime/network.hpp>

#include "alloc_counter.hpp"
#include "test_support.hpp"

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <vector>

using namespace envmotion::nn;

namespace {
template <class Model>
void check_no_allocation_in_steps() {
    using Tr = lstm_dense_traits<Model>;
    constexpr std::size_t in = Model::in_size, out = Model::out_size;
    const auto p = random_lstm_dense(Tr::input, Tr::hidden, Tr::output, 1);
    auto model = make_model<Model>(p);
    std::vector<Model> avatars(5, model);
    std::vector<float> x(5 * in, 0.25f), y(5 * out);
    model.step(std::span<const float, in>(x.data(), in));  // warm-up
    const std::size_t before = g_allocations.load();
    float sink = 0.0f;
    for (int t = 0; t < 1000; ++t) {
        x[static_cast<std::size_t>(t) % in] = static_cast<float>(t % 7) * 0.1f;
        sink += model.step(std::span<const float, in>(x.data(), in))[0];
        if (t % 10 == 0) Model::step_batch(std::span<Model>(avatars), x, y);
        if (t % 250 == 0) model.reset();
    }
    const std::size_t during = g_allocations.load() - before;
    CHECK(during == 0);
    CHECK(std::isfinite(sink));
}
}  // namespace

TEST_CASE("the allocation counter works (a vector push_back is seen)") {
    const std::size_t before = g_allocations.load();
    std::vector<int> v;
    v.push_back(1);
    CHECK(g_allocations.load() - before >= 1);
    const std::size_t b2 = g_allocations.load();
    auto m = make_model<LstmDense<float, 3, 4, 2>>(random_lstm_dense(3, 4, 2, 1));  // weights + state
    CHECK(g_allocations.load() - b2 >= 3);
}

TEST_CASE("no heap allocation across 1000 steps (+ batched steps), every backend and storage") {
    check_no_allocation_in_steps<LstmDense<float, 101, 256, 153, backend::Simd>>();
    check_no_allocation_in_steps<LstmDense<float, 101, 256, 153, backend::Reference>>();
    check_no_allocation_in_steps<LstmDense<float, 101, 256, 153, backend::Simd, bf16>>();
    check_no_allocation_in_steps<LstmDense<float, 101, 256, 153, backend::Simd, std::int8_t>>();
    check_no_allocation_in_steps<LstmDense<float, 7, 16, 5, backend::Simd, float, activation::Sigmoid>>();
}

TEST_CASE("runtime::EnsembleNetwork: state and batch steps allocate nothing after warm-up") {
    // A block-diagonal LSTM of 2 x 16 units (the recurrent entries off the blocks zeroed): make_network
    // splits it into an EnsembleNetwork of two members.
    auto p = random_lstm_dense(10, 32, 7, 4);
    for (std::size_t r = 0; r < 4 * 32; ++r)
        for (std::size_t c = 0; c < 32; ++c)
            if ((r % 32) / 16 != c / 16) p.lstm.weight_hh[r * 32 + c] = 0.0f;
    envmotion::io::ModelFile mf;
    mf.params = p;
    const auto net = envmotion::runtime::make_network(mf);
    REQUIRE(net->kernel().rfind("ensemble 2 x ", 0) == 0);
    auto state = net->make_state();
    auto batch = net->make_batch(3);
    std::vector<float> x(10, 0.25f);
    const float* xp[3] = {x.data(), x.data(), x.data()};
    state->step(x);  // warm-up
    batch->step(0, 3, xp);
    const std::size_t before = g_allocations.load();
    float sink = 0.0f;
    for (int t = 0; t < 1000; ++t) {
        x[static_cast<std::size_t>(t) % x.size()] = static_cast<float>(t % 7) * 0.1f;
        sink += state->step(x)[0];
        if (t % 10 == 0) batch->step(0, 3, xp);
        if (t % 250 == 0) {
            state->reset();
            batch->reset(1);
        }
    }
    CHECK(g_allocations.load() - before == 0);
    CHECK(std::isfinite(sink + batch->output(2)[0]));
}
