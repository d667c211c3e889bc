// Evaluation metrics on constructed cases with known answers, and on a real CMU clip.
// SPDX-License-Identifier: MIT
#include <envmotion/io/bvh.hpp>
#include <envmotion/runtime/metrics.hpp>
#include <envmotion/skeleton/clip_ops.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>
#include <envmotion/skeleton/joint_map.hpp>
#include <envmotion/skeleton/skeleton_builder.hpp>

#include "test_support.hpp"

#include <cmath>
#include <limits>
#include <random>

using namespace envmotion;
using namespace envmotion::runtime;
using envmotion::test::joint_index;
using V = math::Vec3<double>;
using Q = math::Quat<double>;

namespace {

// CMU-31 names and parents with simple offsets (metres); Head has a 0.1 m End Site straight up.
skeleton::Skeleton<double> cmu31_skeleton() {
    const auto& js = skeleton::joint_sets::cmu31;
    skeleton::SkeletonBuilder<double> b;
    for (std::size_t j = 0; j < js.size(); ++j) {
        const int p = js.parents[j];
        b.add_joint(std::string(js.names[j]), p < 0 ? std::nullopt : std::optional<std::size_t>(static_cast<std::size_t>(p)),
                    p < 0 ? V::Zero() : V(0.01 * double(j % 3), 0.1, 0.0),
                    skeleton::SkeletonBuilder<double>::bvh_default_channels(p < 0));
    }
    b.set_end_site(*js.index_of("Head"), V(0, 0.1, 0));
    return b.build();
}

// A motion of `frames` frames where every joint sits at a fixed random place 0.5-1.5 m high and
// has a fixed random rotation (not FK-consistent: the metrics only compare values).
Motion<double> static_motion(std::size_t frames, std::size_t joints, unsigned seed = 1) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1, 1);
    std::vector<V> p(joints);
    std::vector<Q> q(joints);
    for (std::size_t j = 0; j < joints; ++j) {
        p[j] = V(u(rng), 1.0 + 0.5 * u(rng), u(rng));
        q[j] = Q(u(rng), u(rng), u(rng), u(rng)).normalized();
    }
    Motion<double> m;
    m.frames = frames;
    m.joints = joints;
    for (std::size_t f = 0; f < frames; ++f) {
        m.positions.insert(m.positions.end(), p.begin(), p.end());
        m.rotations.insert(m.rotations.end(), q.begin(), q.end());
    }
    return m;
}


skeleton::Clip<double> real_clip(const std::filesystem::path& p) {
    auto c = skeleton::scaled(skeleton::drop_first_frame(io::read_bvh<double>(p)), 0.056444);
    return skeleton::resample(c, 30.0);
}

}  // namespace

TEST_CASE("metrics: CMU-31 joint groups by name partition the skeleton") {
    const auto s = cmu31_skeleton();
    const auto g = cmu31_joint_groups(s);
    CHECK(g.all.size() == 31);
    CHECK(g.root == std::vector<std::size_t>{0});
    CHECK(g.lower.size() == 10);
    CHECK(g.upper.size() == 20);
    std::vector<std::string> lower;
    for (auto j : g.lower) lower.push_back(s.name(j));
    CHECK(lower == std::vector<std::string>{"LHipJoint", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase",
                                            "RHipJoint", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"});
    CHECK(std::find(g.upper.begin(), g.upper.end(), joint_index(s, "Head")) != g.upper.end());
    CHECK(std::find(g.upper.begin(), g.upper.end(), joint_index(s, "LowerBack")) != g.upper.end());
    CHECK(std::find(g.lower.begin(), g.lower.end(), joint_index(s, "RightToeBase")) != g.lower.end());
    CHECK(foot_joints(s) == std::vector<std::size_t>{joint_index(s, "LeftFoot"), joint_index(s, "LeftToeBase"), joint_index(s, "RightFoot"), joint_index(s, "RightToeBase")});

    skeleton::SkeletonBuilder<double> b;
    b.add_joint("root", std::nullopt, V::Zero(), {});
    const auto other = b.build();
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(cmu31_joint_groups(other), "has no joint 'Hips' (it has 1 joints, first 'root')");
    const std::array<std::string_view, 1> both{"Hips"};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(joint_groups(s, both, both), "both root and lower body");
}

TEST_CASE("metrics: identical motion has zero errors; a 10 cm shift is exactly 10 cm MPJPE and 0 MPJRE") {
    const auto s = cmu31_skeleton();
    const auto g = cmu31_joint_groups(s);
    const auto gt = static_motion(40, s.size());
    const auto e0 = mpjpe_cm(s, g, gt.view(), gt.view());
    const auto r0 = mpjre_deg(s, g, gt.view(), gt.view());
    // Positions: exactly 0. Rotations: q^-1 * q is the identity only up to rounding when the
    // compiler contracts the quaternion product into FMAs (-march=native): zero to 1e-12 degrees.
    for (double v : {e0.all, e0.upper, e0.lower, e0.root}) CHECK(v == 0.0);
    for (double v : {r0.all, r0.upper, r0.lower, r0.root}) CHECK(std::abs(v) < 1e-12);

    auto shifted = gt;
    for (auto& p : shifted.positions) p += V(0.06, 0.0, -0.08);  // |shift| = 0.1 m
    const auto e = mpjpe_cm(s, g, shifted.view(), gt.view());
    for (double v : {e.all, e.upper, e.lower, e.root}) CHECK(v == doctest::Approx(10.0).epsilon(1e-12));
    const auto r = mpjre_deg(s, g, shifted.view(), gt.view());
    CHECK(std::abs(r.all) < 1e-12);

    // A shift of one joint only: that joint's group carries it, diluted by the group size.
    auto one = gt;
    for (std::size_t f = 0; f < one.frames; ++f) one.positions[f * one.joints + joint_index(s, "LeftFoot")] += V(0, 0.2, 0);
    const auto e1 = mpjpe_cm(s, g, one.view(), gt.view());
    CHECK(e1.all == doctest::Approx(20.0 / 31));
    CHECK(e1.lower == doctest::Approx(20.0 / 10));
    CHECK(e1.upper == 0.0);
    CHECK(e1.root == 0.0);
}

TEST_CASE("metrics: rotating one joint by a known angle gives MPJRE = angle / J") {
    const auto s = cmu31_skeleton();
    const auto g = cmu31_joint_groups(s);
    const auto gt = static_motion(25, s.size(), 7);
    for (double deg : {5.0, 30.0, 170.0}) {
        auto pred = gt;
        const Q turn(Eigen::AngleAxisd(math::deg_to_rad(deg), V(1, 2, -0.5).normalized()));
        for (std::size_t f = 0; f < pred.frames; ++f) {
            auto& q = pred.rotations[f * pred.joints + joint_index(s, "LeftArm")];
            q = q * turn;
            if (f % 2) q.coeffs() = -q.coeffs();  // the same rotation: must not count
        }
        const auto r = mpjre_deg(s, g, pred.view(), gt.view());
        CHECK(r.all == doctest::Approx(deg / 31).epsilon(1e-9));
        CHECK(r.upper == doctest::Approx(deg / 20).epsilon(1e-9));
        CHECK(r.lower == doctest::Approx(0.0).epsilon(1e-9));
        CHECK(r.root == doctest::Approx(0.0).epsilon(1e-9));
    }
    auto pred = gt;
    for (std::size_t f = 0; f < pred.frames; ++f) pred.rotations[f * pred.joints] = pred.rotations[f * pred.joints] * Q(Eigen::AngleAxisd(0.5, V::UnitY()));
    const auto r = mpjre_deg(s, g, pred.view(), gt.view());
    CHECK(r.root == doctest::Approx(math::rad_to_deg(0.5)));
    CHECK(r.all == doctest::Approx(math::rad_to_deg(0.5) / 31));
}

TEST_CASE("metrics: sizes are checked and the messages say what was expected") {
    const auto s = cmu31_skeleton();
    const auto g = cmu31_joint_groups(s);
    const auto a = static_motion(10, s.size());
    const auto b = static_motion(11, s.size());
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(mpjpe_cm(s, g, a.view(), b.view()), "prediction has 10 frames, ground truth 11");
    auto c = a;
    c.positions.pop_back();
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(mpjre_deg(s, g, c.view(), a.view()), "expected 310 rotations and positions");
    const auto d = static_motion(10, 5);
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(mpjpe_cm(s, g, d.view(), a.view()), "expected 31 joints (the skeleton's), found 5");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(jitter(a.view(), 0.0), "expected fps > 0");
}

TEST_CASE("metrics: jitter is 0 for constant velocity and 6a for the cubic a t^3") {
    const std::size_t F = 20, J = 3;
    const double fps = 30, dt = 1 / fps;
    Motion<double> m = static_motion(F, J);
    for (std::size_t f = 0; f < F; ++f) m.positions[f * J + 1] = V(0.5, 1, 0) + V(1.3, 0, -0.7) * (double(f) * dt);
    CHECK(jitter(m.view(), fps).mean == doctest::Approx(0.0).epsilon(1e-6));
    CHECK(jitter(m.view(), fps).samples == F - 3);
    // Constant acceleration (parabola) has zero jerk too.
    for (std::size_t f = 0; f < F; ++f) m.positions[f * J + 2] = V(0, 0.5 * 9.81 * std::pow(double(f) * dt, 2), 0);
    CHECK(std::abs(jitter(m.view(), fps).mean) < 1e-6);
    // x(t) = a t^3: third derivative 6a, the third difference over dt^3 is exact.
    const double a = 2.5;
    for (std::size_t f = 0; f < F; ++f) m.positions[f * J + 0] = V(a * std::pow(double(f) * dt, 3), 1, 0);
    CHECK(jitter(m.view(), fps).mean == doctest::Approx(6 * a / double(J)).epsilon(1e-6));
    // Too short: undefined.
    const auto short_m = static_motion(3, J);
    CHECK(std::isnan(jitter(short_m.view(), fps).mean));
    CHECK(jitter(short_m.view(), fps).samples == 0);
}

TEST_CASE("metrics: a foot dragged along the floor skates; a lifted or slow foot does not") {
    const auto s = cmu31_skeleton();
    const auto feet = foot_joints(s);
    const std::size_t toe = joint_index(s, "LeftToeBase"), F = 30;
    auto base = static_motion(F, s.size());  // every joint >= 0.5 m high: no contact at all
    CHECK(foot_skating(base.view(), feet).skating_frames == 0);
    CHECK(foot_skating(base.view(), feet).frames == F - 1);

    const auto move_toe = [&](double height, double step) {
        auto m = base;
        for (std::size_t f = 0; f < F; ++f) m.positions[f * m.joints + toe] = V(0.3 + step * double(f), height, 0.1);
        return foot_skating(m.view(), feet);
    };
    const auto dragged = move_toe(0.02, 0.03);
    CHECK(dragged.skating_frames == F - 1);
    CHECK(dragged.share() == 1.0);
    CHECK(move_toe(0.08, 0.03).skating_frames == 0);   // lifted: above 5 cm
    CHECK(move_toe(0.02, 0.02).skating_frames == 0);   // slow: 2 cm per frame
    CHECK(move_toe(0.02, 0.0).skating_frames == 0);    // planted
    CHECK(move_toe(0.049, 0.026).skating_frames == F - 1);

    // Dragged for frames 0..10, then lifted: 10 skating pairs; the lift-off pair (10 -> 11) does not count.
    auto m = base;
    for (std::size_t f = 0; f < F; ++f)
        m.positions[f * m.joints + joint_index(s, "RightFoot")] = V(0.03 * double(f), f <= 10 ? 0.01 : 0.2, 0.4);
    const auto r = foot_skating(m.view(), feet);
    CHECK(r.skating_frames == 10);
    CHECK(r.share() == doctest::Approx(10.0 / double(F - 1)));
    // Heights are measured from the floor option: with the floor at -0.05 the toe at y = 0.02 is
    // 0.07 above it, out of contact range.
    SkatingOptions o;
    o.floor_height = -0.05;  // toe at 0.02 is 0.07 above this floor: not in contact range
    auto d = base;
    for (std::size_t f = 0; f < F; ++f) d.positions[f * d.joints + toe] = V(0.03 * double(f), 0.02, 0);
    CHECK(foot_skating(d.view(), feet, o).skating_frames == 0);
    o.distance_threshold = 0.05;
    o.floor_height = 0;
    CHECK(foot_skating(d.view(), feet, o).skating_frames == 0);  // 3 cm < 5 cm threshold
}

TEST_CASE("metrics: head top from the End Site follows the world rotation; posture and penetration counts") {
    const auto s = cmu31_skeleton();
    const std::size_t head = joint_index(s, "Head");
    auto m = static_motion(4, s.size());
    for (auto& q : m.rotations) q = Q::Identity();
    for (std::size_t f = 0; f < 4; ++f) m.positions[f * m.joints + head] = V(0, 1.5, 0);
    m.rotations[1 * m.joints + 0] = Q(Eigen::AngleAxisd(math::pi<double>, V::UnitX()));           // root flipped: site points down
    m.rotations[2 * m.joints + joint_index(s, "Neck1")] = Q(Eigen::AngleAxisd(math::pi<double> / 2, V::UnitZ()));  // site sideways
    m.rotations[3 * m.joints + head] = Q(Eigen::AngleAxisd(math::pi<double> / 3, V::UnitX()));      // tilted 60 deg
    const auto h = head_top_heights(s, m.view());
    REQUIRE(h.size() == 4);
    CHECK(h[0] == doctest::Approx(1.6));
    CHECK(h[1] == doctest::Approx(1.4));
    CHECK(h[2] == doctest::Approx(1.5));
    CHECK(h[3] == doctest::Approx(1.55));
    HeadOptions no_site;
    no_site.use_end_site = false;
    no_site.radius = 0.12;
    CHECK(head_top_heights(s, m.view(), no_site)[1] == doctest::Approx(1.62));
    no_site.joint = "Skull";
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(head_top_heights(s, m.view(), no_site), "no joint 'Skull'");

    // Posture: standing head top 1.70, threshold 0.10 -> crouch below 1.60.
    const std::vector<double> tops{1.70, 1.65, 1.59, 1.40, 1.72, 1.30, 1.61};
    const std::vector<unsigned char> expect{0, 0, 0, 1, 1, 1, 1};
    const auto p = posture_accuracy(tops, expect, 1.70, 0.10);
    CHECK(p.upright_as_upright == 2);
    CHECK(p.upright_as_crouch == 1);
    CHECK(p.crouch_as_crouch == 2);
    CHECK(p.crouch_as_upright == 2);
    CHECK(p.frames() == 7);
    CHECK(p.accuracy() == doctest::Approx(4.0 / 7));
    CHECK(p.crouch_recall() == doctest::Approx(0.5));
    CHECK(posture_accuracy(tops, {}, 1.7, 0.1).frames() == 0);
    CHECK(std::isnan(posture_accuracy(tops, {}, 1.7, 0.1).accuracy()));
    const std::vector<unsigned char> short_labels{0, 1};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(posture_accuracy(tops, short_labels, 1.7, 0.1), "expected 7 expected-posture labels");

    // Penetration: only frames with a ceiling count.
    const double none = std::numeric_limits<double>::quiet_NaN();
    const std::vector<double> ceiling{none, 1.60, 1.60, 1.50, 1.50, none, 1.55};
    const auto pen = head_penetration(tops, ceiling);
    CHECK(pen.ceiling_frames == 5);
    CHECK(pen.penetrating_frames == 3);  // 1.65 > 1.60, 1.72 > 1.50, 1.61 > 1.55; 1.59 and 1.40 clear
    CHECK(pen.share() == doctest::Approx(0.6));
    CHECK(pen.max_depth == doctest::Approx(0.22));
    CHECK(pen.mean_depth == doctest::Approx((0.05 + 0.22 + 0.06) / 3));
    CHECK(head_penetration(tops, ceiling, 0.055).penetrating_frames == 2);
    CHECK(head_penetration(tops, {}).ceiling_frames == 0);
    CHECK(std::isnan(head_penetration(tops, {}).share()));
}

TEST_CASE("metrics: evaluate, combine frame-weighted, JSON round trip and the markdown table") {
    const auto s = cmu31_skeleton();
    const auto g = cmu31_joint_groups(s);
    const std::size_t head = joint_index(s, "Head"), F = 20;
    auto gt = static_motion(F, s.size(), 3);
    for (auto& q : gt.rotations) q = Q::Identity();
    for (std::size_t f = 0; f < F; ++f) gt.positions[f * gt.joints + head] = V(0, f < 10 ? 1.6 : 1.4, 0);  // head top 1.7 / 1.5
    auto pred = gt;
    for (std::size_t f = 10; f < F; ++f) pred.positions[f * pred.joints + head] = V(0, 1.6, 0);  // does not crouch
    std::vector<unsigned char> expect(F, 0);
    std::vector<double> ceiling(F, std::numeric_limits<double>::quiet_NaN());
    for (std::size_t f = 10; f < F; ++f) {
        expect[f] = 1;
        ceiling[f] = 1.55;
    }
    EvalContext ctx;
    ctx.fps = 30;
    ctx.expected_crouch = expect;
    ctx.ceiling = ceiling;
    const auto m = evaluate(s, g, pred.view(), gt.view(), ctx);
    CHECK(m.frames == F);
    CHECK(m.standing_head_top == doctest::Approx(1.7));  // median over the expected-upright frames
    CHECK(m.mpjpe_cm.all == doctest::Approx(20.0 * 10 / (F * 31.0)));
    CHECK(m.mpjpe_cm.upper == doctest::Approx(20.0 * 10 / (F * 20.0)));
    CHECK(m.mpjre_deg.all == 0.0);
    CHECK(m.posture.accuracy() == doctest::Approx(0.5));
    CHECK(m.posture_gt.accuracy() == 1.0);
    CHECK(m.penetration.share() == 1.0);
    CHECK(m.penetration.mean_depth == doctest::Approx(0.15));
    CHECK(m.penetration_gt.penetrating_frames == 0);
    CHECK(m.skating.frames == F - 1);
    // Jitter: the ground-truth head steps down 0.2 m at frame 10; a step's third differences are
    // d, -2d, d in frames 10, 11, 12, each times fps^3 = 27000; every other joint is still.
    CHECK(m.jitter_gt.mean == doctest::Approx((0.2 + 0.4 + 0.2) * 27000.0 / (double(F - 3) * 31)));
    CHECK(std::abs(m.jitter.mean) < 1e-9);  // still joints: p - 3p + 3p - p rounds to ~1e-16 m

    // Counterfactual: sensor off keeps the head at 1.7 top everywhere; sensor on = gt.
    auto cf = counterfactual(s, g, gt.view(), pred.view(), gt.view(), ceiling);
    CHECK(cf.ceiling_frames == 10);
    CHECK(cf.head_change_ceiling == doctest::Approx(-0.2));
    CHECK(cf.head_change == doctest::Approx(-0.1));
    CHECK(cf.upper_mpjpe_on == 0.0);
    CHECK(cf.upper_mpjpe_off == doctest::Approx(m.mpjpe_cm.upper));
    CHECK(cf.upper_mpjpe_change() == doctest::Approx(-m.mpjpe_cm.upper));

    // Combining: the second part is the identical motion over 5 frames.
    auto small = static_motion(5, s.size(), 9);
    EvalContext ctx2;
    const auto m2 = evaluate(s, g, small.view(), small.view(), ctx2);
    CHECK(m2.mpjpe_cm.all == 0.0);
    CHECK(m2.posture.frames() == 0);
    auto m1 = m;
    m1.counterfactual = cf;
    const std::vector<EvalMetrics> parts{m1, m2};
    const auto c = combine(parts);
    CHECK(c.frames == F + 5);
    CHECK(c.mpjpe_cm.all == doctest::Approx(m.mpjpe_cm.all * double(F) / double(F + 5)));
    CHECK(c.jitter.samples == (F - 3) + 2);
    CHECK(c.jitter_gt.mean == doctest::Approx(m.jitter_gt.mean * double(F - 3) / double(F - 3 + 2)));
    CHECK(c.skating.frames == (F - 1) + 4);
    CHECK(c.posture.frames() == F);
    CHECK(c.posture.accuracy() == doctest::Approx(0.5));
    CHECK(c.penetration.ceiling_frames == 10);
    CHECK(c.penetration.mean_depth == doctest::Approx(0.15));
    REQUIRE(c.counterfactual);
    CHECK(c.counterfactual->head_change_ceiling == doctest::Approx(-0.2));
    CHECK(!combine(std::span<const EvalMetrics>(parts).subspan(1)).counterfactual);

    // JSON: NaN -> null, and back.
    const auto j = to_json(c);
    CHECK(j["mpjpe_cm"]["all"].get<double>() == doctest::Approx(c.mpjpe_cm.all));
    CHECK(j["head_penetration"]["ground_truth"]["mean_depth_m"].is_null());
    const auto text = j.dump(2);
    const auto back = eval_metrics_from_json(nlohmann::ordered_json::parse(text));
    CHECK(to_json(back).dump() == j.dump());
    auto broken = j;
    broken["posture"]["predicted"].erase("crouch_as_upright");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(eval_metrics_from_json(broken), "posture.predicted.crouch_as_upright");
    broken = j;
    broken["mpjre_deg"]["lower"] = "x";
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(eval_metrics_from_json(broken), "mpjre_deg.lower: expected a number or null");

    // Markdown: rows = metrics, columns = methods + ground truth.
    const std::vector<NamedMetrics> methods{{"envmotion", c}, {"no | sensor", m2}};
    const auto md = markdown_table(methods);
    CHECK(md.rfind("| metric | envmotion | no \\| sensor | ground truth |\n|---|---:|---:|---:|\n", 0) == 0);
    char row[160];
    std::snprintf(row, sizeof row, "| MPJPE all (cm) | %.2f | 0.00 |  |\n", c.mpjpe_cm.all);
    CHECK(md.find(row) != std::string::npos);
    CHECK(md.find("| posture accuracy (%) | 50.00 | n/a | 100.00 |\n") != std::string::npos);
    CHECK(md.find("| sensor on-off: head height under ceilings (cm) | -20.00 | n/a |  |\n") != std::string::npos);
    CHECK(md.find("| frames | 25 | 5 | 25 |\n") != std::string::npos);
    CHECK(std::count(md.begin(), md.end(), '\n') == 2 + 16 + 1);
    const auto all = to_json(std::span<const NamedMetrics>(methods));
    CHECK(all["methods"].size() == 2);
    CHECK(all["methods"][1]["name"] == "no | sensor");
}

TEST_CASE("metrics: a real CMU clip against itself, shifted, and its head top against FK") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/07_01.bvh");
    const auto clip = real_clip(path);
    const auto& s = clip.skeleton();
    const auto g = cmu31_joint_groups(s);
    const auto gt = motion_from_clip(clip);
    EvalContext ctx;
    const auto same = evaluate(s, g, gt.view(), gt.view(), ctx);
    for (double v : {same.mpjpe_cm.all, same.mpjpe_cm.upper, same.mpjpe_cm.lower, same.mpjpe_cm.root, same.mpjre_deg.all})
        CHECK(std::abs(v) < 1e-12);  // rotations: zero up to FMA rounding
    CHECK(same.jitter.mean == same.jitter_gt.mean);
    CHECK(same.jitter.mean > 0);
    CHECK(same.skating.skating_frames == same.skating_gt.skating_frames);

    // Shifting the root translation by 10 cm (FK moves every joint with it).
    auto moved = clip;
    for (std::size_t f = 0; f < moved.frames(); ++f) moved.translations(f)[0] += V(0, 0.1, 0);
    const auto shifted = motion_from_clip(moved);
    const auto e = mpjpe_cm(s, g, shifted.view(), gt.view());
    CHECK(e.all == doctest::Approx(10.0).epsilon(1e-9));
    CHECK(e.lower == doctest::Approx(10.0).epsilon(1e-9));
    CHECK(std::abs(mpjre_deg(s, g, shifted.view(), gt.view()).all) < 1e-12);
    CHECK(jitter(shifted.view(), 30).mean == doctest::Approx(same.jitter_gt.mean));

    // Head top: this file's rotation chain against full FK and the End Site transform.
    const auto h = head_top_heights(s, gt.view());
    std::vector<math::Transform<double>> world(s.size());
    const std::size_t head = *s.find("Head");
    for (std::size_t f = 0; f < clip.frames(); f += 7) {
        skeleton::forward_kinematics(s, clip.rotations(f), clip.translations(f), std::span<math::Transform<double>>(world));
        CHECK(h[f] == doctest::Approx(skeleton::end_site_position(s, std::span<const math::Transform<double>>(world), head).y()).epsilon(1e-12));
    }
    // A walking subject is upright: a plausible standing head top, few crouch labels.
    CHECK(same.standing_head_top > 1.4);
    CHECK(same.standing_head_top < 2.0);
}

TEST_CASE("metrics: float motions (the driver's scalar) give the same answers") {
    const auto sd = cmu31_skeleton();
    skeleton::SkeletonBuilder<float> b;
    for (std::size_t j = 0; j < sd.size(); ++j)
        b.add_joint(sd.name(j), sd.parent(j) < 0 ? std::nullopt : std::optional<std::size_t>(static_cast<std::size_t>(sd.parent(j))),
                    sd.offset(j).cast<float>(), std::vector<skeleton::Channel>(sd.channels(j).begin(), sd.channels(j).end()));
    b.set_end_site(*sd.find("Head"), math::Vec3<float>(0, 0.1f, 0));
    const auto s = b.build();
    const auto g = cmu31_joint_groups(s);
    const auto gd = static_motion(12, s.size(), 5);
    Motion<float> gt;
    gt.frames = gd.frames;
    gt.joints = gd.joints;
    for (const auto& p : gd.positions) gt.positions.push_back(p.cast<float>());
    for (const auto& q : gd.rotations) gt.rotations.push_back(q.cast<float>());
    auto pred = gt;
    for (auto& p : pred.positions) p += math::Vec3<float>(0, 0.1f, 0);
    const auto m = evaluate(s, g, pred.view(), gt.view(), EvalContext{});
    CHECK(m.mpjpe_cm.all == doctest::Approx(10.0).epsilon(1e-5));
    CHECK(m.mpjre_deg.all == 0.0);
    CHECK(m.penetration.ceiling_frames == 0);
    const auto hd = head_top_heights(sd, gd.view()), hf = head_top_heights(s, gt.view());
    for (std::size_t f = 0; f < hd.size(); ++f) CHECK(hf[f] == doctest::Approx(hd[f]).epsilon(1e-5));
}
