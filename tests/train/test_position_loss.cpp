// Position term of the training loss: forward kinematics against the skeleton module's, known answers, analytic gradient against finite differences, the engine's wiring.
// SPDX-License-Identifier: MIT
// The train headers come first: they include Eigen with the GCC 12 AVX-512 warning guard.
#include <envmotion/train/position_loss.hpp>
#include <envmotion/train/tbptt.hpp>
#include <envmotion/math/expmap.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>
#include <envmotion/skeleton/skeleton_builder.hpp>

#include "test_support.hpp"

#include <cmath>
#include <vector>

using namespace envmotion;

namespace position_test {

/// Hips with a spine (not on any leg chain) and two CMU legs with hip joints: 12 joints.
struct Rig {
    std::vector<std::string> names;
    std::vector<int> parents;
    std::vector<std::array<double, 3>> offsets;
    skeleton::Skeleton<double> skel;
};

inline Rig rig() {
    skeleton::SkeletonBuilder<double> b;
    const auto hips = b.add_joint("Hips", std::nullopt, {0, 0, 0}, b.bvh_default_channels(true));
    b.add_joint("Spine", hips, {0, 0.1, 0}, b.bvh_default_channels(false));
    for (int side : {1, -1}) {
        const std::string s = side > 0 ? "Left" : "Right";
        const double x = side * 0.09;
        const auto hj = b.add_joint(s == "Left" ? "LHipJoint" : "RHipJoint", hips, {x * 0.5, -0.05, 0.01}, b.bvh_default_channels(false));
        const auto ul = b.add_joint(s + "UpLeg", hj, {x * 0.5, -0.04, 0.0}, b.bvh_default_channels(false));
        const auto l = b.add_joint(s + "Leg", ul, {0.0, -0.42, 0.01}, b.bvh_default_channels(false));
        const auto f = b.add_joint(s + "Foot", l, {0.0, -0.41, -0.02}, b.bvh_default_channels(false));
        b.add_joint(s + "ToeBase", f, {0.0, -0.06, 0.13}, b.bvh_default_channels(false));
    }
    Rig r{{}, {}, {}, b.build()};
    for (std::size_t j = 0; j < r.skel.size(); ++j) {
        r.names.push_back(r.skel.name(j));
        r.parents.push_back(r.skel.parent(j));
        r.offsets.push_back({r.skel.offset(j).x(), r.skel.offset(j).y(), r.skel.offset(j).z()});
    }
    return r;
}

/// Normalisation statistics that are not 0 / 1, so a missed de-normalisation shows.
inline void stats(std::size_t n, std::vector<float>& mean, std::vector<float>& sd) {
    nn::detail::SplitMix64 rng{17};
    mean.resize(n);
    sd.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
        mean[k] = static_cast<float>(rng.uniform(-0.3, 0.3));
        sd[k] = static_cast<float>(rng.uniform(0.2, 0.9));
    }
}

/// A window of B streams x S steps: random inputs in [-1.5, 1.5] and targets in [-1, 1], every
/// frame unpadded but stream 0's last (a padded frame), no sequence starting inside.
inline void fill_window(train::TbpttEngine<double>& e, nn::detail::SplitMix64& rng, std::size_t B, std::size_t S) {
    for (Eigen::Index j = 0; j < e.inputs().cols(); ++j) {
        for (Eigen::Index k = 0; k < e.inputs().rows(); ++k) e.inputs()(k, j) = rng.uniform(-1.5, 1.5);
        for (Eigen::Index k = 0; k < e.targets().rows(); ++k) e.targets()(k, j) = rng.uniform(-1.0, 1.0);
        e.mask()[j] = 1.0;
    }
    e.mask()[static_cast<Eigen::Index>((S - 1) * B)] = 0.0;
    e.resets().assign(B * S, 0);
}

/// Relative error sqrt(sum (fd - g)^2 / sum max(fd^2, g^2)) of the analytic gradient g against
/// central differences of loss_at(p, nullptr), over every third parameter (all tensors).
template <class LossAt>
double gradient_error(std::vector<double>& p, const std::vector<double>& g, LossAt&& loss_at) {
    double num2 = 0.0, den2 = 0.0;
    for (std::size_t i = 0; i < p.size(); i += 3) {
        const double h = 1e-6 * std::max(1.0, std::abs(p[i])), saved = p[i];
        p[i] = saved + h;
        const double lp = loss_at(p, nullptr);
        p[i] = saved - h;
        const double lm = loss_at(p, nullptr);
        p[i] = saved;
        const double fd = (lp - lm) / (2 * h);
        num2 += (fd - g[i]) * (fd - g[i]);
        den2 += std::max(fd * fd, g[i] * g[i]);
    }
    return std::sqrt(num2 / den2);
}

}  // namespace position_test

TEST_CASE("position term: forward kinematics equals the skeleton module's, hips-relative") {
    const auto r = position_test::rig();
    const std::size_t J = r.names.size(), n = 3 * J + 1;  // + root height, which the term ignores
    std::vector<float> mean, sd;
    position_test::stats(n, mean, sd);
    const train::PositionTerm term(r.names, r.parents, r.offsets, mean, sd, 1.0);
    REQUIRE(term.joints().size() == 11);  // every joint but the spine
    nn::detail::SplitMix64 rng{3};
    for (int trial = 0; trial < 5; ++trial) {
        std::vector<double> y(n);
        for (auto& v : y) v = rng.uniform(-2.0, 2.0);
        std::vector<math::Quat<double>> q(J), wq(J);
        std::vector<math::Vec3<double>> t(J), p(J);
        for (std::size_t j = 0; j < J; ++j) {
            math::Vec3<double> e;
            for (Eigen::Index k = 0; k < 3; ++k) e[k] = y[3 * j + static_cast<std::size_t>(k)] * sd[3 * j + static_cast<std::size_t>(k)] + mean[3 * j + static_cast<std::size_t>(k)];
            q[j] = math::from_expmap(e);
            t[j] = j == 0 ? math::Vec3<double>(0.3, 0.9, -1.2) : r.skel.offset(j);  // a root translation, taken out below
        }
        skeleton::world_positions(r.skel, std::span<const math::Quat<double>>(q), std::span<const math::Vec3<double>>(t), std::span(p), std::span(wq));
        std::vector<Eigen::Vector3d> mine(term.joints().size());
        term.positions(y.data(), std::span(mine));
        for (std::size_t i = 0; i < mine.size(); ++i) {
            const auto j = term.joints()[i];
            CAPTURE(r.names[j]);
            CHECK((mine[i] - (p[j] - p[0])).norm() < 1e-12);
        }
    }
}

TEST_CASE("position term: known answer, a knee bent by 90 degrees moves the foot and the toe, nothing else") {
    const auto r = position_test::rig();
    const std::size_t J = r.names.size();
    const std::vector<float> mean(3 * J, 0.0f), sd(3 * J, 1.0f);
    const train::PositionTerm term(r.names, r.parents, r.offsets, mean, sd, 2.5);
    std::vector<double> t(3 * J, 0.0), y(3 * J, 0.0), dy(3 * J, 0.0);
    std::size_t knee = 0;
    while (r.names[knee] != "LeftLeg") ++knee;
    y[3 * knee] = std::numbers::pi / 2;  // about +X
    // Foot: the shin (0, -0.41, -0.02) turned by 90 degrees about X; the toe: shin + foot turned.
    const Eigen::Vector3d shin(0.0, -0.41, -0.02), foot(0.0, -0.06, 0.13);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    const double expected = 2.5 * ((R * shin - shin).squaredNorm() + (R * (shin + foot) - (shin + foot)).squaredNorm());
    CHECK(term.add(y.data(), t.data(), 1.0, dy.data()) == doctest::Approx(expected).epsilon(1e-12));
    // The gradient is on the joints above the moved ones only; the right leg's is zero.
    for (std::size_t j = 0; j < J; ++j) {
        const bool right = r.names[j].rfind("R", 0) == 0, below = r.names[j] == "LeftToeBase";
        if (right || below || r.names[j] == "Spine") {
            CAPTURE(r.names[j]);
            CHECK(Eigen::Vector3d(dy[3 * j], dy[3 * j + 1], dy[3 * j + 2]).norm() == 0.0);
        }
    }
    CHECK(std::abs(dy[3 * knee]) > 0.1);
    // Predicting the target costs nothing and pulls nowhere.
    std::vector<double> dz(3 * J, 0.0);
    CHECK(term.add(t.data(), t.data(), 1.0, dz.data()) == 0.0);
    for (double v : dz) CHECK(v == 0.0);
}

TEST_CASE("position term: the analytic gradient equals central finite differences, small and large angles") {
    const auto r = position_test::rig();
    const std::size_t J = r.names.size(), n = 3 * J + 3;  // + root height and two contacts, untouched
    std::vector<float> mean, sd;
    position_test::stats(n, mean, sd);
    const train::PositionTerm term(r.names, r.parents, r.offsets, mean, sd, 3.0);
    nn::detail::SplitMix64 rng{9};
    for (double range : {1e-6, 0.3, 3.0}) {  // near the identity (the series branch), moderate, near pi
        CAPTURE(range);
        std::vector<double> y(n), t(n);
        for (std::size_t k = 0; k < n; ++k) {
            // Rotation vectors of length ~range after de-normalisation.
            y[k] = (rng.uniform(-range, range) - mean[k]) / sd[k];
            t[k] = (rng.uniform(-range, range) - mean[k]) / sd[k];
        }
        std::vector<double> g(n, 0.0);
        const double scale = 0.7;
        term.add(y.data(), t.data(), scale, g.data());
        double num2 = 0.0, den2 = 0.0;
        for (std::size_t k = 0; k < n; ++k) {
            const double h = 1e-6;
            std::vector<double> yp = y, ym = y, scratch(n, 0.0);
            yp[k] += h;
            ym[k] -= h;
            const double fd = scale * (term.add(yp.data(), t.data(), 1.0, scratch.data()) - term.add(ym.data(), t.data(), 1.0, scratch.data())) / (2 * h);
            num2 += (fd - g[k]) * (fd - g[k]);
            den2 += std::max(fd * fd, g[k] * g[k]);
            if (k >= 3 * J) CHECK(g[k] == 0.0);
        }
        REQUIRE(den2 > 0.0);
        const double rel = std::sqrt(num2 / den2);
        MESSAGE("relative error " << rel);
        CHECK(rel < 1e-7);
    }
}

TEST_CASE("position term: the engine adds it to every unpadded frame, gradient checked through the network") {
    const auto r = position_test::rig();
    const std::size_t J = r.names.size(), In = 4, H = 5, Out = 3 * J + 1, B = 2, S = 4;
    std::vector<float> mean, sd;
    position_test::stats(Out, mean, sd);
    const train::PositionTerm term(r.names, r.parents, r.offsets, mean, sd, 40.0);
    for (unsigned threads : {1u, 2u}) {
        CAPTURE(threads);
        train::detail::WorkerPool pool(threads);
        train::LstmDenseNet<double> net(nn::random_lstm_dense(In, H, Out, 21), threads);
        nn::detail::SplitMix64 rng{4};
        for (auto& v : net.values()) v = 1.5 * v + rng.uniform(-1e-3, 1e-3);
        train::TbpttEngine<double> e(net.layout(), B, S, pool);
        position_test::fill_window(e, rng, B, S);
        std::vector<double> p = net.values(), g(net.size());
        auto loss_at = [&](const std::vector<double>& q, double* grads) {
            e.reset_state();
            return e.run(q.data(), grads).value();
        };
        const double plain = loss_at(p, nullptr);
        e.set_position_term(&term);
        REQUIRE(e.position_term() == &term);
        const double with = loss_at(p, g.data());
        // The added loss is the term's mean over the unpadded frames.
        double expected = 0.0;
        std::vector<double> scratch(Out);
        for (Eigen::Index j = 0; j < e.outputs().cols(); ++j)
            if (e.mask()[j] != 0.0) expected += term.add(e.outputs().col(j).data(), e.targets().col(j).data(), 1.0, scratch.data());
        CHECK(with - plain == doctest::Approx(expected / static_cast<double>(B * S - 1)).epsilon(1e-12));
        const double rel = position_test::gradient_error(p, g, loss_at);
        MESSAGE("relative error " << rel);
        CHECK(rel <= 1e-6);
        e.set_position_term(nullptr);
        CHECK(loss_at(p, nullptr) == doctest::Approx(plain).epsilon(1e-15));
    }
}

TEST_CASE("position term: the cross-frame part matches the legs' frame-to-frame motion, gradient checked through the network") {
    const auto r = position_test::rig();
    const std::size_t J = r.names.size(), In = 4, H = 5, Out = 3 * J + 1, B = 2, S = 5;
    std::vector<float> mean, sd;
    position_test::stats(Out, mean, sd);
    const double wv = 300.0;
    // Where the measured joints are, by the chain positions of positions() (another path than add()'s buffers).
    auto measured = [&](const train::PositionTerm& t, const double* y) {
        std::vector<Eigen::Vector3d> chain(t.joints().size()), out;
        t.positions(y, chain);
        for (std::size_t i = 0; i < t.joints().size(); ++i)
            for (const auto& m : train::default_position_joints())
                if (r.names[t.joints()[i]] == m) out.push_back(chain[i]);
        return out;
    };
    for (double wp : {0.0, 25.0}) {
        const train::PositionTerm term(r.names, r.parents, r.offsets, mean, sd, wp, train::default_position_joints(), wv);
        const train::PositionTerm still(r.names, r.parents, r.offsets, mean, sd, wp);  // the per-frame part alone
        REQUIRE(term.on());
        REQUIRE(term.velocity_on());
        REQUIRE(term.measured_count() == 8);
        CHECK(still.on() == (wp > 0.0));
        for (unsigned threads : {1u, 2u}) {
            CAPTURE(wp);
            CAPTURE(threads);
            train::detail::WorkerPool pool(threads);
            train::LstmDenseNet<double> net(nn::random_lstm_dense(In, H, Out, 23), threads);
            nn::detail::SplitMix64 rng{9};
            for (auto& v : net.values()) v = 1.5 * v + rng.uniform(-1e-3, 1e-3);
            train::TbpttEngine<double> e(net.layout(), B, S, pool);
            position_test::fill_window(e, rng, B, S);  // the padded frame: the one pair it ends does not count
            e.resets()[2 * B + 1] = 1;                 // stream 1 starts a new sequence at step 2: no pair across it
            std::vector<double> p = net.values(), g(net.size());
            auto loss_at = [&](const std::vector<double>& q, double* grads) {
                e.reset_state();
                return e.run(q.data(), grads).value();
            };
            e.set_position_term(&still);
            const double base = loss_at(p, nullptr);
            e.set_position_term(&term);
            const double with = loss_at(p, g.data());
            // Known answer: the sum over the frame pairs (j - B, j) of one stream, both unpadded, no
            // new sequence at j, of wv |dp - dq|^2 over the 8 measured joints, over the unpadded frames.
            double expected = 0.0;
            std::size_t pairs = 0;
            for (std::size_t j = B; j < B * S; ++j) {
                const auto jj = static_cast<Eigen::Index>(j), jp = static_cast<Eigen::Index>(j - B);
                if (e.mask()[jj] == 0.0 || e.mask()[jp] == 0.0 || e.resets()[j]) continue;
                const auto a = measured(term, e.outputs().col(jj).data()), a0 = measured(term, e.outputs().col(jp).data());
                const auto b = measured(term, e.targets().col(jj).data()), b0 = measured(term, e.targets().col(jp).data());
                REQUIRE(a.size() == 8);
                for (std::size_t m = 0; m < a.size(); ++m) expected += wv * ((a[m] - a0[m]) - (b[m] - b0[m])).squaredNorm();
                ++pairs;
            }
            CHECK(pairs == B * (S - 1) - 1 - 1);  // 8 pairs, less the padded last frame's one, less the reset's one
            CHECK(expected > 0.0);
            CHECK(with - base == doctest::Approx(expected / static_cast<double>(B * S - 1)).epsilon(1e-12));
            const double rel = position_test::gradient_error(p, g, loss_at);
            MESSAGE("relative error " << rel);
            CHECK(rel <= 1e-6);
        }
    }
}

TEST_CASE("position term: a pose held still costs the cross-frame part nothing however wrong it is") {
    const auto r = position_test::rig();
    const std::size_t J = r.names.size(), In = 4, H = 5, Out = 3 * J + 1, B = 2, S = 5;
    std::vector<float> mean, sd;
    position_test::stats(Out, mean, sd);
    const double wv = 300.0;
    const train::PositionTerm term(r.names, r.parents, r.offsets, mean, sd, 0.0, train::default_position_joints(), wv);
    train::detail::WorkerPool pool(1);
    train::LstmDenseNet<double> net(nn::random_lstm_dense(In, H, Out, 23), 1);
    for (auto& v : net.values()) v = 0.0;  // y = bias: the same prediction every frame
    nn::detail::SplitMix64 rng{3};
    for (std::size_t k = 0; k < Out; ++k) net.values()[net.layout().off_bd() + k] = rng.uniform(-1.0, 1.0);
    train::TbpttEngine<double> e(net.layout(), B, S, pool);
    Eigen::VectorXd target(static_cast<Eigen::Index>(Out));
    for (Eigen::Index k = 0; k < target.size(); ++k) target[k] = rng.uniform(-1.0, 1.0);
    for (Eigen::Index j = 0; j < e.inputs().cols(); ++j) {
        for (Eigen::Index k = 0; k < e.inputs().rows(); ++k) e.inputs()(k, j) = rng.uniform(-1.5, 1.5);
        e.targets().col(j) = target;
        e.mask()[j] = 1.0;
    }
    e.resets().assign(B * S, 0);
    std::vector<double> g(net.size());
    e.set_position_term(&term);
    const double with = e.run(net.values().data(), g.data()).value();
    e.set_position_term(nullptr);
    e.reset_state();
    const double plain = e.run(net.values().data(), nullptr).value();
    CHECK(plain > 0.0);
    CHECK(with == doctest::Approx(plain).epsilon(1e-14));
}

TEST_CASE("position term: refused settings name the field and what was found") {
    const auto r = position_test::rig();
    const std::size_t J = r.names.size();
    const std::vector<float> mean(3 * J, 0.0f), sd(3 * J, 1.0f);
    CHECK_THROWS_WITH_AS(train::PositionTerm(r.names, r.parents, r.offsets, mean, sd, -1.0),
                         doctest::Contains("position_weight must be a finite number >= 0, found -1"), invalid_argument);
    CHECK_THROWS_WITH_AS(train::PositionTerm(r.names, r.parents, r.offsets, mean, sd, 1.0, {"LeftFoot", "LeftKnee"}),
                         doctest::Contains("the target skeleton has no joint 'LeftKnee'"), invalid_argument);
    CHECK_THROWS_WITH_AS(train::PositionTerm(r.names, r.parents, r.offsets, std::span<const float>(mean).first(6), sd, 1.0),
                         doctest::Contains("expected at least 36 output statistics"), invalid_argument);
    CHECK_THROWS_WITH_AS(train::PositionTerm(r.names, r.parents, r.offsets, mean, sd, 1.0, train::default_position_joints(), -3.0),
                         doctest::Contains("position_velocity_weight must be a finite number >= 0, found -3"), invalid_argument);
    // Weight 0 builds a term that is off: the engine then runs without it.
    const train::PositionTerm off(r.names, r.parents, r.offsets, mean, sd, 0.0);
    CHECK_FALSE(off.on());
}
