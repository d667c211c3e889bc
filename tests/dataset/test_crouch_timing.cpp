// Crouch timing of the generated training takes: fully down before the head reaches a ceiling, down until it has passed.
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/crouch.hpp>
#include <envmotion/dataset/dataset.hpp>
#include <envmotion/dataset/scene_gen.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>

#include "test_support.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <string>
#include <vector>

using namespace envmotion;
using V = math::Vec3<double>;

namespace {

// A straight root path along `dir` (unit, horizontal) at `step` metres per frame.
std::vector<V> straight_path(std::size_t frames, const V& dir, double step) {
    std::vector<V> p(frames);
    for (std::size_t f = 0; f < frames; ++f) p[f] = dir * (step * static_cast<double>(f));
    return p;
}

bool under(const math::Aabb<double>& b, double x, double z) {
    return x >= b.min.x() && x <= b.max.x() && z >= b.min.z() && z <= b.max.z();
}

// What one generated crouch take showed: frames with the head joint's column under a ceiling
// slab, and how many of them had head + 0.10 m above the slab's underside (the issue's
// penetration definition) in the target motion.
struct Timing {
    std::size_t under = 0;
    std::size_t bad = 0;
    std::size_t first_bad = 0;
    double worst = 0.0;  // max (head + 0.10 - underside), metres
    double max_head_ahead = 0.0;  // max horizontal head-root distance in full-weight frames, metres
    std::size_t frames = 0;
    std::size_t unmet = 0;  // the crouch report's ceiling_unmet_frames
    std::size_t revisits = 0;  // frames_revisiting_ceiling (1.5 s, 1.2 m, as runtime::evaluation)
    // First and last frames with crouch weight > 0 and with any sensor cell on (the dataset's
    // 5 x 5 x 2 layout, calibrated to the head top): the sensor must see the slab before the
    // avatar starts lowering, or the network cannot learn to crouch in time.
    std::size_t ramp_first = 0, ramp_last = 0, seen_first = 0, seen_last = 0;
    bool seen = false;
};

// The crouch variant exactly as build_dataset makes it (dataset.hpp, add_take): a segment over
// [0.2 + 0.15 u1, 0.65 + 0.2 u2] of the longest walking run, ceiling at the standing head top
// minus 0.08..0.25 m, pelvis drop clamped to [0.15, 0.40], the ceiling span from half the blend-in
// before the segment to its end, the scene from generate_scene along the root path; then every
// frame of the target (the crouched clip) is checked against every ceiling slab.
Timing crouch_take(const skeleton::Clip<double>& source, double head_top, double u1, double u2, double u_below, double u_depth,
                   const dataset::CrouchOptions<double>& base, const dataset::SceneGenOptions<double>& so) {
    Timing t;
    const auto [wa, wb] = dataset::detail::longest_walking_run(source, 0.3, 2.2);
    const std::size_t run = wb - wa;
    REQUIRE(static_cast<double>(run) >= 1.5 * 30.0);
    const auto first = wa + static_cast<std::size_t>((0.2 + 0.15 * u1) * static_cast<double>(run));
    const auto end = wa + static_cast<std::size_t>((0.65 + 0.2 * u2) * static_cast<double>(run));
    const double ceiling = head_top - (0.08 + u_below * (0.25 - 0.08));
    dataset::CrouchOptions<double> co = base;
    co.depth = std::clamp(head_top - ceiling + 0.05 + 0.07 * u_depth, 0.15, 0.40);
    co.segments = {dataset::CrouchSegment{first, end}};
    co.ceiling = ceiling;
    const auto cr = dataset::crouch_clip(source, co);
    const auto blend = static_cast<std::size_t>(std::lround(co.blend_in_seconds * 30.0));
    const std::size_t c_first = first > blend / 2 ? first - blend / 2 : 0;
    const std::vector<dataset::CeilingSpan<double>> spans{{c_first, end, ceiling}};

    const auto& target = cr.clip;
    const std::size_t F = target.frames(), J = target.joints();
    const auto headings = dataset::hip_headings(target);
    std::vector<V> path(F);
    for (std::size_t f = 0; f < F; ++f) path[f] = V(target.root_position(f).x(), 0.0, target.root_position(f).z());
    std::mt19937_64 rng(7);
    const auto gen = dataset::generate_scene<double>(path, headings, spans, so, rng);
    t.revisits = dataset::frames_revisiting_ceiling<double>(path, gen.scene, spans, 45, 1.2);

    dataset::DatasetSensor grid(dataset::sensor_layout_for_head_top(head_top));
    std::vector<math::Aabb<float>> boxes;
    for (std::size_t b = 0; b < gen.scene.size(); ++b)  // the ceiling slabs only (walls are seen beside the path)
        if (gen.scene.name(b).rfind("ceiling", 0) == 0)
            boxes.push_back(math::Aabb<float>::from_min_max(gen.scene.box(b).min.cast<float>(), gen.scene.box(b).max.cast<float>()));
    std::array<float, dataset::DatasetSensor::cell_count> cells{};
    bool ramp = false;
    for (std::size_t f = 0; f < F; ++f) {
        grid.place(sensor::Placement<float>::from_heading(path[f].cast<float>(), static_cast<float>(headings[f])));
        grid.update(std::span<const math::Aabb<float>>(boxes), std::span<float, dataset::DatasetSensor::cell_count>(cells),
                    sensor::ValueMode::binary);
        if (std::any_of(cells.begin(), cells.end(), [](float v) { return v > 0.0f; })) {
            if (!t.seen) t.seen_first = f;
            t.seen = true;
            t.seen_last = f;
        }
        if (cr.weights[f] > 0.0) {
            if (!ramp) t.ramp_first = f;
            ramp = true;
            t.ramp_last = f;
        }
    }
    const std::size_t head = *target.skeleton().find("Head");
    std::vector<V> pos(F * J);
    skeleton::clip_positions(target, std::span<V>(pos));
    t.frames = F;
    t.unmet = cr.report.ceiling_unmet_frames;
    for (std::size_t f = 0; f < F; ++f) {
        const V& h = pos[f * J + head];
        if (cr.weights[f] >= 1.0) t.max_head_ahead = std::max(t.max_head_ahead, std::hypot(h.x() - path[f].x(), h.z() - path[f].z()));
        bool is_under = false;
        double underside = 1e9;
        for (std::size_t b = 0; b < gen.scene.size(); ++b)
            if (gen.scene.name(b).rfind("ceiling", 0) == 0 && under(gen.scene.box(b), h.x(), h.z())) {
                is_under = true;
                underside = std::min(underside, gen.scene.box(b).min.y());
            }
        if (!is_under) continue;
        ++t.under;
        const double excess = h.y() + 0.10 - underside;
        if (excess > 1e-9) {  // the solver's bisection ends on the boundary: equal up to rounding is not above
            if (t.bad == 0) t.first_bad = f;
            ++t.bad;
        }
        t.worst = std::max(t.worst, excess);
    }
    return t;
}

}  // namespace

TEST_CASE("crouch timing: full depth is held lead/lag metres of root path around a segment, ramps outside") {
    // 1.5 m/s at 30 fps: 0.05 m per frame along +Z. Lead 0.52 m = 10 frames, lag 0.27 m = 5 frames.
    const std::size_t F = 100;
    const auto path = straight_path(F, V(0, 0, 1), 0.05);
    dataset::CrouchOptions<double> o;
    o.segments = {{50, 60}};
    o.lead_distance = 0.52;
    o.lag_distance = 0.27;
    o.blend_in_seconds = o.blend_out_seconds = 0.1;  // 3 frames: frames 37 and 65+2 are the first at 0
    const auto w = dataset::crouch_weights(F, 1.0 / 30.0, o, std::span<const V>(path));
    REQUIRE(w.size() == F);
    for (std::size_t f = 40; f < 65; ++f) CHECK(w[f] == 1.0);
    CHECK(w[39] < 1.0);
    CHECK(w[39] > 0.5);
    CHECK(w[38] > 0.0);
    CHECK(w[38] < w[39]);
    CHECK(w[37] < 1e-12);  // t = 3 / 30 s = the blend: 0 up to rounding
    CHECK(w[65] < 1.0);
    CHECK(w[65] > 0.5);
    CHECK(w[66] > 0.0);
    CHECK(w[67] < 1e-12);
    // Smoothstep values: 1 - t / 0.1 at t = 1/30 and 2/30 -> s = 2/3, 1/3.
    CHECK(w[39] == doctest::Approx(20.0 / 27.0));
    CHECK(w[38] == doctest::Approx(7.0 / 27.0));

    // Standing still: no travel, so the lead reaches back to frame 0; a lead of 0 gives the old
    // behaviour (ramps right at the segment).
    const std::vector<V> still(F, V(1, 0, 2));
    CHECK(dataset::crouch_weights(F, 1.0 / 30.0, o, std::span<const V>(still))[0] == 1.0);
    dataset::CrouchOptions<double> none = o;
    none.lead_distance = none.lag_distance = 0.0;
    const auto w0 = dataset::crouch_weights(F, 1.0 / 30.0, none);
    CHECK(w0[49] < 1.0);
    CHECK(w0[50] == 1.0);
    CHECK(w0[59] == 1.0);
    CHECK(w0[60] < 1.0);

    // Errors name the option.
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::crouch_weights(F, 1.0 / 30.0, o), "need the root path");
    dataset::CrouchOptions<double> neg = o;
    neg.lag_distance = -1.0;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::crouch_weights(F, 1.0 / 30.0, neg, std::span<const V>(path)), "lag_distance");
}

TEST_CASE("crouch timing: ceiling slabs end at the span's end root positions, also on a diagonal path") {
    const std::size_t F = 60;
    for (const V& dir : {V(0, 0, 1), V(0, 0, -1), V(std::sqrt(0.5), 0, std::sqrt(0.5)), V(-0.8, 0, 0.6)}) {
        CAPTURE(dir.transpose());
        const auto path = straight_path(F, dir, 0.04);
        const std::vector<double> headings(F, std::atan2(dir.x(), dir.z()));
        const std::vector<dataset::CeilingSpan<double>> spans{{20, 40, 1.2}};
        dataset::SceneGenOptions<double> so;
        so.walls_max = so.clutter_max = so.shelves_max = 0;
        std::mt19937_64 rng(1);
        const auto gen = dataset::generate_scene<double>(std::span<const V>(path), std::span<const double>(headings),
                                                         std::span<const dataset::CeilingSpan<double>>(spans), so, rng);
        REQUIRE(gen.scene.size() > 0);
        // Along the path: points of the span (20..39) are under a slab, points before 20 and after
        // 39 are not (the slabs are cut at the end planes; before the cut a 45-degree path had the
        // 3 m wide slab reach ~1.2 m past each end).
        auto covered = [&](const V& p) {
            for (std::size_t b = 0; b < gen.scene.size(); ++b)
                if (under(gen.scene.box(b), p.x(), p.z())) return true;
            return false;
        };
        for (std::size_t f = 20; f < 40; ++f) CHECK(covered(path[f]));
        CHECK_FALSE(covered(path[20] - dir * 0.01));
        CHECK_FALSE(covered(path[39] + dir * 0.01));
        for (std::size_t f = 0; f < 19; ++f) CHECK_FALSE(covered(path[f]));
        for (std::size_t f = 41; f < F; ++f) CHECK_FALSE(covered(path[f]));
        // The old reach (no cut) for comparison: the slab covers points well before the span.
        dataset::SceneGenOptions<double> uncut = so;
        uncut.ceiling_end_margin = 100.0;
        std::mt19937_64 rng2(1);
        const auto old = dataset::generate_scene<double>(std::span<const V>(path), std::span<const double>(headings),
                                                         std::span<const dataset::CeilingSpan<double>>(spans), uncut, rng2);
        bool old_covers_before = false;
        for (std::size_t b = 0; b < old.scene.size(); ++b) old_covers_before = old_covers_before || under(old.scene.box(b), path[17].x(), path[17].z());
        CHECK(old_covers_before);  // 0.12 m before the span: inside the 0.2 m along-margin at least
    }
    dataset::SceneGenOptions<double> bad;
    bad.ceiling_end_margin = -0.1;
    std::mt19937_64 rng(1);
    const auto path = straight_path(10, V(0, 0, 1), 0.04);
    const std::vector<double> headings(10, 0.0);
    const std::vector<dataset::CeilingSpan<double>> spans{{2, 8, 1.2}};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::generate_scene<double>(std::span<const V>(path), std::span<const double>(headings),
                                                                       std::span<const dataset::CeilingSpan<double>>(spans), bad, rng),
                                       "ceiling_end_margin");
}

TEST_CASE("crouch timing: generated crouch takes of real walks: head + 0.10 m below the underside wherever it is under the slab") {
    // Walks of four subjects, forward, plus a backward and a sideways dribble (06_xx): the head is
    // ahead of, behind or beside the root there.
    struct Case {
        const char* file;
        double u1, u2, below, depth;
        bool terrain = false;  // uneven terrain: the ceiling (a world height) cannot be met
    };
    const Case cases[] = {{"07_01", 0.0, 1.0, 1.0, 0.0}, {"07_01", 1.0, 0.0, 0.0, 1.0}, {"02_01", 0.5, 0.5, 0.5, 0.5},
                          {"05_01", 0.0, 0.0, 1.0, 1.0}, {"09_01", 1.0, 1.0, 0.0, 0.0}, {"02_02", 0.3, 0.7, 0.7, 0.3},
                          {"06_04", 0.5, 0.5, 1.0, 0.0}, {"06_06", 0.5, 0.5, 0.0, 1.0}, {"03_01", 0.2, 0.8, 0.5, 0.5, true},
                          {"07_04", 0.5, 0.5, 0.5, 0.5}, {"09_12", 0.0, 1.0, 0.5, 0.5}, {"09_12", 1.0, 0.0, 1.0, 0.0}};
    std::size_t takes = 0, old_bad = 0, old_under = 0;
    for (const auto& c : cases) {
        const auto p = test::data_file(std::string("mocap/cmu/") + c.file + ".bvh");
        if (!p) continue;  // data_file reports a missing file (fails under CI=true)
        const auto source = dataset::align_path_to_z(dataset::prepare_clip<double>(*p, 0.056444, 30.0));
        const auto [wa, wb] = dataset::detail::longest_walking_run(source, 0.3, 2.2);
        if (static_cast<double>(wb - wa) < 1.5 * 30.0) continue;  // no crouch copy in the dataset either
        auto h = dataset::head_top_above_feet(source);
        std::nth_element(h.begin(), h.begin() + static_cast<long>(h.size() / 2), h.end());
        const double head_top = h[h.size() / 2];
        const std::string take = std::string(c.file) + " u=" + std::to_string(c.u1) + "," + std::to_string(c.u2);
        CAPTURE(take);
        const auto t = crouch_take(source, head_top, c.u1, c.u2, c.below, c.depth, {}, {});
        // The previous timing: no lead/lag, slabs reaching ceiling_along_margin (0.2 m) and, on a
        // diagonal, up to half their width past the span's ends.
        dataset::CrouchOptions<double> old_co;
        old_co.lead_distance = old_co.lag_distance = 0.0;
        dataset::SceneGenOptions<double> old_so;
        old_so.ceiling_end_margin = 100.0;
        const auto o = crouch_take(source, head_top, c.u1, c.u2, c.below, c.depth, old_co, old_so);
        MESSAGE(take << ": " << t.frames << " frames, head under the slab in " << t.under << ", head + 0.10 m above its underside in "
                     << t.bad << " (worst " << t.worst << " m; head up to " << t.max_head_ahead
                     << " m from the root horizontally); sensor on " << t.seen_first << ".." << t.seen_last << ", crouch weight > 0 "
                     << t.ramp_first << ".." << t.ramp_last << "; previous timing: " << o.bad << " of " << o.under << " (worst " << o.worst << " m)");
        CHECK(t.under > 15);  // the take really passes under the slab (>= 0.5 s)
        if (c.terrain) {
            // 03_xx walk on uneven terrain: the ground (and the head) rise, but the dataset puts
            // the ceiling at a world height from the standing head top over the feet, so even 80
            // degrees of flexion cannot clear it. Not a timing defect: the crouch report says so.
            CHECK(t.unmet > 0);
            CHECK(t.bad > 0);
            continue;
        }
        if (std::string(c.file) == "09_12") {
            // Navigating forward, backward and sideways in a small area: the path comes back under
            // the ceiling outside the crouch, where the target is upright. Such a take must be
            // dropped (runtime::evaluation does; build_dataset should): the guard finds it.
            CHECK(t.revisits > 0);
            continue;
        }
        CHECK(t.revisits == 0);
        CHECK(t.unmet == 0);
        REQUIRE(t.seen);
        CHECK(t.seen_first <= t.ramp_first);  // seen before the avatar starts lowering
        CHECK(t.seen_last >= t.ramp_last - std::min<std::size_t>(t.ramp_last, 10));  // and rising within 1/3 s after it is out of sight
        CHECK(t.bad == 0);
        CHECK(t.worst <= 1e-9);
        CHECK(t.max_head_ahead < 0.45);  // the lead (0.5 m) covers the head's offset
        old_bad += o.bad;
        old_under += o.under;
        ++takes;
    }
    if (takes > 0) {
        MESSAGE("previous timing: head + 0.10 m above the underside in " << old_bad << " of " << old_under << " frames under the slab");
        CHECK(old_bad > 0);  // the check finds the defect the issue reports
    }
}
