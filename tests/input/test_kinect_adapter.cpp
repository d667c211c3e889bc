// Kinect adapter: rest skeleton, FK convention, known-answer rotations, twist rules, confidence, camera space.
// SPDX-License-Identifier: MIT
#include <envmotion/input/camera_to_avatar.hpp>
#include <envmotion/input/kinect_adapter.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>
#include <envmotion/skeleton/kinect_upper.hpp>

#include "test_support.hpp"

#include <array>
#include <random>
#include <span>
#include <vector>

using namespace envmotion;
using Qd = math::Quat<double>;
using Vd = math::Vec3<double>;
namespace ku = skeleton::kinect_upper;
using skeleton::TrackingState;

namespace {

Qd turn_deg(double deg, const Vd& axis) { return Qd(Eigen::AngleAxisd(math::deg_to_rad(deg), axis.normalized())); }

// A random rotation by `max_deg` at most about an axis perpendicular to `dir` (a pure swing).
Qd random_swing(std::mt19937& rng, const Vd& dir, double max_deg) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Vd a(u(rng), u(rng), u(rng));
    a -= dir * dir.dot(a);
    return turn_deg(max_deg * u(rng), a);
}

Qd random_rotation(std::mt19937& rng, double max_deg) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    return turn_deg(max_deg * u(rng), Vd(u(rng), u(rng), u(rng)));
}

std::array<Qd, 17> identities() {
    std::array<Qd, 17> r;
    r.fill(Qd::Identity());
    return r;
}

// Pelvis with yaw and sideways tilt only (what the hip-line rule can represent).
Qd pelvis(double yaw_deg, double roll_deg) { return turn_deg(yaw_deg, Vd::UnitY()) * turn_deg(roll_deg, Vd::UnitZ()); }

}  // namespace

TEST_CASE("kinect_upper: index maps are inverse, depth-first and consistent with joint_sets") {
    const auto& set = skeleton::joint_sets::kinect_v2_upper;
    for (std::size_t k = 0; k < 17; ++k) {
        CHECK(ku::upper_to_skeleton[ku::skeleton_to_upper[k]] == k);
        if (k > 0) {
            const auto p = static_cast<std::size_t>(set.parents[ku::skeleton_to_upper[k]]);
            CHECK(ku::upper_to_skeleton[p] < k);  // parent first
        }
    }
    const auto s = ku::rest_skeleton<double>();
    REQUIRE(s.size() == 17);
    CHECK(s.name(0) == "SpineBase");
    CHECK(s.name(2) == "SpineShoulder");
    CHECK(s.name(9) == "HandTipLeft");
    CHECK(s.name(16) == "ThumbRight");
    for (std::size_t k = 1; k < 17; ++k) {
        const std::size_t j = ku::skeleton_to_upper[k];
        CHECK(s.name(k) == set.names[j]);
        CHECK(s.name(static_cast<std::size_t>(s.parent(k))) == set.names[static_cast<std::size_t>(set.parents[j])]);
        CHECK(s.offset(k).norm() == doctest::Approx(ku::BoneLengths<double>::defaults().length[j]));
    }
    // T-pose facing +Z, left = +X: left elbow at +X, right at -X, head above, thumbs forward.
    CHECK(s.offset(ku::upper_to_skeleton[5]).x() > 0.2);
    CHECK(s.offset(ku::upper_to_skeleton[9]).x() < -0.2);
    CHECK(s.offset(ku::upper_to_skeleton[3]).y() > 0.1);
    CHECK(s.offset(ku::upper_to_skeleton[14]).z() > 0.05);
    CHECK(s.offset(ku::upper_to_skeleton[16]).z() > 0.05);
}

TEST_CASE("kinect_upper: bone lengths from a frame; bad frames name the bone") {
    input::KinectAdapter<double> ad;
    auto rot = identities();
    skeleton::KinectBody<double> body;
    input::kinect_body_from_pose<double>(ad, rot, Vd(0, 1, 0), false, body);
    const auto L = ku::measure_bone_lengths<double>(body.positions, body.states);
    for (std::size_t j = 1; j < 17; ++j) CHECK(L.length[j] == doctest::Approx(ku::BoneLengths<double>::defaults().length[j]));
    body.states[6] = TrackingState::not_tracked;  // WristLeft
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(ku::measure_bone_lengths<double>(body.positions, body.states),
                                       "measure_bone_lengths: bone ElbowLeft -> WristLeft: expected both ends tracked or inferred, found a not-tracked joint");
    body.states[6] = TrackingState::tracked;
    body.positions[3] = body.positions[2];  // Head on Neck
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(ku::measure_bone_lengths<double>(body.positions, body.states),
                                       "measure_bone_lengths: bone Neck -> Head: expected a length > 1 mm, found 0.000000 m");
    ku::BoneLengths<double> bad = ku::BoneLengths<double>::defaults();
    bad.length[7] = 0;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(ku::rest_skeleton(bad), "bone length of 'HandLeft': expected > 0 m, found 0.000000");
}

TEST_CASE("kinect_upper: model-convention FK equals skeleton::world_positions with translations q * offset") {
    std::mt19937 rng(7);
    const auto s = ku::rest_skeleton<double>();
    for (int trial = 0; trial < 20; ++trial) {
        std::array<Qd, 17> rot;
        for (auto& q : rot) q = random_rotation(rng, 170);
        const Vd root(0.1, 0.9, -0.2);
        std::array<Vd, 17> pos;
        std::array<Qd, 17> world;
        ku::kinect_upper_positions<double>(s, rot, root, pos, world);
        std::vector<Qd> r(17);
        std::vector<Vd> t(17), p2(17);
        std::vector<Qd> w2(17);
        for (std::size_t k = 0; k < 17; ++k) {
            const std::size_t j = ku::skeleton_to_upper[k];
            r[k] = rot[j];
            t[k] = k == 0 ? root : Vd(rot[j] * s.offset(k));
        }
        skeleton::world_positions<double>(s, r, t, p2, w2);
        for (std::size_t k = 0; k < 17; ++k) {
            const std::size_t j = ku::skeleton_to_upper[k];
            CHECK((p2[k] - pos[j]).norm() < 1e-12);
            ENVMOTION_CHECK_QUAT_EQ(w2[k], world[j], 1e-12);
        }
    }
}

TEST_CASE("kinect adapter: rest pose in -> identity rotations out, full confidence") {
    input::KinectAdapter<double> ad;
    skeleton::KinectBody<double> body;
    input::kinect_body_from_pose<double>(ad, identities(), Vd(0.3, 1.0, -0.4), false, body);
    input::UpperBodyPose<double> out;
    ad.solve(body, out);
    CHECK(out.missing == 0);
    CHECK((out.root_position - Vd(0.3, 1.0, -0.4)).norm() < 1e-15);
    for (std::size_t j = 0; j < 17; ++j) {
        ENVMOTION_CHECK_QUAT_EQ(out.rotations[j], Qd::Identity(), 1e-9);
        CHECK(out.rotations[j].w() >= 0.0);
        CHECK(out.confidence[j] == 1.0);
    }
    std::array<double, 51> v{};
    input::encode_upper_body<double>(out.rotations, v);
    for (double x : v) CHECK(std::abs(x) < 1e-9);
}

TEST_CASE("kinect adapter: known rotations back from positions only (swings, pelvis yaw/roll, spine twist from shoulders)") {
    std::mt19937 rng(11);
    input::KinectAdapter<double> ad;
    for (int trial = 0; trial < 50; ++trial) {
        std::array<Qd, 17> truth;
        std::uniform_real_distribution<double> u(-1, 1);
        truth[0] = pelvis(170 * u(rng), 25 * u(rng));
        for (std::size_t j = 1; j < 17; ++j) truth[j] = random_swing(rng, ku::rest_direction<double>(j), 100);
        truth[12] = random_rotation(rng, 60);  // upper spine with twist: recovered from the shoulder line
        truth[4] = truth[8] = Qd::Identity();  // clavicles at rest keep the shoulder line = the spine's +X
        skeleton::KinectBody<double> body;
        input::kinect_body_from_pose<double>(ad, truth, Vd(0, 1, 0), false, body);
        input::UpperBodyPose<double> out;
        ad.solve(body, out);
        REQUIRE(out.missing == 0);
        for (std::size_t j = 0; j < 17; ++j) {
            INFO("trial " << trial << " joint " << skeleton::joint_sets::kinect_v2_upper.names[j]);
            ENVMOTION_CHECK_QUAT_EQ(out.rotations[j], truth[j], 1e-9);
        }
    }
}

TEST_CASE("kinect adapter: a twist about the forearm is invisible without orientations, recovered with them") {
    input::KinectAdapter<double> ad;
    auto truth = identities();
    truth[6] = turn_deg(70, Vd::UnitX());  // WristLeft bone (forearm) twisted about its own axis
    skeleton::KinectBody<double> body;
    input::kinect_body_from_pose<double>(ad, truth, Vd(0, 1, 0), false, body);
    input::UpperBodyPose<double> out;
    ad.solve(body, out);
    // Positions only: forearm direction unchanged, so its rotation is identity; the hand and
    // thumb bones, which moved with the twist, absorb it in their own rotations.
    ENVMOTION_CHECK_QUAT_EQ(out.rotations[6], Qd::Identity(), 1e-9);
    CHECK(test::quat_angle(out.rotations[14], Qd::Identity()) > math::deg_to_rad(30.0));
    input::kinect_body_from_pose<double>(ad, truth, Vd(0, 1, 0), true, body);
    ad.solve(body, out);
    for (std::size_t j = 0; j < 17; ++j) ENVMOTION_CHECK_QUAT_EQ(out.rotations[j], truth[j], 1e-9);
}

TEST_CASE("kinect adapter: known rotations with twist back when orientations are given") {
    std::mt19937 rng(5);
    input::KinectAdapter<double> ad;
    for (int trial = 0; trial < 50; ++trial) {
        std::array<Qd, 17> truth;
        std::uniform_real_distribution<double> u(-1, 1);
        truth[0] = pelvis(180 * u(rng), 20 * u(rng));
        for (std::size_t j = 1; j < 17; ++j) truth[j] = random_rotation(rng, 120);
        // Secondary children share the twist reference of their primary sibling (the Kinect
        // orientation of their start joint): clavicles like the neck, thumbs like the hands.
        truth[4] = truth[8] = truth[2];
        truth[14] = truth[7];
        truth[16] = truth[11];
        skeleton::KinectBody<double> body;
        input::kinect_body_from_pose<double>(ad, truth, Vd(0, 1, 0), true, body);
        input::UpperBodyPose<double> out;
        ad.solve(body, out);
        REQUIRE(out.missing == 0);
        for (std::size_t j = 0; j < 17; ++j) {
            INFO("trial " << trial << " joint " << skeleton::joint_sets::kinect_v2_upper.names[j]);
            ENVMOTION_CHECK_QUAT_EQ(out.rotations[j], truth[j], 1e-9);
        }
        // use_orientations = false on the same frame: the twisted rotations are not recovered.
        input::KinectAdapterConfig<double> cfg;
        cfg.use_orientations = false;
        input::KinectAdapter<double> no(ku::BoneLengths<double>::defaults(), cfg);
        no.solve(body, out);
        double worst = 0;
        for (std::size_t j = 1; j < 17; ++j) worst = std::max(worst, test::quat_angle(out.rotations[j], truth[j]));
        CHECK(worst > math::deg_to_rad(5.0));
    }
}

TEST_CASE("kinect adapter: confidence from tracking state, missing bones held or rest") {
    input::KinectAdapter<double> ad;
    auto truth = identities();
    truth[5] = turn_deg(40, Vd::UnitZ());  // ElbowLeft bone (upper arm) raised
    skeleton::KinectBody<double> body;
    input::kinect_body_from_pose<double>(ad, truth, Vd(0, 1, 0), false, body);
    input::UpperBodyPose<double> out;
    ad.solve(body, out);
    ENVMOTION_CHECK_QUAT_EQ(out.rotations[5], truth[5], 1e-9);

    body.states[5] = TrackingState::inferred;  // ElbowLeft inferred: its bone and the forearm get 0.5
    ad.solve(body, out);
    CHECK(out.confidence[5] == 0.5);
    CHECK(out.confidence[6] == 0.5);
    CHECK(out.confidence[4] == 1.0);
    CHECK(out.missing == 0);

    body.states[5] = TrackingState::not_tracked;  // now missing: held at the last value, confidence 0
    input::kinect_body_from_pose<double>(ad, identities(), Vd(0, 1, 0), false, body);
    body.states[5] = TrackingState::not_tracked;
    ad.solve(body, out);
    CHECK(out.confidence[5] == 0.0);
    CHECK(out.confidence[6] == 0.0);
    CHECK(out.missing == ((1u << 5) | (1u << 6)));
    ENVMOTION_CHECK_QUAT_EQ(out.rotations[5], truth[5], 1e-9);  // held
    ad.reset();
    ad.solve(body, out);
    ENVMOTION_CHECK_QUAT_EQ(out.rotations[5], Qd::Identity(), 1e-12);  // nothing held after reset

    input::KinectAdapterConfig<double> cfg;
    cfg.min_state = TrackingState::tracked;  // inferred joints count as missing
    cfg.confidence_inferred = 0.25;
    input::KinectAdapter<double> strict(ku::BoneLengths<double>::defaults(), cfg);
    input::kinect_body_from_pose<double>(ad, truth, Vd(0, 1, 0), false, body);
    body.states[12] = TrackingState::inferred;  // HipLeft: the pelvis falls back to the shoulder line
    strict.solve(body, out);
    CHECK(out.missing == 0);
    CHECK(out.confidence[0] == 1.0);
    ENVMOTION_CHECK_QUAT_EQ(out.rotations[0], Qd::Identity(), 1e-9);
    body.states[4] = TrackingState::inferred;  // and ShoulderLeft: no line left, pelvis held
    strict.solve(body, out);
    CHECK((out.missing & 1u) == 1u);
    CHECK(out.confidence[0] == 0.0);
}

TEST_CASE("camera to avatar: axes, handedness, tilt and floor plane") {
    const auto c = input::CameraToAvatar<double>::facing_sensor(Vd(0, 0.8, 2.5));
    // Person's left shoulder is at camera -X; in avatar space left is +X. Facing -Z -> +Z.
    CHECK((c.point(Vd(-0.2, 0.1, 2.5)) - Vd(0.2, 0.9, 0.0)).norm() < 1e-12);
    CHECK((c.direction(Vd(0, 0, -1)) - Vd(0, 0, 1)).norm() < 1e-12);
    CHECK(c.rotation.toRotationMatrix().determinant() == doctest::Approx(1.0));
    // Tilted down 15 degrees: the optical axis points down towards the person.
    const double p = math::deg_to_rad(15.0);
    const auto t = input::CameraToAvatar<double>::from_sensor_pose(p, Vd(0, 1.2, 2.0));
    const Vd axis = t.direction(Vd(0, 0, 1));
    CHECK(axis.y() == doctest::Approx(-std::sin(p)));
    CHECK(axis.z() == doctest::Approx(-std::cos(p)));
    // The same sensor through the SDK's floor clip plane (normal = world up seen from the camera).
    const auto f = input::CameraToAvatar<double>::from_floor_clip_plane(0, std::cos(p), -std::sin(p), 1.2, 2.0);
    ENVMOTION_CHECK_QUAT_EQ(f.rotation, t.rotation, 1e-12);
    CHECK((f.translation - t.translation).norm() < 1e-12);
    // A camera point on the floor lands at avatar y = 0.
    const Vd floor_cam = Vd(0, std::cos(p), -std::sin(p)) * -1.2 + Vd(0.3, 0, 0).cross(Vd(0, std::cos(p), -std::sin(p)));
    CHECK(f.point(floor_cam).y() == doctest::Approx(0.0).epsilon(1e-12));
}

TEST_CASE("kinect adapter: camera-space frame of a known pose solves like the avatar-space frame") {
    std::mt19937 rng(3);
    input::KinectAdapter<double> ad;
    auto truth = identities();
    truth[0] = pelvis(20, 5);
    for (std::size_t j : {5u, 6u, 9u, 10u}) truth[j] = random_swing(rng, ku::rest_direction<double>(j), 80);
    skeleton::KinectBody<double> avatar;
    input::kinect_body_from_pose<double>(ad, truth, Vd(0, 1, 0), true, avatar);
    const auto cam = input::CameraToAvatar<double>::from_sensor_pose(0.2, Vd(0.1, 0.9, 2.6));
    // Camera-space body = inverse transform of the avatar-space one.
    skeleton::KinectBody<double> camera_body = avatar;
    const Qd inv = cam.rotation.conjugate();
    for (std::size_t k = 0; k < 25; ++k) {
        camera_body.positions[k] = inv * (avatar.positions[k] - cam.translation);
        if (avatar.orientations[k].coeffs().squaredNorm() > 0) camera_body.orientations[k] = inv * avatar.orientations[k];
    }
    CHECK(camera_body.positions[4].x() < camera_body.positions[8].x());  // left shoulder at camera -X
    skeleton::KinectBody<double> scratch;
    input::UpperBodyPose<double> a, b;
    ad.solve(avatar, a);
    ad.solve_camera(cam, camera_body, scratch, b);
    for (std::size_t j = 0; j < 17; ++j) ENVMOTION_CHECK_QUAT_EQ(a.rotations[j], b.rotations[j], 1e-9);
    CHECK((b.root_position - Vd(0, 1, 0)).norm() < 1e-12);
}

TEST_CASE("kinect adapter: float instantiation and the 51 network values round-trip") {
    input::KinectAdapter<float> ad;
    std::array<math::Quat<float>, 17> truth;
    truth.fill(math::Quat<float>::Identity());
    truth[5] = math::Quat<float>(Eigen::AngleAxisf(0.7f, math::Vec3<float>::UnitZ()));
    truth[9] = math::Quat<float>(Eigen::AngleAxisf(-0.4f, math::Vec3<float>::UnitY()));
    skeleton::KinectBody<float> body;
    input::kinect_body_from_pose<float>(ad, truth, math::Vec3<float>(0, 1, 0), false, body);
    input::UpperBodyPose<float> out;
    ad.solve(body, out);
    static_assert(input::upper_body_value_count() == 51);
    static_assert(input::upper_body_value_count(math::RotationEncoding::rot6d) == 102);
    std::array<float, 51> v{};
    input::encode_upper_body<float>(out.rotations, v);
    // expmap of joint 5 (ElbowLeft, values 15..17) = 0.7 about +Z
    CHECK(v[15] == doctest::Approx(0.0).epsilon(1e-5));
    CHECK(v[17] == doctest::Approx(0.7).epsilon(1e-5));
    CHECK(v[9 * 3 + 1] == doctest::Approx(-0.4).epsilon(1e-5));
    for (std::size_t j = 0; j < 17; ++j) {
        const auto q = math::decode_rotation<float>(std::span<const float>(v).subspan(j * 3, 3), math::RotationEncoding::expmap);
        ENVMOTION_CHECK_QUAT_EQ(q, truth[j], 1e-4f);
    }
    std::array<double, 102> r6{};
    input::UpperBodyPose<double> outd;
    input::KinectAdapter<double> add;
    skeleton::KinectBody<double> bd;
    input::kinect_body_from_pose<double>(add, identities(), Vd(0, 1, 0), false, bd);
    add.solve(bd, outd);
    input::encode_upper_body<double>(outd.rotations, r6, math::RotationEncoding::rot6d);
    CHECK(r6[0] == doctest::Approx(1.0));
    CHECK(r6[4] == doctest::Approx(1.0));
}

TEST_CASE("kinect adapter: span entry point (avatar-space positions, no orientations) equals the struct one") {
    std::mt19937 rng(21);
    input::KinectAdapter<float> a, b;
    std::array<math::Quat<float>, 17> truth;
    for (std::size_t j = 0; j < 17; ++j)
        truth[j] = random_swing(rng, ku::rest_direction<double>(j), 60).cast<float>();
    truth[0] = pelvis(30, 0).cast<float>();
    skeleton::KinectBody<float> body;
    input::kinect_body_from_pose<float>(a, truth, math::Vec3<float>(0, 1, 0), false, body);
    body.states[10] = TrackingState::not_tracked;  // WristRight dropped
    std::array<math::Vec3<float>, 25> positions = body.positions;
    std::array<TrackingState, 25> states = body.states;
    std::array<math::Quat<float>, 17> rot;
    std::array<float, 17> conf;
    const std::uint32_t missing = a.solve(positions, states, {}, rot, conf);
    input::UpperBodyPose<float> out;
    b.solve(positions, states, {}, out);
    CHECK(missing == out.missing);
    CHECK(missing == ((1u << 10) | (1u << 11) | (1u << 16)));  // forearm, hand and thumb bones
    for (std::size_t j = 0; j < 17; ++j) {
        CHECK(rot[j].coeffs() == out.rotations[j].coeffs());
        CHECK(conf[j] == out.confidence[j]);
    }
    CHECK(out.root_position == body.positions[0]);
}
