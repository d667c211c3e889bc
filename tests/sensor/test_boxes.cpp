// Box types: Aabb closed-interval rules and the oriented-box separating-axis test.
// SPDX-License-Identifier: MIT
#include <envmotion/math/aabb.hpp>
#include <envmotion/math/obb.hpp>

#include "test_support.hpp"

#include <random>

using namespace envmotion::math;
using Vd = Vec3<double>;
using B = Aabb<double>;

namespace {
Obb<double> yaw_box(const Vd& c, double deg, const Vd& h) {
    return Obb<double>::from_quat(c, Quat<double>(Eigen::AngleAxisd(deg_to_rad(deg), Vd::UnitY())), h);
}
}  // namespace

TEST_CASE("aabb: validity, touching overlap, containment, distance") {
    const B a{{0, 0, 0}, {1, 1, 1}};
    CHECK(a.valid());
    CHECK(!B{}.valid());
    CHECK(!(B{{0, 0, 0}, {1, 0, 1}}.valid()));
    CHECK(!(B{{0, 0, 0}, {1, INFINITY, 1}}.valid()));
    CHECK(a.overlaps(B{{1, 0, 0}, {2, 1, 1}}));        // shared face
    CHECK(a.overlaps(B{{1, 1, 1}, {2, 2, 2}}));        // shared corner
    CHECK(!a.overlaps(B{{1.0000001, 0, 0}, {2, 1, 1}}));
    CHECK(a.contains(Vd(1, 1, 1)));
    CHECK(!a.contains(Vd(1, 1, 1.01)));
    CHECK(a.contains(B{{0, 0.2, 0.2}, {1, 0.5, 0.5}}));
    CHECK(a.squared_distance(Vd(0.5, 0.5, 0.5)) == 0.0);
    CHECK(a.squared_distance(Vd(3, 0.5, 0.5)) == doctest::Approx(4.0));
    CHECK(a.squared_distance(Vd(2, 2, 2)) == doctest::Approx(3.0));
    CHECK(a.closest_point(Vd(2, 0.5, -1)) == Vd(1, 0.5, 0));
    B m;
    m.merge(a);
    m.merge(Vd(-1, 2, 0.5));
    CHECK(m.min == Vd(-1, 0, 0));
    CHECK(m.max == Vd(1, 2, 1));
    CHECK(a.inflated(0.5).min == Vd(-0.5, -0.5, -0.5));
}

TEST_CASE("obb: corners, bounds and the separating axes of a yaw rotation") {
    const auto o = yaw_box({0, 0, 0}, 45, {1, 1, 1});
    const double r2 = std::sqrt(2.0);
    CHECK((o.bounds().max - Vd(r2, 1, r2)).norm() < 1e-12);
    CHECK(o.contains(Vd(1.3, 0, 0)));
    CHECK(!o.contains(Vd(1.3, 0, 0.3)));
    CHECK((o.corner(7) - o.rotation * Vd(1, 1, 1)).norm() < 1e-12);
    CHECK(SeparatingAxes<double>(o.rotation).count == 5);
    CHECK(SeparatingAxes<double>(Mat3<double>::Identity()).count == 3);
    std::mt19937 rng(3);
    std::normal_distribution<double> n;
    CHECK(SeparatingAxes<double>(Quat<double>(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix()).count == 15);
}

TEST_CASE("obb vs aabb: known answers (faces, rotated corners, edge-edge, containment)") {
    const double r2 = std::sqrt(2.0);
    const auto d = yaw_box({0, 0, 0}, 45, {1, 1, 1});  // diamond reaching x = +-sqrt(2)
    CHECK(overlaps(d, B{{r2 - 1e-9, -1, -0.01}, {3, 1, 0.01}}));
    CHECK(!overlaps(d, B{{r2 + 1e-9, -1, -0.01}, {3, 1, 0.01}}));
    // In the bounding square's corner but outside the diamond: only a box axis separates.
    CHECK(d.bounds().overlaps(B{{1.0, 0, 1.0}, {1.4, 1, 1.4}}));
    CHECK(!overlaps(d, B{{1.0, 0, 1.0}, {1.4, 1, 1.4}}));
    // Touching faces at exact quarter turns.
    const Obb<double> a{{0, 0, 0}, Mat3<double>::Identity(), {1, 1, 1}};
    CHECK(overlaps(a, B{{1, -1, -1}, {2, 1, 1}}));
    CHECK(!overlaps(a, B{{std::nextafter(1.0, 2.0), -1, -1}, {2, 1, 1}}));
    // Containment both ways.
    CHECK(overlaps(a, B{{-0.1, -0.1, -0.1}, {0.1, 0.1, 0.1}}));
    CHECK(overlaps(a, B{{-5, -5, -5}, {5, 5, 5}}));
    // Edge-edge: configurations where every face axis overlaps but a cross-product axis
    // separates exist and are found (random near-contact search, fixed seed).
    const B box{{-1, -1, -1}, {1, 1, 1}};
    std::mt19937 rng(7);
    std::normal_distribution<double> n;
    int cross_only = 0;
    for (int c = 0; c < 20000; ++c) {
        const Quat<double> q = Quat<double>(n(rng), n(rng), n(rng), n(rng)).normalized();
        const Vd dir = Vd(n(rng), n(rng), n(rng)).normalized();
        const Obb<double> o = Obb<double>::from_quat(dir * 2.1, q, {0.9, 0.9, 0.9});
        bool faces_overlap = true;
        for (int k = 0; k < 3; ++k) {
            const Vd e = Vd::Unit(k);
            const auto pa = project(o, e), pb = project(box, e);
            faces_overlap = faces_overlap && !(pa.hi < pb.lo || pb.hi < pa.lo);
            const Vd f = o.rotation.col(k);
            const auto qa = project(o, f), qb = project(box, f);
            faces_overlap = faces_overlap && !(qa.hi < qb.lo || qb.hi < qa.lo);
        }
        if (faces_overlap && !overlaps(o, box)) ++cross_only;
    }
    CHECK(cross_only > 0);
}

TEST_CASE("obb vs aabb: a point inside both always means overlap; reported separations have a certificate") {
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(-1.0, 1.0), h(0.05, 1.0);
    std::normal_distribution<double> n;
    int sep = 0, hit = 0;
    for (int c = 0; c < 10000; ++c) {
        const Obb<double> o = Obb<double>::from_quat(Vd(u(rng), u(rng), u(rng)) * 1.5,
                                                     Quat<double>(n(rng), n(rng), n(rng), n(rng)).normalized(),
                                                     Vd(h(rng), h(rng), h(rng)));
        const Vd bc(u(rng), u(rng), u(rng)), bh(h(rng), h(rng), h(rng));
        const B b{bc - bh, bc + bh};
        const bool ov = overlaps(o, b);
        if (ov) {
            ++hit;
            continue;
        }
        ++sep;
        // Certificate: some axis separates the 8 corners of each box (checked in long double).
        const SeparatingAxes<double> axes(o.rotation);
        bool certified = false;
        for (std::size_t k = 0; k < axes.count && !certified; ++k) {
            long double alo = INFINITY, ahi = -INFINITY, blo = INFINITY, bhi = -INFINITY;
            for (std::size_t i = 0; i < 8; ++i) {
                const Vd ca = o.corner(i);
                const Vd cb((i & 1) ? b.max.x() : b.min.x(), (i & 2) ? b.max.y() : b.min.y(), (i & 4) ? b.max.z() : b.min.z());
                long double pa = 0, pb = 0;
                for (int j = 0; j < 3; ++j) {
                    pa += (long double)axes.axis[k][j] * ca[j];
                    pb += (long double)axes.axis[k][j] * cb[j];
                }
                alo = std::min(alo, pa), ahi = std::max(ahi, pa), blo = std::min(blo, pb), bhi = std::max(bhi, pb);
            }
            certified = ahi < blo || bhi < alo;
        }
        CHECK(certified);
        // And no sampled point lies in both.
        for (int s = 0; s < 20; ++s) {
            const Vd p = o.center + o.rotation * Vd(u(rng) * o.half.x(), u(rng) * o.half.y(), u(rng) * o.half.z());
            CHECK(!b.contains(p));
        }
    }
    CHECK(sep > 1000);
    CHECK(hit > 1000);
}
