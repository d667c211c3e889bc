// Euler angles: known answers, round trips in all six orders, gimbal lock, unwrapping.
// SPDX-License-Identifier: MIT
#include <envmotion/math/euler.hpp>

#include "test_support.hpp"

#include <random>
#include <vector>

using namespace envmotion::math;
using Q = Quat<double>;
using V = Vec3<double>;
using envmotion::test::random_rotation;

namespace {
Q axis_angle(double deg, const V& axis) { return Q(Eigen::AngleAxisd(deg_to_rad(deg), axis)); }
}  // namespace

TEST_CASE("euler: ZYX 90 deg about Z then X applied to unit vectors (BVH order, left-to-right)") {
    // Channels "Zrotation Yrotation Xrotation" = (90, 0, 90): R = Rz(90) * Rx(90).
    const Q q = from_euler<double>({90.0, 0.0, 90.0}, EulerOrder::ZYX, AngleUnit::degrees);
    // Rx(90) maps +Y to +Z, Rz(90) leaves +Z: so +Y -> +Z.
    CHECK((q * V::UnitY() - V::UnitZ()).norm() < 1e-12);
    // Rx(90) leaves +X; Rz(90) maps +X to +Y.
    CHECK((q * V::UnitX() - V::UnitY()).norm() < 1e-12);
    // Rx(90) maps +Z to -Y; Rz(90) maps -Y to +X.
    CHECK((q * V::UnitZ() - V::UnitX()).norm() < 1e-12);
}

TEST_CASE("euler: each order composes its listed axes left to right") {
    const V ang(0.3, -0.7, 1.1);
    for (EulerOrder o : all_euler_orders) {
        const auto ax = euler_axes(o);
        const Q expected = Q(Eigen::AngleAxisd(ang[0], V::Unit(ax[0]))) *
                           Q(Eigen::AngleAxisd(ang[1], V::Unit(ax[1]))) *
                           Q(Eigen::AngleAxisd(ang[2], V::Unit(ax[2])));
        ENVMOTION_CHECK_QUAT_EQ(from_euler(ang, o), expected, 1e-12);
    }
}

TEST_CASE("euler: degrees and radians agree") {
    const Q a = from_euler<double>({10.0, 20.0, 30.0}, EulerOrder::YXZ, AngleUnit::degrees);
    const Q b = from_euler<double>({deg_to_rad(10.0), deg_to_rad(20.0), deg_to_rad(30.0)}, EulerOrder::YXZ);
    ENVMOTION_CHECK_QUAT_EQ(a, b, 1e-14);
    const V d = to_euler(a, EulerOrder::YXZ, AngleUnit::degrees);
    CHECK(d[0] == doctest::Approx(10.0).epsilon(1e-12));
    CHECK(d[1] == doctest::Approx(20.0).epsilon(1e-12));
    CHECK(d[2] == doctest::Approx(30.0).epsilon(1e-12));
}

TEST_CASE("euler: round trip over 20,000 random rotations in every order") {
    std::mt19937 rng(7);
    double worst = 0.0;
    for (EulerOrder o : all_euler_orders) {
        for (int n = 0; n < 20000 / 6; ++n) {
            const Q q = random_rotation(rng);
            const V e = to_euler(q, o);
            CHECK(std::abs(e[1]) <= pi<double> / 2 + 1e-12);
            worst = std::max(worst, envmotion::test::quat_angle(q, from_euler(e, o)));
        }
    }
    CHECK(worst < 1e-12);
}

TEST_CASE("euler: round trip at and near gimbal lock, double and float") {
    for (EulerOrder o : all_euler_orders) {
        for (double middle : {90.0, -90.0, 89.9999999, -89.99999, 90.0 - 1e-9, 89.99}) {
            for (double outer : {-170.0, -30.0, 0.0, 45.0, 179.0}) {
                const Q q = from_euler<double>({outer, middle, 25.0}, o, AngleUnit::degrees);
                const V e = to_euler(q, o);
                ENVMOTION_CHECK_QUAT_EQ(from_euler(e, o), q, 1e-9);
                const Quat<float> qf = q.cast<float>();
                const Vec3<float> ef = to_euler(qf, o);
                ENVMOTION_CHECK_QUAT_EQ(from_euler(ef, o), qf, 2e-3f);
            }
        }
    }
}

TEST_CASE("euler: wrap_angle") {
    CHECK(wrap_angle(3 * pi<double>) == doctest::Approx(pi<double>));
    CHECK(wrap_angle(-pi<double>) == doctest::Approx(pi<double>));
    CHECK(wrap_angle(0.5 + 4 * pi<double>) == doctest::Approx(0.5));
}

TEST_CASE("euler: unwrapping removes 360 deg jumps and keeps every rotation") {
    // A root turning continuously through 900 degrees about Y while tilting: to_euler wraps it.
    std::vector<V> seq;
    std::vector<Q> truth;
    for (int n = 0; n <= 300; ++n) {
        const double yaw = 3.0 * n, tilt = 20.0 * std::sin(n * 0.05);
        const Q q = axis_angle(yaw, V::UnitY()) * axis_angle(tilt, V::UnitX());
        truth.push_back(q);
        seq.push_back(to_euler(q, EulerOrder::YXZ, AngleUnit::degrees));
    }
    double raw_max_jump = 0.0;
    for (std::size_t n = 1; n < seq.size(); ++n) raw_max_jump = std::max(raw_max_jump, (seq[n] - seq[n - 1]).cwiseAbs().maxCoeff());
    CHECK(raw_max_jump > 170.0);  // the wrapped input does jump
    unwrap_euler(std::span<V>(seq), AngleUnit::degrees);
    double max_jump = 0.0;
    for (std::size_t n = 1; n < seq.size(); ++n) max_jump = std::max(max_jump, (seq[n] - seq[n - 1]).cwiseAbs().maxCoeff());
    CHECK(max_jump < 10.0);
    for (std::size_t n = 0; n < seq.size(); ++n)
        ENVMOTION_CHECK_QUAT_EQ(from_euler(seq[n], EulerOrder::YXZ, AngleUnit::degrees), truth[n], 1e-9);
}

TEST_CASE("euler: order from axes") {
    CHECK(euler_order_from_axes(2, 1, 0) == EulerOrder::ZYX);
    CHECK(euler_order_from_axes(0, 0, 1) == std::nullopt);
    CHECK(to_string(EulerOrder::YZX) == "YZX");
}
