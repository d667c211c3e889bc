// The issue-13 definitions (hips-relative lower-body MPJPE, lowest-toe skating and speed, stop,
// jitter, ceiling penetration, crouch timing, lower-body lag) on hand-made motions whose every
// number is computed by hand.
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/dataset.hpp>
#include <envmotion/runtime/evaluation.hpp>
#include <envmotion/runtime/metrics.hpp>
#include <envmotion/runtime/root_path.hpp>
#include <envmotion/skeleton/joint_map.hpp>
#include <envmotion/skeleton/skeleton_builder.hpp>

#include "test_support.hpp"

#include <cmath>
#include <limits>
#include <numbers>

using namespace envmotion;
using namespace envmotion::runtime;
namespace rt = envmotion::runtime;
using envmotion::test::joint_index;
using V = math::Vec3<double>;
using Q = math::Quat<double>;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// CMU-31 names and parents; offsets do not matter (the measures read positions only).
skeleton::Skeleton<double> cmu31() {
    const auto& js = skeleton::joint_sets::cmu31;
    skeleton::SkeletonBuilder<double> b;
    for (std::size_t j = 0; j < js.size(); ++j) {
        const int p = js.parents[j];
        b.add_joint(std::string(js.names[j]), p < 0 ? std::nullopt : std::optional<std::size_t>(static_cast<std::size_t>(p)),
                    p < 0 ? V::Zero() : V(0, 0.1, 0), skeleton::SkeletonBuilder<double>::bvh_default_channels(p < 0));
    }
    b.set_end_site(*js.index_of("Head"), V(0, 0.1, 0));
    return b.build();
}

// F frames, every joint at (0, 1, 0), identity rotations.
Motion<double> still(std::size_t frames, std::size_t joints) {
    Motion<double> m;
    m.frames = frames;
    m.joints = joints;
    m.positions.assign(frames * joints, V(0, 1, 0));
    m.rotations.assign(frames * joints, Q::Identity());
    return m;
}

V& at(Motion<double>& m, std::size_t f, std::size_t j) { return m.positions[f * m.joints + j]; }


// The legs of a standing body in its hips frame (Hips at the origin, LeftUpLeg on +X).
const std::array<V, 8> legs_hips_frame{V(0.1, 0, 0),    V(0.1, -0.45, 0),  V(0.1, -0.85, 0),  V(0.1, -0.9, 0.15),
                                       V(-0.1, 0, 0),   V(-0.1, -0.45, 0), V(-0.1, -0.85, 0), V(-0.1, -0.9, 0.15)};

// Places Hips at `hips` and the eight leg joints at hips + R_y(yaw) legs[k] in frame f.
void place_legs(Motion<double>& m, const skeleton::Skeleton<double>& s, std::size_t f, const std::array<V, 8>& legs, const V& hips, double yaw) {
    const Q r(Eigen::AngleAxis<double>(yaw, V::UnitY()));
    at(m, f, joint_index(s, "Hips")) = hips;
    for (std::size_t k = 0; k < 8; ++k) at(m, f, joint_index(s, std::string(cmu31_leg_names[k]).c_str())) = hips + r * legs[k];
}

}  // namespace

TEST_CASE("definitions: hips-relative lower-body MPJPE is blind to where the body stands and which way it faces") {
    const auto s = cmu31();
    const std::size_t F = 4;
    auto gt = still(F, s.size());
    for (std::size_t f = 0; f < F; ++f) place_legs(gt, s, f, legs_hips_frame, V(0, 1, 0), 0.0);
    // The prediction: the same legs with LeftFoot 8 cm forward (+Z in the hips frame): 8 cm / 8 joints.
    auto legs = legs_hips_frame;
    legs[2] += V(0, 0, 0.08);
    auto pred = still(F, s.size());
    for (std::size_t f = 0; f < F; ++f) place_legs(pred, s, f, legs, V(0, 1, 0), 0.0);
    CHECK(hips_relative_lower_mpjpe_cm(s, pred.view(), gt.view()) == doctest::Approx(1.0).epsilon(1e-12));
    // Translated and turned copies (a different place and yaw in every frame, prediction and
    // ground truth independently): the same 1.0 cm, while world MPJPE sees metres.
    auto pred_moved = pred, gt_moved = gt;
    for (std::size_t f = 0; f < F; ++f) {
        place_legs(pred_moved, s, f, legs, V(3.0 + double(f), 1.2, -5.0), 0.3 + 1.7 * double(f));
        place_legs(gt_moved, s, f, legs_hips_frame, V(-2.0, 0.9, 7.0 * double(f)), -2.9 + 0.8 * double(f));
    }
    CHECK(hips_relative_lower_mpjpe_cm(s, pred_moved.view(), gt_moved.view()) == doctest::Approx(1.0).epsilon(1e-12));
    CHECK(hips_relative_lower_mpjpe_cm(s, gt_moved.view(), gt.view()) == doctest::Approx(0.0).epsilon(1e-12));
    CHECK(mpjpe_cm(s, cmu31_joint_groups(s), pred_moved.view(), gt.view()).lower > 100.0);

    // The hip line turned 90 degrees while the other leg joints stay: LeftUpLeg at +Z, RightUpLeg
    // at -Z. The hips frame turns (x, z) -> (z, -x): both hip joints land where the ground truth's
    // are (error 0); a joint at (x, y, z) lands at (z, y, -x), |(z - x, 0, -x - z)| =
    // sqrt(2 (x^2 + z^2)): 0.1 sqrt 2 for the knees and ankles, sqrt(2 (0.01 + 0.0225)) for the toes.
    auto turned = gt;
    for (std::size_t f = 0; f < F; ++f) {
        at(turned, f, joint_index(s, "LeftUpLeg")) = V(0, 1, 0.1);
        at(turned, f, joint_index(s, "RightUpLeg")) = V(0, 1, -0.1);
    }
    const double expect = 100.0 * (4 * 0.1 * std::sqrt(2.0) + 2 * std::sqrt(2 * (0.01 + 0.0225))) / 8;
    CHECK(expect == doctest::Approx(13.4448).epsilon(1e-5));
    CHECK(hips_relative_lower_mpjpe_cm(s, turned.view(), gt.view()) == doctest::Approx(expect).epsilon(1e-12));
    // Missing joints and sizes are named.
    auto short_gt = still(F - 1, s.size());
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(hips_relative_lower_mpjpe_cm(s, pred.view(), short_gt.view()), "prediction has 4 frames, ground truth 3");
}

TEST_CASE("definitions: skating counts the lower toe near the clip's floor moving faster than 0.3 m/s") {
    const auto s = cmu31();
    const std::size_t F = 31, L = joint_index(s, "LeftToeBase"), R = joint_index(s, "RightToeBase");
    const double fps = 30;
    const auto toes = toe_joints(s);
    CHECK(toes[0] == L);
    CHECK(toes[1] == R);
    auto slide = [&](double speed, double left_y, double right_y) {
        auto m = still(F, s.size());
        for (std::size_t f = 0; f < F; ++f) {
            at(m, f, L) = V(0.1, left_y, speed * double(f) / fps);
            at(m, f, R) = V(-0.1, right_y, 0.4);
        }
        return m;
    };
    // A toe sliding at 0.5 m/s at floor height (it is the clip's lowest toe: the floor is 0.02).
    auto m = slide(0.5, 0.02, 0.10);
    auto t = lowest_toe_track(m.view(), toes, fps);
    REQUIRE(t.speed.size() == F - 1);
    CHECK(t.floor == 0.02);
    CHECK(t.speed[7] == doctest::Approx(0.5).epsilon(1e-12));
    CHECK(t.height[7] == 0.0);
    auto r = lowest_toe_skating(t);
    CHECK(r.frames == F - 1);
    CHECK(r.skating_frames == F - 1);
    CHECK(r.share() == 1.0);
    CHECK(SpeedStat::of(t.speed).median == doctest::Approx(0.5).epsilon(1e-12));
    // At 0.25 m/s it is slow enough: 0 %.
    CHECK(lowest_toe_skating(lowest_toe_track(slide(0.25, 0.02, 0.10).view(), toes, fps)).skating_frames == 0);
    // The other toe moving fast but higher does not count: the lower toe is still.
    m = slide(0.0, 0.0, 0.03);
    for (std::size_t f = 0; f < F; ++f) at(m, f, R).z() = double(f) / fps;  // 1 m/s, 3 cm up
    t = lowest_toe_track(m.view(), toes, fps);
    CHECK(lowest_toe_skating(t).skating_frames == 0);
    CHECK(SpeedStat::of(t.speed).median == 0.0);
    // ... and when it is the lower one it does: 100 %.
    m = slide(0.0, 0.03, 0.01);
    for (std::size_t f = 0; f < F; ++f) at(m, f, R).z() = double(f) / fps;
    t = lowest_toe_track(m.view(), toes, fps);
    CHECK(t.floor == 0.01);
    CHECK(lowest_toe_skating(t).skating_frames == F - 1);
    CHECK(SpeedStat::of(t.speed).median == doctest::Approx(1.0).epsilon(1e-12));
    // Height: the floor is the lowest toe height of the clip (the right toe touches y = 0 in frame
    // 0 only); the sliding left toe 5 cm above it is within reach (<= 5 cm), 6 cm above is not.
    for (double y : {0.05, 0.06}) {
        m = slide(0.5, y, 0.20);
        at(m, 0, R).y() = 0.0;
        t = lowest_toe_track(m.view(), toes, fps);
        CHECK(t.floor == 0.0);
        CHECK(lowest_toe_skating(t).skating_frames == (y == 0.05 ? F - 1 : 0));
    }
    // The frame pair: the toe lower at frame f, its own motion from f - 1 to f. Two still toes 1 m
    // apart that swap which is lower at frame 15 never move (a jump between the two would read 30 m/s).
    m = still(F, s.size());
    for (std::size_t f = 0; f < F; ++f) {
        at(m, f, L) = V(0, f < 15 ? 0.0 : 0.01, 0);
        at(m, f, R) = V(1, f < 15 ? 0.01 : 0.0, 0);
    }
    t = lowest_toe_track(m.view(), toes, fps);
    CHECK(*std::max_element(t.speed.begin(), t.speed.end()) == 0.0);
    CHECK(lowest_toe_skating(t).skating_frames == 0);
    // Options: 0.2 m/s and 1 cm.
    ToeSkatingOptions o;
    o.speed = 0.2;
    CHECK(lowest_toe_skating(lowest_toe_track(slide(0.25, 0.02, 0.10).view(), toes, fps), o).skating_frames == F - 1);
    // 1.5 cm above the floor (the right toe's 0.02 in frame 0): in reach by default, not within 1 cm.
    m = slide(0.25, 0.035, 0.2);
    at(m, 0, R).y() = 0.02;
    CHECK(lowest_toe_skating(lowest_toe_track(m.view(), toes, fps), o).skating_frames == F - 1);
    o.within = 0.01;
    CHECK(lowest_toe_skating(lowest_toe_track(m.view(), toes, fps), o).skating_frames == 0);
    CHECK(lowest_toe_track(still(1, s.size()).view(), toes, fps).speed.empty());
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(lowest_toe_track(m.view(), {L, 99}, fps), "toe joint index 99 out of range (31 joints)");
}

TEST_CASE("definitions: stop behaviour is the lowest toe's median speed from 1 s after the path stops") {
    // A polyline at 1 m/s over 3 m, sampled at 30 fps, arrives at frame 90 and stays.
    const auto path = RootPath::polyline({math::Vec3<float>(0, 0, 0), math::Vec3<float>(0, 0, 3)}, 1.0);
    const std::size_t F = 150;
    std::vector<V> root(F);
    for (std::size_t f = 0; f < F; ++f) root[f] = path.at(double(f) / 30.0).position.cast<double>();
    const auto stop = path_stop_frame(std::span<const V>(root), 30.0);
    REQUIRE(stop);
    CHECK(*stop == 90);
    const auto speeds = horizontal_speeds(std::span<const V>(root), 30.0);
    CHECK(SpeedStat::of(speeds).median == doctest::Approx(1.0).epsilon(1e-5));  // 90 moving pairs of 149
    std::vector<V> moving(root.begin(), root.begin() + 60);
    CHECK(!path_stop_frame(std::span<const V>(moving), 30.0));  // still walking at the end
    std::vector<V> standing(10, V(1, 0, 2));
    CHECK(path_stop_frame(std::span<const V>(standing), 30.0) == std::optional<std::size_t>(0));

    const auto s = cmu31();
    const std::size_t L = joint_index(s, "LeftToeBase"), R = joint_index(s, "RightToeBase");
    // The lowest toe keeps stepping at 0.25 m/s until frame 130, then stands: pairs ending at
    // frames 120..130 (11) move, 131..149 (19) do not: median 0. Stepping to the end: 0.25.
    for (std::size_t until : {std::size_t(130), F}) {
        auto m = still(F, s.size());
        double z = 0;
        for (std::size_t f = 0; f < F; ++f) {
            if (f > 0 && f <= until) z += 0.25 / 30.0;
            at(m, f, L) = V(0.1, 0.0, z);
            at(m, f, R) = V(-0.1, 0.2, 0);
        }
        const auto t = lowest_toe_track(m.view(), toe_joints(s), 30.0);
        const auto after = speed_after_stop(t, *stop);
        CHECK(after.count == 30);
        CHECK(after.median == doctest::Approx(until == F ? 0.25 : 0.0).epsilon(1e-9));
        CHECK(speed_after_stop(t, *stop, 2.0).count == 0);  // 2 s after frame 90 is past the end
        CHECK(std::isnan(speed_after_stop(t, *stop, 2.0).median));
    }
}

TEST_CASE("definitions: jitter of a cubic trajectory is its analytic third derivative") {
    // p_j(t) = a + b t + c t^2 + d_j t^3: the third difference is exactly 6 d_j / fps^3, so jitter
    // = mean_j 6 |d_j| = (6 * 3 + 6 * 0.5) / 2 = 10.5 m/s^3 for |d| = |(1, 2, 2)| = 3 and 0.5.
    const std::array<V, 2> d{V(1, 2, -2), V(0, 0, -0.5)};
    Motion<double> m;
    m.frames = 40;
    m.joints = 2;
    m.rotations.assign(80, Q::Identity());
    for (std::size_t f = 0; f < m.frames; ++f) {
        const double t = double(f) / 30.0;
        for (std::size_t j = 0; j < 2; ++j)
            m.positions.push_back(V(0.3, 1.0, -0.2) + V(0.5, -0.1, 1.0) * t + V(-0.4, 0.2, 0.7) * (t * t) + d[j] * (t * t * t));
    }
    const auto r = jitter(m.view(), 30.0);
    CHECK(r.samples == 37);
    CHECK(r.mean == doctest::Approx(10.5).epsilon(1e-7));
    // Constant acceleration alone (d = 0): no jerk.
    for (std::size_t f = 0; f < m.frames; ++f)
        for (std::size_t j = 0; j < 2; ++j) {
            const double t = double(f) / 30.0;
            m.positions[f * 2 + j] -= d[j] * (t * t * t);
        }
    CHECK(jitter(m.view(), 30.0).mean == doctest::Approx(0.0).epsilon(1e-7));
}

TEST_CASE("definitions: ceiling penetration is the head joint + 0.10 m above the slab's underside") {
    const auto s = cmu31();
    const std::size_t head = joint_index(s, "Head"), F = 10;
    auto m = still(F, s.size());
    // A slab with its underside at 1.30 m over frames 2..7; the head joint (not the head top: the
    // End Site's 0.10 m would count twice) at 1.10, 1.19, 1.15, 1.21, 1.25, 1.40 under it, and at
    // 1.50 in the open (not counted): 1.21, 1.25 and 1.40 are in, 3 of 6.
    const std::array<double, F> y{1.5, 1.5, 1.10, 1.19, 1.15, 1.21, 1.25, 1.40, 1.5, 1.5};
    std::vector<double> ceiling(F, kNaN);
    for (std::size_t f = 0; f < F; ++f) {
        at(m, f, head) = V(0, y[f], 0);
        if (f >= 2 && f <= 7) ceiling[f] = 1.30;
    }
    const auto p = head_joint_penetration(s, m.view(), ceiling);
    CHECK(p.ceiling_frames == 6);
    CHECK(p.penetrating_frames == 3);
    CHECK(p.share() == 0.5);
    CHECK(p.mean_depth == doctest::Approx((0.01 + 0.05 + 0.20) / 3).epsilon(1e-9));
    CHECK(p.max_depth == doctest::Approx(0.20).epsilon(1e-9));
    // With 5 cm clearance only 1.25 + 0.05 = 1.30 (not above) and 1.40: 1 of 6.
    CHECK(head_joint_penetration(s, m.view(), ceiling, 0.05).penetrating_frames == 1);
    CHECK(head_joint_penetration(s, m.view(), std::span<const double>{}).ceiling_frames == 0);
}

TEST_CASE("definitions: crouch onset and exit relative to the ceiling's edges") {
    const std::size_t F = 60;
    std::vector<double> ceiling(F, kNaN);
    for (std::size_t f = 20; f < 40; ++f) ceiling[f] = 1.2;  // under it: frames 20..39, leaves at 40
    auto label = [&](std::size_t a, std::size_t b) {
        std::vector<unsigned char> c(F, 0);
        for (std::size_t f = a; f < b && f < F; ++f) c[f] = 1;
        return c;
    };
    // Down 5 frames before the edge, up 5 frames after leaving; a 2-frame dip at 10 is noise.
    auto c = label(15, 45);
    c[10] = c[11] = 1;
    auto t = crouch_timing(c, ceiling);
    CHECK(t.has_ceiling);
    CHECK(t.onset == std::optional<double>(-5));
    CHECK(t.exit == std::optional<double>(5));
    // Late: down 3 frames after the edge, up under the ceiling 4 frames before leaving.
    t = crouch_timing(label(23, 36), ceiling);
    CHECK(t.onset == std::optional<double>(3));
    CHECK(t.exit == std::optional<double>(-4));
    CHECK(!t.exit_censored);
    // Never down; down to the end of the clip (the exit counts as F - leave = 20, a lower bound);
    // up for the last 3 frames only (a run cut by the clip's end counts: 57 - 40); no ceiling.
    t = crouch_timing(label(0, 0), ceiling);
    CHECK(!t.onset);
    CHECK(!t.exit);
    t = crouch_timing(label(18, F), ceiling);
    CHECK(t.onset == std::optional<double>(-2));
    CHECK(t.exit == std::optional<double>(20));
    CHECK(t.exit_censored);
    t = crouch_timing(label(18, 57), ceiling);
    CHECK(t.exit == std::optional<double>(17));
    CHECK(!t.exit_censored);
    // A ceiling that lasts to the clip's end: nothing to leave while down; up under it is negative.
    std::vector<double> to_end(F, kNaN);
    for (std::size_t f = 20; f < F; ++f) to_end[f] = 1.2;
    t = crouch_timing(label(18, F), to_end);
    CHECK(t.onset == std::optional<double>(-2));
    CHECK(!t.exit);
    t = crouch_timing(label(18, 50), to_end);
    CHECK(t.exit == std::optional<double>(-10));
    CHECK(!crouch_timing(c, std::vector<double>(F, kNaN)).has_ceiling);
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(crouch_timing(c, std::vector<double>(3, kNaN)), "expected 60 ceiling heights (one per frame), found 3");
}

TEST_CASE("definitions: the lower body's cross-correlation lag finds a known delay") {
    const auto s = cmu31();
    const std::size_t F = 90;  // three 30-frame gait cycles
    // Legs swinging forward/back and lifting, each joint with its own phase (hips still).
    auto legs_at = [&](double f) {
        auto l = legs_hips_frame;
        for (std::size_t k = 1; k < 8; ++k) {
            if (k == 4) continue;
            const double ph = 2 * std::numbers::pi * f / 30.0 + (k < 4 ? 0.0 : std::numbers::pi) + 0.2 * double(k);
            l[k] += V(0, 0.05 * std::max(0.0, std::sin(ph)), 0.2 * std::cos(ph) * double(k % 4) / 3.0);
        }
        return l;
    };
    auto gt = still(F, s.size());
    for (std::size_t f = 0; f < F; ++f) place_legs(gt, s, f, legs_at(double(f)), V(0, 1, 0.5 * double(f) / 30.0), 0.1);
    for (int delay : {3, -2, 0}) {
        auto pred = still(F, s.size());
        for (std::size_t f = 0; f < F; ++f) place_legs(pred, s, f, legs_at(double(f) - delay), V(2, 1, 0), 1.0);  // elsewhere, turned
        CHECK(lower_body_lag(s, pred.view(), gt.view()) == std::optional<int>(delay));
    }
    CHECK(!lower_body_lag(s, gt.view(), still(F, s.size()).view()));  // a still ground truth: nothing to correlate
    CHECK(!lower_body_lag(s, still(21, s.size()).view(), still(21, s.size()).view()));  // too short for +-10
}

TEST_CASE("definitions: evaluate, evaluate_motion, combine, JSON and the tables") {
    const auto s = cmu31();
    const auto g = cmu31_joint_groups(s);
    const std::size_t F = 30, L = joint_index(s, "LeftToeBase"), R = joint_index(s, "RightToeBase"), head = joint_index(s, "Head");
    // Ground truth: planted toes, head joint at 1.5 (top 1.6), crouching to 1.2 (top 1.3) under a
    // 1.45 m slab over frames 10..19 from frame 8. Prediction: the left toe slides at 0.5 m/s on
    // the floor, the head stays up (1.5 + 0.10 > 1.45: all 10 ceiling frames in).
    auto gt = still(F, s.size());
    for (std::size_t f = 0; f < F; ++f) {
        at(gt, f, L) = V(0.1, 0.0, 0.0);
        at(gt, f, R) = V(-0.1, 0.1, 0.0);
        at(gt, f, head) = V(0, f >= 8 && f < 20 ? 1.2 : 1.5, 0);
    }
    auto pred = gt;
    for (std::size_t f = 0; f < F; ++f) {
        at(pred, f, L) = V(0.1, 0.0, 0.5 * double(f) / 30.0);
        at(pred, f, head) = V(0, 1.5, 0);
    }
    std::vector<unsigned char> expect(F, 0);
    std::vector<double> ceiling(F, kNaN);
    for (std::size_t f = 10; f < 20; ++f) {
        expect[f] = 1;
        ceiling[f] = 1.45;
    }
    std::vector<V> root(F);
    for (std::size_t f = 0; f < F; ++f) root[f] = V(0, 0, std::min(double(f), 12.0) / 30.0);  // 1 m/s, stops at frame 12
    EvalContext ctx;
    ctx.expected_crouch = expect;
    ctx.ceiling = ceiling;
    ctx.root = root;
    ctx.stop_frame = path_stop_frame(std::span<const V>(root), 30.0);
    REQUIRE(ctx.stop_frame == std::optional<std::size_t>(12));
    EvalOptions eo;
    eo.stop_after_seconds = 0.5;
    const auto m = evaluate(s, g, pred.view(), gt.view(), ctx, eo);
    const auto& q = m.quality;
    CHECK(q.lower_mpjpe_hips_cm == doctest::Approx(100.0 * (0.5 * 14.5 / 30.0) / 8).epsilon(1e-9));  // mean |dz| of one toe over 30 frames / 8
    CHECK(q.skating.share() == 1.0);
    CHECK(q.skating_gt.share() == 0.0);
    CHECK(q.toe_speed.median == doctest::Approx(0.5));
    CHECK(q.toe_speed_gt.median == 0.0);
    CHECK(q.path_speed.count == F - 1);
    CHECK(q.path_speed.median == 0.0);  // 12 moving pairs of 29
    CHECK(q.stop_takes == 1);
    CHECK(q.stop_toe_speed.count == 3);  // pairs ending at frames 27, 28, 29: 0.5 s after the stop at 12
    CHECK(q.stop_toe_speed.median == doctest::Approx(0.5));
    CHECK(q.stop_toe_speed_gt.median == 0.0);
    CHECK(q.penetration.share() == 1.0);
    CHECK(q.penetration_gt.share() == 0.0);  // 1.2 + 0.10 < 1.45
    CHECK(m.standing_head_top == doctest::Approx(1.6));
    CHECK(q.onset_lag.takes == 0);  // never down
    CHECK(q.onset_lag_gt.mean() == -2.0);
    CHECK(q.exit_lag_gt.mean() == 0.0);
    CHECK(q.ceiling_takes == 1);
    CHECK(q.crouched_takes == 0);
    CHECK(q.crouched_takes_gt == 1);
    CHECK(q.open_takes == 1);
    CHECK(q.upright_takes == 1);
    CHECK(q.upright_takes_gt == 1);  // 18 of 20 open frames upright
    CHECK(q.lower_lag.takes == 0);   // the still ground-truth legs give no lag
    // Against the mocap's own class: the ground truth is down in frames 8..19, the prediction
    // never, so 12 crouch frames read upright and the other 18 agree.
    CHECK(q.posture_vs_gt.crouch_as_upright == 12);
    CHECK(q.posture_vs_gt.upright_as_upright == 18);
    CHECK(q.posture_vs_gt.crouch_as_crouch + q.posture_vs_gt.upright_as_crouch == 0);
    CHECK(q.posture_vs_gt.accuracy() == doctest::Approx(0.6));

    // Without ground truth: the same measures of the prediction; the path speed from ctx.root.
    const auto r = evaluate_motion(s, pred.view(), ctx, eo);
    CHECK(std::isnan(r.mpjpe_cm.all));
    CHECK(std::isnan(r.quality.lower_mpjpe_hips_cm));
    CHECK(r.quality.skating.share() == 1.0);
    CHECK(r.quality.skating_gt.frames == 0);
    CHECK(r.quality.toe_speed.median == doctest::Approx(0.5));
    CHECK(r.quality.penetration.penetrating_frames == 10);
    CHECK(r.quality.crouched_takes == 0);
    CHECK(r.jitter.mean == doctest::Approx(0.0).epsilon(1e-6));
    CHECK(r.standing_head_top == doctest::Approx(1.6));  // the prediction's head top (no ground truth)

    // Combined with a still take: speeds pooled (29 x 0.5 and 29 x 0: median of 58 = 0.25),
    // skating summed, the MPJPE frame-weighted.
    auto calm = gt;
    const auto m2 = evaluate(s, g, calm.view(), gt.view(), ctx, eo);
    const std::vector<EvalMetrics> parts{m, m2};
    const auto c = combine(parts);
    CHECK(c.quality.toe_speed.count == 58);
    CHECK(c.quality.toe_speed.median == doctest::Approx(0.25));
    CHECK(c.quality.skating.skating_frames == 29);
    CHECK(c.quality.skating.frames == 58);
    CHECK(c.quality.lower_mpjpe_hips_cm == doctest::Approx(q.lower_mpjpe_hips_cm / 2));
    CHECK(c.quality.ceiling_takes == 2);
    CHECK(c.quality.crouched_takes == 1);
    CHECK(c.quality.onset_lag.mean() == -2.0);
    CHECK(c.quality.penetration.ceiling_frames == 20);
    CHECK(c.quality.penetration.penetrating_frames == 10);
    CHECK(m2.quality.posture_vs_gt.accuracy() == 1.0);  // the ground truth against itself
    CHECK(c.quality.posture_vs_gt.accuracy() == doctest::Approx(48.0 / 60.0));

    // JSON round trip (medians and counts; samples stay in memory).
    const auto j = to_json(c);
    CHECK(j["definitions"]["lowest_toe_speed_m_per_s"]["predicted"]["median"].get<double>() == doctest::Approx(0.25));
    CHECK(j["definitions"]["takes"]["crouched"] == 1);
    const auto back = eval_metrics_from_json(nlohmann::ordered_json::parse(j.dump()));
    CHECK(to_json(back).dump() == j.dump());
    CHECK(back.quality.toe_speed.samples.empty());
    const std::vector<EvalMetrics> from_json{back, back};
    CHECK(std::isnan(combine(from_json).quality.toe_speed.median));  // medians do not combine
    CHECK(combine(from_json).quality.toe_speed.count == 116);
    auto broken = j;
    broken["definitions"]["takes"].erase("upright");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(eval_metrics_from_json(broken), "definitions.takes.upright");
    auto old = j;
    old.erase("definitions");  // a report from before the definitions reads back with them empty
    CHECK(eval_metrics_from_json(old).quality.ceiling_takes == 0);
    auto older = j;  // a report from before posture_vs_ground_truth: no frames, NaN accuracy
    older["definitions"].erase("posture_vs_ground_truth");
    CHECK(eval_metrics_from_json(older).quality.posture_vs_gt.frames() == 0);
    CHECK(back.quality.posture_vs_gt.frames() == 60);
    // A lower-bound exit is counted as such through combine and JSON; reports from before the
    // count read back with none; more than the takes is refused.
    TakeMean censored_exits;
    censored_exits.add(20.0, true);
    censored_exits.add(17.0);
    censored_exits.add(std::nullopt, true);  // no value: neither a take nor a lower bound
    CHECK(censored_exits.takes == 2);
    CHECK(censored_exits.censored == 1);
    auto two = back;
    two.quality.exit_lag = censored_exits;
    const std::vector<EvalMetrics> pair{two, two};
    const auto joined = combine(pair);
    CHECK(joined.quality.exit_lag.takes == 4);
    CHECK(joined.quality.exit_lag.censored == 2);
    const auto jc = to_json(joined);
    CHECK(jc["definitions"]["crouch_exit_lag_frames"]["predicted"]["censored"] == 2);
    CHECK(eval_metrics_from_json(nlohmann::ordered_json::parse(jc.dump())).quality.exit_lag.censored == 2);
    auto uncounted = jc;
    uncounted["definitions"]["crouch_exit_lag_frames"]["predicted"].erase("censored");
    CHECK(eval_metrics_from_json(uncounted).quality.exit_lag.censored == 0);
    auto too_many = jc;
    too_many["definitions"]["crouch_exit_lag_frames"]["predicted"]["censored"] = 5u;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(eval_metrics_from_json(too_many), "crouch_exit_lag_frames.predicted.censored: expected at most takes (4), found 5");

    // Tables.
    const std::vector<AblationRow> rows{{"model", c, m2, m}};
    const auto md = ablation_table(rows);
    CHECK(md.rfind("| method | lower MPJPE upright (cm) |", 0) == 0);
    char line[400];
    // Jitter: the ground-truth head steps 0.3 m down at frame 8 and up at 20: third differences
    // 0.3, 0.6, 0.3 per step, x 27000 / (27 samples x 31 joints) = 77.4 m/s^3; the combined
    // prediction has it in its second take only: 38.7. Posture on the crouch take (m): 20 of 30
    // frames right (the 10 under the slab upright), ground truth 28 of 30 (down 2 frames early);
    // against the mocap's class 18 of 30, the mocap itself 100 %.
    std::snprintf(line, sizeof line, "| model | 0.00 | n/a | %.2f | 50.0 | 0.25 | 39 | 50.0 | 66.7 | 60.0 | 1/2 | 2/2 | -2.0 | 0.0 | n/a |\n",
                  q.lower_mpjpe_hips_cm);
    CHECK(md.find(line) != std::string::npos);
    CHECK(md.find("| mocap (ground truth) | 0.00 | n/a | 0.00 | 0.0 | 0.00 | 77 | 0.0 | 93.3 | 100.0 | 2/2 | 2/2 | -2.0 | 0.0 | 0.0 |\n") !=
          std::string::npos);
    // With walk takes (here: the crouch take's metrics standing in) their MPJPE gets its column.
    const std::vector<AblationRow> walk_rows{{"model", c, m2, m, m}};
    std::snprintf(line, sizeof line, "| model | 0.00 | %.2f | %.2f | 50.0 |", q.lower_mpjpe_hips_cm, q.lower_mpjpe_hips_cm);
    CHECK(ablation_table(walk_rows).find(line) != std::string::npos);
    CHECK(ablation_table(walk_rows).find("| mocap (ground truth) | 0.00 | 0.00 | 0.00 | 0.0 |") != std::string::npos);
    const std::vector<NamedMetrics> rec{{"model", r}};
    const auto rt = recorded_table(rec);
    CHECK(rt.find("| model | 0.00 | 0.50 | 100.0 | 0.500 | 1 | 0 | 100.0 | 0/1 | 1/1 | n/a | n/a |\n") != std::string::npos);
}

TEST_CASE("eval takes: a crouched copy only where its target clears the ceiling (head + 0.10 m below it); none on uneven ground") {
    rt::EvalTakeOptions o;
    std::size_t crouch_takes = 0;
    for (const char* name : {"07_04", "03_01"}) {
        const auto p = test::data_file(std::string("mocap/cmu/") + name + ".bvh");
        if (!p) return;  // data_file reports a missing file (fails under CI=true)
        const auto clip = dataset::align_path_to_z(dataset::prepare_clip<double>(*p, 0.056444, 30.0));
        const auto takes = rt::make_eval_takes(clip, name, o);
        REQUIRE(!takes.empty());
        CHECK(takes[0].variant == "upright");
        if (std::string(name) == "03_01") {
            // Walking up uneven ground: the ceiling is a world height, the target cannot clear it.
            CHECK(takes.size() == 1);
            continue;
        }
        REQUIRE(takes.size() == 2);
        const auto& t = takes[1];
        CHECK(t.variant == "crouch");
        ++crouch_takes;
        const auto m = rt::motion_from_clip(t.target);
        const std::size_t head = joint_index(t.target.skeleton(), "Head");
        std::size_t under = 0;
        for (std::size_t f = 0; f < m.frames; ++f) {
            if (std::isnan(t.ceiling[f])) continue;
            ++under;
            CHECK_MESSAGE(m.positions[f * m.joints + head].y() + 0.10 <= t.ceiling[f] + 1e-6, "frame " << f);
        }
        CHECK(under > 30);
    }
    CHECK(crouch_takes == 1);
}
