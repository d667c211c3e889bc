// Scenes along a clip's root path: ceilings over crouch segments, open space elsewhere, distractors that are not overhead.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_DATASET_SCENE_GEN_HPP
#define ENVMOTION_DATASET_SCENE_GEN_HPP

#include <envmotion/error.hpp>
#include <envmotion/math/aabb.hpp>
#include <envmotion/math/vec3.hpp>
#include <envmotion/sensor/scene.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <random>
#include <span>
#include <string>
#include <vector>

namespace envmotion::dataset {

/// Frames [first, end) of a root path under one ceiling whose underside is at `height` (metres
/// above the floor).
template <class T>
struct CeilingSpan {
    std::size_t first = 0;
    std::size_t end = 0;
    T height = T(0);
};

/// Options of generate_scene. Metres, world frame (+Y up), floor at y = floor_height.
template <class T>
struct SceneGenOptions {
    T floor_height = T(0);
    /// Ceiling slabs: thickness, half width across the path, margin along the path.
    T ceiling_thickness = T(0.3);
    T ceiling_half_width = T(1.5);
    T ceiling_along_margin = T(0.2);
    /// How far (metres) a ceiling may reach past its span's first and last root positions along
    /// the travel direction there: every slab of the span is cut at that plane (on the dominant
    /// horizontal axis of the travel direction, the slabs being axis-aligned), so the slabs of a
    /// diagonal path do not overhang the span's ends by up to half their width. 0 = the ceiling
    /// starts and ends exactly above the span's end root positions; the crouch's lead/lag distance
    /// (CrouchOptions) then keeps the head fully down wherever it is under the slab.
    T ceiling_end_margin = T(0);
    /// Slabs whose chunk starts within this path length (metres) of a span's end are cut there;
    /// farther ones are left alone (a path that curves back must keep its ceiling).
    T ceiling_end_cut_range = T(1.5);
    /// The path is cut into chunks of about this length; each chunk under a ceiling gets one box.
    T chunk_length = T(0.3);
    /// Walls beside the path (full height, so the sensor's side columns see them, never overhead).
    std::size_t walls_max = 2;
    T wall_distance_min = T(0.7);
    T wall_distance_max = T(1.4);
    T wall_height = T(2.5);
    T wall_thickness = T(0.1);
    /// Low clutter beside the path, entirely below clutter_height_max (under the sensor layers).
    std::size_t clutter_max = 4;
    T clutter_height_max = T(0.9);
    /// Head-height shelves beside the path (seen by side cells, not overhead).
    std::size_t shelves_max = 1;
    T shelf_bottom = T(1.15);
    T shelf_top = T(1.6);
};

/// A scene for a clip, with the ceilings it contains.
template <class T>
struct GeneratedScene {
    sensor::Scene<T> scene;
    std::vector<CeilingSpan<T>> ceilings;
};

namespace detail {
/// Unit direction of travel at frame f (central difference over +-k frames), or of the heading
/// when the root barely moves.
template <class T>
math::Vec3<T> travel_direction(std::span<const math::Vec3<T>> path, std::span<const T> headings, std::size_t f) {
    const std::size_t k = 5;
    const std::size_t a = f >= k ? f - k : 0, b = std::min(path.size() - 1, f + k);
    math::Vec3<T> d = path[b] - path[a];
    d.y() = T(0);
    if (d.norm() > T(0.05)) return d.normalized();
    return math::Vec3<T>(std::sin(headings[f]), T(0), std::cos(headings[f]));
}
}  // namespace detail

/// Builds a scene around a root path. `path`: per frame root position (metres, world frame; its
/// y is ignored, boxes stand on `floor_height`); `headings`: per frame yaw (radians about +Y,
/// 0 = +Z); `ceilings`: the spans to cover (each gets slabs whose underside is at its height
/// above the floor, over the path chunks of its frames, extended `ceiling_along_margin` along
/// the path and `ceiling_half_width` across, and cut `ceiling_end_margin` past the span's first
/// and last root positions). Everything else is open overhead: walls,
/// clutter and shelves are placed beside the path at least wall_distance_min (walls, shelves) or
/// 0.4 m (clutter) away from every path point, so none is overhead. Deterministic for `rng`.
template <class T>
GeneratedScene<T> generate_scene(std::span<const math::Vec3<T>> path, std::span<const T> headings,
                                 std::span<const CeilingSpan<T>> ceilings, const SceneGenOptions<T>& o,
                                 std::mt19937_64& rng) {
    if (path.size() != headings.size() || path.empty())
        ENVMOTION_THROW(dimension_error, "generate_scene: expected one heading per path point (and a non-empty path), found " +
                                             std::to_string(path.size()) + " points and " + std::to_string(headings.size()) + " headings");
    GeneratedScene<T> out;
    out.scene.set_floor_height(o.floor_height);
    const T fy = o.floor_height;
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    auto U = [&](T a, T b) { return a + static_cast<T>(uni(rng)) * (b - a); };

    // Ceilings: one slab per chunk of path, an AABB around the chunk expanded across and along.
    if (!(o.ceiling_end_margin >= T(0)) || !std::isfinite(o.ceiling_end_margin) || !(o.ceiling_end_cut_range >= T(0)))
        ENVMOTION_THROW(invalid_argument, "generate_scene: options ceiling_end_margin / ceiling_end_cut_range: expected finite metres >= 0, found " +
                                              std::to_string(o.ceiling_end_margin) + " / " + std::to_string(o.ceiling_end_cut_range));
    std::size_t ceiling_id = 0;
    for (const auto& c : ceilings) {
        if (c.first >= c.end || c.end > path.size())
            ENVMOTION_THROW(invalid_argument, "generate_scene: ceiling span [" + std::to_string(c.first) + ", " + std::to_string(c.end) +
                                                  ") outside a path of " + std::to_string(path.size()) + " frames");
        out.ceilings.push_back(c);
        // The planes that end this span: axis (0 = x, 2 = z), the side that stays, the bound.
        struct Cut {
            int axis;
            T sign;
            T bound;
        };
        auto end_cut = [&](std::size_t k, T outward) {
            const math::Vec3<T> d = detail::travel_direction(path, headings, k) * outward;
            const int axis = std::abs(d.x()) > std::abs(d.z()) ? 0 : 2;
            const T sign = d[axis] >= T(0) ? T(1) : T(-1);  // keep coordinates with sign * (x - bound) <= 0
            return Cut{axis, sign, path[k][axis] + sign * o.ceiling_end_margin};
        };
        const Cut cut_in = end_cut(c.first, T(-1)), cut_out = end_cut(c.end - 1, T(1));
        std::vector<T> arc(c.end - c.first, T(0));  // path length from the span's first frame
        for (std::size_t k = c.first + 1; k < c.end; ++k) {
            math::Vec3<T> d = path[k] - path[k - 1];
            d.y() = T(0);
            arc[k - c.first] = arc[k - 1 - c.first] + d.norm();
        }
        auto apply_cut = [](math::Aabb<T>& b, const Cut& cut) {
            if (cut.sign > T(0)) b.max[cut.axis] = std::min(b.max[cut.axis], cut.bound);
            else b.min[cut.axis] = std::max(b.min[cut.axis], cut.bound);
        };
        std::size_t f = c.first;
        while (f < c.end) {
            std::size_t g = f;
            T travelled = T(0);
            while (g + 1 < c.end && travelled < o.chunk_length) {
                math::Vec3<T> d = path[g + 1] - path[g];
                d.y() = T(0);
                travelled += d.norm();
                ++g;
            }
            math::Aabb<T> box;
            for (std::size_t k = f; k <= g; ++k) {
                const math::Vec3<T> dir = detail::travel_direction(path, headings, k);
                const math::Vec3<T> across(dir.z(), T(0), -dir.x());
                for (T s : {T(-1), T(1)})
                    for (T a : {T(-1), T(1)}) {
                        math::Vec3<T> p = path[k] + across * (s * o.ceiling_half_width) + dir * (a * o.ceiling_along_margin);
                        p.y() = fy + c.height;
                        box.merge(math::Aabb<T>::from_min_max(p, p));
                    }
            }
            box.max.y() = fy + c.height + o.ceiling_thickness;
            if (arc[f - c.first] <= o.ceiling_end_cut_range) apply_cut(box, cut_in);
            if (arc.back() - arc[g - c.first] <= o.ceiling_end_cut_range) apply_cut(box, cut_out);
            if (box.min.x() < box.max.x() && box.min.z() < box.max.z())
                out.scene.add("ceiling" + std::to_string(ceiling_id) + "_" + std::to_string(f), box);
            f = g + 1;
        }
        ++ceiling_id;
    }

    // Distractors beside the path, rejected if any path point is closer than `clear` in plan view.
    auto clear_of_path = [&](const math::Aabb<T>& b, T clear) {
        for (const auto& p : path) {
            const T dx = std::max({b.min.x() - p.x(), T(0), p.x() - b.max.x()});
            const T dz = std::max({b.min.z() - p.z(), T(0), p.z() - b.max.z()});
            if (dx * dx + dz * dz < clear * clear) return false;
        }
        return true;
    };
    auto beside = [&](T dist, T half_len, T half_thick, T y0, T y1) {
        const auto f = static_cast<std::size_t>(uni(rng) * static_cast<double>(path.size() - 1));
        const math::Vec3<T> dir = detail::travel_direction(path, headings, f);
        const math::Vec3<T> across(dir.z(), T(0), -dir.x());
        const T side = uni(rng) < 0.5 ? T(-1) : T(1);
        const math::Vec3<T> c = path[f] + across * (side * dist);
        // Axis-aligned approximation of a box oriented along the path direction.
        const T hx = std::abs(dir.x()) * half_len + std::abs(across.x()) * half_thick;
        const T hz = std::abs(dir.z()) * half_len + std::abs(across.z()) * half_thick;
        return math::Aabb<T>::from_min_max(math::Vec3<T>(c.x() - hx, fy + y0, c.z() - hz), math::Vec3<T>(c.x() + hx, fy + y1, c.z() + hz));
    };
    auto place = [&](const std::string& kind, std::size_t count, auto&& make, T clear) {
        std::size_t placed = 0;
        for (std::size_t attempt = 0; placed < count && attempt < 20 * count; ++attempt) {
            const math::Aabb<T> b = make();
            if (!b.valid() || !clear_of_path(b, clear)) continue;
            out.scene.add(kind + std::to_string(placed), b);
            ++placed;
        }
    };
    const auto n_walls = static_cast<std::size_t>(uni(rng) * static_cast<double>(o.walls_max + 1));
    place("wall", n_walls, [&] {
        return beside(U(o.wall_distance_min, o.wall_distance_max), U(T(0.5), T(2.0)), o.wall_thickness / T(2), T(0), o.wall_height);
    }, o.wall_distance_min - o.wall_thickness);
    const auto n_clutter = static_cast<std::size_t>(uni(rng) * static_cast<double>(o.clutter_max + 1));
    place("clutter", n_clutter, [&] {
        return beside(U(T(0.6), T(1.3)), U(T(0.1), T(0.3)), U(T(0.1), T(0.3)), T(0), U(T(0.2), o.clutter_height_max));
    }, T(0.4));
    const auto n_shelves = static_cast<std::size_t>(uni(rng) * static_cast<double>(o.shelves_max + 1));
    place("shelf", n_shelves, [&] {
        return beside(U(o.wall_distance_min + T(0.1), o.wall_distance_max), U(T(0.3), T(1.0)), T(0.15), o.shelf_bottom, o.shelf_top);
    }, o.wall_distance_min - T(0.15));
    return out;
}

/// Whether `p` (plan view, y ignored) is within `clearance` metres of the footprint of a ceiling
/// slab (a box named "ceiling*") of `scene`.
template <class T>
bool near_ceiling_footprint(const sensor::Scene<T>& scene, const math::Vec3<T>& p, T clearance) {
    for (std::size_t b = 0; b < scene.size(); ++b) {
        if (scene.name(b).rfind("ceiling", 0) != 0) continue;
        const auto& box = scene.box(b);
        const T dx = std::max({box.min.x() - p.x(), T(0), p.x() - box.max.x()});
        const T dz = std::max({box.min.z() - p.z(), T(0), p.z() - box.max.z()});
        if (dx * dx + dz * dz < clearance * clearance) return true;
    }
    return false;
}

/// Frames whose root (path point, plan view) comes within `clearance` metres of the footprint of
/// a ceiling slab (a box named "ceiling*" in `scene`) although the frame is more than
/// `guard_frames` away from every span in `spans`: a path that wanders back under its ceiling
/// outside the crouch (e.g. CMU 09_12, navigating forward, backward and sideways in a small area)
/// would put an upright target under a ceiling, a contradiction no network can learn. A crouch
/// take with any such frame should not be made (runtime::evaluation drops it with 1.5 s and
/// 1.2 m; build_dataset should do the same). Metres, world frame, y ignored.
template <class T>
std::size_t frames_revisiting_ceiling(std::span<const math::Vec3<T>> path, const sensor::Scene<T>& scene,
                                      std::span<const CeilingSpan<T>> spans, std::size_t guard_frames, T clearance) {
    std::size_t n = 0;
    for (std::size_t f = 0; f < path.size(); ++f) {
        bool near_span = false;
        for (const auto& c : spans) near_span = near_span || (f + guard_frames >= c.first && f < c.end + guard_frames);
        if (near_span) continue;
        n += near_ceiling_footprint(scene, path[f], clearance) ? 1 : 0;
    }
    return n;
}

}  // namespace envmotion::dataset

#endif
