// runtime::split_block_diagonal and runtime::EnsembleNetwork: a merged ensemble (the layout
// python/envmotion/ensemble.py writes) splits back into its members exactly, and runs without its
// zero blocks with the merged network's outputs (reference loops, float tolerance), a batch equal
// to its states bit for bit.
// SPDX-License-Identifier: MIT
#include "nn_test_util.hpp"
#include "test_support.hpp"

#include <envmotion/io/weights.hpp>
#include <envmotion/nn/params.hpp>
#include <envmotion/runtime/network.hpp>

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

namespace nn = envmotion::nn;
namespace rt = envmotion::runtime;

namespace {

// K members as one LSTM of K*H units, laid out as envmotion.ensemble does (written again here from
// the layout rules, independently of the C++ split).
nn::LstmDenseParams ens_merge(const std::vector<nn::LstmDenseParams>& ms) {
    const std::size_t k = ms.size(), h = ms[0].hidden(), in = ms[0].input(), out = ms[0].output(), kh = k * h;
    nn::LstmDenseParams p;
    p.lstm.input = in;
    p.lstm.hidden = kh;
    p.dense.input = kh;
    p.dense.output = out;
    p.lstm.weight_ih.assign(4 * kh * in, 0.0f);
    p.lstm.weight_hh.assign(4 * kh * kh, 0.0f);
    p.lstm.bias_ih.assign(4 * kh, 0.0f);
    p.lstm.bias_hh.assign(4 * kh, 0.0f);
    p.dense.weight.assign(out * kh, 0.0f);
    p.dense.bias.assign(out, 0.0f);
    for (std::size_t j = 0; j < k; ++j)
        for (std::size_t q = 0; q < 4; ++q)
            for (std::size_t u = 0; u < h; ++u) {
                const std::size_t dst = q * kh + j * h + u, src = q * h + u;
                for (std::size_t c = 0; c < in; ++c) p.lstm.weight_ih[dst * in + c] = ms[j].lstm.weight_ih[src * in + c];
                for (std::size_t c = 0; c < h; ++c) p.lstm.weight_hh[dst * kh + j * h + c] = ms[j].lstm.weight_hh[src * h + c];
                p.lstm.bias_ih[dst] = ms[j].lstm.bias_ih[src];
                p.lstm.bias_hh[dst] = ms[j].lstm.bias_hh[src];
            }
    for (std::size_t j = 0; j < k; ++j)
        for (std::size_t o = 0; o < out; ++o) {
            for (std::size_t c = 0; c < h; ++c) p.dense.weight[o * kh + j * h + c] = ms[j].dense.weight[o * h + c] / static_cast<float>(k);
            p.dense.bias[o] += ms[j].dense.bias[o] / static_cast<float>(k);
        }
    return p;
}

std::vector<nn::LstmDenseParams> ens_members(std::size_t k, std::size_t in, std::size_t h, std::size_t out) {
    std::vector<nn::LstmDenseParams> ms;
    for (std::size_t j = 0; j < k; ++j) ms.push_back(nn::random_lstm_dense(in, h, out, 100 + j));
    return ms;
}

std::vector<float> ens_run(const rt::Network& net, const std::vector<float>& x, std::size_t steps) {
    auto st = net.make_state();
    std::vector<float> y;
    for (std::size_t t = 0; t < steps; ++t) {
        const auto o = st->step(std::span<const float>(x.data() + t * net.input(), net.input()));
        y.insert(y.end(), o.begin(), o.end());
    }
    return y;
}

}  // namespace

TEST_CASE("split_block_diagonal: the merged layout splits back into its members (dense / K, the bias on member 0)") {
    const auto ms = ens_members(3, 10, 24, 7);
    const auto merged = ens_merge(ms);
    const auto parts = rt::split_block_diagonal(merged);
    REQUIRE(parts.size() == 3);
    for (std::size_t j = 0; j < 3; ++j) {
        INFO("member " << j);
        CHECK(parts[j].input() == 10);
        CHECK(parts[j].hidden() == 24);
        CHECK(parts[j].output() == 7);
        CHECK(parts[j].lstm.weight_ih == ms[j].lstm.weight_ih);
        CHECK(parts[j].lstm.weight_hh == ms[j].lstm.weight_hh);
        CHECK(parts[j].lstm.bias_ih == ms[j].lstm.bias_ih);
        CHECK(parts[j].lstm.bias_hh == ms[j].lstm.bias_hh);
        std::vector<float> w(ms[j].dense.weight);
        for (auto& v : w) v /= 3.0f;
        CHECK(parts[j].dense.weight == w);
        if (j == 0) CHECK(parts[0].dense.bias == merged.dense.bias);
        else CHECK(std::all_of(parts[j].dense.bias.begin(), parts[j].dense.bias.end(), [](float v) { return v == 0.0f; }));
    }
    // Four members of 16 are also two of 32: the largest K wins.
    const auto four = rt::split_block_diagonal(ens_merge(ens_members(4, 5, 16, 3)));
    CHECK(four.size() == 4);
    // Members below min_member_hidden are not split out: four of 8 units are split as two of 16.
    CHECK(rt::split_block_diagonal(ens_merge(ens_members(4, 5, 8, 3))).size() == 2);
    CHECK(rt::split_block_diagonal(ens_merge(ens_members(4, 5, 8, 3)), 8).size() == 4);
    CHECK(rt::split_block_diagonal(ens_merge(ens_members(2, 5, 8, 3))).empty());
}

TEST_CASE("split_block_diagonal: a full recurrent matrix, or one entry off the blocks, is not an ensemble") {
    CHECK(rt::split_block_diagonal(nn::random_lstm_dense(10, 64, 7, 5)).empty());
    auto merged = ens_merge(ens_members(2, 6, 16, 4));
    CHECK(rt::split_block_diagonal(merged).size() == 2);
    merged.lstm.weight_hh[(2 * 32 + 20) * 32 + 3] = 1e-30f;  // gate g, unit 20 (member 1) reads unit 3 (member 0)
    CHECK(rt::split_block_diagonal(merged).empty());
}

TEST_CASE("make_network: an ensemble runs as its members, with the merged network's outputs") {
    envmotion::io::ModelFile mf;
    mf.params = ens_merge(ens_members(4, 12, 32, 9));
    const auto net = rt::make_network(mf);
    CHECK(net->hidden() == 128);
    CHECK(net->kernel().rfind("ensemble 4 x dynamic 12x32x9 simd ", 0) == 0);
    const auto merged = rt::make_network(mf, rt::NetworkKernel::merged);
    CHECK(merged->kernel().rfind("dynamic 12x128x9 simd ", 0) == 0);
    CHECK(merged->hidden() == 128);
    const auto ref = rt::make_network(mf, rt::NetworkKernel::reference);

    const std::size_t steps = 40;
    const auto x = nn_test::input_sequence(steps, 12, 9);
    const auto ye = ens_run(*net, x, steps), ym = ens_run(*merged, x, steps), yr = ens_run(*ref, x, steps);
    REQUIRE(ye.size() == yr.size());
    float worst_ref = 0.0f, worst_merged = 0.0f, scale = 0.0f;
    for (std::size_t i = 0; i < ye.size(); ++i) {
        worst_ref = std::max(worst_ref, std::fabs(ye[i] - yr[i]));
        worst_merged = std::max(worst_merged, std::fabs(ye[i] - ym[i]));
        scale = std::max(scale, std::fabs(yr[i]));
    }
    INFO("max |ensemble - reference| " << worst_ref << ", max |ensemble - merged simd| " << worst_merged << ", scale " << scale);
    CHECK(scale > 0.05f);
    CHECK(worst_ref < 1e-5f * std::max(1.0f, scale));
    CHECK(worst_merged < 1e-5f * std::max(1.0f, scale));

    // bf16 storage: the members keep it.
    mf.dtype = envmotion::io::WeightDtype::bf16;
    CHECK(rt::make_network(mf)->kernel().find(" bf16") != std::string::npos);
}

TEST_CASE("EnsembleNetwork: a batch of avatars equals their own states bit for bit, reset included") {
    envmotion::io::ModelFile mf;
    mf.params = ens_merge(ens_members(2, 8, 16, 5));
    const auto net = rt::make_network(mf);
    REQUIRE(net->kernel().rfind("ensemble 2 x ", 0) == 0);
    const std::size_t n = 3, steps = 25;
    auto batch = net->make_batch(n);
    REQUIRE(batch->size() == n);
    std::vector<std::unique_ptr<rt::NetworkState>> states;
    std::vector<std::vector<float>> xs;
    for (std::size_t b = 0; b < n; ++b) {
        states.push_back(net->make_state());
        xs.push_back(nn_test::input_sequence(steps, 8, 20 + b));
    }
    std::size_t mismatches = 0;
    for (std::size_t t = 0; t < steps; ++t) {
        if (t == 12) {  // avatar 1 starts a new sequence
            batch->reset(1);
            states[1]->reset();
        }
        std::vector<const float*> xp;
        for (std::size_t b = 0; b < n; ++b) xp.push_back(xs[b].data() + t * 8);
        batch->step(0, 1, xp.data());
        batch->step(1, n - 1, xp.data() + 1);
        for (std::size_t b = 0; b < n; ++b) {
            const auto ys = states[b]->step(std::span<const float>(xp[b], 8));
            const auto yb = batch->output(b);
            REQUIRE(ys.size() == yb.size());
            if (std::memcmp(ys.data(), yb.data(), ys.size() * sizeof(float)) != 0) ++mismatches;
        }
    }
    CHECK(mismatches == 0);
}

TEST_CASE("EnsembleNetwork: members must agree on input and output sizes") {
    envmotion::io::ModelFile a, b;
    a.params = nn::random_lstm_dense(8, 16, 5, 1);
    b.params = nn::random_lstm_dense(8, 16, 6, 2);
    std::vector<std::shared_ptr<const rt::Network>> ms{rt::make_network(a), rt::make_network(b)};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::EnsembleNetwork(ms), "EnsembleNetwork: member 1 is 8 -> 6, member 0 is 8 -> 5");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::EnsembleNetwork({}), "expected at least one member network");
}
