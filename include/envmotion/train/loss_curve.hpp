// train loss curve: an SVG plot of train and dev loss per epoch (io::SvgWriter).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TRAIN_LOSS_CURVE_HPP
#define ENVMOTION_TRAIN_LOSS_CURVE_HPP

#include <envmotion/io/svg.hpp>
#include <envmotion/train/reports.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

namespace envmotion::train {

/// The loss curve as an SVG document: x = epoch (1-based), y = loss (log10 scale when the
/// losses span more than a factor 10); train in blue (id "train"), dev in orange (id "dev"),
/// the best dev epoch marked. An empty history gives a plot with a "no epochs" note.
inline std::string loss_curve_svg(const std::vector<EpochReport>& history, const std::string& title = "envmotion train") {
    const double W = 720, H = 420, left = 80, right = 20, top = 40, bottom = 50;
    io::SvgWriter svg(W, H);
    svg.title(title);
    svg.text(W / 2, 24, title, 15, "middle");
    const io::SvgStyle axis{"none", "#444444", 1.0, 1.0, 1.0, ""};
    svg.line(left, H - bottom, W - right, H - bottom, axis);
    svg.line(left, top, left, H - bottom, axis);
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const auto& e : history)
        for (double v : {e.train_loss, e.dev_loss})
            if (std::isfinite(v) && v > 0) {
                lo = std::min(lo, v);
                hi = std::max(hi, v);
            }
    if (history.empty() || !(hi >= lo)) {
        svg.text(W / 2, H / 2, "no epochs", 13, "middle");
        return svg.str();
    }
    const bool logy = hi / lo > 10.0;
    auto fy = [&](double v) { return logy ? std::log10(v) : v; };
    double y0 = fy(lo), y1 = fy(hi);
    if (y1 - y0 < 1e-12) {
        y0 -= 0.5 * std::abs(y0) + 1e-3;
        y1 += 0.5 * std::abs(y1) + 1e-3;
    }
    const double pad = 0.05 * (y1 - y0);
    y0 -= pad;
    y1 += pad;
    const double n = static_cast<double>(history.back().epoch + 1);
    const double x_lo = history.size() > 1 ? static_cast<double>(history.front().epoch + 1) : 0.5;
    const double x_hi = history.size() > 1 ? n : 1.5;
    auto px = [&](double epoch1) { return left + (epoch1 - x_lo) / (x_hi - x_lo) * (W - left - right); };
    auto py = [&](double v) { return H - bottom - (fy(v) - y0) / (y1 - y0) * (H - top - bottom); };
    // Ticks: 5 on y, up to 10 on x.
    const io::SvgStyle grid{"none", "#dddddd", 1.0, 1.0, 1.0, ""};
    for (int i = 0; i <= 4; ++i) {
        const double yv = y0 + (y1 - y0) * i / 4.0;
        const double v = logy ? std::pow(10.0, yv) : yv;
        const double y = H - bottom - (yv - y0) / (y1 - y0) * (H - top - bottom);
        svg.line(left, y, W - right, y, grid);
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.3g", v);
        svg.text(left - 6, y + 4, buf, 11, "end");
    }
    const std::size_t count = history.size();
    const std::size_t every = std::max<std::size_t>(1, (count + 9) / 10);
    for (std::size_t i = 0; i < count; i += every) {
        const double e1 = static_cast<double>(history[i].epoch + 1);
        svg.text(px(e1), H - bottom + 16, std::to_string(history[i].epoch + 1), 11, "middle");
    }
    svg.text((left + W - right) / 2, H - 12, "epoch", 12, "middle");
    svg.text(16, top - 14, logy ? "loss (log scale)" : "loss", 12, "start");
    auto series = [&](const char* id, const char* colour, bool dev) {
        std::vector<std::array<double, 2>> pts;
        for (const auto& e : history) {
            const double v = dev ? e.dev_loss : e.train_loss;
            if (std::isfinite(v) && v > 0) pts.push_back({px(static_cast<double>(e.epoch + 1)), py(v)});
        }
        if (pts.empty()) return false;
        svg.begin_group(id);
        svg.polyline(pts, io::SvgStyle{"none", colour, 2.0, 1.0, 1.0, ""});
        for (const auto& p : pts) svg.circle(p[0], p[1], 2.5, io::SvgStyle{colour, "none", 0.0, 1.0, 1.0, ""});
        svg.end_group();
        return true;
    };
    series("train", "#1f77b4", false);
    const bool has_dev = series("dev", "#ff7f0e", true);
    for (const auto& e : history)
        if (e.best && std::isfinite(e.dev_loss) && e.dev_loss > 0)
            svg.circle(px(static_cast<double>(e.epoch + 1)), py(e.dev_loss), 5.0, io::SvgStyle{"none", "#d62728", 1.5, 1.0, 1.0, ""});
    svg.line(W - 170, top + 8, W - 150, top + 8, io::SvgStyle{"none", "#1f77b4", 2.0, 1.0, 1.0, ""});
    svg.text(W - 145, top + 12, "train loss", 11);
    if (has_dev) {
        svg.line(W - 170, top + 26, W - 150, top + 26, io::SvgStyle{"none", "#ff7f0e", 2.0, 1.0, 1.0, ""});
        svg.text(W - 145, top + 30, "dev loss (o best)", 11);
    }
    return svg.str();
}

/// Writes loss_curve_svg to a file (io_error when it cannot be written).
inline void write_loss_curve(const std::filesystem::path& path, const std::vector<EpochReport>& history,
                             const std::string& title = "envmotion train") {
    std::ofstream f(path, std::ios::binary);
    if (!f) ENVMOTION_THROW(io_error, "cannot open SVG file '" + path.string() + "' for writing");
    f << loss_curve_svg(history, title);
    if (!f) ENVMOTION_THROW(io_error, "failed writing SVG file '" + path.string() + "'");
}

}  // namespace envmotion::train

#endif
