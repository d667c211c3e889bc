// TBPTT engine: finite-difference gradient check (double), thread-count agreement, forward vs nn::DynamicLstmDense.
// SPDX-License-Identifier: MIT
// The train headers come first: they include Eigen with the GCC 12 AVX-512 warning guard.
#include <envmotion/train/adam.hpp>
#include <envmotion/train/tbptt.hpp>
#include <envmotion/nn/dynamic_lstm_dense.hpp>

#include "test_support.hpp"

#include <cmath>
#include <vector>

using namespace envmotion;

namespace {

/// A small problem with everything the engine handles: carried state, a reset inside the
/// window, a padded (mask 0) frame, non-uniform channel weights.
template <class T>
void fill_problem(train::TbpttEngine<T>& e, std::uint64_t seed) {
    nn::detail::SplitMix64 rng{seed};
    const auto& L = e.layout();
    const std::size_t B = e.batch(), S = e.steps();
    for (Eigen::Index j = 0; j < e.inputs().cols(); ++j) {
        for (Eigen::Index r = 0; r < e.inputs().rows(); ++r) e.inputs()(r, j) = static_cast<T>(rng.uniform(-1.5, 1.5));
        for (Eigen::Index r = 0; r < e.targets().rows(); ++r) e.targets()(r, j) = static_cast<T>(rng.uniform(-1.0, 1.0));
        e.mask()[j] = T(1);
    }
    e.mask()[static_cast<Eigen::Index>((S - 1) * B + 0)] = T(0);  // padding at the end of stream 0
    e.resets().assign(B * S, 0);
    e.resets()[(S / 2) * B + (B - 1)] = 1;  // stream B-1 starts a new sequence mid-window
    for (Eigen::Index k = 0; k < static_cast<Eigen::Index>(L.output); ++k) e.channel_weights()[k] = static_cast<T>(rng.uniform(0.2, 2.0));
    for (Eigen::Index b = 0; b < static_cast<Eigen::Index>(B); ++b)
        for (Eigen::Index k = 0; k < static_cast<Eigen::Index>(L.hidden); ++k) {
            e.hidden_state()(k, b) = static_cast<T>(rng.uniform(-0.8, 0.8));
            e.cell_state()(k, b) = static_cast<T>(rng.uniform(-1.5, 1.5));
        }
}

struct TensorRange {
    const char* name;
    std::size_t begin, end;
};

std::vector<TensorRange> tensors(const train::ParamLayout& L) {
    return {{"lstm.weight_ih", L.off_wx(), L.off_wh()},   {"lstm.weight_hh", L.off_wh(), L.off_bih()},
            {"lstm.bias_ih", L.off_bih(), L.off_bhh()},   {"lstm.bias_hh", L.off_bhh(), L.off_wd()},
            {"linear.weight", L.off_wd(), L.off_bd()},    {"linear.bias", L.off_bd(), L.size()}};
}

}  // namespace

TEST_CASE("tbptt: finite-difference gradient check in double, every parameter tensor") {
    const std::size_t In = 4, H = 6, Out = 5, B = 3, S = 7;
    struct Variant {
        unsigned threads;
        bool velocity, dropout;
    };
    for (const Variant& tv : {Variant{1u, false, false}, Variant{2u, false, false}, Variant{1u, true, false}, Variant{2u, true, false},
                              Variant{1u, false, true}, Variant{2u, true, true}}) {
        // Plain variables, not a structured binding: clang 14 cannot capture those in CAPTURE's lambda.
        const unsigned threads = tv.threads;
        const bool velocity = tv.velocity, dropout = tv.dropout;
        CAPTURE(threads);
        CAPTURE(velocity);
        CAPTURE(dropout);
        train::detail::WorkerPool pool(threads);
        // Perturbed in double so that no value is a float (catches float truncation anywhere).
        train::LstmDenseNet<double> net(nn::random_lstm_dense(In, H, Out, 11), threads);
        nn::detail::SplitMix64 rng{5};
        for (auto& v : net.values()) v = 1.7 * v + rng.uniform(-1e-3, 1e-3);
        train::TbpttEngine<double> e(net.layout(), B, S, pool);
        fill_problem(e, 3);
        if (velocity) {  // the velocity term, one channel without it (as contacts are)
            Eigen::VectorXd u(static_cast<Eigen::Index>(Out));
            for (Eigen::Index k = 0; k < u.size(); ++k) u[k] = k == 2 ? 0.0 : rng.uniform(0.5, 3.0);
            e.set_velocity_weights(u);
        }
        if (dropout) {  // a fixed mask: a third of the entries dropped, the rest scaled by 1.5
            e.set_dropout(true);
            for (Eigen::Index j = 0; j < e.dropout_mask().size(); ++j) e.dropout_mask().data()[j] = rng.uniform() < 1.0 / 3.0 ? 0.0 : 1.5;
        }
        const Eigen::MatrixXd h0 = e.hidden_state(), c0 = e.cell_state();
        std::vector<double> g(net.size());
        const double loss = e.run(net.data(), g.data()).value();
        CHECK(loss > 0.0);
        // The carried state after the window is what a fresh forward gives (run advances it).
        auto loss_at = [&](std::vector<double>& p) {
            e.hidden_state() = h0;
            e.cell_state() = c0;
            return e.run(p.data(), nullptr).value();
        };
        std::vector<double> p = net.values();
        CHECK(loss_at(p) == doctest::Approx(loss).epsilon(1e-15));
        for (const auto& t : tensors(net.layout())) {
            double num2 = 0.0, den2 = 0.0, worst = 0.0;
            for (std::size_t i = t.begin; i < t.end; ++i) {
                const double h = 1e-6 * std::max(1.0, std::abs(p[i]));
                const double saved = p[i];
                p[i] = saved + h;
                const double lp = loss_at(p);
                p[i] = saved - h;
                const double lm = loss_at(p);
                p[i] = saved;
                const double fd = (lp - lm) / (2 * h);
                num2 += (fd - g[i]) * (fd - g[i]);
                den2 += std::max(fd * fd, g[i] * g[i]);
                worst = std::max(worst, std::abs(fd - g[i]));
            }
            const double rel = std::sqrt(num2 / den2);
            MESSAGE(std::string(t.name) << ": relative error " << rel << ", max abs diff " << worst);
            CHECK_MESSAGE(rel <= 1e-6, std::string(t.name) << " relative error " << rel);
            CHECK(den2 > 0.0);  // the tensor does get a gradient
        }
        // Both biases get the same gradient (they are summed in the forward pass).
        for (std::size_t i = 0; i < 4 * H; ++i) CHECK(g[net.layout().off_bih() + i] == g[net.layout().off_bhh() + i]);
    }
}

TEST_CASE("tbptt: the velocity term's value is the weighted change of the residual between a stream's frames") {
    // Known answer from the outputs: loss(with u) - loss(without) = sum over frames j whose
    // predecessor j - B is in the window, both unpadded and no reset at j, of
    // sum_k u_k ((y - t)_j - (y - t)_{j-B})_k^2, over the mask sum. Padding, a reset and the
    // window's first frame each remove pairs here.
    const std::size_t In = 4, H = 8, Out = 3, B = 2, S = 5;
    train::detail::WorkerPool pool(2);
    train::LstmDenseNet<double> net(nn::random_lstm_dense(In, H, Out, 4), 2);
    train::TbpttEngine<double> e(net.layout(), B, S, pool);
    fill_problem(e, 9);
    const Eigen::MatrixXd h0 = e.hidden_state(), c0 = e.cell_state();
    const double plain = e.run(net.data(), nullptr).value();
    const Eigen::MatrixXd r = e.outputs() - e.targets();
    Eigen::VectorXd u(3);
    u << 0.5, 2.0, 0.0;
    double expect = 0.0, mask_sum = 0.0;
    int pairs = 0;
    for (std::size_t j = 0; j < B * S; ++j) {
        const auto jj = static_cast<Eigen::Index>(j);
        mask_sum += e.mask()[jj];
        if (j < B || e.mask()[jj] == 0.0 || e.mask()[jj - static_cast<Eigen::Index>(B)] == 0.0 || e.resets()[j]) continue;
        const Eigen::VectorXd v = r.col(jj) - r.col(jj - static_cast<Eigen::Index>(B));
        expect += (u.array() * v.array() * v.array()).sum();
        ++pairs;
    }
    CHECK(pairs == static_cast<int>(B * (S - 1)) - 2);  // the padded frame and the reset take one pair each
    e.set_velocity_weights(u);
    e.hidden_state() = h0;
    e.cell_state() = c0;
    const double with = e.run(net.data(), nullptr).value();
    CHECK(with - plain == doctest::Approx(expect / mask_sum).epsilon(1e-12));
    CHECK(expect > 0.0);
    e.set_velocity_weights(Eigen::VectorXd::Zero(3));  // all zero = off again
    e.hidden_state() = h0;
    e.cell_state() = c0;
    CHECK(e.run(net.data(), nullptr).value() == doctest::Approx(plain).epsilon(1e-15));
    CHECK_THROWS_WITH_AS(e.set_velocity_weights(Eigen::VectorXd::Zero(2)), doctest::Contains("expected 3 velocity weights, found 2"),
                         dimension_error);
}

TEST_CASE("tbptt: dropout masks what the dense layer sees and not the carried state") {
    // Known answers: a mask of ones is the plain network (loss, gradient, state bit for bit); a
    // mask of 2 on every unit gives y = 2 Wd h + bd with the same carried state; a mask that
    // drops every unit gives y = bd.
    const std::size_t In = 4, H = 6, Out = 3, B = 2, S = 4;
    train::detail::WorkerPool pool(2);
    train::LstmDenseNet<double> net(nn::random_lstm_dense(In, H, Out, 6), 2);
    train::TbpttEngine<double> e(net.layout(), B, S, pool);
    fill_problem(e, 4);
    const Eigen::MatrixXd h0 = e.hidden_state(), c0 = e.cell_state();
    std::vector<double> g0(net.size()), g1(net.size());
    auto rerun = [&](std::vector<double>* g) {
        e.hidden_state() = h0;
        e.cell_state() = c0;
        return e.run(net.data(), g ? g->data() : nullptr).value();
    };
    const double plain = rerun(&g0);
    const Eigen::MatrixXd y0 = e.outputs(), h1 = e.hidden_state();
    CHECK_FALSE(e.dropout());
    e.set_dropout(true);
    CHECK(e.dropout_mask().rows() == static_cast<Eigen::Index>(H));
    CHECK(e.dropout_mask().cols() == static_cast<Eigen::Index>(B * S));
    CHECK((e.dropout_mask().array() == 1.0).all());  // allocated as ones
    CHECK(rerun(&g1) == doctest::Approx(plain).epsilon(1e-14));
    double worst = 0.0;
    for (std::size_t i = 0; i < g0.size(); ++i) worst = std::max(worst, std::abs(g1[i] - g0[i]));
    CHECK(worst < 1e-14);
    CHECK(e.hidden_state() == h1);
    const Eigen::Map<const Eigen::VectorXd> bd(net.data() + net.layout().off_bd(), static_cast<Eigen::Index>(Out));
    e.dropout_mask().setConstant(2.0);
    rerun(nullptr);
    const Eigen::MatrixXd twice = 2.0 * (y0.colwise() - bd);  // y0 - bd = Wd h
    CHECK((e.outputs().colwise() - bd - twice).cwiseAbs().maxCoeff() < 1e-12);
    CHECK(e.hidden_state() == h1);
    e.dropout_mask().setZero();
    rerun(&g1);
    CHECK((e.outputs().colwise() - bd).cwiseAbs().maxCoeff() == 0.0);
    for (std::size_t i = net.layout().off_wx(); i < net.layout().off_bd(); ++i) CHECK(g1[i] == 0.0);  // no gradient reaches the LSTM or Wd
    e.set_dropout(false);
    CHECK(rerun(&g1) == doctest::Approx(plain).epsilon(1e-14));
}

TEST_CASE("tbptt: one and two threads give the same loss, gradient and carried state") {
    const std::size_t In = 9, H = 40, Out = 7, B = 5, S = 6;
    const auto params = nn::random_lstm_dense(In, H, Out, 2);
    std::vector<std::vector<double>> grads;
    std::vector<double> losses;
    std::vector<Eigen::MatrixXd> states;
    for (std::size_t threads : {1u, 2u}) {
        train::detail::WorkerPool pool(threads);
        train::LstmDenseNet<double> net(params, threads);
        train::TbpttEngine<double> e(net.layout(), B, S, pool);
        fill_problem(e, 8);
        std::vector<double> g(net.size()), torch(net.size());
        e.run(net.data(), g.data());
        losses.push_back(e.run(net.data(), g.data()).value());  // second window: carried state
        net.layout().to_torch(g.data(), torch.data());
        grads.push_back(torch);
        states.push_back(e.hidden_state());
    }
    CHECK(losses[0] == doctest::Approx(losses[1]).epsilon(1e-13));
    double worst = 0.0;
    for (std::size_t i = 0; i < grads[0].size(); ++i) worst = std::max(worst, std::abs(grads[0][i] - grads[1][i]));
    CHECK(worst < 1e-12);
    CHECK((states[0] - states[1]).cwiseAbs().maxCoeff() < 1e-13);
}

TEST_CASE("tbptt: forward outputs equal nn::DynamicLstmDense over windows with carried state") {
    const std::size_t In = 6, H = 24, Out = 5, S = 4, windows = 3;
    const auto params = nn::random_lstm_dense(In, H, Out, 9);
    nn::DynamicLstmDense ref(params);
    nn::detail::SplitMix64 rng{4};
    std::vector<float> xs(S * windows * In);
    for (auto& x : xs) x = static_cast<float>(rng.uniform(-1, 1));
    const auto ys = ref.run(xs);
    train::detail::WorkerPool pool(2);
    train::LstmDenseNet<float> net(params, 2);
    train::TbpttEngine<float> e(net.layout(), 1, S, pool);
    e.reset_state();
    e.resets().assign(S, 0);
    e.mask().setOnes();
    double worst = 0.0;
    for (std::size_t w = 0; w < windows; ++w) {
        for (std::size_t t = 0; t < S; ++t)
            for (std::size_t k = 0; k < In; ++k) e.inputs()(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(t)) = xs[((w * S) + t) * In + k];
        e.run(net.data(), nullptr);
        for (std::size_t t = 0; t < S; ++t)
            for (std::size_t k = 0; k < Out; ++k)
                worst = std::max(worst, static_cast<double>(std::abs(e.outputs()(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(t)) -
                                                                      ys[(w * S + t) * Out + k])));
    }
    CHECK(worst < 2e-6);
    // Layout round trip: the internal permutation is invisible from outside.
    const auto back = net.params();
    CHECK(back.lstm.weight_hh == params.lstm.weight_hh);
    CHECK(back.lstm.weight_ih == params.lstm.weight_ih);
    CHECK(back.dense.weight == params.dense.weight);
    CHECK(back.lstm.bias_hh == params.lstm.bias_hh);
}

TEST_CASE("adam: weight decay is torch.optim.AdamW's decoupled decay (values from torch 1.13)") {
    // torch.optim.AdamW([p], lr=0.01, weight_decay=0.1) in float64 over these three gradients;
    // the expected parameters after each step were printed by /usr/bin/python3 with Debian's torch.
    train::AdamOptions o;
    o.weight_decay = 0.1;
    train::Adam<double> adam(5, o);
    std::vector<double> p = {0.5, -1.25, 2.0, 0.0, -0.3};
    const double grads[3][5] = {{0.2, -0.1, 0.05, 1.0, -0.4}, {0.1, 0.3, -0.05, 0.5, 0.0}, {-0.2, 0.1, 0.0, 0.25, 0.4}};
    const double torch_p[3][5] = {{0.4895000005, -1.2387500010, 1.9880000020, -0.0099999999, -0.2897000002},
                                  {0.4796887047, -1.2424531491, 1.9865383177, -0.0193117962, -0.2827097179},
                                  {0.4781011853, -1.2467798966, 1.9849586229, -0.0277195009, -0.2832856853}};
    for (int t = 0; t < 3; ++t) {
        adam.step(p.data(), grads[t], 0.01);
        for (int i = 0; i < 5; ++i) {
            INFO("step " << t + 1 << ", parameter " << i);
            CHECK(p[static_cast<std::size_t>(i)] == doctest::Approx(torch_p[t][i]).epsilon(1e-9));
        }
    }
    // Without decay the same steps leave a zero-gradient parameter where it was.
    train::Adam<double> plain(1);
    double q = 0.7;
    const double zero = 0.0;
    plain.step(&q, &zero, 0.01);
    CHECK(q == 0.7);
}

TEST_CASE("adam: the update rule on a known answer; clipping scales to the max norm") {
    // One parameter, g = 2 at every step: m_t = 2 (1 - b1^t), v_t = 4 (1 - b2^t), so after bias
    // correction every step moves by lr * 2 / (2 + eps) ~ lr.
    train::Adam<double> adam(1);
    double p = 1.0;
    const double g = 2.0;
    for (int t = 0; t < 3; ++t) adam.step(&p, &g, 0.1);
    CHECK(p == doctest::Approx(1.0 - 3 * 0.1 * 2.0 / (2.0 + 1e-8)).epsilon(1e-12));
    std::vector<float> gs = {3.0f, 4.0f};
    CHECK(train::clip_grad_norm(gs.data(), 2, 1.0) == doctest::Approx(5.0));
    CHECK(gs[0] == doctest::Approx(0.6).epsilon(1e-6));
    CHECK(gs[1] == doctest::Approx(0.8).epsilon(1e-6));
    std::vector<float> small = {0.3f, 0.4f};
    train::clip_grad_norm(small.data(), 2, 1.0);
    CHECK(small[0] == 0.3f);
    train::LrOptions lr;
    lr.lr = 1.0;
    lr.final_fraction = 0.1;
    CHECK(train::learning_rate(lr, 0, 0, 0.0) == doctest::Approx(1.0));
    CHECK(train::learning_rate(lr, 5, 0, 0.5) == doctest::Approx(0.55));
    CHECK(train::learning_rate(lr, 10, 0, 1.0) == doctest::Approx(0.1));
    lr.schedule = train::LrSchedule::exponential;
    lr.gamma = 0.5;
    lr.warmup_steps = 4;
    CHECK(train::learning_rate(lr, 1, 2, 0.3) == doctest::Approx(0.25 * 0.5));
}
