// Exponential map, 6D, encodings, geodesic angle, sign continuity, swing-twist, slerp sampling.
// SPDX-License-Identifier: MIT
#include <envmotion/math/encoding.hpp>
#include <envmotion/math/expmap.hpp>
#include <envmotion/math/quat.hpp>
#include <envmotion/math/transform.hpp>

#include "test_support.hpp"

#include <random>
#include <vector>

using namespace envmotion::math;
using Q = Quat<double>;
using V = Vec3<double>;
using envmotion::test::random_rotation;

TEST_CASE("expmap: known answers") {
    const V r = to_expmap(Q(Eigen::AngleAxisd(0.5, V::UnitY())));
    CHECK((r - V(0, 0.5, 0)).norm() < 1e-15);
    // w < 0 representation of the same rotation gives the same (canonical) vector.
    const Q q(Eigen::AngleAxisd(2.0, V(1, 1, 0).normalized()));
    CHECK((to_expmap(Q(-q.coeffs())) - to_expmap(q)).norm() < 1e-14);
    CHECK(to_expmap(Q::Identity()).norm() == 0.0);
    // Rotation by 3*pi/2 about +X is -pi/2 about X.
    CHECK((to_expmap(Q(Eigen::AngleAxisd(1.5 * pi<double>, V::UnitX()))) - V(-pi<double> / 2, 0, 0)).norm() < 1e-12);
    ENVMOTION_CHECK_QUAT_EQ(from_expmap(V(0, 0, pi<double>)), Q(0, 0, 0, 1), 1e-15);
}

TEST_CASE("expmap: round trips over random rotations and at tiny angles (double and float)") {
    std::mt19937 rng(11);
    for (int n = 0; n < 20000; ++n) {
        const Q q = random_rotation(rng);
        const V r = to_expmap(q);
        CHECK(r.norm() <= pi<double> + 1e-12);
        ENVMOTION_CHECK_QUAT_EQ(from_expmap(r), q, 1e-12);
    }
    for (double a : {1e-300, 1e-20, 1e-10, 1e-6, 1e-5, 9.99e-5, 1e-4, 1.01e-4, 1e-3}) {
        const V axis = V(0.3, -0.5, 0.8).normalized();
        const Q q(Eigen::AngleAxisd(a, axis));
        const V r = to_expmap(q);
        CHECK(std::isfinite(r.norm()));
        CHECK(r.norm() == doctest::Approx(a).epsilon(1e-9));
        CHECK((r - axis * a).norm() <= 1e-12 * a + 1e-300);
        ENVMOTION_CHECK_QUAT_EQ(from_expmap(r), q, 1e-15);
        const Vec3<float> rf = to_expmap(q.cast<float>());
        CHECK(std::isfinite(rf.norm()));
        CHECK(rf.norm() == doctest::Approx(static_cast<float>(a)).epsilon(1e-4));
    }
}

TEST_CASE("expmap: continuous through pi with to_expmap_near on a hemisphere-consistent sequence") {
    std::vector<Q> seq;
    const V axis = V(1, 2, 3).normalized();
    for (int n = 0; n <= 400; ++n) seq.push_back(Q(Eigen::AngleAxisd(0.02 * n, axis)));  // 0 .. 8 rad
    make_sign_continuous(std::span<Q>(seq));
    V prev = to_expmap(seq[0]);
    double max_step = 0.0, max_step_plain = 0.0;
    V prev_plain = prev;
    for (std::size_t n = 1; n < seq.size(); ++n) {
        const V r = to_expmap_near(seq[n], prev);
        max_step = std::max(max_step, (r - prev).norm());
        ENVMOTION_CHECK_QUAT_EQ(from_expmap(r), seq[n], 1e-12);
        prev = r;
        const V p = to_expmap(seq[n]);
        max_step_plain = std::max(max_step_plain, (p - prev_plain).norm());
        prev_plain = p;
    }
    CHECK(max_step < 0.021);
    CHECK(max_step_plain > 6.0);  // the canonical map flips at pi: why to_expmap_near exists
}

TEST_CASE("rot6d: round trip, Gram-Schmidt of perturbed input, degenerate inputs") {
    std::mt19937 rng(5);
    std::normal_distribution<double> noise(0.0, 0.05);
    for (int n = 0; n < 5000; ++n) {
        const Q q = random_rotation(rng);
        auto v = to_rot6d(q);
        ENVMOTION_CHECK_QUAT_EQ(from_rot6d(v), q, 1e-12);
        // Scaling the columns does not change the rotation.
        v.head<3>() *= 3.0;
        v.tail<3>() *= 0.2;
        ENVMOTION_CHECK_QUAT_EQ(from_rot6d(v), q, 1e-12);
        // Perturbed input still yields a proper rotation close to q.
        for (int k = 0; k < 6; ++k) v[k] += noise(rng);
        const Q p = from_rot6d(v);
        CHECK(std::abs(p.norm() - 1.0) < 1e-12);
        CHECK(p.toRotationMatrix().determinant() == doctest::Approx(1.0));
    }
    Eigen::Matrix<double, 6, 1> zero = Eigen::Matrix<double, 6, 1>::Zero();
    ENVMOTION_CHECK_QUAT_EQ(from_rot6d(zero), Q::Identity(), 0.0);
    Eigen::Matrix<double, 6, 1> parallel;
    parallel << 1, 0, 0, 2, 0, 0;
    const Q pq = from_rot6d(parallel);
    CHECK((pq * V::UnitX() - V::UnitX()).norm() < 1e-12);  // first column kept
    CHECK(std::abs(pq.norm() - 1.0) < 1e-12);
}

TEST_CASE("encodings: every encoding round trips, sizes and names") {
    std::mt19937 rng(9);
    for (auto e : {RotationEncoding::expmap, RotationEncoding::euler, RotationEncoding::rot6d}) {
        CHECK(parse_rotation_encoding(to_string(e)) == e);
        double buf[6];
        for (int n = 0; n < 2000; ++n) {
            const Q q = random_rotation(rng);
            encode_rotation(q, e, std::span<double>(buf, values_per_joint(e)));
            ENVMOTION_CHECK_QUAT_EQ(decode_rotation(std::span<const double>(buf, values_per_joint(e)), e), q, 1e-11);
        }
    }
    CHECK(values_per_joint(RotationEncoding::rot6d) == 6);
    CHECK(values_per_joint(RotationEncoding::expmap) == 3);
    CHECK(!parse_rotation_encoding("quat"));
}

TEST_CASE("geodesic angle: known answers, symmetric, sign-invariant, accurate near 0 and pi") {
    const Q a = Q::Identity();
    const Q b(Eigen::AngleAxisd(1.0, V::UnitZ()));
    CHECK(geodesic_angle(a, b) == doctest::Approx(1.0).epsilon(1e-14));
    CHECK(geodesic_angle(b, a) == doctest::Approx(1.0).epsilon(1e-14));
    CHECK(geodesic_angle(a, Q(-b.coeffs())) == doctest::Approx(1.0).epsilon(1e-14));
    CHECK(geodesic_angle(a, Q(Eigen::AngleAxisd(1e-9, V::UnitX()))) == doctest::Approx(1e-9).epsilon(1e-6));
    CHECK(geodesic_angle(a, Q(Eigen::AngleAxisd(pi<double> - 1e-9, V::UnitX()))) ==
          doctest::Approx(pi<double> - 1e-9).epsilon(1e-12));
    // Rotating 3.5 rad one way is 2*pi - 3.5 the other way.
    CHECK(geodesic_angle(a, Q(Eigen::AngleAxisd(3.5, V::UnitY()))) == doctest::Approx(2 * pi<double> - 3.5));
}

TEST_CASE("sign continuity: consecutive dots are non-negative and rotations unchanged") {
    std::vector<Q> seq;
    std::mt19937 rng(2);
    for (int n = 0; n < 200; ++n) {
        Q q(Eigen::AngleAxisd(0.1 * n, V(0, 1, 0.2).normalized()));
        if (rng() % 2) q.coeffs() = -q.coeffs();
        seq.push_back(q);
    }
    const auto orig = seq;
    make_sign_continuous(std::span<Q>(seq));
    for (std::size_t n = 1; n < seq.size(); ++n) CHECK(seq[n].dot(seq[n - 1]) >= 0.0);
    for (std::size_t n = 0; n < seq.size(); ++n) ENVMOTION_CHECK_QUAT_EQ(seq[n], orig[n], 1e-15);
    CHECK(canonical(Q(-1, 0, 0, 0)).w() == 1.0);
}

TEST_CASE("swing-twist: q = swing * twist, twist about the axis, swing perpendicular") {
    std::mt19937 rng(4);
    for (int n = 0; n < 5000; ++n) {
        const Q q = random_rotation(rng);
        const V axis = random_rotation(rng) * V::UnitX();
        const auto st = swing_twist(q, axis);
        ENVMOTION_CHECK_QUAT_EQ(st.swing * st.twist, q, 1e-12);
        CHECK(st.twist.vec().cross(axis).norm() < 1e-12);  // twist axis parallel to axis
        CHECK(std::abs(st.swing.vec().dot(axis)) < 1e-12);  // swing axis perpendicular
    }
    // Known: 30 deg about Y then 90 about X (q = Rx * Ry), twist about Y is 30 deg.
    const Q q = Q(Eigen::AngleAxisd(pi<double> / 2, V::UnitX())) * Q(Eigen::AngleAxisd(pi<double> / 6, V::UnitY()));
    const auto st = swing_twist(q, V(V::UnitY()));
    ENVMOTION_CHECK_QUAT_EQ(st.twist, Q(Eigen::AngleAxisd(pi<double> / 6, V::UnitY())), 1e-12);
    ENVMOTION_CHECK_QUAT_EQ(st.swing, Q(Eigen::AngleAxisd(pi<double> / 2, V::UnitX())), 1e-12);
    // Degenerate: a half turn about X has no twist about Y.
    const auto d = swing_twist(Q(0, 1, 0, 0), V(V::UnitY()));
    ENVMOTION_CHECK_QUAT_EQ(d.twist, Q::Identity(), 1e-15);
    ENVMOTION_CHECK_QUAT_EQ(d.swing * d.twist, Q(0, 1, 0, 0), 1e-15);
}

TEST_CASE("slerp sampling and transforms") {
    std::vector<Q> seq{Q::Identity(), Q(Eigen::AngleAxisd(1.0, V::UnitZ())), Q(Eigen::AngleAxisd(2.0, V::UnitZ()))};
    ENVMOTION_CHECK_QUAT_EQ(sample_slerp(std::span<const Q>(seq), 0.5), Q(Eigen::AngleAxisd(0.5, V::UnitZ())), 1e-14);
    ENVMOTION_CHECK_QUAT_EQ(sample_slerp(std::span<const Q>(seq), 1.75), Q(Eigen::AngleAxisd(1.75, V::UnitZ())), 1e-14);
    ENVMOTION_CHECK_QUAT_EQ(sample_slerp(std::span<const Q>(seq), -3.0), seq[0], 0.0);
    ENVMOTION_CHECK_QUAT_EQ(sample_slerp(std::span<const Q>(seq), 9.0), seq[2], 0.0);
    const Transform<double> t{Q(Eigen::AngleAxisd(pi<double> / 2, V::UnitY())), V(1, 2, 3)};
    CHECK((t.apply(V::UnitZ()) - V(2, 2, 3)).norm() < 1e-12);  // +Z turned to +X, then moved
    CHECK(((t * t.inverse()).translation).norm() < 1e-12);
    CHECK((t.inverse().apply(t.apply(V(0.3, -4, 5))) - V(0.3, -4, 5)).norm() < 1e-12);
}
