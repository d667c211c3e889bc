// Includes only single_include/envmotion/envmotion.hpp and exercises the main templates.
// SPDX-License-Identifier: MIT
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <envmotion/envmotion.hpp>

#ifndef ENVMOTION_SINGLE_INCLUDE_HPP
#error "this test must see the single header, not include/envmotion/envmotion.hpp"
#endif

using namespace envmotion;

TEST_CASE("single header: rotations round trip") {
    const math::Quat<double> q = math::from_euler<double>({30.0, -20.0, 45.0}, math::EulerOrder::ZYX,
                                                          math::AngleUnit::degrees);
    const auto back = math::from_expmap(math::to_expmap(q));
    CHECK(math::geodesic_angle(q, back) < 1e-12);
}

TEST_CASE("single header: skeleton, BVH, FK and CSV") {
    const char* bvh =
        "HIERARCHY\nROOT hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
        " JOINT spine\n {\n  OFFSET 0 1 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  End Site\n  {\n   OFFSET 0 1 0\n  }\n }\n}\n"
        "MOTION\nFrames: 2\nFrame Time: 0.5\n0 1 0 0 0 0 0 0 0\n0 1 0 0 0 0 -90 0 0\n";
    const auto clip = io::parse_bvh<double>(bvh, "tiny.bvh");
    REQUIRE(clip.frames() == 2);
    std::vector<math::Vec3<double>> pos(4);
    skeleton::clip_positions(clip, std::span(pos));
    CHECK((pos[1] - math::Vec3<double>(0, 2, 0)).norm() < 1e-12);
    std::vector<math::Transform<double>> world(2);
    skeleton::forward_kinematics(clip.skeleton(), clip.rotations(1), clip.translations(1), std::span(world));
    // Spine turned -90 deg about Z: its End Site (0,1,0) points along +X.
    CHECK((skeleton::end_site_position(clip.skeleton(), std::span<const math::Transform<double>>(world), 1) -
           math::Vec3<double>(1, 2, 0)).norm() < 1e-12);
    const auto table = io::parse_csv_table(io::format_csv_table(io::positions_table(clip)), "t.csv");
    CHECK(table.columns[2] == "hips_x");
    CHECK(table.rows.size() == 2);
    const auto r30 = skeleton::resample(clip, 4.0);
    CHECK(r30.frames() == 3);
    static_assert(skeleton::joint_sets::kinect_v2_upper.size() * 3 == 51);
    CHECK_THROWS_AS(io::parse_bvh<double>("HIERARCHY\nROOT\n", "bad.bvh"), envmotion::parse_error);
}

TEST_CASE("single header: sensor grid, LSTM backends side by side, Kinect adapter") {
    // A ceiling slab from 1.6 m to 3 m over everything: exactly the upper layer is on.
    sensor::Scene<float> scene;
    scene.add("ceiling", math::Aabb<float>::from_min_max({-10.0f, 1.6f, -10.0f}, {10.0f, 3.0f, 10.0f}));
    sensor::DefaultGrid grid;
    grid.place(sensor::Placement<float>::from_heading_deg(math::Vec3<float>::Zero(), 0.0f));
    std::array<float, 50> cells{};
    grid.update(scene, std::span<float, 50>(cells));
    for (std::size_t i = 0; i < 50; ++i) CHECK(cells[i] == (i >= 25 ? 1.0f : 0.0f));

    // Reference and Simd backends of the same small model agree step by step.
    using Ref = nn::LstmDense<float, 7, 16, 5, nn::backend::Reference>;
    using Fast = nn::LstmDense<float, 7, 16, 5, nn::backend::Simd>;
    const auto params = nn::random_lstm_dense(7, 16, 5, 42);
    auto a = nn::make_model<Ref>(params);
    auto b = nn::make_model<Fast>(params);
    std::array<float, 7> x{};
    for (int t = 0; t < 20; ++t) {
        for (std::size_t k = 0; k < 7; ++k) x[k] = std::sin(0.3f * static_cast<float>(t) + static_cast<float>(k));
        const auto ya = a.step(std::span<const float, 7>(x));
        const auto yb = b.step(std::span<const float, 7>(x));
        for (std::size_t k = 0; k < 5; ++k) CHECK(std::abs(ya[k] - yb[k]) < 1e-5f);
    }

    // The adapter on its own rest pose gives identity rotations (away from the pelvis frame).
    input::KinectAdapter<double> adapter;
    input::UpperBodyPose<double> pose;
    skeleton::KinectBody<double> body;
    const std::array<math::Quat<double>, 17> rest_rot = [] {
        std::array<math::Quat<double>, 17> r;
        r.fill(math::Quat<double>::Identity());
        return r;
    }();
    input::kinect_body_from_pose(adapter, std::span<const math::Quat<double>, 17>(rest_rot), math::Vec3<double>(0, 1, 0), false, body);
    adapter.solve(body, pose);
    for (std::size_t j = 0; j < 17; ++j) CHECK(math::geodesic_angle(pose.rotations[j], math::Quat<double>::Identity()) < 1e-9);
}

TEST_CASE("single header: the avatar driver on the shipped model, with a ceiling") {
    const auto model = runtime::DriverModel::load(std::filesystem::path(ENVMOTION_SINGLE_HEADER_SOURCE_DIR) / "examples/models/default.emw");
    runtime::AvatarDriver d(model);
    sensor::Scene<double> scene;
    scene.add("ceiling", math::Aabb<double>::from_min_max({-2, 1.25, -2}, {2, 2.6, 2}));
    d.set_scene(std::make_shared<const runtime::SceneIndex>(scene));
    runtime::UpperBodyFrame in;
    const runtime::FullBodyPose* p = nullptr;
    for (int t = 0; t < 20; ++t) p = &d.step(in, {});
    CHECK(p->world.size() == 31);
    CHECK((p->flags & runtime::sensor_on) != 0);
    CHECK(std::isfinite(p->head_height));
}
