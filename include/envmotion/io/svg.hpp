// Minimal SVG writer: shapes in pixel space plus viewports that map world planes to panels.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_IO_SVG_HPP
#define ENVMOTION_IO_SVG_HPP

#include <envmotion/error.hpp>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <span>
#include <string>
#include <string_view>
#include <utility>

namespace envmotion::io {

/// Presentation attributes of one shape ("none" disables fill or stroke).
struct SvgStyle {
    std::string fill = "none";
    std::string stroke = "#000000";
    double stroke_width = 1.0;
    double fill_opacity = 1.0;
    double stroke_opacity = 1.0;
    /// Optional dash pattern, e.g. "4 2" (empty: solid).
    std::string dash;
};

/// Maps a rectangle of a world plane (u to the right, v up or down) onto a pixel rectangle with
/// one uniform scale, centred. Used for top views (u = world x, v = world z, v down the page, the
/// view from above with +Y towards the viewer) and side views (v = height, up the page).
struct SvgViewport {
    double x = 0, y = 0, width = 100, height = 100;  ///< pixel rectangle
    double u_min = 0, u_max = 1, v_min = 0, v_max = 1;  ///< world rectangle
    bool v_up = true;  ///< true: larger v is higher on the page

    double scale() const noexcept {
        return std::min(width / (u_max - u_min), height / (v_max - v_min));
    }
    std::array<double, 2> map(double u, double v) const noexcept {
        const double s = scale();
        const double ox = x + (width - s * (u_max - u_min)) / 2;
        const double oy = y + (height - s * (v_max - v_min)) / 2;
        return {ox + (u - u_min) * s, v_up ? oy + (v_max - v) * s : oy + (v - v_min) * s};
    }
};

namespace detail {
/// Appends every part to out (avoids chains of temporary strings).
template <class... Parts>
void append(std::string& out, const Parts&... parts) {
    (out.append(std::string_view(parts)), ...);
}
}  // namespace detail

/// Accumulates an SVG document. Coordinates are pixels (x right, y down). Text is XML-escaped.
/// Nothing is written until save() or str().
class SvgWriter {
public:
    SvgWriter(double width, double height) : width_(width), height_(height) {}

    double width() const noexcept { return width_; }
    double height() const noexcept { return height_; }

    void rect(double x, double y, double w, double h, const SvgStyle& s) {
        detail::append(body_, "<rect x=\"", num(x), "\" y=\"", num(y), "\" width=\"", num(w), "\" height=\"", num(h),
                       "\"", style(s), "/>\n");
    }
    void line(double x0, double y0, double x1, double y1, const SvgStyle& s) {
        detail::append(body_, "<line x1=\"", num(x0), "\" y1=\"", num(y0), "\" x2=\"", num(x1), "\" y2=\"", num(y1),
                       "\"", style(s), "/>\n");
    }
    void circle(double cx, double cy, double r, const SvgStyle& s) {
        detail::append(body_, "<circle cx=\"", num(cx), "\" cy=\"", num(cy), "\" r=\"", num(r), "\"", style(s), "/>\n");
    }
    /// Closed polygon through the points.
    void polygon(std::span<const std::array<double, 2>> pts, const SvgStyle& s) { poly("polygon", pts, s); }
    /// Open polyline through the points (stick figures, paths).
    void polyline(std::span<const std::array<double, 2>> pts, const SvgStyle& s) { poly("polyline", pts, s); }
    /// Text at (x, y) baseline; anchor "start", "middle" or "end".
    void text(double x, double y, std::string_view t, double size = 12, std::string_view anchor = "start",
              std::string_view fill = "#000000") {
        detail::append(body_, "<text x=\"", num(x), "\" y=\"", num(y), "\" font-size=\"", num(size),
                       "\" font-family=\"sans-serif\" text-anchor=\"", escape(anchor), "\" fill=\"", escape(fill), "\">",
                       escape(t), "</text>\n");
    }
    /// Starts a group clipped to a pixel rectangle (shapes drawn until end_group stay inside it).
    void begin_clip(double x, double y, double w, double h) {
        const std::string id = "clip" + std::to_string(clips_++);
        detail::append(body_, "<clipPath id=\"", id, "\"><rect x=\"", num(x), "\" y=\"", num(y), "\" width=\"", num(w),
                       "\" height=\"", num(h), "\"/></clipPath>\n<g clip-path=\"url(#", id, ")\">\n");
        ++open_;
    }
    /// Starts a plain group with an optional id (for later styling or tests).
    void begin_group(std::string_view id = {}) {
        if (id.empty()) {
            body_ += "<g>\n";
        } else {
            detail::append(body_, "<g id=\"", escape(id), "\">\n");
        }
        ++open_;
    }
    /// Starts a plain group with the given attributes in order (values are XML-escaped), e.g.
    /// {{"class", "figure"}, {"data-frame", "10"}}, so readers and tests can find it.
    void begin_group_attributes(std::initializer_list<std::pair<std::string_view, std::string_view>> attributes) {
        body_ += "<g";
        for (const auto& [name, value] : attributes) detail::append(body_, " ", name, "=\"", escape(value), "\"");
        body_ += ">\n";
        ++open_;
    }
    void end_group() {
        if (open_ == 0) return;
        body_ += "</g>\n";
        --open_;
    }
    /// A <title> for the document (shown by viewers as a tooltip).
    void title(std::string_view t) { title_ = std::string(t); }

    /// The document; groups still open are closed.
    std::string str() const {
        std::string out;
        detail::append(out, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"",
                       num(width_), "\" height=\"", num(height_), "\" viewBox=\"0 0 ", num(width_), " ", num(height_), "\">\n");
        if (!title_.empty()) detail::append(out, "<title>", escape(title_), "</title>\n");
        detail::append(out, "<rect x=\"0\" y=\"0\" width=\"", num(width_), "\" height=\"", num(height_),
                       "\" fill=\"#ffffff\"/>\n");
        out += body_;
        for (std::size_t i = 0; i < open_; ++i) out += "</g>\n";
        out += "</svg>\n";
        return out;
    }
    /// Writes the document; io_error when the file cannot be written.
    void save(const std::filesystem::path& path) const {
        std::ofstream f(path, std::ios::binary);
        if (!f) ENVMOTION_THROW(io_error, "cannot open SVG file '" + path.string() + "' for writing");
        f << str();
        if (!f) ENVMOTION_THROW(io_error, "failed writing SVG file '" + path.string() + "'");
    }

    /// XML-escapes &, <, >, " and '.
    static std::string escape(std::string_view t) {
        std::string o;
        o.reserve(t.size());
        for (char c : t) {
            switch (c) {
                case '&': o += "&amp;"; break;
                case '<': o += "&lt;"; break;
                case '>': o += "&gt;"; break;
                case '"': o += "&quot;"; break;
                case '\'': o += "&apos;"; break;
                default: o += c;
            }
        }
        return o;
    }
    /// Pixel numbers with two decimals ("-0.00" normalised to "0.00").
    static std::string num(double v) {
        char buf[48];
        std::snprintf(buf, sizeof buf, "%.2f", v);
        std::string s(buf);
        if (s == "-0.00") s = "0.00";
        return s;
    }

private:
    void poly(const char* tag, std::span<const std::array<double, 2>> pts, const SvgStyle& s) {
        detail::append(body_, "<", tag, " points=\"");
        for (std::size_t i = 0; i < pts.size(); ++i) detail::append(body_, i ? " " : "", num(pts[i][0]), ",", num(pts[i][1]));
        detail::append(body_, "\"", style(s), "/>\n");
    }
    static std::string style(const SvgStyle& s) {
        std::string a;
        detail::append(a, " fill=\"", escape(s.fill), "\" stroke=\"", escape(s.stroke), "\" stroke-width=\"",
                       num(s.stroke_width), "\"");
        if (s.fill_opacity < 1.0) detail::append(a, " fill-opacity=\"", num(s.fill_opacity), "\"");
        if (s.stroke_opacity < 1.0) detail::append(a, " stroke-opacity=\"", num(s.stroke_opacity), "\"");
        if (!s.dash.empty()) detail::append(a, " stroke-dasharray=\"", escape(s.dash), "\"");
        return a;
    }

    double width_, height_;
    std::string body_;
    std::string title_;
    std::size_t clips_ = 0;
    std::size_t open_ = 0;
};

}  // namespace envmotion::io

#endif
