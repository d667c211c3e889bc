// runtime smoothing: One-Euro filters against their closed forms (step, ramp lag, white-noise
// variance), the quaternion filter against the scalar one, and the driver's switch.
// SPDX-License-Identifier: MIT
#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/runtime/crowd.hpp>
#include <envmotion/runtime/smoothing.hpp>

#include "driver_pairs.hpp"
#include "test_support.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <utility>
#include <vector>

namespace em = envmotion;
namespace rt = envmotion::runtime;
using em::math::Quat;
using em::math::Vec3;

namespace {
constexpr float sm_fps = 30.0f;
/// The plain first-order One-Euro filter: no lag compensation, no two-tap average.
rt::OneEuroOptions sm_plain(float min_cutoff, float beta = 0.0f) { return {min_cutoff, beta, 1.0f, 0.0f, false}; }
Quat<float> sm_about_x(double angle) { return Quat<float>(Eigen::AngleAxis<float>(static_cast<float>(angle), Vec3<float>::UnitX())); }
}  // namespace

TEST_CASE("one_euro_alpha: 1 / (1 + fps / (2 pi fc))") {
    CHECK(rt::one_euro_alpha(1.5f, 30.0f) == doctest::Approx(1.0 / (1.0 + 30.0 / (2.0 * 3.14159265358979 * 1.5))).epsilon(1e-6));
    CHECK(rt::one_euro_alpha(30.0f / (2.0f * 3.14159265f), 30.0f) == doctest::Approx(0.5).epsilon(1e-6));  // tau = one frame
}

TEST_CASE("step input: y_n = 1 - (1 - alpha)^n, and the first output after the step already moves (0 frames latency)") {
    rt::OneEuroScalar f;
    const auto o = sm_plain(2.0f);
    const double a = rt::one_euro_alpha(2.0f, sm_fps);
    CHECK(f.filter(0.0f, sm_fps, o) == 0.0f);  // the first sample passes
    for (int n = 1; n <= 30; ++n) {
        const float y = f.filter(1.0f, sm_fps, o);
        CHECK(y == doctest::Approx(1.0 - std::pow(1.0 - a, n)).epsilon(1e-5));
    }
    // A filter with one frame of delay would still output 0 in the step frame.
    rt::OneEuroScalar g;
    g.filter(0.0f, sm_fps, o);
    CHECK(g.filter(1.0f, sm_fps, o) == doctest::Approx(a).epsilon(1e-6));
    CHECK(a > 0.25);
}

TEST_CASE("ramp input: the steady-state lag is fps / (2 pi cutoff(speed)) frames; with lag compensation it is 0") {
    const double v = 0.9;  // units per second
    for (float beta : {0.0f, 0.5f, 2.0f}) {
        rt::OneEuroScalar f;
        const auto o = sm_plain(1.0f, beta);
        double y = 0, x = 0;
        for (int n = 0; n < 600; ++n) {
            x = v * n / sm_fps;
            y = f.filter(static_cast<float>(x), sm_fps, o);
        }
        CHECK(f.speed() == doctest::Approx(v).epsilon(1e-4));  // the raw difference is unbiased
        const double fc = 1.0 + beta * v;
        const double lag_frames = sm_fps / (2.0 * 3.14159265358979 * fc);
        INFO("beta " << beta << " cutoff " << fc << " Hz");
        CHECK((x - y) * sm_fps / v == doctest::Approx(lag_frames).epsilon(2e-3));
        rt::OneEuroScalar c;
        rt::OneEuroOptions oc = o;
        oc.lag_compensation = 1.0f;
        for (int n = 0; n < 600; ++n) y = c.filter(static_cast<float>(v * n / sm_fps), sm_fps, oc);
        CHECK(std::abs(x - y) < 1e-4 * v * 20.0);  // float rounding of a value near 18
    }
}

TEST_CASE("white noise: output variance sigma^2 alpha / (2 - alpha) (first-order low-pass, beta 0)") {
    std::mt19937 rng(7);
    std::normal_distribution<float> n(0.0f, 1.0f);
    const auto o = sm_plain(2.0f);
    const double a = rt::one_euro_alpha(2.0f, sm_fps);
    rt::OneEuroScalar f;
    double s2 = 0;
    const int N = 40000;
    f.filter(0.0f, sm_fps, o);
    for (int i = 0; i < 200; ++i) f.filter(n(rng), sm_fps, o);
    for (int i = 0; i < N; ++i) {
        const double y = f.filter(n(rng), sm_fps, o);
        s2 += y * y;
    }
    CHECK(s2 / N == doctest::Approx(a / (2.0 - a)).epsilon(0.05));
    CHECK(a / (2.0 - a) < 0.2);  // i.e. a real reduction of the noise power
}

TEST_CASE("two-tap: the mean of the last two filtered samples; ramp lag still 0 with compensation; white-noise power sigma^2 alpha / 2") {
    // Step: (y_n + y_{n-1}) / 2 of the plain filter's y_n = 1 - (1 - alpha)^n; the step frame moves.
    rt::OneEuroOptions o = sm_plain(2.0f);
    o.two_tap = true;
    const double a = rt::one_euro_alpha(2.0f, sm_fps);
    rt::OneEuroScalar f;
    CHECK(f.filter(0.0f, sm_fps, o) == 0.0f);
    for (int n = 1; n <= 30; ++n) {
        const double y = 1.0 - std::pow(1.0 - a, n), y_prev = 1.0 - std::pow(1.0 - a, n - 1);
        CHECK(f.filter(1.0f, sm_fps, o) == doctest::Approx(0.5 * (y + y_prev)).epsilon(1e-5));
    }
    // Ramp: compensated, no steady-state lag (the half frame included); uncompensated, half a
    // frame more than the plain filter's fps / (2 pi fc); in between, that lag times (1 - lag).
    const double v = 0.9;
    for (float lag : {0.0f, 0.5f, 1.0f}) {
        rt::OneEuroOptions r = sm_plain(1.0f, 0.5f);
        r.two_tap = true;
        r.lag_compensation = lag;
        rt::OneEuroScalar g;
        double x = 0, y = 0;
        for (int n = 0; n < 600; ++n) y = g.filter(static_cast<float>(x = v * n / sm_fps), sm_fps, r);
        const double plain_lag = sm_fps / (2.0 * 3.14159265358979 * (1.0 + 0.5 * v));
        CHECK((x - y) * sm_fps / v == doctest::Approx((1.0 - lag) * (plain_lag + 0.5)).epsilon(2e-3).scale(1.0));
    }
    // White noise (sigma 1): var((y_n + y_{n-1}) / 2) = var(y) (2 - alpha) / 2 = alpha / 2, against
    // the plain filter's alpha / (2 - alpha). The frame-to-frame difference, where flicker shows:
    // plain d_n = alpha (x_n - y_{n-1}), var = 2 alpha^2 / (2 - alpha); two-tap (d_n + d_{n-1}) / 2
    // with cov(d_n, d_{n-1}) = -alpha^3 / (2 - alpha), var = alpha^2 / 2, i.e. (2 - alpha) / 4 of it.
    std::mt19937 rng(11);
    std::normal_distribution<float> nd(0.0f, 1.0f);
    rt::OneEuroScalar h, p;
    const auto plain = sm_plain(2.0f);
    double s2 = 0, d2 = 0, d2_plain = 0, prev = 0, prev_plain = 0;
    const int N = 40000;
    h.filter(0.0f, sm_fps, o);
    p.filter(0.0f, sm_fps, plain);
    for (int i = 0; i < 200; ++i) {
        const float x = nd(rng);
        prev = h.filter(x, sm_fps, o);
        prev_plain = p.filter(x, sm_fps, plain);
    }
    for (int i = 0; i < N; ++i) {
        const float x = nd(rng);
        const double y = h.filter(x, sm_fps, o), yp = p.filter(x, sm_fps, plain);
        s2 += y * y;
        d2 += (y - prev) * (y - prev);
        d2_plain += (yp - prev_plain) * (yp - prev_plain);
        prev = y;
        prev_plain = yp;
    }
    CHECK(s2 / N == doctest::Approx(a / 2.0).epsilon(0.05));
    CHECK(d2_plain / N == doctest::Approx(2.0 * a * a / (2.0 - a)).epsilon(0.05));
    CHECK(d2 / N == doctest::Approx(a * a / 2.0).epsilon(0.05));
}

TEST_CASE("rotation filter about a fixed axis equals the scalar filter on the angle; q and -q are one input") {
    for (const auto& o : {rt::OneEuroOptions{1.5f, 0.5f, 1.0f, 1.0f}, rt::OneEuroOptions{1.0f, 0.0f, 1.0f, 0.0f},
                          rt::OneEuroOptions{1.5f, 0.5f, 1.0f, 1.0f, false}, rt::OneEuroOptions{1.0f, 0.0f, 1.0f, 0.0f, false}}) {
        rt::OneEuroRotation r;
        rt::OneEuroScalar s;
        double worst = 0;
        for (int n = 0; n < 120; ++n) {
            const double angle = 0.6 * std::sin(0.15 * n) + 0.02 * n + (n == 40 ? 0.3 : 0.0);  // with a spike
            Quat<float> q = sm_about_x(angle);
            if (n % 2) q.coeffs() = -q.coeffs();
            const Quat<float> y = r.filter(q, sm_fps, o);
            const float ys = s.filter(static_cast<float>(angle), sm_fps, o);
            const Quat<float> want = sm_about_x(ys);
            worst = std::max(worst, static_cast<double>(em::math::geodesic_angle(y, want)));
        }
        CHECK(worst < 2e-5);
    }
}

TEST_CASE("the driver's default rotation filter trails a constant turn by half the two-tap filter's lag: 0.5 x (fps / (2 pi fc) + 1/2) frames") {
    const rt::OneEuroOptions o = rt::SmoothingOptions{}.rotations;
    CHECK(o.two_tap);
    for (double w : {0.5, 2.0, 6.0}) {  // rad/s about a fixed axis
        rt::OneEuroRotation r;
        Quat<float> y;
        double angle = 0;
        for (int n = 0; n < 300; ++n) y = r.filter(sm_about_x(angle = w * n / sm_fps), sm_fps, o);
        const double fc = o.min_cutoff + o.beta * w;
        const double want = (1.0 - o.lag_compensation) * (sm_fps / (2.0 * 3.14159265358979 * fc) + 0.5);
        INFO("w " << w << " rad/s, cutoff " << fc << " Hz");
        CHECK(r.angular_velocity().x() == doctest::Approx(w).epsilon(1e-3));
        // y lags the input about +X by `want` frames of the turn: the relative rotation y^-1 x.
        const Quat<float> d = (y.conjugate() * sm_about_x(angle)).normalized();
        const double lag_angle = 2.0 * std::atan2(static_cast<double>(d.x()), static_cast<double>(d.w()));
        CHECK(lag_angle * sm_fps / w == doctest::Approx(want).epsilon(5e-3));
        CHECK(want < 0.5);  // at most half a frame at any speed (0.98 frames without the compensation at rest)
    }
}

namespace {
/// Frames by which `o` delays the midpoint of a 0.30 m smoothstep rise of the root height over
/// `seconds` (standing up from a crouch), the crossing times interpolated between frames.
double sm_rise_midpoint_delay(const rt::OneEuroOptions& o, double seconds) {
    const int n = static_cast<int>(std::lround(seconds * sm_fps));
    std::vector<double> in(30, 0.0);
    for (int k = 0; k <= n; ++k) {
        const double u = double(k) / n;
        in.push_back(0.30 * u * u * (3.0 - 2.0 * u));
    }
    in.resize(in.size() + 30, 0.30);
    rt::OneEuroScalar f;
    std::vector<double> out;
    for (double x : in) out.push_back(f.filter(static_cast<float>(x), sm_fps, o));
    const auto crossing = [](const std::vector<double>& s, double level) {
        for (std::size_t i = 1; i < s.size(); ++i)
            if (s[i] >= level) return double(i - 1) + (level - s[i - 1]) / (s[i] - s[i - 1]);
        return -1.0;
    };
    return crossing(out, 0.15) - crossing(in, 0.15);
}
}  // namespace

TEST_CASE("the driver's default root-height filter lets a stand-up through at most one frame late (the earlier 1 Hz did not)") {
    const rt::OneEuroOptions o = rt::SmoothingOptions{}.root_height;
    rt::OneEuroOptions earlier = o;
    earlier.min_cutoff = 1.0f;
    for (double seconds : {1.0 / 3.0, 0.5, 1.0}) {
        INFO("rise over " << seconds << " s");
        const double d = sm_rise_midpoint_delay(o, seconds);
        CHECK(d > 0.0);  // a causal filter cannot lead a rise that starts from rest
        CHECK(d < 1.0);
        CHECK(sm_rise_midpoint_delay(earlier, seconds) > d);
    }
    CHECK(sm_rise_midpoint_delay(earlier, 0.5) > 1.0);
}

TEST_CASE("PoseSmoother filters every joint and the root height; first frame passes unchanged") {
    rt::PoseSmoother sm(3);
    rt::SmoothingOptions o;
    std::vector<Quat<float>> q{sm_about_x(0.0), sm_about_x(0.5), sm_about_x(-0.2)};
    CHECK(sm.filter(std::span<Quat<float>>(q), 0.9f, sm_fps, o) == 0.9f);
    ENVMOTION_CHECK_QUAT_EQ(q[1], sm_about_x(0.5), 1e-6);
    std::vector<Quat<float>> q2{sm_about_x(0.3), sm_about_x(0.5), sm_about_x(-0.2)};
    const float h = sm.filter(std::span<Quat<float>>(q2), 1.0f, sm_fps, o);
    CHECK(h > 0.9f);
    CHECK(h < 1.0f + 0.1f);
    const float a = em::math::geodesic_angle(q2[0], sm_about_x(0.0));
    CHECK(a > 0.0f);
    CHECK(a < 0.3f + 0.2f);
    ENVMOTION_CHECK_QUAT_EQ(q2[1], sm_about_x(0.5), 1e-6);  // a constant joint stays
}

TEST_CASE("driver: smoothing switch; off = the network's output, on = 0 frames latency (same frame count, flag set)") {
    const auto model = rt::DriverModel::load(std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / "fast.emw");
    rt::DriverOptions off, on;
    off.smoothing.enabled = off.foot_lock.enabled = off.clearance.enabled = false;
    on = off;
    on.smoothing.enabled = true;
    // An arm swinging at 0.95 Hz (the gait band, which the filter must pass), then the same swing
    // with a frame-to-frame flicker of +-0.08 rad on it (the 15 Hz the filter exists to remove).
    // Measured from frame 20: the network's own start from a zero state jumps the leg by ~6 cm in
    // its first frames, which the filter smooths too (and must: it is a jump).
    for (const float flicker : {0.0f, 0.08f}) {
        CAPTURE(flicker);
        rt::AvatarDriver a(model, off), b(model, on);
        rt::UpperBodyFrame in;
        double diff = 0, leg_diff = 0, jerk_a = 0, jerk_b = 0;
        std::vector<Vec3<float>> ha, hb;
        const std::size_t knee = *model->skeleton->find("LeftLeg"), hips = *model->skeleton->find("Hips");
        for (int t = 0; t < 90; ++t) {
            const float angle = 0.5f * std::sin(0.2f * static_cast<float>(t)) + (t % 2 ? flicker : -flicker);
            in.rotations[5] = Quat<float>(Eigen::AngleAxis<float>(angle, Vec3<float>::UnitX()));
            rt::RootMotion root;
            root.position = Vec3<float>(0, 0, 0.033f * static_cast<float>(t));
            const auto& pa = a.step(in, root);
            const auto& pb = b.step(in, root);
            CHECK((pa.flags & rt::smoothed) == 0);
            CHECK((pb.flags & rt::smoothed) != 0);
            if (t == 0) {
                CHECK((pa.world[knee].translation - pb.world[knee].translation).norm() < 1e-6f);  // first frame passes
            }
            diff = std::max(diff, static_cast<double>((pa.world[knee].translation - pb.world[knee].translation).norm()));
            // The knee relative to the hips: the rotations' filter alone (the root height has its own, 1 Hz).
            const Vec3<float> leg_a = pa.world[knee].translation - pa.world[hips].translation;
            const Vec3<float> leg_b = pb.world[knee].translation - pb.world[hips].translation;
            if (t >= 20) leg_diff = std::max(leg_diff, static_cast<double>((leg_a - leg_b).norm()));
            ha.push_back(pa.world[knee].translation);
            hb.push_back(pb.world[knee].translation);
        }
        for (std::size_t f = 23; f < ha.size(); ++f) {
            jerk_a += (ha[f] - 3 * ha[f - 1] + 3 * ha[f - 2] - ha[f - 3]).norm();
            jerk_b += (hb[f] - 3 * hb[f - 1] + 3 * hb[f - 2] - hb[f - 3]).norm();
        }
        MESSAGE("flicker " << flicker << ": knee moved by the filter up to " << diff << " m (" << leg_diff
                           << " m relative to the hips); third-difference sum off " << jerk_a << ", on " << jerk_b);
        CHECK(diff > 1e-4);  // it does change the output
        if (flicker == 0.0f) {
            CHECK(leg_diff < 0.002);  // the gait band passes: the leg within 2 mm of the network's (0.6 mm at 10 Hz)
        } else {
            CHECK(jerk_b < 0.5 * jerk_a);  // the flicker is taken out
        }
    }
}

TEST_CASE("a model's declared filter (metadata extra.smoothing) is what its drivers run, unless use_model_filter is off") {
    const auto file = std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / "nosensor.emw";
    auto mf = em::io::read_model_file(file);
    REQUIRE_FALSE(mf.metadata.extra.contains("smoothing"));
    const auto plain = rt::DriverModel::from_file(mf, "plain");
    CHECK_FALSE(plain->smoothing.has_value());
    // Fields not given keep SmoothingOptions' defaults.
    mf.metadata.extra["smoothing"] = {{"rotations", {{"min_cutoff", 4.0}, {"lag_compensation", 0.0}}}, {"root_height", {{"two_tap", false}}}};
    const auto declared = rt::DriverModel::from_file(mf, "declared");
    REQUIRE(declared->smoothing.has_value());
    const rt::SmoothingOptions defaults;
    CHECK(declared->smoothing->rotations.min_cutoff == 4.0f);
    CHECK(declared->smoothing->rotations.lag_compensation == 0.0f);
    CHECK(declared->smoothing->rotations.beta == defaults.rotations.beta);
    CHECK(declared->smoothing->rotations.two_tap);
    CHECK_FALSE(declared->smoothing->root_height.two_tap);
    CHECK(declared->smoothing->root_height.min_cutoff == defaults.root_height.min_cutoff);

    rt::DriverOptions spelt;  // the declared filter given explicitly to a model without one
    spelt.smoothing.rotations = declared->smoothing->rotations;
    spelt.smoothing.root_height = declared->smoothing->root_height;
    spelt.foot_lock.enabled = spelt.clearance.enabled = false;
    rt::DriverOptions own = spelt;  // the library's filter, the model's ignored
    own.smoothing = rt::SmoothingOptions{};
    own.smoothing.use_model_filter = false;
    rt::DriverOptions by_default;
    by_default.foot_lock.enabled = by_default.clearance.enabled = false;
    rt::AvatarDriver a(declared, by_default), b(plain, spelt), c(declared, own), d(plain, by_default);
    CHECK(a.options().smoothing.rotations.min_cutoff == 4.0f);  // what runs, shown
    CHECK(a.options().smoothing.use_model_filter);
    CHECK(c.options().smoothing.rotations.min_cutoff == defaults.rotations.min_cutoff);
    CHECK(declared->with_model_filter(rt::DriverOptions{}).smoothing.rotations.min_cutoff == 4.0f);
    CHECK_FALSE(declared->with_model_filter(rt::DriverOptions{}).smoothing.use_model_filter);
    CHECK(plain->with_model_filter(rt::DriverOptions{}).smoothing.rotations.min_cutoff == defaults.rotations.min_cutoff);
    rt::Crowd crowd(declared, 2);
    CHECK(crowd.avatar(1).options().smoothing.rotations.min_cutoff == 4.0f);
    // A swinging arm over a walk: a == b bit for bit (the same filter), c == d (the library's), and
    // the two filters give different poses.
    const auto [ab, cd, ac] = em::test::drive_pairs(a, b, c, d, 60, [](int t, rt::UpperBodyFrame& in, rt::RootMotion& root) {
        in.rotations[5] = sm_about_x(0.6 * std::sin(0.35 * t));
        root.position = Vec3<float>(0, 0, 0.04f * static_cast<float>(t));
    });
    CHECK(ab == 0.0);
    CHECK(cd == 0.0);
    CHECK(ac > 1e-3);
    // set_options keeps running the model's filter while use_model_filter is on.
    a.set_options(rt::DriverOptions{});
    CHECK(a.options().smoothing.rotations.min_cutoff == 4.0f);
}

TEST_CASE("a bad extra.smoothing names the file and the field") {
    const auto file = std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / "nosensor.emw";
    const auto base = em::io::read_model_file(file);
    const std::pair<nlohmann::json, const char*> cases[] = {
        {nlohmann::json::array(), "m.emw: metadata field 'extra.smoothing': expected an object with \"rotations\" and / or \"root_height\", found []"},
        {{{"rotation", {{"beta", 1}}}}, "m.emw: metadata field 'extra.smoothing.rotation': unknown (expected \"rotations\" or \"root_height\")"},
        {{{"rotations", 3}}, "m.emw: metadata field 'extra.smoothing.rotations': expected an object of filter fields, found 3"},
        {{{"rotations", {{"cutoff", 3}}}}, "m.emw: metadata field 'extra.smoothing.rotations.cutoff': unknown field (expected one of min_cutoff, beta, d_cutoff, lag_compensation, two_tap)"},
        {{{"rotations", {{"lag_compensation", 2}}}}, "m.emw: metadata field 'extra.smoothing.rotations.lag_compensation': expected a number in [0, 1], found 2"},
        {{{"root_height", {{"min_cutoff", 0}}}}, "m.emw: metadata field 'extra.smoothing.root_height.min_cutoff': expected a number in (0, 1000] (Hz), found 0"},
        {{{"root_height", {{"beta", "fast"}}}}, "m.emw: metadata field 'extra.smoothing.root_height.beta': expected a number in [0, 1000], found \"fast\""},
        {{{"rotations", {{"two_tap", 1}}}}, "m.emw: metadata field 'extra.smoothing.rotations.two_tap': expected true or false, found 1"},
    };
    for (const auto& c : cases) {
        const nlohmann::json& value = c.first;
        const std::string message = c.second;
        CAPTURE(value.dump());
        auto mf = base;
        mf.metadata.extra["smoothing"] = value;
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::DriverModel::from_file(mf, "m.emw"), message);
    }
}
