// Delay estimation by normalised cross-correlation: synthetic known answers and real clips with injected delays.
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/dataset.hpp>
#include <envmotion/dataset/delay.hpp>
#include <envmotion/dataset/operator_sim.hpp>
#include <envmotion/io/bvh.hpp>
#include <envmotion/skeleton/clip_ops.hpp>

#include "test_support.hpp"

#include <random>
#include <sstream>

using namespace envmotion;

namespace {
skeleton::Clip<double> load_clip_30fps(const std::filesystem::path& p) {
    auto c = skeleton::drop_zero_frames(skeleton::drop_first_frame(io::read_bvh<double>(p)));
    return skeleton::resample(skeleton::scaled(c, 0.056444), 30.0);
}
std::vector<double> upper_speed(const dataset::OperatorRecording<double>& rec) {
    return dataset::kinect_upper_body_speed<double>(rec.positions, rec.states);
}
}  // namespace

TEST_CASE("delay: synthetic signal shifted by a known lag, integer and fractional") {
    std::mt19937 rng(1);
    std::normal_distribution<double> n(0.0, 1.0);
    std::vector<double> base(400);
    for (auto& v : base) v = n(rng);
    const auto target = dataset::smooth<double>(base, 3);
    for (long lag : {0L, 1L, 7L, 18L, -5L}) {
        std::vector<double> op(target.size());
        for (std::size_t f = 0; f < op.size(); ++f) {
            const long src = static_cast<long>(f) - lag;
            op[f] = target[static_cast<std::size_t>(std::clamp(src, 0L, static_cast<long>(target.size()) - 1))];
        }
        const auto e = dataset::estimate_delay<double>(target, op, 30.0);
        CHECK(e.lag == lag);
        CHECK(std::abs(e.lag_frames - static_cast<double>(lag)) < 0.2);
        CHECK(e.correlation > 0.95);
        CHECK(e.lag_seconds == doctest::Approx(e.lag_frames / 30.0));
    }
    // Half-frame shift by linear interpolation: the parabola puts it between the integers.
    std::vector<double> half(target.size());
    for (std::size_t f = 1; f < half.size(); ++f) half[f] = 0.5 * (target[f] + target[f - 1]);
    const auto e = dataset::estimate_delay<double>(target, half, 30.0);
    CHECK(e.lag_frames > 0.2);
    CHECK(e.lag_frames < 0.8);
}

TEST_CASE("delay: angular speed known answer, weighting and tracking states") {
    // One bone of 0.5 m turning 0.1 rad per frame about Z; a 5 cm bone is ignored (too short).
    std::vector<math::Vec3<double>> pos;
    for (int f = 0; f < 10; ++f) {
        pos.push_back({0, 0, 0});
        pos.push_back({0.5 * std::cos(0.1 * f), 0.5 * std::sin(0.1 * f), 0});
        pos.push_back({0, 0.05 * std::cos(0.3 * f), 0.05 * std::sin(0.3 * f)});
    }
    const std::vector<int> parents{-1, 0, 0};
    dataset::SpeedOptions<double> raw;
    raw.direction_radius = 0;
    const auto s = dataset::bone_angular_speed<double>(pos, 3, parents, {}, raw);
    REQUIRE(s.size() == 10);
    for (double v : s) CHECK(v == doctest::Approx(0.1 * 0.5));
    // An untracked end removes the bone from the two frames it touches.
    std::vector<std::uint8_t> st(30, 2);
    st[5 * 3 + 1] = 1;
    const auto t = dataset::bone_angular_speed<double>(pos, 3, parents, st, raw);
    CHECK(t[5] == 0.0);
    CHECK(t[6] == 0.0);
    CHECK(t[7] == doctest::Approx(0.05));
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::bone_angular_speed<double>(pos, 4, parents), "bone_angular_speed: 30 positions");
}

TEST_CASE("delay: errors and alignment ranges") {
    std::vector<double> short_sig(5, 1.0), flat(100, 1.0), ok(100);
    for (std::size_t i = 0; i < ok.size(); ++i) ok[i] = std::sin(0.3 * static_cast<double>(i));
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::estimate_delay<double>(short_sig, ok, 30.0),
                                       "estimate_delay: expected signals of at least 8 frames, found 5 and 100");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::estimate_delay<double>(flat, flat, 30.0),
                                       "estimate_delay: no lag in +-1.5");
    const auto r = dataset::align_by_lag(100, 100, 6);
    CHECK(r.target_begin == 0);
    CHECK(r.operator_begin == 6);
    CHECK(r.count == 94);
    const auto n = dataset::align_by_lag(100, 90, -4);
    CHECK(n.target_begin == 4);
    CHECK(n.operator_begin == 0);
    CHECK(n.count == 90);
    CHECK(dataset::align_by_lag(10, 10, 20).count == 0);
}

TEST_CASE("delay: real clips, injected 0-600 ms through the virtual operator, recovered within one frame in >= 95%") {
    const char* clips[] = {"02_01", "05_01", "06_01", "07_01", "07_04", "07_06", "07_09", "09_12", "01_05", "02_06"};
    std::size_t total = 0, within = 0;
    double worst = 0.0;
    for (const char* name : clips) {
        ENVMOTION_REQUIRE_DATA(path, std::string("mocap/cmu/") + name + ".bvh");
        const auto target = load_clip_30fps(path);
        dataset::OperatorOptions ideal;
        ideal.jitter_m = 0.0;
        ideal.dropout_probability = 0.0;
        const auto target_speed = upper_speed(dataset::simulate_operator(target, ideal));
        for (int d = 0; d <= 600; d += 50) {
            dataset::OperatorOptions o;  // default noise: 4 mm jitter, dropouts
            o.delay_ms = d;
            o.seed = static_cast<std::uint64_t>(1000 + d);
            o.amplitude = 0.9;
            const auto op_speed = upper_speed(dataset::simulate_operator(target, o));
            const auto e = dataset::estimate_delay<double>(target_speed, op_speed, 30.0);
            const double err_frames = std::abs(e.lag_frames - d * 30.0 / 1000.0);
            worst = std::max(worst, err_frames);
            ++total;
            within += err_frames <= 1.0 ? 1 : 0;
        }
    }
    MESSAGE("delay recovery within one frame: " << within << " / " << total << ", worst error " << worst << " frames");
    CHECK(total == 130);
    CHECK(static_cast<double>(within) >= 0.95 * static_cast<double>(total));
}

TEST_CASE("delay: multi-channel pose signals, synthetic known answers: half a cycle anti-correlates") {
    // Two "arms" swinging in opposite phase (period 32 frames) plus a slow non-periodic drift.
    const std::size_t F = 200;
    auto make = [&](long shift) {
        dataset::Channels<double> c;
        c.frames = F;
        c.channels = 2;
        for (std::size_t f = 0; f < F; ++f) {
            const double t = static_cast<double>(static_cast<long>(f) - shift);
            const double drift = 0.02 * std::sin(t / 37.0);
            c.values.push_back(std::sin(2.0 * math::pi<double> * t / 32.0) + drift);
            c.values.push_back(-std::sin(2.0 * math::pi<double> * t / 32.0) + drift);
        }
        return c;
    };
    const auto a = make(0);
    // Half a period away the per-side channels swap: correlation about -1, not +1.
    CHECK(dataset::normalised_cross_correlation<double>(a, a, 16) < -0.9);
    CHECK(dataset::normalised_cross_correlation<double>(a, a, 0) == doctest::Approx(1.0));
    // Their sum of speeds (what a speed signal sees) is the same at both lags.
    for (long lag : {3L, 9L, 15L}) {
        const auto e = dataset::estimate_delay<double>(a, make(lag), 30.0);
        CHECK(e.lag == lag);
        CHECK(std::abs(e.lag_frames - static_cast<double>(lag)) < 0.2);  // parabolic refinement of an exact peak
        CHECK(e.correlation > 0.9);
    }
    dataset::Channels<double> bad = a;
    bad.channels = 3;
    bad.values.resize(F * 3);
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::estimate_delay<double>(a, bad, 30.0), "same channel count");
    dataset::Channels<double> short_c{4, 2, std::vector<double>(8, 0.0)};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::estimate_delay<double>(short_c, short_c, 30.0), "at least 8 frames");
    // Pose channels: 16 joints relative to SpineBase, x y z; an untracked joint holds its value.
    std::vector<math::Vec3<double>> k25(2 * 25, math::Vec3<double>::Zero());
    std::vector<std::uint8_t> st(2 * 25, 2);
    const std::size_t hand_left = 7;  // Kinect JointType HandLeft
    k25[hand_left] = math::Vec3<double>(0.3, 0.9, 0.1);
    k25[25 + hand_left] = math::Vec3<double>(9, 9, 9);
    st[25 + hand_left] = 1;  // inferred in frame 1: keeps frame 0's value
    k25[25 + 0] = math::Vec3<double>(0, 0.1, 0);  // SpineBase moves in frame 1
    const auto ch = dataset::kinect_upper_body_channels<double>(k25, st);
    REQUIRE(ch.frames == 2);
    REQUIRE(ch.channels == 48);
    std::size_t u_hand = 0;
    for (std::size_t u = 0; u < 17; ++u)
        if (skeleton::joint_sets::kinect_v2_upper_indices[u] == hand_left) u_hand = u;
    REQUIRE(u_hand > 0);
    CHECK(ch.at(0, (u_hand - 1) * 3 + 0) == 0.3);
    CHECK(ch.at(0, (u_hand - 1) * 3 + 1) == 0.9);
    CHECK(ch.at(1, (u_hand - 1) * 3 + 1) == 0.9);  // held, not 9 - 0.1
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::kinect_upper_body_channels<double>(std::span<const math::Vec3<double>>(k25.data(), 24)),
                                       "frames x 25");
}

TEST_CASE("delay: real walks through the virtual operator, 100-500 ms: speed aliases by half a gait cycle, pose channels do not") {
    // Walks of four subjects and a sideways dribble, prepared as build_dataset does (30 fps, path
    // along +Z, upright seated spine, default Kinect noise: 4 mm jitter, dropouts), delays
    // 100..500 ms. Measured once over 8 clips x 9 delays: speed 69 / 72 within one frame (07_12,
    // a brisk walk, at 400-500 ms came back as -29, 18, 51 ms: half its gait cycle), pose
    // channels 72 / 72.
    const char* clips[] = {"07_01", "02_01", "07_12", "06_04", "09_12"};
    std::size_t total = 0, within_speed = 0, within_pose = 0;
    double worst_pose = 0.0;
    for (const char* name : clips) {
        const auto p = test::data_file(std::string("mocap/cmu/") + name + ".bvh");
        if (!p) continue;
        const auto target = dataset::align_path_to_z(dataset::prepare_clip<double>(*p, 0.056444, 30.0));
        dataset::OperatorOptions ideal;
        ideal.delay_ms = 0;
        ideal.jitter_m = 0;
        ideal.dropout_probability = 0;
        const auto ideal_rec = dataset::simulate_operator(target, ideal);
        const auto ideal_speed = upper_speed(ideal_rec);
        const auto ideal_pose = dataset::kinect_upper_body_channels<double>(ideal_rec.positions, ideal_rec.states);
        std::ostringstream line;  // (string concatenation here trips g++ 12's -Wstringop-overflow at -O3)
        for (int d = 100; d <= 500; d += 100) {
            dataset::OperatorOptions o;
            o.delay_ms = d;
            o.seed = static_cast<std::uint64_t>(77 + d);
            const auto rec = dataset::simulate_operator(target, o);
            const double truth = d * 30.0 / 1000.0;
            const auto es = dataset::estimate_delay<double>(ideal_speed, upper_speed(rec), 30.0);
            const auto ep = dataset::estimate_delay<double>(ideal_pose, dataset::kinect_upper_body_channels<double>(rec.positions, rec.states), 30.0);
            const double err_p = std::abs(ep.lag_frames - truth);
            line << ' ' << d << "->" << std::lround(es.lag_seconds * 1000.0) << '/' << std::lround(ep.lag_seconds * 1000.0);
            ++total;
            within_speed += std::abs(es.lag_frames - truth) <= 1.0 ? 1 : 0;
            within_pose += err_p <= 1.0 ? 1 : 0;
            worst_pose = std::max(worst_pose, err_p);
            CHECK(ep.correlation > 0.5);
        }
        MESSAGE(std::string(name) << " injected -> recovered ms (speed / pose channels):" << line.str());
    }
    MESSAGE("within one frame (33 ms): speed " << within_speed << " / " << total << ", pose channels " << within_pose << " / " << total
                                             << " (worst " << worst_pose << " frames)");
    if (total > 0) {
        CHECK(within_pose == total);
        CHECK(worst_pose <= 1.0);
        CHECK(within_speed < total);  // the speed signal does alias on these walks (07_12 at 400 and 500 ms)
    }
}
