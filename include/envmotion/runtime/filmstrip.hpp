// Side-view filmstrip of a motion through a scene as SVG: stick figures every k frames over the scene boxes (the paper's Figs. 2-3).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_FILMSTRIP_HPP
#define ENVMOTION_RUNTIME_FILMSTRIP_HPP

#include <envmotion/error.hpp>
#include <envmotion/io/svg.hpp>
#include <envmotion/math/aabb.hpp>
#include <envmotion/math/obb.hpp>
#include <envmotion/math/vec3.hpp>
#include <envmotion/sensor/scene.hpp>
#include <envmotion/skeleton/skeleton.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace envmotion::runtime {

/// Options of the filmstrip. World units are metres (+Y up, floor plane x-z), pixels are SVG user units.
///
/// Panel geometry (pixels), top to bottom: `title_px` for the title, then the plot, then
/// `footer_px` for the scale bar; left and right `side_px`. In the plot, a point at distance d
/// along the forward axis and height h maps to
///   x = side_px + (d - distance_min) * px_per_m,   y = top + title_px + (height_max - h) * px_per_m
/// (top = the panel's top edge, 0 for a single filmstrip): one scale on both axes, so figures and
/// boxes keep their proportions.
struct FilmstripOptions {
    /// Draw frames 0, k, 2k, ... (k >= 1).
    std::size_t every_k = 10;
    double px_per_m = 120;
    /// Panel title (filmstrip_svg) or overall title above the panels (filmstrip_stack_svg).
    std::string title;
    /// Horizontal axis: a direction in the floor plane as (x, z), normalised. nullopt: from the
    /// first to the last root (joint 0) position, world +Z when the root moves less than 1 cm.
    std::optional<std::array<double, 2>> forward;
    /// Distance 0 is the first frame's root position projected on the forward axis.
    /// Fixed plot ranges (metres); nullopt: the figures' extent plus `margin` (distance), and from
    /// 0.1 m below the floor (or the lowest figure point) to the highest figure point plus `margin` (height).
    std::optional<std::array<double, 2>> distance_range;
    std::optional<std::array<double, 2>> height_range;
    double margin = 0.4;
    /// A box is drawn when its extent across the forward axis overlaps the figures' lateral extent
    /// widened by this (metres): ceilings over the path show, walls beside it do not cover the figures.
    double lateral_margin = 0.3;
    /// Head circle: radius (metres), on top of this joint along its bone from the parent.
    std::string head_joint = "Head";
    double head_radius = 0.1;
    double stroke_px = 1.8;
    /// Earlier figures lighter, later darker (else all dark).
    bool fade = true;
    /// Length of the scale bar (metres).
    double scale_bar_m = 1.0;
    double title_px = 30;
    double footer_px = 34;
    double side_px = 20;
};

/// Where a filmstrip's world plane lands in pixels, and which frames it draws.
struct FilmstripLayout {
    /// (distance along forward, height) -> pixels of the plot rectangle (v up).
    io::SvgViewport viewport;
    /// Unit forward direction (x, z) and the world (x, z) point at distance 0.
    std::array<double, 2> forward{0, 1};
    std::array<double, 2> origin{0, 0};
    /// Pixel size of the whole panel (title, plot, footer).
    double width = 0, height = 0;
    /// Frames drawn: 0, k, 2k, ... < frames.
    std::vector<std::size_t> sampled_frames;
    /// World height of the floor line (the scene's floor, else 0).
    double floor_height = 0;

    template <class T>
    double distance(const math::Vec3<T>& p) const noexcept {
        return (double(p.x()) - origin[0]) * forward[0] + (double(p.z()) - origin[1]) * forward[1];
    }
    template <class T>
    double lateral(const math::Vec3<T>& p) const noexcept {
        return (double(p.x()) - origin[0]) * forward[1] - (double(p.z()) - origin[1]) * forward[0];
    }
};

/// One motion in a scene to draw: `positions` holds `frames` x skeleton.size() world joint
/// positions (metres, +Y up), frame-major.
template <class T>
struct FilmstripPanel {
    const skeleton::Skeleton<T>& skeleton;
    std::span<const math::Vec3<T>> positions;
    std::size_t frames;
    const sensor::Scene<T>& scene;
    std::string title;
};

namespace detail {

template <class T>
void check_filmstrip(const FilmstripPanel<T>& p, const FilmstripOptions& o) {
    if (p.frames == 0) ENVMOTION_THROW(invalid_argument, "filmstrip: expected at least one frame, found 0");
    if (p.positions.size() != p.frames * p.skeleton.size())
        ENVMOTION_THROW(dimension_error, "filmstrip: expected " + std::to_string(p.frames * p.skeleton.size()) +
                                             " positions (frames x joints = " + std::to_string(p.frames) + " x " +
                                             std::to_string(p.skeleton.size()) + "), found " + std::to_string(p.positions.size()));
    if (o.every_k == 0) ENVMOTION_THROW(invalid_argument, "filmstrip: option every_k must be >= 1, found 0");
    if (!(o.px_per_m > 0) || !std::isfinite(o.px_per_m))
        ENVMOTION_THROW(invalid_argument, "filmstrip: option px_per_m must be > 0, found " + std::to_string(o.px_per_m));
    for (const auto* r : {&o.distance_range, &o.height_range})
        if (*r && !((**r)[0] < (**r)[1]))
            ENVMOTION_THROW(invalid_argument, "filmstrip: a fixed range must have min < max, found [" + std::to_string((**r)[0]) +
                                                  ", " + std::to_string((**r)[1]) + "]");
}

template <class T>
std::array<double, 2> auto_forward(const FilmstripPanel<T>& p, const FilmstripOptions& o) {
    std::array<double, 2> f{0, 1};
    if (o.forward) {
        f = *o.forward;
    } else {
        const std::size_t J = p.skeleton.size();
        const auto& a = p.positions[0];
        const auto& b = p.positions[(p.frames - 1) * J];
        f = {double(b.x() - a.x()), double(b.z() - a.z())};
        if (std::hypot(f[0], f[1]) < 0.01) f = {0, 1};
    }
    const double n = std::hypot(f[0], f[1]);
    if (!(n > 0) || !std::isfinite(n))
        ENVMOTION_THROW(invalid_argument, "filmstrip: option forward must be a non-zero (x, z) direction");
    return {f[0] / n, f[1] / n};
}

struct Extent {
    double lo = 1e300, hi = -1e300;
    void add(double v) noexcept {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
};

/// Distance, height and lateral extents of the sampled figures of one panel (with head circles).
template <class T>
std::array<Extent, 3> figure_extents(const FilmstripPanel<T>& p, const FilmstripLayout& l, const FilmstripOptions& o) {
    std::array<Extent, 3> e;
    const std::size_t J = p.skeleton.size();
    for (std::size_t f : l.sampled_frames)
        for (std::size_t j = 0; j < J; ++j) {
            const auto& q = p.positions[f * J + j];
            e[0].add(l.distance(q));
            e[1].add(double(q.y()));
            e[2].add(l.lateral(q));
        }
    if (p.skeleton.find(o.head_joint)) {
        e[1].hi += 2 * o.head_radius;
        e[0].lo -= o.head_radius;
        e[0].hi += o.head_radius;
    }
    return e;
}

inline std::string fade_colour(std::size_t i, std::size_t n, bool fade) {
    // From light steel blue (first) to dark navy (last).
    const double t = (!fade || n < 2) ? 1.0 : double(i) / double(n - 1);
    const double a[3] = {158, 188, 218}, b[3] = {8, 48, 107};
    char buf[16];
    std::snprintf(buf, sizeof buf, "#%02x%02x%02x", static_cast<unsigned>(std::lround(a[0] + t * (b[0] - a[0]))),
                  static_cast<unsigned>(std::lround(a[1] + t * (b[1] - a[1]))),
                  static_cast<unsigned>(std::lround(a[2] + t * (b[2] - a[2]))));
    return buf;
}

inline std::string metres_label(double m) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g m", m);
    return buf;
}

}  // namespace detail

/// Layout of panels drawn together: one forward axis (the first panel's unless given), one
/// origin (the first panel's first root position) and the union of the panels' ranges, so the
/// strips line up when stacked. Throws invalid_argument / dimension_error on bad input.
template <class T>
FilmstripLayout filmstrip_layout(std::span<const FilmstripPanel<T>> panels, const FilmstripOptions& o) {
    if (panels.empty()) ENVMOTION_THROW(invalid_argument, "filmstrip: expected at least one panel");
    for (const auto& p : panels) detail::check_filmstrip(p, o);
    FilmstripLayout l;
    const auto& first = panels.front();
    l.forward = detail::auto_forward(first, o);
    l.origin = {double(first.positions[0].x()), double(first.positions[0].z())};
    l.floor_height = first.scene.floor_height() ? double(*first.scene.floor_height()) : 0.0;
    detail::Extent dist, height;
    for (const auto& p : panels) {
        FilmstripLayout pl = l;
        for (std::size_t f = 0; f < p.frames; f += o.every_k) pl.sampled_frames.push_back(f);
        const auto e = detail::figure_extents(p, pl, o);
        dist.add(e[0].lo);
        dist.add(e[0].hi);
        height.add(e[1].lo);
        height.add(e[1].hi);
    }
    for (std::size_t f = 0; f < first.frames; f += o.every_k) l.sampled_frames.push_back(f);
    const auto [d0, d1] = o.distance_range ? *o.distance_range : std::array<double, 2>{dist.lo - o.margin, dist.hi + o.margin};
    const auto [h0, h1] = o.height_range ? *o.height_range
                                         : std::array<double, 2>{std::min(l.floor_height, height.lo) - 0.1, height.hi + o.margin};
    auto& vp = l.viewport;
    vp.u_min = d0;
    vp.u_max = d1;
    vp.v_min = h0;
    vp.v_max = h1;
    vp.v_up = true;
    vp.x = o.side_px;
    vp.y = o.title_px;
    vp.width = (d1 - d0) * o.px_per_m;
    vp.height = (h1 - h0) * o.px_per_m;
    l.width = vp.width + 2 * o.side_px;
    l.height = o.title_px + vp.height + o.footer_px;
    return l;
}

/// Draws one panel into `svg` with its top edge at pixel row `top`, using `layout` (from
/// filmstrip_layout; its sampled_frames are recomputed for this panel). Structure:
/// <g class="filmstrip" data-panel="index"> with the title, a clipped plot holding the scene boxes
/// (class "box"), the floor line and one <g class="figure" data-frame="f"> per sampled frame
/// (bones as lines from each joint to its parent, zero-length bones skipped, and the head as a
/// circle of head_radius sitting on the head joint along its bone), then the scale bar.
template <class T>
void draw_filmstrip(io::SvgWriter& svg, double top, const FilmstripLayout& layout, const FilmstripPanel<T>& p,
                    const FilmstripOptions& o, std::size_t index = 0) {
    detail::check_filmstrip(p, o);
    FilmstripLayout l = layout;
    l.viewport.y = top + o.title_px;
    l.sampled_frames.clear();
    for (std::size_t f = 0; f < p.frames; f += o.every_k) l.sampled_frames.push_back(f);
    const auto& vp = l.viewport;
    const std::size_t J = p.skeleton.size();
    const std::string idx = std::to_string(index);
    svg.begin_group_attributes({{"class", "filmstrip"}, {"data-panel", idx}});
    if (!p.title.empty()) svg.text(o.side_px, top + o.title_px * 0.7, p.title, 14);

    svg.begin_clip(vp.x, vp.y, vp.width, vp.height);
    io::SvgStyle frame;
    frame.stroke = "#b0b0b0";
    svg.rect(vp.x, vp.y, vp.width, vp.height, frame);

    // Scene boxes in the side projection: along forward x height, for boxes across the path.
    const auto ext = detail::figure_extents(p, l, o);
    const math::Vec3<T> fwd(T(l.forward[0]), T(0), T(l.forward[1]));
    const math::Vec3<T> lat(T(l.forward[1]), T(0), T(-l.forward[0]));
    const double fwd0 = l.origin[0] * l.forward[0] + l.origin[1] * l.forward[1];
    const double lat0 = l.origin[0] * l.forward[1] - l.origin[1] * l.forward[0];
    for (std::size_t i = 0; i < p.scene.size(); ++i) {
        const auto& b = p.scene.box(i);
        const auto pl = math::project(b, lat);
        if (double(pl.hi) - lat0 < ext[2].lo - o.lateral_margin || double(pl.lo) - lat0 > ext[2].hi + o.lateral_margin) continue;
        const auto pf = math::project(b, fwd);
        const auto a = vp.map(double(pf.lo) - fwd0, double(b.max.y()));
        const auto c = vp.map(double(pf.hi) - fwd0, double(b.min.y()));
        io::SvgStyle s;
        s.fill = "#8c8c8c";
        s.fill_opacity = 0.55;
        s.stroke = "#404040";
        svg.begin_group_attributes({{"class", "box"}, {"data-name", p.scene.name(i)}});
        svg.rect(a[0], a[1], c[0] - a[0], c[1] - a[1], s);
        svg.end_group();
    }
    io::SvgStyle floor;
    floor.stroke = "#2ca02c";
    floor.stroke_width = 2;
    const auto fa = vp.map(vp.u_min, l.floor_height), fb = vp.map(vp.u_max, l.floor_height);
    svg.line(fa[0], fa[1], fb[0], fb[1], floor);

    const auto head = p.skeleton.find(o.head_joint);
    const double r_px = o.head_radius * vp.scale();
    for (std::size_t k = 0; k < l.sampled_frames.size(); ++k) {
        const std::size_t f = l.sampled_frames[k];
        io::SvgStyle bone;
        bone.stroke = detail::fade_colour(k, l.sampled_frames.size(), o.fade);
        bone.stroke_width = o.stroke_px;
        svg.begin_group_attributes({{"class", "figure"}, {"data-frame", std::to_string(f)}});
        const auto pos = [&](std::size_t j) { return p.positions[f * J + j]; };
        const auto px = [&](const math::Vec3<T>& q) { return vp.map(l.distance(q), double(q.y())); };
        for (std::size_t j = 1; j < J; ++j) {
            const int par = p.skeleton.parent(j);
            if (par < 0) continue;
            const auto& a = pos(static_cast<std::size_t>(par));
            const auto& c = pos(j);
            if ((c - a).norm() < T(1e-6)) continue;
            const auto pa = px(a), pc = px(c);
            svg.line(pa[0], pa[1], pc[0], pc[1], bone);
        }
        if (head) {
            const auto h = pos(*head);
            math::Vec3<T> dir = math::Vec3<T>::UnitY();
            const int par = p.skeleton.parent(*head);
            if (par >= 0) {
                const math::Vec3<T> d = h - pos(static_cast<std::size_t>(par));
                if (d.norm() > T(1e-6)) dir = d.normalized();
            }
            const auto c = px(math::Vec3<T>(h + dir * T(o.head_radius)));
            io::SvgStyle hs = bone;
            hs.fill = "#ffffff";
            svg.circle(c[0], c[1], r_px, hs);
        }
        svg.end_group();
    }
    svg.end_group();  // clip

    // Scale bar and frame note in the footer.
    io::SvgStyle bar;
    bar.stroke = "#000000";
    bar.stroke_width = 2;
    const double y = vp.y + vp.height + o.footer_px * 0.45, x0 = vp.x, x1 = vp.x + o.scale_bar_m * vp.scale();
    svg.line(x0, y, x1, y, bar);
    svg.line(x0, y - 4, x0, y + 4, bar);
    svg.line(x1, y - 4, x1, y + 4, bar);
    svg.text(x1 + 6, y + 4, detail::metres_label(o.scale_bar_m), 11);
    svg.text(vp.x + vp.width, y + 4,
             "every " + std::to_string(o.every_k) + " frames, " + std::to_string(l.sampled_frames.size()) + " of " +
                 std::to_string(p.frames) + "; side view, distance along the path",
             11, "end", "#404040");
    svg.end_group();
}

/// A single filmstrip as an SVG writer (call .str() or .save(path)); title = o.title.
template <class T>
io::SvgWriter filmstrip(const skeleton::Skeleton<T>& skel, std::span<const math::Vec3<T>> positions, std::size_t frames,
                        const sensor::Scene<T>& scene, const FilmstripOptions& o = {}) {
    const std::array<FilmstripPanel<T>, 1> panel{{{skel, positions, frames, scene, o.title}}};
    const auto l = filmstrip_layout(std::span<const FilmstripPanel<T>>(panel), o);
    io::SvgWriter svg(l.width, l.height);
    svg.title(o.title.empty() ? std::string("envmotion filmstrip") : o.title);
    draw_filmstrip(svg, 0.0, l, panel[0], o, 0);
    return svg;
}

/// The SVG document of filmstrip().
template <class T>
std::string filmstrip_svg(const skeleton::Skeleton<T>& skel, std::span<const math::Vec3<T>> positions, std::size_t frames,
                          const sensor::Scene<T>& scene, const FilmstripOptions& o = {}) {
    return filmstrip(skel, positions, frames, scene, o).str();
}

/// Panels stacked one above the other, each with its own title, sharing one layout (forward
/// axis, origin, ranges, scale) so the same distance is at the same x in every strip; o.title,
/// when set, heads the document. For the paper figure: the same input through an open scene
/// and through a scene with an overhead obstacle.
template <class T>
io::SvgWriter filmstrip_stack(std::span<const FilmstripPanel<T>> panels, const FilmstripOptions& o = {}) {
    const auto l = filmstrip_layout(panels, o);
    const double head = o.title.empty() ? 0.0 : o.title_px;
    io::SvgWriter svg(l.width, head + double(panels.size()) * l.height);
    svg.title(o.title.empty() ? std::string("envmotion filmstrips") : o.title);
    if (!o.title.empty()) svg.text(l.width / 2, o.title_px * 0.7, o.title, 16, "middle");
    for (std::size_t i = 0; i < panels.size(); ++i) draw_filmstrip(svg, head + double(i) * l.height, l, panels[i], o, i);
    return svg;
}

template <class T>
std::string filmstrip_stack_svg(std::span<const FilmstripPanel<T>> panels, const FilmstripOptions& o = {}) {
    return filmstrip_stack(panels, o).str();
}

}  // namespace envmotion::runtime

#endif
