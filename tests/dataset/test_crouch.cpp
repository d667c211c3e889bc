// Two-bone IK known answers and limits; crouch targets on real CMU walks; low-posture labels on real clips.
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/crouch.hpp>
#include <envmotion/io/bvh.hpp>
#include <envmotion/skeleton/clip_ops.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>
#include <envmotion/skeleton/two_bone_ik.hpp>

#include "test_support.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <utility>
#include <vector>

using namespace envmotion;
using V = math::Vec3<double>;
using Q = math::Quat<double>;

namespace {

constexpr double cmu_scale = 0.056444;

bool finite(const V& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }
bool finite(const Q& q) { return std::isfinite(q.w()) && finite(V(q.vec())); }

V random_unit(std::mt19937& rng) {
    std::normal_distribution<double> n;
    V v(n(rng), n(rng), n(rng));
    return v.normalized();
}

// Applies a solve to the two bone vectors: where the chain's joints end up.
struct Applied {
    V mid, end;
};
Applied apply(const skeleton::TwoBoneIkResult<double>& r, const V& root, const V& mid, const V& end) {
    const V m = root + r.upper_delta * (mid - root);
    return {m, m + r.lower_delta * (end - mid)};
}

// A real CMU clip in metres with the converter frames dropped, as the dataset builder reads it.
skeleton::Clip<double> load_metres(const std::filesystem::path& p) {
    return skeleton::scaled(skeleton::drop_zero_frames(skeleton::drop_first_frame(io::read_bvh<double>(p))), cmu_scale);
}

std::vector<math::Transform<double>> clip_world(const skeleton::Clip<double>& c) {
    std::vector<math::Transform<double>> w(c.frames() * c.joints());
    skeleton::clip_forward_kinematics(c, std::span<math::Transform<double>>(w));
    return w;
}

// The CMU knee is a pure hinge: measured over every file in shared/data, every LeftLeg local
// rotation turns about (cos 20 deg, sin 20 deg, 0) in the knee frame and every RightLeg one about
// (cos 20 deg, -sin 20 deg, 0) (the axes perpendicular to the bones), with angles 0..146 deg and
// off-axis parts below 2e-6 rad (the files' 6-digit Euler angles). Signed flexion about the
// hinge, via swing-twist, written here independently of the library's hinge estimate.
V cmu_knee_axis(bool left) {
    const double a = math::deg_to_rad(20.0);
    return V(std::cos(a), left ? std::sin(a) : -std::sin(a), 0.0);
}

struct KneeAngle {
    double flexion;    // signed twist about the hinge, radians
    double off_hinge;  // angle of the swing part (0 for a pure hinge), radians
};
KneeAngle knee_angle(const Q& local, bool left) {
    const V axis = cmu_knee_axis(left);
    const auto st = math::swing_twist(local, axis);
    const double s = st.twist.vec().dot(axis);
    return {2.0 * std::atan2(s, st.twist.w()), math::geodesic_angle(st.swing, Q::Identity())};
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Two-bone IK

static_assert(noexcept(skeleton::solve_two_bone_ik(std::declval<const V&>(), std::declval<const V&>(), std::declval<const V&>(),
                                                   std::declval<const V&>(), std::declval<const V&>())),
              "the IK solve is a hot-path noexcept call");

TEST_CASE("two-bone IK: known answers (right angle and 3-4-5 triangle)") {
    // Straight unit-length chain hanging down; target one down, one forward: the knee must bend
    // 90 degrees and sit at (0, 0, 1) with the pole forward (+Z).
    {
        const V root(0, 0, 0), mid(0, -1, 0), end(0, -2, 0), target(0, -1, 1);
        const auto r = skeleton::solve_two_bone_ik(root, mid, end, target, V(0, 0, 1));
        CHECK(r.clamp == skeleton::IkClamp::none);
        CHECK(r.flexion == doctest::Approx(math::pi<double> / 2).epsilon(1e-12));
        CHECK((r.mid - V(0, 0, 1)).norm() < 1e-12);
        CHECK((r.end - target).norm() < 1e-12);
        const auto a = apply(r, root, mid, end);
        CHECK((a.mid - V(0, 0, 1)).norm() < 1e-12);
        CHECK((a.end - target).norm() < 1e-12);
    }
    // Bones 3 and 4, target at distance 5 along +X, pole +Y: flexion 90 degrees, root angle
    // acos(0.6), knee at (1.8, 2.4, 0).
    {
        const V root(1, 2, 3);
        const V mid = root + V(0, -3, 0), end = mid + V(0, -4, 0);
        const auto r = skeleton::solve_two_bone_ik(root, mid, end, root + V(5, 0, 0), V(0, 1, 0));
        CHECK(r.clamp == skeleton::IkClamp::none);
        CHECK(r.flexion == doctest::Approx(math::pi<double> / 2).epsilon(1e-12));
        CHECK((r.mid - (root + V(1.8, 2.4, 0))).norm() < 1e-12);
        const auto a = apply(r, root, mid, end);
        CHECK((a.end - (root + V(5, 0, 0))).norm() < 1e-12);
        CHECK((a.mid - (root + V(1.8, 2.4, 0))).norm() < 1e-12);
    }
}

TEST_CASE("two-bone IK: random reachable targets are reached to 1e-9 with the knee on the pole side") {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> len(0.2, 1.0), unit(0.0, 1.0);
    skeleton::TwoBoneIkOptions<double> opt;
    int checked = 0;
    double worst = 0;
    for (int i = 0; i < 2000; ++i) {
        const double l1 = len(rng), l2 = len(rng);
        const V root = V(unit(rng), unit(rng), unit(rng)) * 4.0 - V(2, 2, 2);
        const V mid = root + random_unit(rng) * l1;
        const V end = mid + random_unit(rng) * l2;
        const double d_max = skeleton::two_bone_reach(l1, l2, opt.min_flexion);
        const double d_min = skeleton::two_bone_reach(l1, l2, opt.max_flexion);
        const double d_soft = d_max - opt.soft_band * (l1 + l2);
        const double d = d_min + (d_soft - d_min) * (0.001 + 0.998 * unit(rng));
        const V dir = random_unit(rng);
        const V pole = random_unit(rng);
        if (std::abs(pole.dot(dir)) > 0.99) continue;
        const auto r = skeleton::solve_two_bone_ik(root, mid, end, root + dir * d, pole, opt);
        REQUIRE(r.clamp == skeleton::IkClamp::none);
        const auto a = apply(r, root, mid, end);
        worst = std::max(worst, (a.end - (root + dir * d)).norm());
        CHECK((a.end - (root + dir * d)).norm() < 1e-9);
        CHECK((a.mid - r.mid).norm() < 1e-9);
        CHECK(std::abs((a.mid - root).norm() - l1) < 1e-12);
        CHECK(std::abs((a.end - a.mid).norm() - l2) < 1e-12);
        // The knee lies on the pole's side of the root->target line.
        const V pole_perp = pole - dir * dir.dot(pole);
        CHECK((a.mid - root).dot(pole_perp) > 0.0);
        // ... and in the plane spanned by that line and the pole.
        CHECK(std::abs((a.mid - root).dot(dir.cross(pole_perp).normalized())) < 1e-9);
        // Reported flexion = the angle between the bones.
        const double flex = std::acos(std::clamp((a.mid - root).normalized().dot((a.end - a.mid).normalized()), -1.0, 1.0));
        CHECK(r.flexion == doctest::Approx(flex).epsilon(1e-6));
        ++checked;
    }
    CHECK(checked > 1900);
    MESSAGE("random reachable targets: " << checked << " solved, worst end error " << worst << " m");
}

TEST_CASE("two-bone IK: unreachable targets are clamped without NaN, never past the limits") {
    const V root(0, 1, 0), mid(0.1, 0.6, 0.05), end(0.1, 0.1, 0.0);
    const double l1 = (mid - root).norm(), l2 = (end - mid).norm();
    skeleton::TwoBoneIkOptions<double> opt;
    opt.min_flexion = math::deg_to_rad(2.0);
    const double d_max = skeleton::two_bone_reach(l1, l2, opt.min_flexion);
    const double d_min = skeleton::two_bone_reach(l1, l2, opt.max_flexion);
    const V pole(0, 0, 1);
    struct Case {
        V target;
        skeleton::IkClamp expected;
    };
    const Case cases[] = {
        {root + V(0, -10, 0), skeleton::IkClamp::max_reach},  // far beyond reach
        {root + V(0.3, -0.9, 0.4) * 3.0, skeleton::IkClamp::max_reach},
        {root + V(0, -0.01, 0), skeleton::IkClamp::min_reach},  // closer than the folded chain
        {root, skeleton::IkClamp::min_reach},                  // at the root itself
        {root + V(0, 0, 1e-300), skeleton::IkClamp::min_reach},
    };
    for (const auto& c : cases) {
        const auto r = skeleton::solve_two_bone_ik(root, mid, end, c.target, pole, opt);
        CHECK(r.clamp == c.expected);
        CHECK(finite(r.upper_delta));
        CHECK(finite(r.lower_delta));
        CHECK(finite(r.mid));
        CHECK(finite(r.end));
        const auto a = apply(r, root, mid, end);
        CHECK((a.end - r.end).norm() < 1e-9);
        const double reach = (a.end - root).norm();
        CHECK(reach <= d_max + 1e-12);
        CHECK(reach >= d_min - 1e-9);
        CHECK(r.flexion >= opt.min_flexion - 1e-9);
        CHECK(r.flexion <= opt.max_flexion + 1e-9);
        if ((c.target - root).norm() > 1e-6) {  // the end stops on the root->target line
            const V dir = (c.target - root).normalized();
            CHECK(((a.end - root) - dir * (a.end - root).dot(dir)).norm() < 1e-9);
        }
    }
    // Zero-length bone: nothing changes, reported as degenerate.
    const auto dg = skeleton::solve_two_bone_ik(root, root, end, V(0, 0, 0), pole, opt);
    CHECK(dg.clamp == skeleton::IkClamp::degenerate);
    ENVMOTION_CHECK_QUAT_EQ(dg.upper_delta, Q::Identity(), 0.0);
}

TEST_CASE("two-bone IK: the soft limit is continuous, monotone and never exceeds full reach") {
    const V root(0, 0, 0), mid(0, -0.4, 0.02), end(0, -0.8, 0);
    const double l1 = (mid - root).norm(), l2 = (end - mid).norm();
    skeleton::TwoBoneIkOptions<double> opt;
    opt.soft_band = 0.02;
    const double d_max = l1 + l2, d_soft = d_max - 0.02 * (l1 + l2);
    double prev = 0;
    for (int i = 0; i <= 400; ++i) {
        const double d = 0.7 + 0.25 * i / 400.0;
        const auto r = skeleton::solve_two_bone_ik(root, mid, end, V(0, -d, 0), V(0, 0, 1), opt);
        const double reached = (r.end - root).norm();
        CHECK(reached >= prev - 1e-15);
        CHECK(reached <= d_max);
        if (d < d_soft) {
            CHECK(r.clamp == skeleton::IkClamp::none);
            CHECK(reached == doctest::Approx(d).epsilon(1e-12));
        } else {
            CHECK(r.clamped());
            // Documented bound of the miss inside the band: x - b tanh(x / b).
            const double b = d_max - d_soft, x = d - d_soft;
            CHECK(d - reached == doctest::Approx(x - b * std::tanh(x / b)).epsilon(1e-9));
        }
        prev = reached;
    }
}

TEST_CASE("two-bone IK: the pole picks the bending side") {
    const V root(0, 0, 0), mid(0, -0.5, 0), end(0, -1, 0), target(0, -0.8, 0);
    for (const V& pole : {V(0, 0, 1), V(0, 0, -1), V(1, 0, 0), V(-1, 0.3, 0)}) {
        const auto r = skeleton::solve_two_bone_ik(root, mid, end, target, pole);
        CHECK(r.clamp == skeleton::IkClamp::none);
        const auto a = apply(r, root, mid, end);
        CHECK((a.end - target).norm() < 1e-12);
        // Straight chain, target 0.8 away: the knee moves sqrt(0.25 - 0.16) = 0.3 off the line.
        const V side = (a.mid - V(0, -0.4, 0));
        CHECK(side.norm() == doctest::Approx(0.3).epsilon(1e-12));
        const V pole_perp = V(pole.x(), 0, pole.z()).normalized();
        CHECK(side.normalized().dot(pole_perp) == doctest::Approx(1.0).epsilon(1e-12));
    }
}

TEST_CASE("two-bone IK: float reaches targets to 1e-4 m") {
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> unit(0.f, 1.f);
    for (int i = 0; i < 200; ++i) {
        const math::Vec3<float> root(0, 1, 0);
        const math::Vec3<float> mid = root + math::Vec3<float>(0.1f * unit(rng), -0.42f, 0.05f * unit(rng));
        const math::Vec3<float> end = mid + math::Vec3<float>(0, -0.41f, -0.1f * unit(rng));
        const math::Vec3<float> target = root + math::Vec3<float>(0.2f * unit(rng) - 0.1f, -0.5f - 0.2f * unit(rng), 0.2f * unit(rng));
        const auto r = skeleton::solve_two_bone_ik(root, mid, end, target, math::Vec3<float>(0, 0, 1));
        const math::Vec3<float> m = root + r.upper_delta * (mid - root);
        const math::Vec3<float> e = m + r.lower_delta * (end - mid);
        CHECK((e - target).norm() < 1e-4f);
    }
}

// ---------------------------------------------------------------------------------------------
// Crouch targets on real walks

TEST_CASE("crouch: real walks keep their feet, knees bend forward, pelvis drops by the depth, head clears") {
    for (const char* name : {"07_01", "05_01", "02_01"}) {
        ENVMOTION_REQUIRE_DATA(path, std::string("mocap/cmu/") + name + ".bvh");
        const std::string take = name;
        CAPTURE(take);
        const auto clip = load_metres(path);
        const std::size_t F = clip.frames(), J = clip.joints();
        dataset::CrouchOptions<double> opt;
        opt.depth = 0.25;
        opt.blend_in_seconds = opt.blend_out_seconds = 0.3;
        opt.lead_distance = opt.lag_distance = 0.0;  // exactly the segment at full depth (counted below)
        opt.segments = {{F / 4, 3 * F / 4}};
        opt.ceiling = 1.10;  // standing head top ~1.44 m; lowered by 0.25 it still needs flexion
        opt.ceiling_margin = 0.05;
        // This low ceiling tests the head-top margin at the flexion limit; the head-joint margin
        // (which needs more flexion here than 80 degrees give) is checked in test_crouch_timing.cpp.
        opt.head_joint_margin = 0.0;
        const auto res = dataset::crouch_clip(clip, opt);
        const auto& rep = res.report;
        REQUIRE(res.clip.frames() == F);
        REQUIRE(res.weights.size() == F);

        const auto w0 = clip_world(clip);
        const auto w1 = clip_world(res.clip);
        const std::size_t head = *clip.skeleton().find("Head");
        const V head_top = clip.skeleton().end_site(head);
        double foot_err = 0, foot_ori = 0, toe_ori = 0, min_clear = 1e9, max_off_hinge = 0;
        double min_flex = 1e9, max_flex = -1e9, clamped_err = 0, unclamped_err = 0;
        std::size_t ramp_frames = 0, untouched = 0, clamped = 0;
        for (std::size_t f = 0; f < F; ++f) {
            const double w = res.weights[f];
            const bool in_segment = f >= F / 4 && f < 3 * F / 4;
            if (in_segment) CHECK(w == 1.0);
            for (const char* foot : {"LeftFoot", "RightFoot"}) {
                const std::size_t j = *clip.skeleton().find(foot);
                const double e = (w1[f * J + j].translation - w0[f * J + j].translation).norm();
                foot_err = std::max(foot_err, e);
                if (res.clamped[f]) {
                    ++clamped;
                    clamped_err = std::max(clamped_err, e);
                    CHECK(w < 1.0);  // reach is limited only where a ramp barely bends a straight leg
                } else {
                    unclamped_err = std::max(unclamped_err, e);
                }
                foot_ori = std::max(foot_ori, test::quat_angle(w1[f * J + j].rotation, w0[f * J + j].rotation));
            }
            for (const char* toe : {"LeftToeBase", "RightToeBase"}) {
                const std::size_t j = *clip.skeleton().find(toe);
                toe_ori = std::max(toe_ori, test::quat_angle(w1[f * J + j].rotation, w0[f * J + j].rotation));
            }
            // Pelvis: lowered by weight x depth, nothing else about the root changes.
            const V drop = clip.root_position(f) - res.clip.root_position(f);
            CHECK(std::abs(drop.y() - w * opt.depth) < 1e-12);
            CHECK(std::abs(drop.x()) + std::abs(drop.z()) == 0.0);
            if (in_segment) CHECK(std::abs(drop.y() - 0.25) < 1e-12);
            if (w == 0.0) {
                ++untouched;
                for (std::size_t j = 0; j < J; ++j) {
                    CHECK(res.clip.rotations(f)[j].coeffs() == clip.rotations(f)[j].coeffs());
                    CHECK(res.clip.translations(f)[j] == clip.translations(f)[j]);
                }
            } else {
                if (w < 1.0) ++ramp_frames;
                for (const bool left : {true, false}) {
                    const std::size_t j = *clip.skeleton().find(left ? "LeftLeg" : "RightLeg");
                    const auto before = knee_angle(clip.rotations(f)[j], left);
                    const auto after = knee_angle(res.clip.rotations(f)[j], left);
                    CHECK(after.flexion > 0.0);  // still bent forward: no flip, no hyper-extension
                    CHECK(after.flexion < math::deg_to_rad(150.0));
                    CHECK(after.flexion > before.flexion - 1e-9);  // lowering only bends it more
                    min_flex = std::min(min_flex, after.flexion);
                    max_flex = std::max(max_flex, after.flexion);
                    max_off_hinge = std::max(max_off_hinge, after.off_hinge - before.off_hinge);
                }
            }
            if (w == 1.0) min_clear = std::min(min_clear, *opt.ceiling - w1[f * J + head].apply(head_top).y());
        }
        MESSAGE(take << ": " << F << " frames, " << rep.full_frames << " full, " << ramp_frames << " ramp; foot error "
                     << foot_err << " m, foot/toe orientation " << foot_ori << "/" << toe_ori << " rad; knee flexion "
                     << math::rad_to_deg(min_flex) << ".." << math::rad_to_deg(max_flex) << " deg, off-hinge "
                     << max_off_hinge << " rad; head clearance " << min_clear << " m; max spine flexion "
                     << math::rad_to_deg(rep.max_spine_flexion) << " deg; IK reach limited in " << rep.clamped_frames
                     << " frame(s), foot error there " << clamped_err << " m");
        // The bar is 5 mm everywhere; where the reach was not limited the solve is exact
        // to rounding; where it was (soft band near full extension), the miss stays under 1 mm.
        CHECK(foot_err < 0.005);
        CHECK(unclamped_err < 1e-9);
        CHECK(clamped_err < 0.001);
        CHECK(clamped / 2 <= rep.clamped_frames);
        CHECK(rep.clamped_frames * 20 < rep.modified_frames);  // rare: under 5% of the frames
        CHECK(foot_ori < 1e-9);
        CHECK(toe_ori < 1e-9);
        // The knee stays the same pure hinge: no off-axis part beyond the input's own (~1e-6 rad,
        // 6-digit Euler angles; the solver uses the clip's mean hinge axis).
        CHECK(max_off_hinge < 1e-5);
        CHECK(min_clear >= opt.ceiling_margin - 1e-9);
        CHECK(rep.max_spine_flexion > 0.0);  // the ceiling needed flexion, not depth alone
        CHECK(ramp_frames > 0);
        CHECK(untouched > 0);
        // The report says what the test measured.
        CHECK(rep.knee_flips == 0);
        CHECK(rep.ceiling_unmet_frames == 0);
        CHECK(rep.max_foot_position_error == doctest::Approx(foot_err).epsilon(1e-3));
        CHECK(rep.min_head_clearance == doctest::Approx(min_clear).epsilon(1e-9));
        CHECK(rep.full_frames == 3 * F / 4 - F / 4);
        CHECK(rep.modified_frames == rep.full_frames + ramp_frames);

        // Ordinary BVH: format -> parse gives the same FK within 1e-6 m.
        const auto back = io::parse_bvh<double>(io::format_bvh(res.clip), std::string(name) + "_crouch.bvh");
        REQUIRE(back.frames() == F);
        const auto wb = clip_world(back);
        double rt = 0;
        for (std::size_t i = 0; i < wb.size(); ++i) rt = std::max(rt, (wb[i].translation - w1[i].translation).norm());
        CHECK(rt < 1e-6);
    }
}

TEST_CASE("crouch: ramps are smooth and monotone; whole-clip crouch without ceiling leaves the spine alone") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/07_01.bvh");
    const auto clip = load_metres(path);
    const std::size_t F = clip.frames();
    dataset::CrouchOptions<double> opt;
    opt.segments = {{100, 200}};
    opt.blend_in_seconds = 0.25;
    opt.blend_out_seconds = 0.5;
    opt.lead_distance = opt.lag_distance = 0.0;  // ramps right at the segment (lead/lag: test_crouch_timing.cpp)
    const auto w = dataset::crouch_weights(F, clip.frame_time(), opt);
    std::size_t in = 0, out = 0;
    for (std::size_t f = 1; f < 100; ++f) CHECK(w[f] >= w[f - 1]);
    for (std::size_t f = 201; f < F; ++f) CHECK(w[f] <= w[f - 1]);
    for (std::size_t f = 0; f < F; ++f) {
        if (f < 100 && w[f] > 0) ++in;
        if (f >= 200 && w[f] > 0) ++out;
    }
    // 0.25 s and 0.5 s of ramp: 30 and 60 frames (the CMU frame time is 0.0083333 s, a hair
    // under 1/120, so the 30th frame before the segment is still just inside the ramp).
    CHECK(in == 30);
    CHECK(out == 60);
    CHECK(w[99] > 0.99);
    CHECK(w[70] < 0.01);

    dataset::CrouchOptions<double> whole;
    whole.depth = 0.2;
    const auto res = dataset::crouch_clip(clip, whole);
    CHECK(res.report.full_frames == F);
    CHECK(res.report.max_spine_flexion == 0.0);
    CHECK(res.report.knee_flips == 0);
    CHECK(res.report.max_foot_position_error < 1e-9);
    for (const char* j : {"LowerBack", "Spine", "Spine1", "Neck", "Neck1", "Head", "LeftArm"}) {
        const std::size_t k = *clip.skeleton().find(j);
        for (std::size_t f = 0; f < F; f += 7) CHECK(res.clip.rotations(f)[k].coeffs() == clip.rotations(f)[k].coeffs());
    }
}

TEST_CASE("crouch: bad options and clips fail with messages naming what is wrong") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/07_01.bvh");
    const auto clip = load_metres(path);
    dataset::CrouchOptions<double> opt;
    opt.left.lower = "LeftKnee";
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::crouch_clip(clip, opt),
                                       "option left.lower: joint 'LeftKnee' not found in the skeleton (joints: Hips, LHipJoint");
    opt = {};
    opt.right.foot = "RightToeBase";
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::crouch_clip(clip, opt),
                                       "option right: expected foot 'RightToeBase' to be a child of 'RightLeg', its parent is 'RightFoot'");
    opt = {};
    opt.depth = -0.1;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::crouch_clip(clip, opt), "option depth: expected a finite number >= 0");
    opt = {};
    opt.ceiling = 1.2;
    opt.flexion = {{"LeftArm", 1.0}};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::crouch_clip(clip, opt),
                                       "joint 'LeftArm' is not on the path from the root to head joint 'Head'");
    opt = {};
    opt.weights = {0.5, 0.5};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::crouch_clip(clip, opt), "option weights has 2 entries, expected one per frame");
    opt = {};
    opt.segments = {{10, 100000}};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::crouch_clip(clip, opt), "segment 0 = frames [10, 100000)");
    opt = {};
    const auto units = skeleton::drop_first_frame(io::read_bvh<double>(path));  // not scaled to metres
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::crouch_clip(units, opt), "scale the clip to metres first");
}

TEST_CASE("crouch: a per-frame weight curve replaces the segments") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/05_01.bvh");
    const auto clip = load_metres(path);
    dataset::CrouchOptions<double> opt;
    opt.depth = 0.3;
    opt.weights.resize(clip.frames());
    for (std::size_t f = 0; f < clip.frames(); ++f)
        opt.weights[f] = 0.5 - 0.5 * std::cos(2.0 * math::pi<double> * static_cast<double>(f) / static_cast<double>(clip.frames()));
    const auto res = dataset::crouch_clip(clip, opt);
    for (std::size_t f = 0; f < clip.frames(); f += 11)
        CHECK(clip.root_position(f).y() - res.clip.root_position(f).y() == doctest::Approx(0.3 * opt.weights[f]).epsilon(1e-12));
    CHECK(res.report.knee_flips == 0);
    CHECK(res.report.max_foot_position_error < 1e-9);
}

// ---------------------------------------------------------------------------------------------
// Low-posture labels on real clips

TEST_CASE("low postures: 01_05 and 01_13 go under, the upright walks 07_01..07_11 never do") {
    // Threshold from the measured head-joint heights (printed below): the lowest frame of any
    // upright walk 07_01..07_11 is at 1.27 m, the playground clips spend about 5% of their frames
    // under 0.95 m. 1.0 m (75% of the standing head height of ~1.33 m) leaves 0.27 m of margin
    // above the walks and still catches the "go under" postures.
    constexpr double threshold = 1.0;
    auto pct = [](std::vector<double> v, double p) {
        std::sort(v.begin(), v.end());
        return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
    };
    for (const char* name : {"01_05", "01_13"}) {
        ENVMOTION_REQUIRE_DATA(path, std::string("mocap/cmu/") + name + ".bvh");
        const std::string take = name;
        CAPTURE(take);
        const auto clip = load_metres(path);
        const auto lab = dataset::label_low_postures(clip, threshold);
        MESSAGE(take << " head height (m) min/p1/p5/p25/p50/max: " << pct(lab.head_height, 0) << " "
                     << pct(lab.head_height, 0.01) << " " << pct(lab.head_height, 0.05) << " " << pct(lab.head_height, 0.25)
                     << " " << pct(lab.head_height, 0.5) << " " << pct(lab.head_height, 1.0) << "; below " << threshold
                     << " m: " << lab.low_frames << " of " << clip.frames() << " frames in " << lab.segments.size()
                     << " segment(s)");
        CHECK(lab.low_frames > 60);  // more than half a second in total
        REQUIRE(!lab.segments.empty());
        std::size_t sum = 0;
        for (const auto& s : lab.segments) {
            sum += s.end - s.first;
            CHECK(s.min_head_height < threshold);
            for (std::size_t f = s.first; f < s.end; ++f) CHECK(lab.low[f] == 1);
            if (s.first > 0) CHECK(lab.low[s.first - 1] == 0);
            if (s.end < clip.frames()) CHECK(lab.low[s.end] == 0);
        }
        CHECK(sum == lab.low_frames);
        CHECK(pct(lab.head_height, 0.01) < 0.9);
    }
    double lowest = 1e9;
    for (int take = 1; take <= 11; ++take) {
        const std::string name = std::string("07_") + (take < 10 ? "0" : "") + std::to_string(take);
        ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/" + name + ".bvh");
        CAPTURE(name);
        const auto lab = dataset::label_low_postures(load_metres(path), threshold);
        CHECK(lab.low_frames == 0);
        CHECK(lab.segments.empty());
        lowest = std::min(lowest, *std::min_element(lab.head_height.begin(), lab.head_height.end()));
    }
    MESSAGE("upright walks 07_01..07_11: lowest head height " << lowest << " m");
    CHECK(lowest > 1.2);
    // A procedural crouch of a walk is labelled low where it is crouched deep enough.
    ENVMOTION_REQUIRE_DATA(walk, "mocap/cmu/07_01.bvh");
    dataset::CrouchOptions<double> opt;
    opt.depth = 0.3;
    opt.ceiling = 1.05;
    const auto crouched = dataset::crouch_clip(load_metres(walk), opt);
    const auto lab = dataset::label_low_postures(crouched.clip, threshold);
    CHECK(lab.low_frames == crouched.clip.frames());
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::label_low_postures(crouched.clip, threshold, "Skull"),
                                       "joint 'Skull' not found");
}
