// runtime::RootPath: where the avatar walks — a straight line, a polyline of waypoints at a
// speed, or the recorded root trajectory of a clip — sampled as RootMotion per time.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_ROOT_PATH_HPP
#define ENVMOTION_RUNTIME_ROOT_PATH_HPP

#include <envmotion/error.hpp>
#include <envmotion/math/vec3.hpp>
#include <envmotion/runtime/locomotion.hpp>
#include <envmotion/runtime/root_motion.hpp>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace envmotion::runtime {

/// A path on the floor plane (x, z), metres; at(t) gives the avatar's RootMotion at t seconds.
/// Kinds:
/// - straight: from `start` along `heading` at `speed` m/s, forever;
/// - polyline: through waypoints at `speed`, stopping at the last one; the heading follows the
///   tangent averaged over +-`turn_radius` metres of path (corners are rounded, not snapped);
/// - samples: one RootMotion per frame at `fps` (a clip's root trajectory), held after the end.
class RootPath {
public:
    static RootPath straight(double speed, double heading = 0.0, math::Vec3<float> start = math::Vec3<float>::Zero()) {
        if (!std::isfinite(speed) || !std::isfinite(heading) || !start.allFinite())
            ENVMOTION_THROW(invalid_argument, "RootPath::straight: expected finite speed, heading and start");
        RootPath p;
        p.kind_ = Kind::straight;
        p.speed_ = speed;
        p.heading_ = heading;
        p.start_ = start;
        return p;
    }

    static RootPath polyline(std::vector<math::Vec3<float>> waypoints, double speed, double turn_radius = 0.5) {
        if (waypoints.size() < 2) ENVMOTION_THROW(invalid_argument, "RootPath::polyline: expected at least 2 waypoints, found " + std::to_string(waypoints.size()));
        if (!(speed > 0.0) || !std::isfinite(speed)) ENVMOTION_THROW(invalid_argument, "RootPath::polyline: speed: expected > 0 m/s");
        RootPath p;
        p.kind_ = Kind::polyline;
        p.speed_ = speed;
        p.turn_radius_ = turn_radius;
        p.cum_.push_back(0.0);
        for (std::size_t i = 0; i < waypoints.size(); ++i) {
            if (!waypoints[i].allFinite()) ENVMOTION_THROW(invalid_argument, "RootPath::polyline: waypoint " + std::to_string(i) + " is not finite");
            waypoints[i].y() = 0.0f;
            if (i > 0) {
                const double d = (waypoints[i] - waypoints[i - 1]).norm();
                if (!(d > 1e-6)) ENVMOTION_THROW(invalid_argument, "RootPath::polyline: waypoints " + std::to_string(i - 1) + " and " + std::to_string(i) + " coincide");
                p.cum_.push_back(p.cum_.back() + d);
            }
        }
        p.points_ = std::move(waypoints);
        return p;
    }

    static RootPath samples(std::vector<RootMotion> frames, double fps) {
        if (frames.empty()) ENVMOTION_THROW(invalid_argument, "RootPath::samples: no frames");
        if (!(fps > 0.0)) ENVMOTION_THROW(invalid_argument, "RootPath::samples: fps must be > 0");
        RootPath p;
        p.kind_ = Kind::samples;
        p.fps_ = fps;
        p.frames_ = std::move(frames);
        return p;
    }

    /// The avatar's root motion at t seconds (t < 0 counts as 0). noexcept, no allocation.
    RootMotion at(double t) const noexcept {
        t = std::max(0.0, t);
        RootMotion r;
        switch (kind_) {
            case Kind::straight: {
                const double d = speed_ * t;
                r.position = start_ + math::Vec3<float>(static_cast<float>(std::sin(heading_) * d), 0.0f, static_cast<float>(std::cos(heading_) * d));
                r.position.y() = 0.0f;
                r.heading = static_cast<float>(heading_);
                return r;
            }
            case Kind::polyline: {
                const double s = std::min(speed_ * t, cum_.back());
                r.position = point_at(s);
                // Tangent averaged over the neighbourhood (chord from s - radius to s + radius).
                const double a = std::max(0.0, s - turn_radius_), b = std::min(cum_.back(), s + turn_radius_);
                math::Vec3<float> d = point_at(b) - point_at(a);
                if (d.squaredNorm() < 1e-12f) d = points_.back() - points_[points_.size() - 2];
                r.heading = std::atan2(d.x(), d.z());
                return r;
            }
            case Kind::samples: {
                const double f = t * fps_;
                const auto i0 = std::min(frames_.size() - 1, static_cast<std::size_t>(f));
                const std::size_t i1 = std::min(frames_.size() - 1, i0 + 1);
                const float a = static_cast<float>(std::clamp(f - static_cast<double>(i0), 0.0, 1.0));
                r.position = frames_[i0].position * (1.0f - a) + frames_[i1].position * a;
                // Headings are unwrapped by the caller (continuous): linear interpolation is fine.
                r.heading = frames_[i0].heading * (1.0f - a) + frames_[i1].heading * a;
                return r;
            }
        }
        return r;
    }

    /// at(t) plus the look-ahead a locomotion model reads: RootMotion::ahead = the positions at
    /// t + runtime::lookahead_seconds (a polyline and a clip's samples hold their end, so a path
    /// that stops looks ahead to where it stops). noexcept, no allocation.
    RootMotion at_with_lookahead(double t) const noexcept {
        RootMotion r = at(t);
        std::array<math::Vec3<float>, 3> a;
        for (std::size_t i = 0; i < 3; ++i) a[i] = at(std::max(0.0, t) + static_cast<double>(lookahead_seconds[i])).position;
        r.ahead = a;
        return r;
    }

    /// Length of a polyline in metres (0 for the other kinds).
    double length() const noexcept { return kind_ == Kind::polyline ? cum_.back() : 0.0; }

private:
    enum class Kind { straight, polyline, samples };
    RootPath() = default;

    math::Vec3<float> point_at(double s) const noexcept {
        const auto it = std::upper_bound(cum_.begin(), cum_.end(), s);
        std::size_t i = static_cast<std::size_t>(std::distance(cum_.begin(), it));
        i = std::clamp<std::size_t>(i, 1, points_.size() - 1);
        const double a = std::clamp((s - cum_[i - 1]) / (cum_[i] - cum_[i - 1]), 0.0, 1.0);
        return points_[i - 1] + (points_[i] - points_[i - 1]) * static_cast<float>(a);
    }

    Kind kind_ = Kind::straight;
    double speed_ = 0.0, heading_ = 0.0, turn_radius_ = 0.5, fps_ = 30.0;
    math::Vec3<float> start_ = math::Vec3<float>::Zero();
    std::vector<math::Vec3<float>> points_;
    std::vector<double> cum_;
    std::vector<RootMotion> frames_;
};

namespace detail {
inline double parse_path_number(std::string_view tok, const std::string& spec, const char* what) {
    double v = 0.0;
    const auto* end = tok.data() + tok.size();
    const auto r = std::from_chars(tok.data(), end, v);
    if (tok.empty() || r.ec != std::errc() || r.ptr != end || !std::isfinite(v))
        ENVMOTION_THROW(invalid_argument, "--path '" + spec + "': " + what + ": expected a number, found '" + std::string(tok) + "'");
    return v;
}
}  // namespace detail

/// Parses a command-line path:
///   straight:SPEED[:HEADING_DEG]                 from the origin, heading 0 = +Z
///   polyline:SPEED:X,Z;X,Z;...                   waypoints in metres (at least two)
/// Errors (invalid_argument) quote the spec and name the part that is wrong.
inline RootPath parse_path_spec(const std::string& spec) {
    std::vector<std::string_view> parts;
    std::string_view rest(spec);
    for (std::size_t c; (c = rest.find(':')) != std::string_view::npos; rest.remove_prefix(c + 1)) parts.push_back(rest.substr(0, c));
    parts.push_back(rest);
    if (parts[0] == "straight") {
        if (parts.size() < 2 || parts.size() > 3)
            ENVMOTION_THROW(invalid_argument, "--path '" + spec + "': expected straight:SPEED or straight:SPEED:HEADING_DEG");
        const double speed = detail::parse_path_number(parts[1], spec, "SPEED");
        const double heading = parts.size() == 3 ? detail::parse_path_number(parts[2], spec, "HEADING_DEG") : 0.0;
        if (speed < 0.0) ENVMOTION_THROW(invalid_argument, "--path '" + spec + "': SPEED: expected >= 0 m/s");
        return RootPath::straight(speed, heading * 3.14159265358979323846 / 180.0);
    }
    if (parts[0] == "polyline") {
        if (parts.size() != 3) ENVMOTION_THROW(invalid_argument, "--path '" + spec + "': expected polyline:SPEED:X,Z;X,Z;...");
        const double speed = detail::parse_path_number(parts[1], spec, "SPEED");
        std::vector<math::Vec3<float>> pts;
        std::string_view w = parts[2];
        while (!w.empty()) {
            const auto semi = w.find(';');
            const std::string_view pt = w.substr(0, semi);
            const auto comma = pt.find(',');
            if (comma == std::string_view::npos)
                ENVMOTION_THROW(invalid_argument, "--path '" + spec + "': waypoint " + std::to_string(pts.size()) + ": expected X,Z, found '" + std::string(pt) + "'");
            pts.emplace_back(static_cast<float>(detail::parse_path_number(pt.substr(0, comma), spec, "X")), 0.0f,
                             static_cast<float>(detail::parse_path_number(pt.substr(comma + 1), spec, "Z")));
            if (semi == std::string_view::npos) break;
            w.remove_prefix(semi + 1);
        }
        return RootPath::polyline(std::move(pts), speed);
    }
    ENVMOTION_THROW(invalid_argument, "--path '" + spec + "': expected straight:SPEED[:HEADING_DEG] or polyline:SPEED:X,Z;X,Z;...");
}

}  // namespace envmotion::runtime

#endif
