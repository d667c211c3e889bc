// runtime::Clearance: sphere-vs-underside known answers; a standing biped under a 1.30 m ceiling
// is lowered just enough with its feet kept; eased in ahead of the edge at the rate limit; the
// open scene is untouched; and the shipped model through the driver under a 1.30 m ceiling.
// SPDX-License-Identifier: MIT
#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/runtime/clearance.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>
#include <envmotion/skeleton/skeleton_builder.hpp>

#include "test_biped.hpp"
#include "test_support.hpp"

#include <cmath>
#include <vector>

namespace em = envmotion;
namespace rt = envmotion::runtime;
using em::math::Aabb;
using em::math::Quat;
using em::math::Vec3;

namespace {

/// The small biped of tests/support/test_biped.hpp.
em::skeleton::Skeleton<float> cl_biped() { return em::test::small_biped(); }

Quat<float> cl_about_x(float a) { return Quat<float>(Eigen::AngleAxis<float>(a, Vec3<float>::UnitX())); }

struct ClBody {
    const em::skeleton::Skeleton<float>& s;
    std::vector<Quat<float>> rot;
    std::vector<Vec3<float>> trans;
    std::vector<em::math::Transform<float>> world;
    explicit ClBody(const em::skeleton::Skeleton<float>& sk) : s(sk), rot(sk.size()), trans(sk.size()), world(sk.size()) {}
    /// Standing, knees slightly bent (0.2 rad), hips at (x, ., z); the feet flat, ankles 0.08 m up.
    void stand(float x, float z) {
        for (auto& q : rot) q = Quat<float>::Identity();
        for (std::size_t j = 0; j < s.size(); ++j) trans[j] = s.offset(j);
        for (const char* side : {"Left", "Right"}) {
            rot[*s.find(std::string(side) + "UpLeg")] = cl_about_x(-0.1f);
            rot[*s.find(std::string(side) + "Leg")] = cl_about_x(0.2f);
            rot[*s.find(std::string(side) + "Foot")] = cl_about_x(-0.1f);
        }
        trans[0] = Vec3<float>(x, 0.08f + 0.84f * std::cos(0.1f) + 0.05f, z);
        em::skeleton::forward_kinematics(s, std::span<const Quat<float>>(rot), std::span<const Vec3<float>>(trans), std::span(world));
    }
    Vec3<float> pos(const char* j) const { return world[*s.find(j)].translation; }
    Quat<float> wrot(const char* j) const { return world[*s.find(j)].rotation; }
};

em::sensor::BoxBvh<float> cl_bvh_of(std::vector<Aabb<float>>& boxes) { return em::sensor::BoxBvh<float>(std::span<const Aabb<float>>(boxes)); }

}  // namespace

TEST_CASE("sphere_need: the vertical drop a sphere needs to pass under a box") {
    const auto box = Aabb<float>::from_min_max({-1, 1.3f, 0}, {1, 2, 2});
    // Under the footprint: centre + r - underside.
    CHECK(rt::Clearance::sphere_need({0, 1.25f, 1}, 0.1f, box) == doctest::Approx(0.05f));
    CHECK(rt::Clearance::sphere_need({0, 1.15f, 1}, 0.1f, box) == 0.0f);  // clear by 5 cm
    // 6 cm outside the edge (z = -0.06): the sphere's cap over the footprint, sqrt(0.1^2 - 0.06^2) = 0.08.
    CHECK(rt::Clearance::sphere_need({0, 1.25f, -0.06f}, 0.1f, box) == doctest::Approx(1.25f + 0.08f - 1.3f).epsilon(1e-4));
    CHECK(rt::Clearance::sphere_need({0, 1.25f, -0.11f}, 0.1f, box) == 0.0f);  // farther than r
    CHECK(rt::Clearance::sphere_need({0, 2.5f, 1}, 0.1f, box) == 0.0f);        // on top of it
}

TEST_CASE("a standing biped under a 1.30 m ceiling: lowered just enough, feet kept, knees bent forward; the open is untouched") {
    const auto s = cl_biped();
    rt::Clearance c(s);
    REQUIRE(c.valid());
    CHECK(c.sphere_count() == 6);  // Head, Neck1, Neck, Spine1, LeftArm, RightArm
    ClBody b(s);
    rt::ClearanceOptions o;
    o.lookahead_seconds = 0.0f;
    // Open scene: bit-identical.
    {
        std::vector<Aabb<float>> none;
        const auto bvh = cl_bvh_of(none);
        b.stand(0, 0);
        const auto before = b.world;
        const auto r = c.apply(s, std::span(b.rot), std::span(b.trans), std::span(b.world), bvh, {0, 0, 0}, 30.0f, o);
        CHECK_FALSE(r.active);
        CHECK(r.need == 0.0f);
        for (std::size_t j = 0; j < s.size(); ++j) {
            CHECK(b.world[j].translation == before[j].translation);
            CHECK(b.world[j].rotation.coeffs() == before[j].rotation.coeffs());
        }
    }
    std::vector<Aabb<float>> boxes{Aabb<float>::from_min_max({-2, 1.30f, -2}, {2, 2.6f, 2}), Aabb<float>::from_min_max({1.5f, 0, -2}, {1.7f, 2.6f, 2})};
    const auto bvh = cl_bvh_of(boxes);
    c.reset();
    b.stand(0, 0);
    const float head0 = b.pos("Head").y();
    const Vec3<float> ankle_l = b.pos("LeftFoot"), ankle_r = b.pos("RightFoot"), toe_l = b.pos("LeftToeBase");
    const Quat<float> foot_l = b.wrot("LeftFoot");
    const auto r = c.apply(s, std::span(b.rot), std::span(b.trans), std::span(b.world), bvh, {0, 0, 0}, 30.0f, o);
    // The pose would penetrate by head + 0.10 - 1.30; the net lowers it by that plus the margin, at once (no look-ahead).
    CHECK(r.need == doctest::Approx(head0 + 0.10f - 1.30f).epsilon(1e-4));
    CHECK(r.active);
    CHECK_FALSE(r.limited);
    CHECK(b.pos("Head").y() + 0.10f <= 1.30f - o.margin + 1e-3f);
    CHECK(b.pos("Head").y() + 0.10f >= 1.30f - o.margin - 2e-3f);  // just enough, not more
    CHECK(r.drop == doctest::Approx(head0 - b.pos("Head").y()).epsilon(1e-4));
    CHECK(r.pelvis_drop >= std::min(o.max_pelvis_drop, o.pelvis_share * r.drop) - 1e-4f);  // the pelvis first (0.30 m)...
    CHECK(r.flexion > 0.0f);                                  // ...the spine the rest
    for (std::size_t i = 0; i < c.sphere_count(); ++i)
        for (const auto& box : boxes)
            CHECK(rt::Clearance::sphere_need(b.world[c.sphere_joint(i)].translation, i == 0 ? o.head_radius : o.body_radius, box) <= 1e-3f);
    // Feet kept where they were (position and orientation), bones unchanged, knees still forward.
    CHECK((b.pos("LeftFoot") - ankle_l).norm() < 1e-3f);
    CHECK((b.pos("RightFoot") - ankle_r).norm() < 1e-3f);
    CHECK((b.pos("LeftToeBase") - toe_l).norm() < 1.5e-3f);
    ENVMOTION_CHECK_QUAT_EQ(b.wrot("LeftFoot"), foot_l, 2e-3);
    CHECK((b.pos("LeftLeg") - b.pos("LeftUpLeg")).norm() == doctest::Approx(0.42f).epsilon(1e-4));
    CHECK((b.pos("LeftLeg") - b.pos("LeftUpLeg")).cross(b.pos("LeftFoot") - b.pos("LeftLeg")).x() > 0.0f);  // bent forward (+Z knee)
    CHECK(b.pos("LeftLeg").z() > b.pos("LeftUpLeg").z());
    // The head pitched forward (flexion about the lateral axis +X turns up towards +Z).
    CHECK(b.pos("Head").z() > 0.0f);
}

TEST_CASE("walking under a ceiling edge: eased in ahead of it at max_rate, no hard catch, eased out at release_rate") {
    const auto s = cl_biped();
    rt::Clearance c(s);
    ClBody b(s);
    rt::ClearanceOptions o;  // look-ahead 1 s, max_rate 0.6 m/s, release 0.15 m/s
    // Underside 1.40 m: a drop the pelvis alone makes (flexion, beyond max_pelvis_drop, would move
    // the head forward into the box ahead of the look-ahead; see the standing case above).
    std::vector<Aabb<float>> boxes{Aabb<float>::from_min_max({-2, 1.40f, 2.0f}, {2, 2.6f, 3.0f})};
    const auto bvh = cl_bvh_of(boxes);
    const float v = 1.0f;  // m/s along +Z
    float prev = 0.0f;
    int first_drop = -1, entry = -1;
    float max_pen = 0.0f;
    for (int t = 0; t < 200; ++t) {
        const float z = v * static_cast<float>(t) / 30.0f;
        b.stand(0, z);
        const float head_free = b.pos("Head").y();
        const Vec3<float> head_xz = b.pos("Head");
        const auto r = c.apply(s, std::span(b.rot), std::span(b.trans), std::span(b.world), bvh, {0, 0, z}, 30.0f, o);
        const float drop = r.active ? head_free - b.pos("Head").y() : 0.0f;
        if (drop > 0.0f && first_drop < 0) first_drop = t;
        if (entry < 0 && head_xz.z() + o.head_radius > 2.0f) entry = t;
        // Rate limits (a hard catch would exceed max_rate / fps).
        CHECK(drop <= prev + o.max_rate / 30.0f + 1e-3f);
        CHECK(drop >= prev - o.release_rate / 30.0f - 2e-3f);
        for (std::size_t i = 0; i < c.sphere_count(); ++i)
            max_pen = std::max(max_pen, rt::Clearance::sphere_need(b.world[c.sphere_joint(i)].translation, i == 0 ? o.head_radius : o.body_radius,
                                                                   boxes[0]));
        prev = drop;
    }
    INFO("first drop at frame " << first_drop << ", head reaches the edge at frame " << entry);
    REQUIRE(first_drop >= 0);
    // The drop needed is 0.256 m (head 1.546 m + 0.10 m - 1.40 m + margin); at 0.6 m/s that takes
    // 12.8 frames: it must start that early, and not much earlier (the ease-in is the look-ahead's
    // depth - max_rate x t, so it begins when t = depth / max_rate, 0.43 s = 13 frames ahead).
    CHECK(o.max_rate == 0.6f);
    CHECK(first_drop <= entry - 13);
    CHECK(first_drop >= entry - 16);
    CHECK(max_pen < 1e-3f);
    CHECK(prev == 0.0f);  // back upright 1.7 s after the ceiling (0.256 m at 0.15 m/s)
}

TEST_CASE("driver: a shipped model under a 1.30 m ceiling — head + 0.10 m below the underside with the net; open scene unchanged") {
    // nosensor.emw sees no ceiling, so its network alone walks into this one (checked below): the
    // safety net has real work. The default model crouches under it by itself (0 of 72 frames inside
    // when this test was written), which would leave the net nothing to prove.
    const auto model = rt::DriverModel::load(std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / "nosensor.emw");
    em::sensor::Scene<double> sc;
    sc.add("ceiling", Aabb<double>::from_min_max({-1.5, 1.30, 2.0}, {1.5, 2.6, 4.0}));
    const auto low = std::make_shared<const rt::SceneIndex>(sc);
    rt::DriverOptions on, off;
    off.clearance.enabled = false;
    rt::AvatarDriver a(model, on), b(model, off), open_a(model, on), open_b(model, off);
    a.set_scene(low);
    b.set_scene(low);
    rt::UpperBodyFrame in;
    std::size_t under = 0, pen_on = 0, pen_off = 0, need_frames = 0;
    for (int t = 0; t < 180; ++t) {
        in.rotations[5] = Quat<float>(Eigen::AngleAxis<float>(0.4f * std::sin(0.2f * static_cast<float>(t)), Vec3<float>::UnitX()));
        rt::RootMotion root;
        root.position = Vec3<float>(0, 0, 1.0f * static_cast<float>(t) / 30.0f);
        const auto& p = a.step(in, root);
        const auto& q = b.step(in, root);
        const auto& po = open_a.step(in, root);
        const auto& qo = open_b.step(in, root);
        // Open scene: the safety net changes nothing.
        CHECK((po.flags & rt::clearance_active) == 0);
        for (std::size_t j = 0; j < po.world.size(); ++j) CHECK((po.world[j].translation - qo.world[j].translation).norm() == 0.0f);
        const Vec3<float> head = p.world[model->head_joint].translation;
        const bool is_under = head.z() > 2.0f && head.z() < 4.0f;
        if (is_under) {
            ++under;
            pen_on += head.y() + 0.10f > 1.30f + 1e-3f ? 1 : 0;
            const Vec3<float> hq = q.world[model->head_joint].translation;
            pen_off += hq.y() + 0.10f > 1.30f ? 1 : 0;
        }
        need_frames += p.clearance_need > 0.0f ? 1 : 0;
        CHECK(((p.flags & rt::clearance_active) != 0) == (p.clearance_drop > 0.0f));
        CHECK(q.clearance_drop == 0.0f);
    }
    MESSAGE("frames under the ceiling " << under << ": head inside with the net " << pen_on << ", network alone " << pen_off
                                        << "; frames the net needed " << need_frames);
    CHECK(under > 40);
    CHECK(pen_on == 0);
    CHECK(pen_off > 0);  // the network alone does enter it here, so the check above is not vacuous
}
