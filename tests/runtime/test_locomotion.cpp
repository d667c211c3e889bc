// Locomotion inputs: tracker known answers (straight paths, turns, stops), arc extrapolation, ceiling ahead,
// the driver's features and contact outputs, model metadata round trip and malformed fields.
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/dataset.hpp>
#include <envmotion/io/weights.hpp>
#include <envmotion/nn/params.hpp>
#include <envmotion/runtime/drive.hpp>
#include <envmotion/runtime/locomotion.hpp>

#include "test_support.hpp"

#include <cmath>
#include <numbers>
#include <vector>

namespace em = envmotion;
namespace rt = envmotion::runtime;
using em::math::Vec3;
using Feature = rt::LocomotionFeature;

namespace {


std::filesystem::path shipped(const char* n) { return std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / n; }

float feat(const rt::FullBodyPose& p, Feature f) { return p.locomotion[static_cast<std::size_t>(f)]; }

/// A small random model on the shipped model's skeleton (metadata copied), with `loco`
/// locomotion inputs (the 12 of `dataset build --locomotion`, + the 3 ceiling-behind ones with
/// `behind`) after pose + sensor and optional contact outputs whose output mean is
/// `contact_mean` (the dense rows of the contacts are zeroed, so contact = that mean).
em::io::ModelFile locomotion_model(bool loco, bool contacts, float contact_mean = 0.7f, bool behind = false, bool drop = false) {
    auto mf = em::io::read_model_file(shipped("nosensor.emw"));
    auto& md = mf.metadata;
    std::vector<std::size_t> features;
    for (std::size_t i = 0; loco && i < rt::locomotion_feature_count; ++i) {
        const auto group = rt::locomotion_group(static_cast<Feature>(i));
        if (group == rt::LocomotionGroup::base || (group == rt::LocomotionGroup::ceiling_behind ? behind : drop)) features.push_back(i);
    }
    const std::size_t pose = 51, sensor = 50, nl = features.size();
    const std::size_t in = pose + sensor + nl, out = 31 * 3 + 1 + (contacts ? 2 : 0);
    mf.dtype = em::io::WeightDtype::f32;
    mf.params = em::nn::random_lstm_dense(in, 8, out, 5);
    // Sensor layout of the dataset default (the nosensor model has none).
    md.sensor = nlohmann::json::parse(em::dataset::sensor_layout_json(em::dataset::sensor_layout_for_head_top(1.43), em::sensor::ValueMode::binary).dump());
    md.input_mean.resize(pose, 0.0f);
    md.input_std.resize(pose, 1.0f);
    md.input_mean.resize(in, 0.0f);
    md.input_std.resize(in, 1.0f);
    md.output_mean.resize(out, contact_mean);
    md.output_std.resize(out, 1.0f);
    if (contacts) {
        for (std::size_t h = 0; h < 8; ++h)
            for (std::size_t k : {out - 2, out - 1}) mf.params.dense.weight[k * 8 + h] = 0.0f;
        mf.params.dense.bias[out - 2] = mf.params.dense.bias[out - 1] = 0.0f;
        md.extra["contact_channels"] = {94, 95};
    }
    md.extra["standing_head_top"] = 1.43;
    if (loco) {
        auto names = nlohmann::json::array();
        for (const std::size_t i : features) names.push_back(std::string(rt::locomotion_feature_names[i]));
        md.extra["locomotion_inputs"] = names;
    }
    mf.self_test = em::io::make_self_test(mf.params, 4, 1);
    return mf;
}

}  // namespace

TEST_CASE("locomotion tracker: straight paths at 0, 0.5, 1.0, 1.5 m/s give the speed exactly, no turn") {
    for (double speed : {0.0, 0.5, 1.0, 1.5}) {
        for (double heading : {0.0, 0.6, -2.5}) {
            rt::LocomotionTracker t(30.0);
            CHECK(t.window() == 6);
            CHECK(t.velocity()[0] == 0.0f);  // nothing seen yet
            for (int f = 0; f < 20; ++f) {
                const double d = speed * f / 30.0;
                t.push(static_cast<float>(3.0 + std::sin(heading) * d), static_cast<float>(-1.0 + std::cos(heading) * d), static_cast<float>(heading));
                if (f == 0) CHECK(t.velocity()[1] == 0.0f);  // one frame: no difference yet
            }
            const auto v = t.velocity();
            const auto l = rt::heading_frame(v[0], v[1], static_cast<float>(heading));
            CHECK(l[1] == doctest::Approx(speed).epsilon(1e-4).scale(1.0));  // forward
            CHECK(std::abs(l[0]) < 1e-4f);                                    // sideways
            CHECK(std::abs(t.turn_rate()) < 1e-6f);
        }
    }
}

TEST_CASE("locomotion tracker: a turn at 0.9 rad/s reads 0.9 rad/s, also across the +-pi wrap; sideways walking reads sideways") {
    rt::LocomotionTracker t(30.0);
    const double w = 0.9, r = 2.0;
    for (int f = 0; f < 40; ++f) {
        const double h = 2.6 + w * f / 30.0;  // passes pi at frame 18
        const double wrapped = std::remainder(h, 2 * std::numbers::pi);
        // On the circle: facing (sin h, cos h), centre to the +X side of the start heading.
        t.push(static_cast<float>(r * -std::cos(h)), static_cast<float>(r * std::sin(h)), static_cast<float>(wrapped));
        if (f >= 7) {
            CHECK(t.turn_rate() == doctest::Approx(w).epsilon(1e-4));
            // Chord speed over 0.2 s on a circle: 2 r sin(w dt / 2) / dt (dt = 0.2 s).
            const auto v = t.velocity();
            CHECK(std::hypot(v[0], v[1]) == doctest::Approx(2 * r * std::sin(w * 0.2 / 2) / 0.2).epsilon(1e-3));
        }
    }
    // Walking to the avatar's left (+X in the heading frame) while facing +Z.
    rt::LocomotionTracker s(30.0);
    for (int f = 0; f < 10; ++f) s.push(0.5f * static_cast<float>(f) / 30.0f, 0.0f, 0.0f);
    const auto l = rt::heading_frame(s.velocity()[0], s.velocity()[1], 0.0f);
    CHECK(l[0] == doctest::Approx(0.5).epsilon(1e-4));
    CHECK(std::abs(l[1]) < 1e-6f);
}

TEST_CASE("locomotion tracker: a stop reads exactly zero once the 0.2 s window has passed") {
    rt::LocomotionTracker t(30.0);
    for (int f = 0; f < 30; ++f) t.push(0.0f, static_cast<float>(f) / 30.0f, 0.0f);
    CHECK(t.velocity()[1] == doctest::Approx(1.0).epsilon(1e-4));
    for (int f = 0; f < 6; ++f) {
        t.push(0.0f, 29.0f / 30.0f, 0.0f);
        // Settling: (5 - f) of the 6 window frames still moved.
        CHECK(t.velocity()[1] == doctest::Approx((5.0 - f) / 6.0).epsilon(1e-4));
    }
    CHECK(t.velocity()[1] == 0.0f);
    CHECK(t.turn_rate() == 0.0f);
}

TEST_CASE("locomotion tracker: the point behind along the travelled path, round a corner, standing, and past the ring") {
    using A = std::array<float, 2>;
    auto near = [](A a, A b) { return std::abs(a[0] - b[0]) < 1e-5f && std::abs(a[1] - b[1]) < 1e-5f; };
    rt::LocomotionTracker t(30.0);
    CHECK(near(t.point_behind(0.5f), A{0, 0}));  // nothing seen
    // 0.1 m per frame along +Z from (2, 0) for 10 frames (z = 0 .. 0.9), then along +X for 5 (x = 2.1 .. 2.5).
    for (int f = 0; f < 10; ++f) t.push(2.0f, 0.1f * static_cast<float>(f), 0.0f);
    CHECK(near(t.point_behind(0.0f), A{2.0f, 0.9f}));
    CHECK(near(t.point_behind(0.25f), A{2.0f, 0.65f}));  // between frames: interpolated
    CHECK(near(t.point_behind(5.0f), A{2.0f, 0.0f}));    // farther than travelled: the first point
    for (int f = 1; f <= 5; ++f) t.push(2.0f + 0.1f * static_cast<float>(f), 0.9f, 1.5708f);
    CHECK(near(t.point_behind(0.3f), A{2.2f, 0.9f}));
    CHECK(near(t.point_behind(0.75f), A{2.0f, 0.65f}));  // 0.5 m back to the corner, 0.25 m more along +Z
    // Standing still: every distance is where the path was that far back, not the current point.
    for (int f = 0; f < 20; ++f) t.push(2.5f, 0.9f, 1.5708f);
    CHECK(near(t.point_behind(0.25f), A{2.25f, 0.9f}));
    // A slow walk (1 cm per frame): 0.75 m would be 75 frames back, the ring keeps 64 frames, so
    // the oldest kept point, 0.63 m back.
    t.reset();
    for (int f = 0; f < 100; ++f) t.push(0.0f, 0.01f * static_cast<float>(f), 0.0f);
    CHECK(near(t.point_behind(0.5f), A{0.0f, 0.49f}));
    CHECK(near(t.point_behind(0.75f), A{0.0f, 0.99f - 0.63f}));
}

TEST_CASE("driver: ceiling behind along the path, for models that take it") {
    // A ceiling slab over z in [1, 2] at 1.3 m (the column above a point reaches 0.2 m around it).
    const auto scene = std::make_shared<const rt::SceneIndex>(
        std::vector<em::math::Aabb<float>>{em::math::Aabb<float>::from_min_max({-1.0f, 1.3f, 1.0f}, {1.0f, 2.0f, 2.0f})}, 0.0);
    const auto dm = rt::DriverModel::from_file(locomotion_model(true, false, 0.7f, true), "behind");
    CHECK(dm->locomotion_features.size() == 15);
    CHECK(dm->uses_ceiling_behind);
    CHECK_FALSE(rt::DriverModel::from_file(locomotion_model(true, false), "loco")->uses_ceiling_behind);
    rt::AvatarDriver d(dm);
    d.set_scene(scene);
    rt::AvatarDriver plain(rt::DriverModel::from_file(locomotion_model(true, false), "loco"));
    plain.set_scene(scene);
    rt::UpperBodyFrame in;
    const auto path = rt::RootPath::straight(1.0, 0.0);  // 1 m/s along +Z from the origin
    int seen = 0;
    for (int f = 0; f <= 90; ++f) {
        const auto r = path.at_with_lookahead(f / 30.0);
        d.step(in, r);
        plain.step(in, r);
        const float z = r.position.z();
        const auto& p = d.pose();
        for (std::size_t i = 0; i < 3; ++i) {
            // Known answer: the column around z - d overlaps [1, 2] when |z - d - 1.5| < 0.7
            // (before the walk started, the first point: z = 0).
            const float back = std::max(0.0f, z - rt::behind_metres[i]);
            if (std::abs(std::abs(back - 1.5f) - 0.7f) < 0.02f) continue;  // at an edge: float rounding
            const float want = std::abs(back - 1.5f) < 0.7f ? 1.0f : 0.0f;
            CHECK_MESSAGE(p.locomotion[static_cast<std::size_t>(Feature::ceiling_behind_0) + i] == want, "frame " << f << " i " << i);
            CHECK(d.network_input()[101 + 12 + i] == p.locomotion[static_cast<std::size_t>(Feature::ceiling_behind_0) + i]);
            CHECK(plain.pose().locomotion[static_cast<std::size_t>(Feature::ceiling_behind_0) + i] == 0.0f);  // not computed
            seen += want > 0.5f;
        }
        for (std::size_t k = 0; k < 12; ++k) CHECK(plain.pose().locomotion[k] == p.locomotion[k]);
    }
    CHECK(seen > 90);  // each column is on for ~42 of the 91 frames
    CHECK(rt::parse_locomotion_feature("ceiling_behind_0.5m") == Feature::ceiling_behind_1);
}

TEST_CASE("driver: ceiling drop over the root and the look-ahead points, for models that take it") {
    // A slab over z in [1, 2] with its underside at 1.25 m: 0.18 m below the head top 1.43.
    const auto scene = std::make_shared<const rt::SceneIndex>(
        std::vector<em::math::Aabb<float>>{em::math::Aabb<float>::from_min_max({-1.0f, 1.25f, 1.0f}, {1.0f, 2.0f, 2.0f})}, 0.0);
    const auto dm = rt::DriverModel::from_file(locomotion_model(true, false, 0.7f, false, true), "drop");
    REQUIRE(dm->locomotion_features.size() == 16);
    CHECK(dm->uses_ceiling_drop);
    CHECK_FALSE(dm->uses_ceiling_behind);
    rt::AvatarDriver d(dm);
    d.set_scene(scene);
    rt::UpperBodyFrame in;
    const auto path = rt::RootPath::straight(1.0, 0.0);
    const float ahead[4] = {0.0f, 0.25f, 0.5f, 1.0f};
    int on = 0;
    for (int f = 0; f <= 90; ++f) {
        const auto r = path.at_with_lookahead(f / 30.0);
        d.step(in, r);
        const auto& p = d.pose();
        for (std::size_t i = 0; i < 4; ++i) {
            // The look-ahead points are held at the path's end (straight paths have none): z + t.
            const float z = r.position.z() + ahead[i];
            if (std::abs(std::abs(z - 1.5f) - 0.7f) < 0.02f) continue;  // at an edge
            const float want = std::abs(z - 1.5f) < 0.7f ? 0.18f : 0.0f;
            const float got = p.locomotion[static_cast<std::size_t>(Feature::ceiling_drop_now) + i];
            CHECK_MESSAGE(got == doctest::Approx(want).epsilon(1e-4), "frame " << f << " point " << i);
            CHECK(d.network_input()[101 + 12 + i] == got);  // identity normalisation, right after the 12
            on += want > 0.0f;
        }
        for (std::size_t i = 0; i < 3; ++i) CHECK(p.locomotion[static_cast<std::size_t>(Feature::ceiling_behind_0) + i] == 0.0f);
    }
    CHECK(on > 120);
}

TEST_CASE("extrapolate_arc: straight lines and a quarter circle") {
    const auto a = rt::extrapolate_arc(0.0f, 1.2f, 0.0f, 0.5f);
    CHECK(a[0] == 0.0f);
    CHECK(a[1] == doctest::Approx(0.6));
    const auto s = rt::extrapolate_arc(0.3f, 0.0f, 0.0f, 1.0f);
    CHECK(s[0] == doctest::Approx(0.3));
    // 1 m/s forward turning pi/2 rad/s for 1 s: a quarter circle of radius 2/pi ends at (r, r).
    const auto q = rt::extrapolate_arc(0.0f, 1.0f, static_cast<float>(std::numbers::pi / 2), 1.0f);
    CHECK(q[0] == doctest::Approx(2 / std::numbers::pi).epsilon(1e-5));
    CHECK(q[1] == doctest::Approx(2 / std::numbers::pi).epsilon(1e-5));
    // Tiny turn rates use the series (continuous with the exact arc).
    const auto t = rt::extrapolate_arc(0.0f, 1.0f, 1e-5f, 1.0f);
    CHECK(t[1] == doctest::Approx(1.0).epsilon(1e-6));
    CHECK(t[0] == doctest::Approx(0.5e-5).epsilon(1e-3));
}

TEST_CASE("ceiling_ahead: the head column above a point, against a scene's boxes") {
    std::vector<em::math::Aabb<float>> boxes{em::math::Aabb<float>::from_min_max({-1, 1.25f, 2}, {1, 2.5f, 3})};
    em::sensor::BoxBvh<float> bvh{std::span<const em::math::Aabb<float>>(boxes)};
    // Column: x, z +- 0.2, y from 1.43 - 0.35 = 1.08 to 1.53.
    CHECK(rt::ceiling_ahead(bvh, 0.0f, 2.5f, 0.0f, 1.43f) == 1.0f);
    CHECK(rt::ceiling_ahead(bvh, 0.0f, 1.85f, 0.0f, 1.43f) == 1.0f);  // the column reaches z = 2.05
    CHECK(rt::ceiling_ahead(bvh, 0.0f, 1.75f, 0.0f, 1.43f) == 0.0f);  // reaches only 1.95
    CHECK(rt::ceiling_ahead(bvh, 0.0f, 2.5f, 0.3f, 1.43f) == 1.0f);   // floor 0.3: column 1.38-1.83
    CHECK(rt::ceiling_ahead(bvh, 0.0f, 2.5f, -0.5f, 1.43f) == 0.0f);  // column tops at 1.03 < 1.25
    // How deep: the underside 1.25 m is 0.18 m below the standing head top 1.43; with the floor
    // at 0.3 it is 0.48 below (clamped to the column's 0.35); a second, lower box wins.
    CHECK(rt::ceiling_drop(bvh, 0.0f, 2.5f, 0.0f, 1.43f) == doctest::Approx(0.18));
    CHECK(rt::ceiling_drop(bvh, 0.0f, 1.75f, 0.0f, 1.43f) == 0.0f);
    CHECK(rt::ceiling_drop(bvh, 0.0f, 2.5f, 0.3f, 1.43f) == doctest::Approx(0.35));
    CHECK(rt::ceiling_drop(bvh, 0.0f, 2.5f, -0.5f, 1.43f) == 0.0f);
    std::vector<em::math::Aabb<float>> two{boxes[0], em::math::Aabb<float>::from_min_max({-0.1f, 1.2f, 2.4f}, {0.1f, 1.22f, 2.6f})};
    em::sensor::BoxBvh<float> bvh2{std::span<const em::math::Aabb<float>>(two)};
    CHECK(rt::ceiling_drop(bvh2, 0.0f, 2.5f, 0.0f, 1.43f) == doctest::Approx(0.23));
    CHECK(rt::ceiling_drop(bvh2, 0.0f, 2.0f, 0.0f, 1.43f) == doctest::Approx(0.18));  // the small one is out of reach
    // A box over the column's top only (underside above the standing head top): nothing to duck.
    std::vector<em::math::Aabb<float>> high{em::math::Aabb<float>::from_min_max({-1, 1.5f, 2}, {1, 2.5f, 3})};
    em::sensor::BoxBvh<float> bvh3{std::span<const em::math::Aabb<float>>(high)};
    CHECK(rt::ceiling_ahead(bvh3, 0.0f, 2.5f, 0.0f, 1.43f) == 1.0f);
    CHECK(rt::ceiling_drop(bvh3, 0.0f, 2.5f, 0.0f, 1.43f) == 0.0f);
    // ceiling_probe gives both from one query (ceiling_drop is its second value): the same values as
    // ceiling_ahead's early-exit query and as a brute-force pass over the boxes, over a grid of points
    // and floors round the three scenes' boxes.
    const std::pair<const em::sensor::BoxBvh<float>*, const std::vector<em::math::Aabb<float>>*> scenes[] = {
        {&bvh, &boxes}, {&bvh2, &two}, {&bvh3, &high}};
    for (const auto& [b, list] : scenes)
        for (float floor : {-0.5f, 0.0f, 0.1f, 0.3f})
            for (float x = -1.4f; x <= 1.41f; x += 0.2f)
                for (float z = 1.5f; z <= 3.51f; z += 0.05f) {
                    const auto p = rt::ceiling_probe(*b, x, z, floor, 1.43f);
                    CHECK(p.ahead == rt::ceiling_ahead(*b, x, z, floor, 1.43f));
                    float drop = 0.0f;
                    for (const auto& box : *list)
                        if (box.overlaps(rt::ceiling_column(x, z, floor, 1.43f))) drop = std::max(drop, floor + 1.43f - box.min.y());
                    CHECK(p.drop == std::clamp(drop, 0.0f, rt::ceiling_below));
                    CHECK(rt::ceiling_drop(*b, x, z, floor, 1.43f) == p.drop);
                }
    CHECK(rt::ceiling_probe(bvh2, 0.0f, 2.5f, 0.0f, 1.43f).drop == doctest::Approx(0.23));
    CHECK(rt::ceiling_probe(bvh3, 0.0f, 2.5f, 0.0f, 1.43f).ahead == 1.0f);
    CHECK(rt::parse_locomotion_feature("ahead_0.5s_z") == Feature::ahead_1_z);
    CHECK(rt::parse_locomotion_feature("ceiling_drop_now") == Feature::ceiling_drop_now);
    CHECK(rt::parse_locomotion_feature("ceiling_drop_1s") == Feature::ceiling_drop_2);
    CHECK_FALSE(rt::parse_locomotion_feature("ahead_2s_z"));
}

TEST_CASE("driver: locomotion features along straight paths with look-ahead, extrapolated, and after a stop") {
    const auto dm = rt::DriverModel::from_file(locomotion_model(true, false), "loco");
    CHECK(dm->locomotion_features.size() == 12);
    CHECK(dm->locomotion_offset == 101);
    CHECK(dm->with_sensor);
    CHECK_FALSE(dm->has_contacts);
    rt::AvatarDriver d(dm);
    rt::UpperBodyFrame in;
    for (double speed : {0.0, 0.5, 1.0, 1.5})
        for (bool lookahead : {true, false}) {
            const auto path = rt::RootPath::straight(speed, 0.4);
            d.reset();
            for (int f = 0; f < 12; ++f) {
                const double t = f / 30.0;
                d.step(in, lookahead ? path.at_with_lookahead(t) : path.at(t));
            }
            const auto& p = d.pose();
            CHECK(feat(p, Feature::speed_forward) == doctest::Approx(speed).epsilon(1e-4).scale(1.0));
            CHECK(std::abs(feat(p, Feature::speed_sideways)) < 1e-4f);
            CHECK(std::abs(feat(p, Feature::turn_rate)) < 1e-5f);
            const double ahead[3] = {0.25, 0.5, 1.0};
            for (int i = 0; i < 3; ++i) {
                CHECK(std::abs(p.locomotion[3 + 2 * i]) < 1e-4f);
                CHECK(p.locomotion[4 + 2 * i] == doctest::Approx(speed * ahead[i]).epsilon(1e-4).scale(1.0));
                CHECK(p.locomotion[9 + i] == 0.0f);  // empty scene
            }
            // The network's input carries them (identity normalisation in this model).
            for (std::size_t k = 0; k < 12; ++k) CHECK(d.network_input()[101 + k] == doctest::Approx(p.locomotion[k]));
        }
    // Walk 1 m/s to z = 2 and stop: 0.2 s after the stop every speed and look-ahead is 0.
    const auto stop = rt::RootPath::polyline({Vec3<float>(0, 0, 0), Vec3<float>(0, 0, 2)}, 1.0);
    d.reset();
    int f = 0;
    for (; f <= 45; ++f) d.step(in, stop.at_with_lookahead(f / 30.0));  // t = 1.5 s: 1 s ahead is already the end
    CHECK(d.pose().locomotion[8] == doctest::Approx(0.5).epsilon(1e-4));
    CHECK(d.pose().locomotion[4] == doctest::Approx(0.25).epsilon(1e-4));
    for (; f <= 60 + 6; ++f) d.step(in, stop.at_with_lookahead(f / 30.0));
    for (std::size_t k = 0; k < 9; ++k) CHECK_MESSAGE(std::abs(d.pose().locomotion[k]) < 1e-5f, rt::locomotion_feature_names[k]);
}

TEST_CASE("driver: explicit velocity / turn rate / look-ahead override the stream; ceiling ahead from the scene") {
    rt::AvatarDriver d(rt::DriverModel::from_file(locomotion_model(true, false), "loco"));
    rt::UpperBodyFrame in;
    rt::RootMotion r;
    r.position = Vec3<float>(1, 0, 1);
    r.heading = static_cast<float>(std::numbers::pi / 2);  // facing +X
    r.velocity = Vec3<float>(0.8f, 0.0f, 0.0f);
    r.turn_rate = 0.5f;
    d.step(in, r);  // first frame: no stream yet, the explicit values are used
    CHECK(feat(d.pose(), Feature::speed_forward) == doctest::Approx(0.8).epsilon(1e-5));
    CHECK(std::abs(feat(d.pose(), Feature::speed_sideways)) < 1e-6f);
    CHECK(feat(d.pose(), Feature::turn_rate) == 0.5f);
    // Extrapolated arc (the same formula as extrapolate_arc).
    const auto e = rt::extrapolate_arc(0.0f, 0.8f, 0.5f, 1.0f);
    CHECK(feat(d.pose(), Feature::ahead_2_x) == doctest::Approx(e[0]).epsilon(1e-5));
    CHECK(feat(d.pose(), Feature::ahead_2_z) == doctest::Approx(e[1]).epsilon(1e-5));
    // Given look-ahead: world points -> heading frame (facing +X: world +X is forward, world -Z is the left).
    r.ahead = std::array<Vec3<float>, 3>{Vec3<float>(1.2f, 0, 1), Vec3<float>(1.4f, 0, 0.9f), Vec3<float>(2.0f, 0, 1.5f)};
    // A ceiling over x in [1.8, 2.5] at 1.3 m: only the 1 s point's column reaches it.
    d.set_scene(std::make_shared<const rt::SceneIndex>(std::vector<em::math::Aabb<float>>{em::math::Aabb<float>::from_min_max({1.8f, 1.3f, -1}, {2.5f, 2, 3})}, 0.0));
    d.step(in, r);
    const auto& p = d.pose();
    CHECK(feat(p, Feature::ahead_0_z) == doctest::Approx(0.2).epsilon(1e-5));
    CHECK(std::abs(feat(p, Feature::ahead_0_x)) < 1e-6f);
    CHECK(feat(p, Feature::ahead_1_z) == doctest::Approx(0.4).epsilon(1e-5));
    CHECK(feat(p, Feature::ahead_1_x) == doctest::Approx(0.1).epsilon(1e-5));
    CHECK(feat(p, Feature::ahead_2_x) == doctest::Approx(-0.5).epsilon(1e-5));
    CHECK(feat(p, Feature::ceiling_0) == 0.0f);
    CHECK(feat(p, Feature::ceiling_1) == 0.0f);
    CHECK(feat(p, Feature::ceiling_2) == 1.0f);
}

TEST_CASE("driver: contact outputs de-normalised and clamped; a paper-layout model has none") {
    {
        rt::AvatarDriver d(rt::DriverModel::from_file(locomotion_model(true, true, 0.7f), "c"));
        CHECK(d.model().has_contacts);
        CHECK(d.model().contact_channels == std::array<std::size_t, 2>{94, 95});
        CHECK(d.model().root_height_channel == 93);
        d.step(rt::UpperBodyFrame{}, rt::RootMotion{});
        CHECK(d.pose().contact[0] == doctest::Approx(0.7));
        CHECK(d.pose().contact[1] == doctest::Approx(0.7));
    }
    {
        rt::AvatarDriver d(rt::DriverModel::from_file(locomotion_model(false, true, 1.7f), "c"));
        CHECK(d.model().locomotion_features.empty());
        d.step(rt::UpperBodyFrame{}, rt::RootMotion{});
        CHECK(d.pose().contact[0] == 1.0f);
    }
    // The shipped models load as before; the paper layout (no new fields) drives with zeros.
    for (const char* n : {"nosensor.emw", "paper.emw"}) {
        if (!std::filesystem::exists(shipped(n))) continue;
        const auto m = rt::DriverModel::load(shipped(n));
        if (m->locomotion_features.empty()) {
            CHECK_FALSE(m->has_contacts);
            rt::AvatarDriver d(m);
            d.step(rt::UpperBodyFrame{}, rt::RootMotion{});
            CHECK(d.pose().contact == std::array<float, 2>{0.0f, 0.0f});
            CHECK(d.pose().locomotion[0] == 0.0f);
        }
    }
}

TEST_CASE("model metadata: locomotion_inputs / contact_channels round trip through the file; malformed fields name themselves") {
    const auto dir = envmotion::test::temp_dir("locomotion_meta");
    const auto file = dir / "loco.emw";
    em::io::write_model_file(file, locomotion_model(true, true));
    const auto m = rt::DriverModel::load(file);
    REQUIRE(m->locomotion_inputs.size() == 12);
    for (std::size_t i = 0; i < 12; ++i) CHECK(m->locomotion_inputs[i] == rt::locomotion_feature_names[i]);
    CHECK(m->has_contacts);
    CHECK(m->standing_head_top == doctest::Approx(1.43));

    auto bad = [](auto edit) {
        auto mf = locomotion_model(true, true);
        edit(mf.metadata.extra);
        return mf;
    };
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::DriverModel::from_file(bad([](auto& x) { x["locomotion_inputs"][3] = "ahead_2s_x"; }), "m.emw"),
                                       "m.emw: metadata field 'extra.locomotion_inputs[3]': expected one of speed_forward");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::DriverModel::from_file(bad([](auto& x) { x["locomotion_inputs"] = "speed_forward"; }), "m.emw"),
                                       "'extra.locomotion_inputs': expected a non-empty array");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::DriverModel::from_file(bad([](auto& x) { x["locomotion_inputs"][1] = "speed_forward"; }), "m.emw"),
                                       "is listed twice");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::DriverModel::from_file(bad([](auto& x) { x["locomotion_inputs"].erase(11); }), "m.emw"),
                                       "the network takes 113 inputs, expected 62 (17 rotations + 11 locomotion inputs) or 112 (+ 50 sensor cells + 11 locomotion inputs)");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::DriverModel::from_file(bad([](auto& x) { x["contact_channels"] = {93, 94}; }), "m.emw"),
                                       "'extra.contact_channels': expected [94, 95]");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::DriverModel::from_file(bad([](auto& x) { x["contact_channels"] = "left"; }), "m.emw"),
                                       "'extra.contact_channels': expected [94, 95]");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::DriverModel::from_file(bad([](auto& x) { x.erase("contact_channels"); }), "m.emw"),
                                       "the network has 96 outputs, expected 31 joints x 3 values + root height = 94");
}
