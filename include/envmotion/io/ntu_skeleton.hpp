// NTU RGB+D `.skeleton` text files (Kinect v2 bodies with w-first joint orientations): reader and writer.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_IO_NTU_SKELETON_HPP
#define ENVMOTION_IO_NTU_SKELETON_HPP

#include <envmotion/error.hpp>
#include <envmotion/io/detail/text.hpp>
#include <envmotion/io/kinect_csv.hpp>
#include <envmotion/skeleton/joint_map.hpp>
#include <envmotion/skeleton/kinect_upper.hpp>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace envmotion::io {

/// One body of one NTU frame: the body-info line and the 25 joints (camera space, metres;
/// orientations w-first in the file, stored as math::Quat).
template <class T>
struct NtuBody {
    std::string id;  ///< the Kinect tracking id as written (a 64-bit integer)
    /// clipedEdges, handLeftConfidence, handLeftState, handRightConfidence, handRightState,
    /// isRestricted, leanX, leanY, trackingState (the body-info line after the id).
    std::array<double, 9> info{};
    skeleton::KinectBody<T> joints;
};

/// Every body of every frame of a `.skeleton` file.
template <class T>
struct NtuSkeletonFile {
    std::string source;
    std::vector<std::vector<NtuBody<T>>> frames;
};

namespace detail {

inline constexpr std::string_view ntu_joint_fields[12] = {"x",      "y",      "z",      "depthX",       "depthY",       "colorX",
                                                          "colorY", "orientationW", "orientationX", "orientationY", "orientationZ",
                                                          "trackingState"};

/// Non-blank lines of a text with their numbers, consumed one at a time.
class LineCursor {
public:
    LineCursor(std::string_view text, std::string source) : source_(std::move(source)) {
        for (const auto& l : split_lines(text))
            if (!split_ws(l.text).empty()) lines_.push_back(l);
    }
    bool done() const noexcept { return next_ >= lines_.size(); }
    /// Non-blank lines not taken yet.
    std::size_t remaining() const noexcept { return lines_.size() - next_; }
    /// The next non-blank line; at end of file a parse_error saying what was expected.
    const Line& take(const std::string& expected) {
        if (done()) ENVMOTION_THROW(parse_error, source_ + ": expected " + expected + ", found end of file");
        return lines_[next_++];
    }
    const Line& peek() const noexcept { return lines_[next_]; }
    std::string where(const Line& l) const { return source_ + ":" + std::to_string(l.number); }

private:
    std::string source_;
    std::vector<Line> lines_;
    std::size_t next_ = 0;
};

inline std::size_t ntu_count(LineCursor& cur, const std::string& what, const std::string& context,
                             std::string* where = nullptr) {
    const Line& l = cur.take(what + context);
    if (where) *where = cur.where(l);
    const auto toks = split_ws(l.text);
    std::size_t n = 0;
    if (toks.size() != 1 || !parse_count(toks[0], n))
        ENVMOTION_THROW(parse_error, cur.where(l) + ": field '" + what + "'" + context +
                                         ": expected one non-negative integer, found " + quoted(l.text));
    return n;
}

}  // namespace detail

/// Parses NTU RGB+D skeleton text: line 1 the frame count; per frame a body count; per body a
/// line of 10 values (bodyID clipedEdges handLeftConfidence handLeftState handRightConfidence
/// handRightState isRestricted leanX leanY trackingState), a joint count (must be 25) and 25
/// lines of 12 values (x y z depthX depthY colorX colorY orientationW orientationX orientationY
/// orientationZ trackingState), joints in joint_sets::kinect_v2 order. Blank lines are ignored.
/// Orientations must be unit (|q| within 0.01 of 1) or all zero (not reported); tracking states
/// 0/1/2. Errors: parse_error "source:line[:column]: <what> of frame F: expected ..., found ...".
template <class T>
NtuSkeletonFile<T> parse_ntu_skeleton_bodies(std::string_view text, const std::string& source = "<memory>") {
    NtuSkeletonFile<T> file;
    file.source = source;
    detail::LineCursor cur(text, source);
    std::string count_at;
    const std::size_t frames = detail::ntu_count(cur, "frame count", "", &count_at);
    // Every frame has at least its body-count line: a larger count cannot be right, and sizing
    // the frame list from it would let one short line ask for gigabytes.
    if (frames > cur.remaining())
        ENVMOTION_THROW(parse_error, count_at + ": field 'frame count': expected at most " + std::to_string(cur.remaining()) +
                                         " (each frame needs a body-count line and " + std::to_string(cur.remaining()) +
                                         " lines follow), found " + std::to_string(frames));
    file.frames.resize(frames);
    for (std::size_t f = 0; f < frames; ++f) {
        const std::string of_frame = " of frame " + std::to_string(f + 1) + " (of " + std::to_string(frames) + ")";
        const std::size_t nb = detail::ntu_count(cur, "body count", of_frame);
        for (std::size_t b = 0; b < nb; ++b) {
            const std::string of_body = " of body " + std::to_string(b + 1) + of_frame;
            NtuBody<T> body;
            {
                const auto& l = cur.take("the body-info line" + of_body);
                const auto toks = detail::split_ws(l.text);
                if (toks.size() != 10)
                    ENVMOTION_THROW(parse_error, cur.where(l) + ": body-info line" + of_body +
                                                     ": expected 10 values (bodyID clipedEdges handLeftConfidence handLeftState "
                                                     "handRightConfidence handRightState isRestricted leanX leanY trackingState), found " +
                                                     std::to_string(toks.size()));
                std::size_t id = 0;
                if (!detail::parse_count(toks[0], id))
                    ENVMOTION_THROW(parse_error, cur.where(l) + ":1: field 'bodyID'" + of_body +
                                                     ": expected a non-negative integer, found " + detail::quoted(toks[0]));
                body.id = std::string(toks[0]);
                static constexpr const char* info_names[9] = {"clipedEdges", "handLeftConfidence", "handLeftState",
                                                              "handRightConfidence", "handRightState", "isRestricted",
                                                              "leanX", "leanY", "trackingState"};
                for (std::size_t k = 0; k < 9; ++k)
                    if (!detail::parse_number(toks[k + 1], body.info[k]))
                        ENVMOTION_THROW(parse_error, cur.where(l) + ":" + std::to_string(k + 2) + ": field '" + info_names[k] + "'" +
                                                         of_body + ": expected a finite number, found " + detail::quoted(toks[k + 1]));
            }
            std::string count_where;
            const std::size_t nj = detail::ntu_count(cur, "joint count", of_body, &count_where);
            if (nj != 25)
                ENVMOTION_THROW(parse_error, count_where + ": field 'joint count'" + of_body + ": expected 25 (Kinect v2), found " +
                                                 std::to_string(nj));
            body.joints.has_orientations = true;
            for (std::size_t j = 0; j < 25; ++j) {
                const std::string joint = " of joint " + std::string(skeleton::joint_sets::kinect_v2.names[j]) + " (" +
                                          std::to_string(j) + ")" + of_body;
                const auto& l = cur.take("a joint line" + joint);
                const auto toks = detail::split_ws(l.text);
                if (toks.size() != 12)
                    ENVMOTION_THROW(parse_error, cur.where(l) + ": joint line" + joint +
                                                     ": expected 12 values (x y z depthX depthY colorX colorY orientationW "
                                                     "orientationX orientationY orientationZ trackingState), found " +
                                                     std::to_string(toks.size()));
                double v[11];
                for (std::size_t k = 0; k < 11; ++k)
                    if (!detail::parse_number(toks[k], v[k]))
                        ENVMOTION_THROW(parse_error, cur.where(l) + ":" + std::to_string(k + 1) + ": field '" +
                                                         std::string(detail::ntu_joint_fields[k]) + "'" + joint +
                                                         ": expected a finite number, found " + detail::quoted(toks[k]));
                if (!detail::parse_tracking_state(toks[11], body.joints.states[j]))
                    ENVMOTION_THROW(parse_error, cur.where(l) + ":12: field 'trackingState'" + joint +
                                                     ": expected 0, 1 or 2 (not tracked, inferred, tracked), found " +
                                                     detail::quoted(toks[11]));
                body.joints.positions[j] = math::Vec3<T>(static_cast<T>(v[0]), static_cast<T>(v[1]), static_cast<T>(v[2]));
                const double n2 = v[7] * v[7] + v[8] * v[8] + v[9] * v[9] + v[10] * v[10];
                if (n2 != 0.0 && std::abs(std::sqrt(n2) - 1.0) > 0.01)
                    ENVMOTION_THROW(parse_error, cur.where(l) + ":8: field 'orientationW..Z'" + joint +
                                                     ": expected a unit quaternion or all zeros, found norm " +
                                                     detail::format_number(std::sqrt(n2)));
                body.joints.orientations[j] = math::Quat<T>(static_cast<T>(v[7]), static_cast<T>(v[8]), static_cast<T>(v[9]),
                                                            static_cast<T>(v[10]));
            }
            file.frames[f].push_back(std::move(body));
        }
    }
    if (!cur.done())
        ENVMOTION_THROW(parse_error, cur.where(cur.peek()) + ": expected end of file after " + std::to_string(frames) +
                                         " frames (frame count on the first line), found " + detail::quoted(cur.peek().text));
    return file;
}

/// One body's recording from an NTU file: the body whose tracking id appears first in the file
/// (NTU's two-person actions hold two ids). Frames where that body is absent become empty frames
/// (all joints not tracked, counted in empty_frames). NTU has no timestamps: they are generated
/// at 30 fps (timestamps_synthesized = true). Camera space; orientations w-first -> math::Quat.
template <class T>
KinectRecording<T> ntu_recording(const NtuSkeletonFile<T>& file) {
    KinectRecording<T> rec;
    rec.source = file.source;
    rec.timestamps_synthesized = true;
    rec.has_orientations = true;
    std::string id;
    for (const auto& fr : file.frames)
        if (!fr.empty()) {
            id = fr.front().id;
            break;
        }
    for (std::size_t f = 0; f < file.frames.size(); ++f) {
        rec.timestamps.push_back(static_cast<std::int64_t>(std::llround(static_cast<double>(f) * 1e7 / 30.0)));
        const NtuBody<T>* found = nullptr;
        for (const auto& b : file.frames[f])
            if (b.id == id) found = &b;
        if (found) {
            rec.bodies.push_back(found->joints);
        } else {
            skeleton::KinectBody<T> empty;
            empty.has_orientations = true;
            rec.bodies.push_back(empty);
            ++rec.empty_frames;
        }
    }
    return rec;
}

template <class T>
KinectRecording<T> parse_ntu_skeleton(std::string_view text, const std::string& source = "<memory>") {
    return ntu_recording(parse_ntu_skeleton_bodies<T>(text, source));
}

template <class T>
KinectRecording<T> read_ntu_skeleton(const std::filesystem::path& path) {
    return parse_ntu_skeleton<T>(detail::read_file(path), path.string());
}

/// NTU skeleton text of a one-body recording (empty frames -> body count 0). The body-info line
/// is `body_id 0 0 0 0 0 0 0 0 2`; depth/color pixel coordinates are not known and written as 0;
/// orientations w-first (zeros when the recording has none). Inverse of parse_ntu_skeleton for
/// positions, states and orientations.
template <class T>
std::string format_ntu_skeleton(const KinectRecording<T>& rec, const std::string& body_id = "72057594037927936") {
    std::string out = std::to_string(rec.frames()) + "\n";
    for (const auto& b : rec.bodies) {
        bool present = false;
        for (auto s : b.states) present = present || s != skeleton::TrackingState::not_tracked;
        if (!present) {
            out += "0\n";
            continue;
        }
        // Built by appending (operator+ chains trip GCC 12's false -Wrestrict, bug 105329).
        out.append("1\n").append(body_id).append(" 0 0 0 0 0 0 0 0 2\n25\n");
        for (std::size_t j = 0; j < 25; ++j) {
            for (int c = 0; c < 3; ++c) out.append(detail::format_number(static_cast<double>(b.positions[j][c]))).push_back(' ');
            out.append("0 0 0 0");
            const auto& q = b.orientations[j];
            for (T v : {q.w(), q.x(), q.y(), q.z()}) {
                out.push_back(' ');
                out.append(detail::format_number(b.has_orientations ? static_cast<double>(v) : 0.0));
            }
            out.push_back(' ');
            out.append(std::to_string(static_cast<int>(b.states[j]))).push_back('\n');
        }
    }
    return out;
}

}  // namespace envmotion::io

#endif
