// runtime::FootLock: a planted foot stays put while the pelvis moves, the knee keeps its side,
// blends follow their smoothstep weights, over-stretch releases; and through the driver.
// SPDX-License-Identifier: MIT
#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/runtime/crowd.hpp>
#include <envmotion/runtime/foot_lock.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>
#include <envmotion/skeleton/skeleton_builder.hpp>

#include "driver_pairs.hpp"
#include "test_biped.hpp"
#include "test_support.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

namespace em = envmotion;
namespace rt = envmotion::runtime;
using em::math::Quat;
using em::math::Vec3;

namespace {

/// The small biped of tests/support/test_biped.hpp.
em::skeleton::Skeleton<float> fl_biped() { return em::test::small_biped(); }

Quat<float> fl_about_x(float a) { return Quat<float>(Eigen::AngleAxis<float>(a, Vec3<float>::UnitX())); }

/// A pose of the fl_biped: knees bent forward by `knee` radians (thighs forward by knee / 2, ankles
/// back by knee / 2 so the feet stay flat), hips at (x, height, z).
struct FlBipedPose {
    const em::skeleton::Skeleton<float>& s;
    std::vector<Quat<float>> rot;
    std::vector<Vec3<float>> trans;
    std::vector<em::math::Transform<float>> world;
    explicit FlBipedPose(const em::skeleton::Skeleton<float>& sk) : s(sk), rot(sk.size(), Quat<float>::Identity()), trans(sk.size()), world(sk.size()) {
        for (std::size_t j = 0; j < s.size(); ++j) trans[j] = s.offset(j);
    }
    void set(const Vec3<float>& hips, float knee) {
        for (auto& q : rot) q = Quat<float>::Identity();
        for (const char* side : {"Left", "Right"}) {
            rot[*s.find(std::string(side) + "UpLeg")] = fl_about_x(-0.5f * knee);  // thigh forward (+Z)
            rot[*s.find(std::string(side) + "Leg")] = fl_about_x(knee);            // shin back
            rot[*s.find(std::string(side) + "Foot")] = fl_about_x(-0.5f * knee);
        }
        trans[0] = hips;
        update();
    }
    /// Forward kinematics again (after editing rot / trans by hand).
    void update() { em::skeleton::forward_kinematics(s, std::span<const Quat<float>>(rot), std::span<const Vec3<float>>(trans), std::span(world)); }
    /// One foot-lock frame on this pose (floor at 0, 30 fps); model: the model's contact values (none: the kinematic estimate).
    rt::FootLockFrame lock_frame(rt::FootLock& lock, const rt::FootLockOptions& o, std::span<const float> model = {}) {
        return lock.apply(s, std::span(rot), std::span<const Vec3<float>>(trans), std::span(world), 0.0f, model, 30.0f, o);
    }
    Vec3<float> pos(const char* j) const { return world[*s.find(j)].translation; }
    /// The network moves its left hip joint by `d` from its rest offset (and so the left leg with it).
    void shift_left_hip(const Vec3<float>& d) {
        const std::size_t up = *s.find("LeftUpLeg");
        trans[up] = s.offset(up) + d;
        update();
    }
};

/// Hip height of FlBipedPose::set's pose with knee bend `knee` whose ankles are 8 cm above the floor
/// (thigh and shin 0.42 m, each turned by knee / 2 from the vertical).
float fl_hip_height(float knee) { return 0.08f + 0.84f * std::cos(0.5f * knee); }

/// Options of the release tests: only the over-stretch test releases (no root-distance limit),
/// and the kinematic estimate finds the low foot planted at any speed.
rt::FootLockOptions stretch_release_options(bool heel_off) {
    rt::FootLockOptions o;
    o.max_root_distance = 10.0f;
    o.speed_on = o.speed_off = 100.0f;
    o.heel_off = heel_off;
    return o;
}

float fl_knee_side(const Vec3<float>& hip, const Vec3<float>& knee, const Vec3<float>& ankle, const Vec3<float>& ref) {
    const Vec3<float> u = (ankle - hip).normalized();
    const Vec3<float> v = (knee - hip) - u * (knee - hip).dot(u);
    return v.dot(ref);
}

}  // namespace

TEST_CASE("LegChain finds both legs of the biped and of the shipped model's skeleton") {
    const auto s = fl_biped();
    const auto l = rt::LegChain::find(s, "LeftFoot", "LeftToeBase");
    REQUIRE(l.valid());
    CHECK(s.name(l.upper) == "LeftUpLeg");
    CHECK(s.name(l.lower) == "LeftLeg");
    CHECK(s.name(l.toe) == "LeftToeBase");
    CHECK(l.subtree_end == l.upper + 4);
    CHECK(l.length == doctest::Approx(0.84f));
    CHECK_FALSE(rt::LegChain::find(s, "NoFoot", "").valid());
    const auto m = rt::DriverModel::load(std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / "fast.emw");
    CHECK(rt::FootLock(*m->skeleton).valid());
}

TEST_CASE("a planted foot stays put (< 1 mm) while the pelvis moves; the knee keeps its side; blend weights are smoothstep(k / n)") {
    const auto s = fl_biped();
    FlBipedPose p(s);
    rt::FootLock lock(s);
    rt::FootLockOptions o;
    o.blend_in_frames = 3;  // the known answers below are for 3 (default 2); out 5 (the default)
    // The network's pose slides with the root at 0.3 m/s (1 cm per frame): the predicted feet
    // skate. Knees bent 0.6 rad; the ankle 0.08 m and the toe 0.02 m above the floor (contact).
    const float knee = 0.6f;
    const float h = fl_hip_height(knee) + 0.05f;
    std::vector<float> wl;
    Vec3<float> first_lock = Vec3<float>::Zero(), first_toe = Vec3<float>::Zero();
    Vec3<float> prev_ankle = Vec3<float>::Zero(), prev_pred = Vec3<float>::Zero();
    int heel_frames = 0;
    for (int t = 0; t < 25; ++t) {
        p.set(Vec3<float>(0, h, 0.01f * static_cast<float>(t)), knee);
        const Vec3<float> pred_ankle = p.pos("LeftFoot"), pred_knee = p.pos("LeftLeg"), pred_hip = p.pos("LeftUpLeg");
        const auto r = p.lock_frame(lock, o);
        wl.push_back(r.weight[0]);
        const Vec3<float> ankle = p.pos("LeftFoot");
        if (t == 0) {
            first_lock = pred_ankle;  // where it landed
            first_toe = p.pos("LeftToeBase");
            CHECK(r.contact[0] == 1.0f);
            CHECK((ankle - pred_ankle).norm() < 1e-6f);
        }
        // Fully locked from the 3rd frame: the toe joint stays; so does the ankle until the hip has
        // moved 0.14 m and heel-off raises it about the toe (next tests).
        if (t >= 2) CHECK((p.pos("LeftToeBase") - first_toe).norm() < 1e-3f);
        if (t >= 2 && lock.heel_off_angle(0) == 0.0f) CHECK((ankle - first_lock).norm() < 1e-3f);
        heel_frames += lock.heel_off_angle(0) > 0.0f ? 1 : 0;
        if (t >= 1) {
            // Continuity: the output never moves faster than the prediction did.
            CHECK((ankle - prev_ankle).norm() <= (pred_ankle - prev_pred).norm() + 1e-5f);
        }
        // The knee stays bent forward (+Z), the side the network put it.
        CHECK(fl_knee_side(pred_hip, p.pos("LeftLeg"), ankle, (pred_knee - pred_hip)) > 0.0f);
        CHECK(fl_knee_side(pred_hip, p.pos("LeftLeg"), ankle, Vec3<float>::UnitZ()) > 0.0f);
        // The toe stays too (the foot re-oriented to its landing orientation).
        if (t >= 2) {
            CHECK((p.pos("LeftToeBase") - (first_lock + Vec3<float>(0, -0.06f, 0.12f))).norm() < 1.5e-3f);
        }
        // Bone lengths are kept.
        CHECK((p.pos("LeftLeg") - p.pos("LeftUpLeg")).norm() == doctest::Approx(0.42f).epsilon(1e-4));
        CHECK((ankle - p.pos("LeftLeg")).norm() == doctest::Approx(0.42f).epsilon(1e-4));
        prev_ankle = ankle;
        prev_pred = pred_ankle;
    }
    CHECK(wl[0] == doctest::Approx(7.0 / 27.0));   // smoothstep(1/3)
    CHECK(wl[1] == doctest::Approx(20.0 / 27.0));  // smoothstep(2/3)
    CHECK(wl[2] == doctest::Approx(1.0));
    CHECK(heel_frames == 10);  // the hip passes 0.141 m from the landed ankle after frame 14 (1 cm per frame)
    CHECK(lock.locked(0));
    // Lift the prediction (swing: knees bent to 1.2 rad, the toe 10.9 cm above where it stood): the
    // lock blends out over 5 frames, smoothstep(1 - k / 5).
    const Vec3<float> locked_at = lock.lock_position(0);
    for (int k = 1; k <= 6; ++k) {
        p.set(Vec3<float>(0, h, 0.24f + 0.01f * static_cast<float>(k)), 1.2f);
        const Vec3<float> pred = p.pos("LeftFoot");
        const auto r = p.lock_frame(lock, o);
        const double x = std::max(0.0, 1.0 - k / 5.0);
        const double w = x * x * (3 - 2 * x);
        CHECK(r.weight[0] == doctest::Approx(w).epsilon(1e-5));
        CHECK(r.contact[0] == 0.0f);
        // The ankle is on the segment between the prediction and the lock, at weight w (reached exactly here).
        CHECK((p.pos("LeftFoot") - (pred + (locked_at - pred) * static_cast<float>(w))).norm() < 1e-3f);
    }
    CHECK_FALSE(lock.locked(0));
}

TEST_CASE("blend_rotations: while a lock blends in and out the leg's local rotations are slerp(network's, the locked leg's, w)") {
    // Known answer against a second lock on the same poses that is fully locked throughout (no
    // blend-in, its contact kept on): its leg is the lock's own solution. Model contact values
    // drive both; heel-off and the release tests are off so both hold the same landing spot.
    const auto s = fl_biped();
    FlBipedPose p(s);
    rt::FootLock a(s), full(s), plain(s);
    rt::FootLockOptions o = stretch_release_options(false);
    o.blend_rotations = true;
    o.blend_in_frames = 3;
    o.blend_out_frames = 4;
    o.support_fallback = false;
    o.swing_clearance = 0.0f;  // it would lift the released foot above the planted right one
    rt::FootLockOptions of = o;
    of.blend_in_frames = 0;
    rt::FootLockOptions op = o;
    op.blend_rotations = false;
    const float knee = 0.6f, h = fl_hip_height(knee) + 0.05f;
    const std::array<std::size_t, 4> leg{*s.find("LeftUpLeg"), *s.find("LeftLeg"), *s.find("LeftFoot"), *s.find("LeftToeBase")};
    const std::array<float, 2> both{1.0f, 1.0f}, right_only{0.0f, 1.0f};
    int blended = 0;
    double worst = 0.0, worst_plain = 0.0;
    for (int t = 0; t < 16; ++t) {
        const Vec3<float> hips(0, h, 0.01f * static_cast<float>(t));
        p.set(hips, knee);
        const std::vector<Quat<float>> net = p.rot;
        p.lock_frame(full, of, both);
        const std::vector<Quat<float>> locked = p.rot;
        p.set(hips, knee);
        p.lock_frame(plain, op, t < 10 ? std::span<const float>(both) : std::span<const float>(right_only));
        const std::vector<Quat<float>> by_target = p.rot;
        p.set(hips, knee);
        const auto r = p.lock_frame(a, o, t < 10 ? std::span<const float>(both) : std::span<const float>(right_only));
        const float w = r.weight[0];
        // smoothstep(k / 3) in, smoothstep(1 - k / 4) out
        if (t == 0) CHECK(w == doctest::Approx(7.0 / 27.0));
        if (t == 11) CHECK(w == doctest::Approx(0.5).epsilon(1e-5));
        if (t >= 2 && t < 10) CHECK(w == 1.0f);
        if (w > 0.0f && w < 1.0f) ++blended;
        for (std::size_t k = 0; k < 4; ++k) {
            const auto j = leg[k];
            const Quat<float> expect = net[j].slerp(w, locked[j]).normalized();
            worst = std::max(worst, static_cast<double>(expect.angularDistance(p.rot[j])));
            if (w > 0.0f && w < 1.0f) worst_plain = std::max(worst_plain, static_cast<double>(expect.angularDistance(by_target[j])));
        }
        if (t == 15) CHECK(w == 0.0f);
    }
    CHECK(blended == 5);  // frames 0, 1 in; 10, 11, 12 out (frame 13's weight is 0)
    CHECK(worst < 2e-4);
    MESSAGE("largest angle from the slerp: " << worst << " rad with blend_rotations, " << worst_plain << " rad blending the ankle target");
    CHECK(worst_plain > 1e-2);  // the target blend is another leg: the test tells them apart
}

TEST_CASE("an unreachable lock is released (over-stretch); the foot steps on an arc and plants again where it came down") {
    // step_land (default): the step's last two frames (u = 0.8, 1 with step_lift_share 0.2 and 5
    // frames) come down over the network's foot of the first of them, fixed in the world, and the
    // foot is locked there at once; off: it follows the network's foot and plants where that is.
    const auto s = fl_biped();
    for (const bool land : {true, false}) {
        INFO("step_land " << land);
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o = stretch_release_options(false);  // the flat foot's release (heel-off: the next test)
        o.step_frames = 5;                                       // the step's frames below
        o.step_land = land;
        const float knee = 0.3f;
        const float h = fl_hip_height(knee) + 0.05f;
        std::vector<int> releases;
        float max_lift = 0.0f;
        Vec3<float> descent_start = Vec3<float>::Zero(), descent_pred = Vec3<float>::Zero();
        for (int t = 0; t < 60; ++t) {
            p.set(Vec3<float>(0, h, 0.02f * static_cast<float>(t)), knee);  // 0.6 m/s away from the lock
            const Vec3<float> hip = p.pos("LeftUpLeg");
            const Vec3<float> pred = p.pos("LeftFoot");
            const Vec3<float> held = lock.lock_position(0);
            const auto r = p.lock_frame(lock, o);
            if (r.released & 1u) {
                releases.push_back(t);
                // Released in the first frame where the hip is farther than the leg's length from the lock.
                CHECK((hip - held).norm() > 0.84f);
                p.set(Vec3<float>(0, h, 0.02f * static_cast<float>(t - 1)), knee);
                CHECK((p.pos("LeftUpLeg") - held).norm() <= 0.84f);
                p.set(Vec3<float>(0, h, 0.02f * static_cast<float>(t)), knee);
            }
            if (releases.empty() || t <= releases.back()) continue;
            const int k = t - releases.back() + 1;  // the step's k-th frame (k = 1: the release frame)
            const Vec3<float> ankle = p.pos("LeftFoot");
            if (k < 6) {
                CHECK_FALSE(lock.locked(0));                          // stepping
                max_lift = std::max(max_lift, ankle.y() - pred.y());  // on an arc above the prediction
            }
            if (k == 4) {
                descent_start = ankle;
                descent_pred = pred;
            }
            if (k == 5) {  // the last frame: still over the descent's start with step_land, else over the glide
                const float dx = std::hypot(ankle.x() - descent_start.x(), ankle.z() - descent_start.z());
                if (land) CHECK(dx < 1e-4f);
                else CHECK(dx == doctest::Approx(0.02f).epsilon(0.05));  // the network's foot moved on with the hips
            }
            if (k == 6) {
                CHECK(lock.locked(0));
                CHECK(r.weight[0] == (land ? 1.0f : doctest::Approx(0.5f)));  // at once / blending in over 2 frames
                const Vec3<float> at = land ? descent_pred : pred;
                CHECK(std::hypot(lock.lock_position(0).x() - at.x(), lock.lock_position(0).z() - at.z()) < 1e-5f);
                CHECK(lock.lock_position(0).y() == doctest::Approx(pred.y()).epsilon(1e-5));
            }
        }
        REQUIRE(releases.size() >= 2);
        // The hip outruns the lock after sqrt(0.84^2 - (0.84 cos 0.15)^2) / 0.02 = 6.3 frames: first release at frame 7.
        CHECK(releases[0] == 7);
        CHECK(max_lift > 0.5f * o.step_height);
        MESSAGE("released at frames " << releases[0] << ", " << releases[1] << "; step lift " << max_lift << " m");
    }
}

TEST_CASE("a forced release's step lifts before it travels and lands vertically (step_lift_share); 0 gives the earlier step") {
    // The release setup of the test above; the step's frames after the release, for step_lift_share
    // 0.2 (default 0.15) and 0 (travel and lift by the lock weight). Known answers, a step of 5
    // frames (default 6), u = 0.2 k in the step's k-th frame (k = 1: the release frame): travel towards the
    // prediction 1 - smoothstep((u - 0.2) / 0.6) = 1, 0.741, 0.259, 0 and lift 4 u (1 - u) h.
    const auto s = fl_biped();
    const float knee = 0.3f;
    const float h = fl_hip_height(knee) + 0.05f;
    std::array<float, 2> first_move{}, gap{};
    for (int variant = 0; variant < 2; ++variant) {
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o = stretch_release_options(false);
        o.step_lift_share = variant == 0 ? 0.2f : 0.0f;
        o.step_frames = 5;
        int release = -1;
        Vec3<float> held = Vec3<float>::Zero(), before = Vec3<float>::Zero();
        for (int t = 0; t < 14; ++t) {
            p.set(Vec3<float>(0, h, 0.02f * static_cast<float>(t)), knee);
            const Vec3<float> pred = p.pos("LeftFoot");
            if (release < 0) held = lock.lock_position(0);
            const auto r = p.lock_frame(lock, o);
            const Vec3<float> ankle = p.pos("LeftFoot");
            if (r.released & 1u) release = t;
            if (release < 0) {
                before = ankle;
                continue;
            }
            const int k = t - release + 1;
            const float u = 0.2f * static_cast<float>(k);
            if (k == 1) {
                first_move[static_cast<std::size_t>(variant)] = std::hypot(ankle.x() - before.x(), ankle.z() - before.z());
                gap[static_cast<std::size_t>(variant)] = std::hypot(held.x() - pred.x(), held.z() - pred.z());
            }
            if (variant == 0 && k == 4) {  // travel 0: above the prediction by the arc, exactly (reachable)
                CHECK(std::hypot(ankle.x() - pred.x(), ankle.z() - pred.z()) < 1e-3f);
                CHECK(ankle.y() - pred.y() == doctest::Approx(4.0f * u * (1.0f - u) * o.step_height).epsilon(1e-2));
            }
            if (variant == 0 && k == 2) {  // travel 0.741 of the way from the prediction to the lock, horizontally
                const Vec3<float> want = pred + (held - pred) * (1.0f - 0.2592593f);
                CHECK(std::hypot(ankle.x() - want.x(), ankle.z() - want.z()) < 2e-3f);
            }
            if (k == 5) break;
        }
        REQUIRE(release == 7);
    }
    // In the release frame the lifted step leaves vertically; the earlier one already travels
    // 1 - smoothstep(0.8) = 10.4 % of the lock-to-prediction gap along the ground.
    MESSAGE("first step frame moves the ankle " << first_move[0] << " m (lift share 0.2) vs " << first_move[1] << " m (0) of a "
                                                << gap[1] << " m gap");
    CHECK(gap[0] == doctest::Approx(gap[1]));
    CHECK(first_move[0] < 1e-3f);
    CHECK(first_move[1] == doctest::Approx(0.104f * gap[1]).epsilon(0.1));
}

TEST_CASE("heel-off: an over-stretched locked foot pivots about its locked toe (toe within 1 mm, hip at 0.97 x leg length) before any release") {
    const auto s = fl_biped();
    const float knee = 0.6f, L = 0.84f;
    const float h = fl_hip_height(knee) + 0.05f;  // hip-ankle 0.8025 m: the flat foot reaches 0.97 L at 0.141 m
    // The same hip path with heel-off on and off: 2 cm per frame away from the landed foot.
    int release_flat = -1, release_heel = -1, first_heel = -1;
    float last_angle = 0.0f, max_rise = 0.0f;
    for (bool heel : {false, true}) {
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o = stretch_release_options(heel);
        Vec3<float> landed_toe = Vec3<float>::Zero(), landed_ankle = Vec3<float>::Zero();
        for (int t = 0; t < 40; ++t) {
            p.set(Vec3<float>(0, h, 0.02f * static_cast<float>(t)), knee);
            const auto r = p.lock_frame(lock, o);
            if (t == 0) {
                landed_toe = p.pos("LeftToeBase");
                landed_ankle = p.pos("LeftFoot");
            }
            if (t < o.blend_in_frames) continue;  // blending in
            if (r.released & 1u) {
                (heel ? release_heel : release_flat) = t;
                break;
            }
            if (!heel) {
                CHECK(r.heel_off == 0u);
                continue;
            }
            CHECK((p.pos("LeftToeBase") - landed_toe).norm() < 1e-3f);  // the ball of the foot stays where it landed
            const float angle = lock.heel_off_angle(0);
            CHECK(angle >= last_angle - 1e-6f);  // the heel rises as the hip moves away
            last_angle = angle;
            if (angle > 0.0f) {
                if (first_heel < 0) first_heel = t;
                CHECK((r.heel_off & 1u) != 0u);
                CHECK(p.pos("LeftFoot").y() > landed_ankle.y());
                max_rise = std::max(max_rise, p.pos("LeftFoot").y() - landed_ankle.y());
                if (angle < o.heel_off_max_angle)  // the smallest pivot that brings the hip to 0.97 L (bisection to 2.4e-4 rad)
                    CHECK((p.pos("LeftUpLeg") - p.pos("LeftFoot")).norm() == doctest::Approx(0.97f * L).epsilon(2e-4));
            } else {
                CHECK((p.pos("LeftFoot") - landed_ankle).norm() < 1e-3f);  // flat as landed while within reach
            }
        }
    }
    // Flat: released when the hip is farther than L from the ankle, sqrt(0.84^2 - 0.8025^2) = 0.248 m: frame 13.
    CHECK(release_flat == 13);
    // Heel-off starts past 0.97 L, at sqrt(0.8148^2 - 0.8025^2) = 0.141 m: frame 8; the release comes only when
    // the largest pivot (1 rad about the toe) no longer reaches.
    CHECK(first_heel == 8);
    CHECK(release_heel > release_flat);
    CHECK(max_rise > 0.05f);
    MESSAGE("flat foot released at frame " << release_flat << "; heel off from frame " << first_heel << ", released at " << release_heel
                                           << ", heel up to " << max_rise << " m");
}

TEST_CASE("heel-off follow: the heel rises until the leg is as extended as the network's, up to heel_off_follow x leg length") {
    // The hip moves 2 cm per frame away from the landed foot. A nearly straight network leg (knee
    // 0.1 rad: hip-ankle L cos 0.05 = 0.99875 L): with heel_off_follow 0.999 heel-off holds the
    // hip at that distance (the knee as straight as the network's, the heel less raised); without,
    // at 0.97 L. A bent network leg (knee 0.6: 0.955 L, less than heel_off_stretch) gives the same
    // legs either way.
    const auto s = fl_biped();
    const float L = 0.84f;
    for (const float knee : {0.1f, 0.6f}) {
        CAPTURE(knee);
        std::vector<Vec3<float>> ankles[2];
        for (int k = 0; k < 2; ++k) {
            const float follow = k == 0 ? 0.0f : 0.999f;
            CAPTURE(follow);
            FlBipedPose p(s);
            rt::FootLock lock(s);
            rt::FootLockOptions o = stretch_release_options(true);
            o.heel_off_follow = follow;
            const float h = fl_hip_height(knee);
            const float expected = knee < 0.3f && follow > 0.0f ? L * std::cos(0.5f * knee) : 0.97f * L;
            Vec3<float> landed_toe = Vec3<float>::Zero();
            int heel_frames = 0;
            for (int t = 0; t < 12; ++t) {
                CAPTURE(t);
                p.set(Vec3<float>(0, h, 0.02f * static_cast<float>(t)), knee);
                const auto r = p.lock_frame(lock, o);
                REQUIRE((r.released & 1u) == 0u);
                if (t == 0) landed_toe = p.pos("LeftToeBase");
                ankles[k].push_back(p.pos("LeftFoot"));
                if (t < o.blend_in_frames) continue;
                CHECK((p.pos("LeftToeBase") - landed_toe).norm() < 1e-3f);
                const float angle = lock.heel_off_angle(0);
                if (angle > 0.0f && angle < o.heel_off_max_angle) {
                    ++heel_frames;
                    CHECK((p.pos("LeftUpLeg") - p.pos("LeftFoot")).norm() == doctest::Approx(expected).epsilon(2e-4));
                }
            }
            // From the end of the blend-in (frame 2) for the straight network leg; for the bent one once the hip
            // is sqrt(0.8148^2 - 0.8025^2) = 0.141 m past the landed ankle (frame 8).
            CHECK(heel_frames == (knee < 0.3f ? 10 : 4));
        }
        if (knee > 0.3f) {
            for (std::size_t t = 0; t < ankles[0].size(); ++t) CHECK((ankles[0][t] - ankles[1][t]).norm() == 0.0f);
        } else {
            CHECK(ankles[1].back().y() < ankles[0].back().y() - 0.01f);  // the longer leg: the heel less raised
        }
    }
}

TEST_CASE("toe-off: a contact release farther than release_step_distance from the network's foot leaves on the arc, up first") {
    // The left foot in contact for frames 0-4 (model value 1, then 0), the pelvis 2 cm further
    // forward every frame: when the contact ends the network's ankle is 10 cm ahead of the lock.
    // Known answers, blend_out_frames 3 (u = k / 3 in the k-th frame after the contact ends),
    // step_lift_share 0.2: the ankle is 1 - smoothstep((u - 0.2) / 0.6) = 0.874, 0.126 of the way
    // from the prediction to the lock horizontally and at least 4 u (1 - u) x step_height over the
    // lock's height; then it is the network's. Beyond the gap, or off, the plain blend: smoothstep(1
    // - u) = 0.741 of the way, at the prediction's height.
    const auto s = fl_biped();
    const float knee = 0.3f, h = fl_hip_height(knee);
    for (const float distance : {0.03f, 0.2f, 0.0f}) {
        CAPTURE(distance);
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o = stretch_release_options(false);
        o.support_fallback = false;
        o.blend_out_frames = 3;
        o.step_lift_share = 0.2f;
        o.release_step_distance = distance;
        const bool arc = distance > 0.0f && distance < 0.1f;
        Vec3<float> held = Vec3<float>::Zero();
        for (int t = 0; t < 8; ++t) {
            p.set(Vec3<float>(0, h, 0.02f * static_cast<float>(t)), knee);
            const Vec3<float> pred = p.pos("LeftFoot");
            const float c[2] = {t < 5 ? 1.0f : 0.0f, 0.0f};
            if (t < 5) held = lock.lock_position(0);
            p.lock_frame(lock, o, std::span<const float>(c, 2));
            const Vec3<float> ankle = p.pos("LeftFoot");
            const int k = t - 4;
            if (k < 1) continue;
            CAPTURE(k);
            const float toward_lock = k == 3 ? 0.0f : arc ? (k == 1 ? 0.8737997f : 0.1262003f)
                                                          : (k == 1 ? 0.7407407f : 0.2592593f);
            const Vec3<float> want = pred + (held - pred) * toward_lock;
            CHECK(std::hypot(ankle.x() - want.x(), ankle.z() - want.z()) < 2e-3f);
            const float lift = arc && k < 3 ? 4.0f * (1.0f / 3.0f) * (2.0f / 3.0f) * o.step_height : 0.0f;
            CHECK(std::abs(ankle.y() - pred.y() - lift) < 1e-3f);
            if (k == 1) CHECK(std::hypot(held.x() - pred.x(), held.z() - pred.z()) == doctest::Approx(0.10f).epsilon(0.02));
        }
        CHECK_FALSE(lock.locked(0));
    }
}

TEST_CASE("model contact values: hysteresis between contact_off and contact_on") {
    const auto s = fl_biped();
    FlBipedPose p(s);
    rt::FootLock lock(s);
    rt::FootLockOptions o;
    // The hysteresis alone: the support fallback would plant the lower foot whenever both values
    // are off, since the kinematic estimate's ground reference is this static pose's own feet.
    o.support_fallback = false;
    const float h = 1.0f;
    const float seq[] = {0.5f, 0.7f, 0.5f, 0.45f, 0.35f, 0.5f, 0.65f};
    const bool want[] = {false, true, true, true, false, false, true};
    for (int t = 0; t < 7; ++t) {
        p.set(Vec3<float>(0, h, 0), 0.4f);
        const float c[2] = {seq[t], 0.0f};
        const auto r = p.lock_frame(lock, o, std::span<const float>(c, 2));
        CHECK(lock.locked(0) == want[t]);
        CHECK_FALSE(lock.locked(1));
        CHECK(r.contact[0] == seq[t]);
    }
}

TEST_CASE("driver: the foot lock on a shipped model — locked feet hold within 1 mm (settle: horizontally, never up), flags and weights agree, off = untouched") {
    // nosensor.emw has no contact outputs, so this drives the kinematic contact estimate; on this
    // synthetic input the default model (contact outputs) plants a foot in only 9 of 300 foot-frames,
    // too few held-lock checks to mean anything. Its contact path is covered by the eval's takes.
    const auto model = rt::DriverModel::load(std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / "nosensor.emw");
    REQUIRE_FALSE(model->has_contacts);
    rt::DriverOptions on, fixed, off;
    fixed.foot_lock.settle = false;
    off.foot_lock.enabled = false;
    rt::AvatarDriver a(model, on), c(model, fixed), b(model, off);
    const auto legs = std::array<rt::LegChain, 2>{rt::LegChain::find(*model->skeleton, "LeftFoot", "LeftToeBase"),
                                                  rt::LegChain::find(*model->skeleton, "RightFoot", "RightToeBase")};
    rt::UpperBodyFrame in;
    std::array<Vec3<float>, 2> prev{}, prev_fixed{};
    std::array<float, 2> prev_w{}, prev_w_fixed{};
    std::size_t locked_frames = 0, held_checks = 0, held_checks_fixed = 0, settled = 0;
    for (int t = 0; t < 150; ++t) {
        in.rotations[5] = Quat<float>(Eigen::AngleAxis<float>(0.5f * std::sin(0.2f * static_cast<float>(t)), Vec3<float>::UnitX()));
        in.rotations[9] = Quat<float>(Eigen::AngleAxis<float>(0.5f * std::cos(0.2f * static_cast<float>(t)), Vec3<float>::UnitX()));
        rt::RootMotion root;
        root.position = Vec3<float>(0, 0, 0.02f * static_cast<float>(t));  // 0.6 m/s
        const auto& p = a.step(in, root);
        const auto& q = b.step(in, root);
        const auto& f = c.step(in, root);
        CHECK(q.foot_lock_weight[0] == 0.0f);
        CHECK((q.flags & (rt::foot_locked_left | rt::foot_locked_right)) == 0);
        for (std::size_t side = 0; side < 2; ++side) {
            const auto bit = side == 0 ? rt::foot_locked_left : rt::foot_locked_right;
            CHECK(((p.flags & bit) != 0) == (p.foot_lock_weight[side] > 0.0f));
            // The locked foot's toe joint (the ball of the foot) holds; its heel may rise (heel-off).
            const Vec3<float> ankle = p.world[legs[side].toe].translation;
            if (p.foot_lock_weight[side] == 1.0f && prev_w[side] == 1.0f) {
                // settle (default): it may come down with the network's foot, never move along the ground or up.
                CHECK(std::hypot(ankle.x() - prev[side].x(), ankle.z() - prev[side].z()) < 1e-3f);
                CHECK(ankle.y() - prev[side].y() < 1e-3f);
                settled += ankle.y() < prev[side].y() - 1e-3f ? 1 : 0;
                ++held_checks;
            }
            locked_frames += p.foot_lock_weight[side] > 0.0f ? 1 : 0;
            prev[side] = ankle;
            prev_w[side] = p.foot_lock_weight[side];
            const Vec3<float> toe_fixed = f.world[legs[side].toe].translation;  // settle off: held in 3D
            if (f.foot_lock_weight[side] == 1.0f && prev_w_fixed[side] == 1.0f) {
                CHECK((toe_fixed - prev_fixed[side]).norm() < 1e-3f);
                ++held_checks_fixed;
            }
            prev_fixed[side] = toe_fixed;
            prev_w_fixed[side] = f.foot_lock_weight[side];
        }
        // The upper body is not touched by the foot lock.
        const std::size_t head = model->head_joint;
        CHECK((p.world[head].translation - q.world[head].translation).norm() < 1e-6f);
    }
    CHECK(held_checks > 20);
    CHECK(held_checks_fixed > 20);
    MESSAGE(locked_frames << " locked foot-frames of 300, " << held_checks << " held-lock checks (" << settled << " coming down), "
                          << held_checks_fixed << " with settle off");
}

TEST_CASE("support fallback: with the model's contacts both off, the lower foot resting on the ground is planted; off, nothing is locked") {
    const auto s = fl_biped();
    const float knee = 0.6f;
    const float h = fl_hip_height(knee);  // ankle 8 cm, toe 2 cm above the floor
    for (bool fallback : {true, false}) {
        CAPTURE(fallback);
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o;
        o.support_fallback = fallback;
        const std::array<float, 2> model{0.1f, 0.2f};  // the model misses both contacts
        Vec3<float> first = Vec3<float>::Zero();
        for (int t = 0; t < 12; ++t) {
            // Standing still, then the pelvis drifts forward 1 cm per frame from frame 4 while the
            // network's left foot stays 2 mm lower than its right (the pose slides with the pelvis).
            p.set(Vec3<float>(0, h, t < 4 ? 0.0f : 0.01f * static_cast<float>(t - 3)), knee);
            p.shift_left_hip(Vec3<float>(0, -0.002f, 0));
            const auto r = p.lock_frame(lock, o, model);
            if (!fallback) {
                CHECK(r.locked == 0u);
                CHECK(r.contact[0] == doctest::Approx(0.1f));
                continue;
            }
            // The left foot (the lower one) is planted from the first frame (the kinematic estimate
            // needs no history for a foot 2 cm above the ground reference), the right never.
            CHECK(r.contact[0] == 1.0f);
            CHECK(r.contact[1] == doctest::Approx(0.2f));
            CHECK((r.locked & 2u) == 0u);
            if (t == 0) first = p.pos("LeftFoot");
            if (t >= 2) CHECK((p.pos("LeftFoot") - first).norm() < 1e-3f);
        }
    }
}

TEST_CASE("support fallback speed: a low foot gliding with the root at 1.8 m/s is planted (below support_fallback_speed 2), not at 0.8") {
    const auto s = fl_biped();
    const float knee = 0.6f;
    const float h = fl_hip_height(knee);  // toe 2 cm above the floor
    for (float limit : {2.0f, 0.8f}) {
        CAPTURE(limit);
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o;
        o.support_fallback_speed = limit;
        o.max_stretch = o.max_root_distance = 100.0f;  // no release: only the choice of support
        const std::array<float, 2> model{0.1f, 0.2f};  // the model misses both contacts
        int planted = 0;
        for (int t = 0; t < 10; ++t) {
            // The whole pose glides forward 6 cm per frame (1.8 m/s, faster than the kinematic
            // estimate's speed_off 1.6), the left foot 2 mm lower.
            p.set(Vec3<float>(0, h, 0.06f * static_cast<float>(t)), knee);
            p.trans[*s.find("LeftUpLeg")].y() -= 0.002f;
            p.update();
            const auto r = p.lock_frame(lock, o, model);
            CHECK((r.locked & 2u) == 0u);  // the higher foot never
            // From the 2nd frame (the first has no speed yet and the estimate plants any low foot).
            if (t >= 1 && r.contact[0] == 1.0f) ++planted;
        }
        if (limit > 1.9f) CHECK(planted == 9);  // 1.8 m/s < 2: the gliding foot is held, frame after frame
        else CHECK(planted == 0);               // faster than the estimate's limits and this one: swinging, left alone
    }
}

TEST_CASE("support during a catch-up step: the model keeps the right foot in contact while it steps; the left, resting, is planted meanwhile") {
    // The right foot's contact stays on (1.0) while the pelvis drags it until a forced release; the
    // left one's stays off (0.0) while it glides along with the pelvis at 0.6 m/s, 2 cm above the floor.
    const auto s = fl_biped();
    const float knee = 0.6f;
    const float h = fl_hip_height(knee);
    for (bool rule : {true, false}) {
        CAPTURE(rule);
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o;
        o.support_during_step = rule;
        o.heel_off = false;
        o.max_root_distance = 0.3f;
        o.step_frames = 5;  // the step's frames counted below
        o.speed_on = 0.5f;  // the gliding left foot is not planted by the kinematic estimate itself
        const std::array<float, 2> model{0.0f, 1.0f};
        int release = -1, left_planted_in_step = 0, left_planted_outside = 0;
        for (int t = 0; t < 40; ++t) {
            p.set(Vec3<float>(0, h, 0.02f * static_cast<float>(t)), knee);
            p.update();
            const auto r = p.lock_frame(lock, o, model);
            if ((r.released & 2u) && release < 0) release = t;
            const bool stepping = release >= 0 && t > release && t < release + 5;  // phases 0.6 .. 0 after the release frame
            if (r.contact[0] == 1.0f) ++(stepping ? left_planted_in_step : left_planted_outside);
            if (release >= 0 && t == release + 5) break;
        }
        REQUIRE(release > 0);
        CHECK(left_planted_outside == 0);  // the right foot supports the body before and after its step
        if (rule) CHECK(left_planted_in_step == 4);
        else CHECK(left_planted_in_step == 0);
    }
}

TEST_CASE("stance drift: a planted foot steps to the network's foot once that is max_drift away, only while the other foot is planted") {
    // Both contacts on; the network moves its left hip (and so its left ankle) sideways by 1 cm per
    // frame while the pelvis stands: the left lock is released in the first frame the predicted
    // ankle is farther than max_drift from where the foot landed, steps, and plants again at the
    // network's foot. With the right foot's contact off (the body stands on the left one) or
    // max_drift 0, the lock holds.
    const auto s = fl_biped();
    const float knee = 0.6f;
    const float h = fl_hip_height(knee);
    struct Case {
        float max_drift;
        std::array<float, 2> model;
        bool releases;
    };
    for (const Case c : {Case{0.095f, {1.0f, 1.0f}, true}, Case{0.095f, {1.0f, 0.0f}, false}, Case{0.0f, {1.0f, 1.0f}, false}}) {
        CAPTURE(c.max_drift);
        CAPTURE(c.model[1]);
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o;
        o.max_drift = c.max_drift;
        o.step_frames = 5;
        o.support_fallback = false;
        o.heel_off = false;    // the held ankle stays where it landed (heel-off would raise it as the hip moves away)
        o.max_stretch = 2.0f;  // and only the drift releases it
        std::vector<int> releases;
        Vec3<float> landed = Vec3<float>::Zero(), descent = Vec3<float>::Zero();
        for (int t = 0; t < 30; ++t) {
            p.set(Vec3<float>(0, h, 0), knee);
            p.shift_left_hip(Vec3<float>(0.01f * static_cast<float>(t), 0, 0));
            const Vec3<float> pred = p.pos("LeftFoot");
            if (t == 0) landed = pred;
            const Vec3<float> held = lock.lock_position(0);
            const auto r = p.lock_frame(lock, o, c.model);
            if (r.released & 1u) {
                releases.push_back(t);
                CHECK(std::hypot(pred.x() - held.x(), pred.z() - held.z()) > c.max_drift);
                CHECK(std::hypot(pred.x() - held.x(), pred.z() - held.z()) <= c.max_drift + 0.0101f);  // the first such frame
            }
            CHECK((r.released & 2u) == 0u);                                 // the right foot's prediction stays where it landed
            if (!releases.empty() && t == releases[0] + 3) descent = pred;  // the step's descent (u = 0.8 of 5 frames)
            if (!releases.empty() && t == releases[0] + 5) {
                // Planted again where the step came down: over the network's foot of the descent's first frame.
                CHECK(lock.locked(0));
                CHECK(std::hypot(lock.lock_position(0).x() - descent.x(), lock.lock_position(0).z() - descent.z()) < 1e-5f);
            }
        }
        if (!c.releases) {
            CHECK(releases.empty());
            CHECK(std::hypot(lock.lock_position(0).x() - landed.x(), lock.lock_position(0).z() - landed.z()) < 1e-5f);
            continue;
        }
        // 0.01 t > 0.095 first at t = 10; the new lock holds the network's foot of t = 13, so the
        // next release is at 0.01 t - 0.13 > 0.095: t = 23.
        REQUIRE(releases.size() >= 2);
        CHECK(releases[0] == 10);
        CHECK(releases[1] == 23);
    }
}

TEST_CASE("stance turn: a planted foot re-plants once the network's foot heading is max_turn away from the locked one") {
    // The network turns its left thigh about +Y by 0.05 rad per frame (the ankle stays under the
    // hip, the toe turns with it): released in the first frame the heading differs by more than
    // max_turn = 0.38 rad (frame 8); the new lock takes the network's heading.
    const auto s = fl_biped();
    const float knee = 0.6f;
    const float h = fl_hip_height(knee);
    for (const float max_turn : {0.38f, 0.0f}) {
        CAPTURE(max_turn);
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o;
        o.max_turn = max_turn;
        o.step_frames = 5;
        const std::array<float, 2> model{1.0f, 1.0f};
        int release = -1;
        for (int t = 0; t < 16; ++t) {
            p.set(Vec3<float>(0, h, 0), knee);
            const std::size_t up = *s.find("LeftUpLeg");
            p.rot[up] = Quat<float>(Eigen::AngleAxis<float>(0.05f * static_cast<float>(t), Vec3<float>::UnitY())) * p.rot[up];
            p.update();
            const Vec3<float> pred_fwd = p.pos("LeftToeBase") - p.pos("LeftFoot");
            const auto r = p.lock_frame(lock, o, model);
            if ((r.released & 1u) && release < 0) release = t;
            if (release >= 0 && t == release + 6) {
                CHECK(lock.locked(0));
                const Vec3<float> fwd = p.pos("LeftToeBase") - p.pos("LeftFoot");
                CHECK(rt::detail::heading_between(fwd, pred_fwd) < 0.051f);  // the heading it came down with
            }
        }
        if (max_turn > 0.0f) CHECK(release == 8);
        else CHECK(release == -1);
    }
    CHECK(rt::detail::heading_between(Vec3<float>(1, 0, 0), Vec3<float>(0, 5, 1)) == doctest::Approx(1.5707963f));
    CHECK(rt::detail::heading_between(Vec3<float>(1, 0, 0), Vec3<float>(-1, 0, -1e-3f)) == doctest::Approx(3.1405927f));
    CHECK(rt::detail::heading_between(Vec3<float>(0, 1, 0), Vec3<float>(1, 0, 0)) == 0.0f);
}

TEST_CASE("stance follow: in single support a planted foot creeps after the network's foot at follow_speed once that is follow_radius away") {
    // The left contact on, the right one off (single support); the network moves its left hip
    // (and so its left ankle) sideways by 1 cm per frame for 8 frames, then holds it 8 cm from
    // where the foot landed. follow_speed 0.15 m/s = 5 mm per frame at 30 fps, follow_radius
    // 3 cm: from the first fully locked frame (t = 2; blend-in 2 frames) the lock moves by
    // min(5 mm, gap - 3 cm) towards the network's ankle: nothing while the gap is <= 3 cm (t <=
    // 3), then 5 mm per frame (t = 4 .. 13) until it holds 3 cm short of the network's foot, 5 cm
    // from the landing spot. With both feet planted (double support) or follow_speed 0 it is
    // held where it landed.
    const auto s = fl_biped();
    const float knee = 0.6f;
    const float h = fl_hip_height(knee);
    struct Case {
        float speed;
        std::array<float, 2> model;
        bool follows;
    };
    for (const Case c : {Case{0.15f, {1.0f, 0.0f}, true}, Case{0.15f, {1.0f, 1.0f}, false}, Case{0.0f, {1.0f, 0.0f}, false}}) {
        CAPTURE(c.speed);
        CAPTURE(c.model[1]);
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o;
        o.follow_speed = c.speed;
        o.follow_radius = 0.03f;
        o.support_fallback = false;
        o.heel_off = false;    // the output ankle is the held one
        o.max_stretch = 2.0f;  // no release
        Vec3<float> landed = Vec3<float>::Zero();
        for (int t = 0; t < 20; ++t) {
            CAPTURE(t);
            p.set(Vec3<float>(0, h, 0), knee);
            p.shift_left_hip(Vec3<float>(0.01f * static_cast<float>(std::min(t, 8)), 0, 0));
            if (t == 0) landed = p.pos("LeftFoot");
            const auto r = p.lock_frame(lock, o, c.model);
            CHECK(r.released == 0u);
            const float expected = c.follows ? 0.005f * static_cast<float>(std::clamp(t - 3, 0, 10)) : 0.0f;
            const Vec3<float> held = lock.lock_position(0);
            CHECK(std::abs(held.x() - landed.x() - expected) < 1e-5f);
            CHECK(std::abs(held.z() - landed.z()) < 1e-6f);
            if (t >= 1) CHECK((p.pos("LeftFoot") - held).norm() < 1e-4f);  // fully locked: the leg reaches the held ankle
        }
    }
}

TEST_CASE("settle: a lock that starts while the ankle still comes down follows it down, never up; off, the landing height is held") {
    // The left contact on from t = 0 while the network's left ankle is 3 cm above its stance
    // height and comes down 1 cm per frame (its hip shifted up by 3, 2, 1, 0 cm), stays there to
    // t = 5, then rises 1 cm per frame (t = 6 .. 8). With settle the held ankle is the landing
    // spot horizontally and min(heights so far) vertically: +3, +2, +1, then 0 cm for good; and
    // once the network's ankle is down its leg and the output leg are the same (the lock holds
    // where the network stands). Off: +3 cm throughout, the output knee bent past the network's.
    const auto s = fl_biped();
    const float knee = 0.6f;
    const float h = fl_hip_height(knee);
    for (const bool settle : {true, false}) {
        CAPTURE(settle);
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o;
        o.settle = settle;
        o.support_fallback = false;
        o.heel_off = false;    // the output ankle is the held one
        o.max_stretch = 2.0f;  // no release
        o.swing_clearance = 0.0f;
        const std::array<float, 2> model{1.0f, 0.0f};
        Vec3<float> landed = Vec3<float>::Zero();
        for (int t = 0; t < 9; ++t) {  // (at t = 9 the leg, 4 cm up, would be straight)
            CAPTURE(t);
            const float dy = t <= 5 ? 0.01f * static_cast<float>(std::max(0, 3 - t)) : 0.01f * static_cast<float>(t - 5);
            p.set(Vec3<float>(0, h, 0), knee);
            p.shift_left_hip(Vec3<float>(0, dy, 0));
            const Vec3<float> pred_knee = p.pos("LeftLeg");
            if (t == 0) landed = p.pos("LeftFoot");
            const auto r = p.lock_frame(lock, o, model);
            CHECK(r.locked == 1u);
            const Vec3<float> held = lock.lock_position(0);
            const float expected = settle ? 0.01f * static_cast<float>(std::max(0, 3 - std::min(t, 3))) : 0.03f;
            CHECK(std::abs(held.y() - (landed.y() - 0.03f) - expected) < 1e-5f);
            CHECK(std::hypot(held.x() - landed.x(), held.z() - landed.z()) < 1e-6f);
            if (t >= 1) CHECK((p.pos("LeftFoot") - held).norm() < 1e-4f);  // fully locked from t = 1 (blend-in 2)
            if (t >= 3 && t <= 5) {
                if (settle) CHECK((p.pos("LeftLeg") - pred_knee).norm() < 1e-4f);  // the network's leg
                else CHECK((p.pos("LeftLeg") - pred_knee).norm() > 0.02f);         // 3 cm shorter: the knee 2+ cm forward
            }
        }
    }
}

TEST_CASE("swing clearance: a foot less planted than the other is kept swing_clearance above the planted one's lowest point") {
    const auto s = fl_biped();
    const float knee = 0.6f;
    const float h = fl_hip_height(knee);
    for (float clearance : {0.01f, 0.0f}) {
        CAPTURE(clearance);
        FlBipedPose p(s);
        rt::FootLock lock(s);
        rt::FootLockOptions o;
        o.swing_clearance = clearance;
        o.support_fallback = false;
        const std::array<float, 2> model{1.0f, 0.0f};  // left planted, right swinging
        for (int t = 0; t < 6; ++t) {
            // The network puts the swing foot 1.5 cm lower than the planted one (its right hip lower).
            p.set(Vec3<float>(0, h, 0.005f * static_cast<float>(t)), knee);
            p.trans[*s.find("RightUpLeg")].y() -= 0.015f;
            p.update();
            const float pred_low = std::min(p.pos("RightFoot").y(), p.pos("RightToeBase").y());
            const auto r = p.lock_frame(lock, o, model);
            const float planted_low = std::min(p.pos("LeftFoot").y(), p.pos("LeftToeBase").y());
            const float swing_low = std::min(p.pos("RightFoot").y(), p.pos("RightToeBase").y());
            if (clearance == 0.0f) {
                CHECK(swing_low == doctest::Approx(pred_low).epsilon(1e-6));  // the network's foot, untouched
                CHECK(r.lifted == 0u);
                continue;
            }
            // lift = (planted_low + clearance - swing_low) x the planted foot's lock weight.
            const float expected = pred_low + std::max(0.0f, planted_low + clearance - pred_low) * r.weight[0];
            CHECK(swing_low == doctest::Approx(expected).epsilon(1e-4));
            if (t >= 2) CHECK(swing_low == doctest::Approx(planted_low + clearance).epsilon(1e-4));  // fully locked
            CHECK(r.lifted == 2u);
            // The swing leg keeps its length and the foot its orientation.
            CHECK((p.pos("RightLeg") - p.pos("RightUpLeg")).norm() == doctest::Approx(0.42f).epsilon(1e-4));
            CHECK((p.pos("RightFoot") - p.pos("RightLeg")).norm() == doctest::Approx(0.42f).epsilon(1e-4));
        }
    }
}

TEST_CASE("a model's declared foot-lock settings (metadata extra.foot_lock) are what its drivers run, unless use_model_settings is off") {
    const auto file = std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / "nosensor.emw";
    auto mf = em::io::read_model_file(file);
    REQUIRE_FALSE(mf.metadata.extra.contains("foot_lock"));
    const auto plain = rt::DriverModel::from_file(mf, "plain");
    CHECK_FALSE(plain->foot_lock.has_value());
    mf.metadata.extra["foot_lock"] = {{"blend_out_frames", 1}, {"heel_off", false}, {"max_root_distance", 0.3}};
    const auto declared = rt::DriverModel::from_file(mf, "declared");
    REQUIRE(declared->foot_lock.has_value());
    const rt::FootLockOptions defaults;
    CHECK(declared->foot_lock->values.blend_out_frames == 1);
    CHECK_FALSE(declared->foot_lock->values.heel_off);
    CHECK(declared->foot_lock->values.max_root_distance == 0.3f);
    CHECK(declared->foot_lock->values.step_frames == defaults.step_frames);
    std::size_t declared_fields = 0;
    for (std::size_t k = 0; k < std::size(rt::foot_lock_fields); ++k) declared_fields += declared->foot_lock->declares(k) ? 1 : 0;
    CHECK(declared_fields == 3);
    // The JSON round trip gives the same three fields.
    const auto j = rt::detail::foot_lock_to_json(*declared->foot_lock);
    CHECK(j == nlohmann::json{{"blend_out_frames", 1}, {"heel_off", false}, {"max_root_distance", 0.3}});
    CHECK(rt::detail::foot_lock_to_json(defaults).size() == std::size(rt::foot_lock_fields));

    // A caller's value of a field the model does not declare is kept; a declared one is the model's.
    rt::DriverOptions caller;
    caller.foot_lock.step_frames = 4;
    caller.foot_lock.blend_out_frames = 7;
    caller.smoothing.enabled = caller.clearance.enabled = false;
    rt::DriverOptions spelt = caller;  // the declared fields given explicitly to the model without them
    spelt.foot_lock.blend_out_frames = 1;
    spelt.foot_lock.heel_off = false;
    spelt.foot_lock.max_root_distance = 0.3f;
    rt::DriverOptions own = caller;  // the caller's settings, the model's ignored
    own.foot_lock.use_model_settings = false;
    rt::AvatarDriver a(declared, caller), b(plain, spelt), c(declared, own), d(plain, caller);
    CHECK(a.options().foot_lock.blend_out_frames == 1);  // what runs, shown
    CHECK(a.options().foot_lock.step_frames == 4);
    CHECK(a.options().foot_lock.max_root_distance == 0.3f);
    CHECK(a.options().foot_lock.use_model_settings);
    CHECK(c.options().foot_lock.blend_out_frames == 7);
    const auto eval_start = declared->with_model_settings(rt::DriverOptions{});
    CHECK(eval_start.foot_lock.blend_out_frames == 1);
    CHECK(eval_start.foot_lock.step_frames == defaults.step_frames);
    CHECK_FALSE(eval_start.foot_lock.use_model_settings);
    CHECK_FALSE(eval_start.smoothing.use_model_filter);
    CHECK(plain->with_model_settings(rt::DriverOptions{}).foot_lock.blend_out_frames == defaults.blend_out_frames);
    rt::Crowd crowd(declared, 2);
    CHECK(crowd.avatar(1).options().foot_lock.blend_out_frames == 1);
    // A walk (arm swing, root at 1.2 m/s): a == b bit for bit, c == d, and the two settings move the legs.
    const auto [ab, cd, ac] = em::test::drive_pairs(a, b, c, d, 120, [](int t, rt::UpperBodyFrame& in, rt::RootMotion& root) {
        in.rotations[5] = Quat<float>(Eigen::AngleAxis<float>(0.5f * std::sin(0.2f * static_cast<float>(t)), Vec3<float>::UnitX()));
        in.rotations[9] = Quat<float>(Eigen::AngleAxis<float>(0.5f * std::cos(0.2f * static_cast<float>(t)), Vec3<float>::UnitX()));
        root.position = Vec3<float>(0, 0, 0.04f * static_cast<float>(t));
    });
    CHECK(ab == 0.0);
    CHECK(cd == 0.0);
    CHECK(ac > 1e-3);
    // set_options keeps running the model's settings while use_model_settings is on.
    a.set_options(rt::DriverOptions{});
    CHECK(a.options().foot_lock.blend_out_frames == 1);
    CHECK(a.options().foot_lock.step_frames == defaults.step_frames);
}

TEST_CASE("a bad extra.foot_lock names the file and the field") {
    const auto file = std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / "nosensor.emw";
    const auto base = em::io::read_model_file(file);
    const std::pair<nlohmann::json, const char*> cases[] = {
        {nlohmann::json::array(), "m.emw: metadata field 'extra.foot_lock': expected an object of foot-lock fields (contact_on, contact_off,"},
        {nlohmann::json::object(), "m.emw: metadata field 'extra.foot_lock': expected an object of foot-lock fields"},
        {{{"blend_out", 3}}, "m.emw: metadata field 'extra.foot_lock.blend_out': unknown field (expected one of contact_on,"},
        {{{"enabled", false}}, "m.emw: metadata field 'extra.foot_lock.enabled': unknown field"},
        {{{"blend_out_frames", 2.5}}, "m.emw: metadata field 'extra.foot_lock.blend_out_frames': expected an integer in [0, 60], found 2.5"},
        {{{"blend_out_frames", 61}}, "m.emw: metadata field 'extra.foot_lock.blend_out_frames': expected an integer in [0, 60], found 61"},
        {{{"max_root_distance", 0}}, "m.emw: metadata field 'extra.foot_lock.max_root_distance': expected a number in [0.05, 5], found 0"},
        {{{"step_height", "high"}}, "m.emw: metadata field 'extra.foot_lock.step_height': expected a number in [0, 0.5], found \"high\""},
        {{{"heel_off", 1}}, "m.emw: metadata field 'extra.foot_lock.heel_off': expected true or false, found 1"},
    };
    for (const auto& c : cases) {
        const nlohmann::json& value = c.first;
        const std::string message = c.second;
        CAPTURE(value.dump());
        auto mf = base;
        mf.metadata.extra["foot_lock"] = value;
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::DriverModel::from_file(mf, "m.emw"), message);
    }
}
