// BVH motion files: reader and writer over skeleton::Clip (any channel layout, End Sites).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_IO_BVH_HPP
#define ENVMOTION_IO_BVH_HPP

#include <envmotion/error.hpp>
#include <envmotion/io/detail/text.hpp>
#include <envmotion/math/euler.hpp>
#include <envmotion/skeleton/pose.hpp>
#include <envmotion/skeleton/skeleton_builder.hpp>

#include <algorithm>
#include <cstddef>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace envmotion::io {

/// Parses BVH text into a clip. Conventions: rotation channels are Euler angles in degrees,
/// composed in the listed channel order (R = R_first * R_second * R_third); a joint's local
/// translation is its OFFSET plus its position channel values (as three.js and Blender read
/// it); units are the file's (scale them with skeleton::scaled). Accepts any number and order
/// of channels per joint (0, 3 or 6, including 6 on every joint), End Sites, tabs or spaces,
/// LF / CRLF / CR line ends. Each frame must be on one line. The number of frame lines must
/// equal `Frames:`. Errors throw parse_error naming `source`, the line, what was expected and
/// what was found.
template <class T = double>
skeleton::Clip<T> parse_bvh(std::string_view text, const std::string& source = "<memory>");

/// Reads a BVH file (see parse_bvh); io_error when it cannot be read.
template <class T = double>
skeleton::Clip<T> read_bvh(const std::filesystem::path& path) {
    const std::string text = detail::read_file(path);
    return parse_bvh<T>(text, path.string());
}

struct BvhWriteOptions {
    /// Rewrite each joint's Euler angles so consecutive frames never jump by ~360 degrees.
    bool unwrap_angles = true;
};

/// BVH text of a clip, with the skeleton's own channel layout. Numbers are written in the
/// shortest form that reads back to the same double, so read -> write -> read is exact up to
/// the Euler conversion (~1e-12 rad).
template <class T>
std::string format_bvh(const skeleton::Clip<T>& clip, const BvhWriteOptions& options = {});

template <class T>
void write_bvh(const skeleton::Clip<T>& clip, const std::filesystem::path& path, const BvhWriteOptions& options = {}) {
    detail::write_file(path, format_bvh(clip, options));
}

// ---------------------------------------------------------------------------------------------

namespace detail {

struct BvhToken {
    std::string_view text;
    std::size_t line;
};

class BvhHierarchyReader {
public:
    BvhHierarchyReader(const std::vector<Line>& lines, const std::string& source) : source_(source) {
        for (std::size_t li = 0; li < lines.size(); ++li) {
            for (auto tok : split_ws(lines[li].text)) tokens_.push_back({tok, lines[li].number});
            if (!tokens_.empty() && tokens_.back().text == "MOTION") {
                motion_line_index_ = li;
                break;
            }
        }
        last_line_ = lines.empty() ? 1 : lines.back().number;
    }

    [[noreturn]] void fail(const std::string& expected, const BvhToken* found) const {
        const std::string where = source_ + ":" + std::to_string(found ? found->line : last_line_);
        ENVMOTION_THROW(parse_error, where + ": expected " + expected + ", found " +
                                         (found ? quoted(found->text) : std::string("end of file")));
    }
    const BvhToken* peek() const noexcept { return pos_ < tokens_.size() ? &tokens_[pos_] : nullptr; }
    const BvhToken& next(const std::string& expected) {
        if (pos_ >= tokens_.size()) fail(expected, nullptr);
        return tokens_[pos_++];
    }
    void expect(std::string_view word) {
        const BvhToken& t = next(quoted(word));
        if (t.text != word) fail(quoted(word), &t);
    }
    template <class T>
    T number(const std::string& what) {
        const BvhToken& t = next(what);
        T v{};
        if (!parse_number(t.text, v)) fail(what, &t);
        return v;
    }
    std::optional<std::size_t> motion_line_index() const noexcept { return motion_line_index_; }
    const std::string& source() const noexcept { return source_; }

private:
    std::string source_;
    std::vector<BvhToken> tokens_;
    std::size_t pos_ = 0;
    std::optional<std::size_t> motion_line_index_;
    std::size_t last_line_ = 1;
};

/// Deepest joint nesting parse_bvh accepts (the root is depth 0). Real skeletons are < 40 deep;
/// the joint reader recurses per level, and 50,000 nested JOINTs (a 2 MB file) overflowed the stack.
inline constexpr std::size_t bvh_max_depth = 1000;

template <class T>
void parse_bvh_joint(BvhHierarchyReader& r, skeleton::SkeletonBuilder<T>& b, const std::string& name,
                     std::optional<std::size_t> parent, std::size_t depth = 0) {
    r.expect("{");
    r.expect("OFFSET");
    math::Vec3<T> offset;
    offset.x() = r.number<T>("OFFSET x of joint '" + name + "' (a number)");
    offset.y() = r.number<T>("OFFSET y of joint '" + name + "' (a number)");
    offset.z() = r.number<T>("OFFSET z of joint '" + name + "' (a number)");
    r.expect("CHANNELS");
    const BvhToken& count_tok = r.next("channel count of joint '" + name + "'");
    std::size_t count = 0;
    if (!parse_count(count_tok.text, count) || count > 6)
        r.fail("channel count 0..6 of joint '" + name + "'", &count_tok);
    std::vector<skeleton::Channel> channels;
    for (std::size_t k = 0; k < count; ++k) {
        const BvhToken& ct = r.next("channel name (Xposition ... Zrotation)");
        auto c = skeleton::parse_channel(ct.text);
        if (!c) r.fail("channel name (Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation)", &ct);
        channels.push_back(*c);
    }
    if (auto problem = b.check_joint(name, parent, channels))
        ENVMOTION_THROW(parse_error, r.source() + ":" + std::to_string(count_tok.line) + ": " + *problem);
    const std::size_t self = b.add_joint(name, parent, offset, channels);
    bool has_end_site = false;
    for (;;) {
        const BvhToken& t = r.next("'JOINT', 'End Site' or '}'");
        if (t.text == "}") return;
        if (t.text == "JOINT") {
            const BvhToken& n = r.next("joint name");
            if (depth + 1 > bvh_max_depth)
                r.fail("at most " + std::to_string(bvh_max_depth) + " levels of nested JOINTs", &t);
            parse_bvh_joint(r, b, std::string(n.text), self, depth + 1);
        } else if (t.text == "End") {
            r.expect("Site");
            if (has_end_site) r.fail("one End Site per joint", &t);
            r.expect("{");
            r.expect("OFFSET");
            math::Vec3<T> e;
            e.x() = r.number<T>("End Site OFFSET x (a number)");
            e.y() = r.number<T>("End Site OFFSET y (a number)");
            e.z() = r.number<T>("End Site OFFSET z (a number)");
            r.expect("}");
            b.set_end_site(self, e);
            has_end_site = true;
        } else {
            r.fail("'JOINT', 'End Site' or '}'", &t);
        }
    }
}

template <class T>
void apply_bvh_frame(const skeleton::Skeleton<T>& s, const std::vector<T>& values, std::span<math::Quat<T>> rot,
                     std::span<math::Vec3<T>> trans) {
    for (std::size_t j = 0; j < s.size(); ++j) {
        const auto ch = s.channels(j);
        const std::size_t base = s.channel_offset(j);
        math::Vec3<T> pos = math::Vec3<T>::Zero();
        math::Vec3<T> angles = math::Vec3<T>::Zero();
        int r = 0;
        for (std::size_t k = 0; k < ch.size(); ++k) {
            const T v = values[base + k];
            if (skeleton::is_rotation(ch[k])) angles[r++] = v;
            else pos[skeleton::channel_axis(ch[k])] = v;
        }
        trans[j] = s.offset(j) + pos;
        rot[j] = s.rotation_order(j) ? math::from_euler(angles, *s.rotation_order(j), math::AngleUnit::degrees)
                                     : math::Quat<T>::Identity();
    }
}

}  // namespace detail

template <class T>
skeleton::Clip<T> parse_bvh(std::string_view text, const std::string& source) {
    const auto lines = detail::split_lines(text);
    detail::BvhHierarchyReader r(lines, source);
    r.expect("HIERARCHY");
    r.expect("ROOT");
    skeleton::SkeletonBuilder<T> builder;
    const auto& root_name = r.next("root joint name");
    detail::parse_bvh_joint(r, builder, std::string(root_name.text), std::nullopt);
    if (const auto* extra = r.peek(); extra && extra->text != "MOTION")
        r.fail(extra->text == "ROOT" ? "'MOTION' (only one ROOT is supported)" : "'MOTION'", extra);
    r.expect("MOTION");
    std::vector<std::size_t> order;
    auto skel = std::make_shared<const skeleton::Skeleton<T>>(builder.build(&order));

    // Header lines after MOTION: "Frames: N" and "Frame Time: t".
    std::size_t li = *r.motion_line_index() + 1;
    auto next_nonempty = [&](const char* expected) -> const detail::Line& {
        while (li < lines.size() && detail::split_ws(lines[li].text).empty()) ++li;
        if (li >= lines.size())
            ENVMOTION_THROW(parse_error, source + ":" + std::to_string(lines.empty() ? 1 : lines.back().number) +
                                             ": expected " + expected + ", found end of file");
        return lines[li++];
    };
    const auto& frames_line = next_nonempty("'Frames: <count>'");
    auto ft = detail::split_ws(frames_line.text);
    std::size_t frame_count = 0;
    if (ft.size() != 2 || ft[0] != "Frames:" || !detail::parse_count(ft[1], frame_count))
        ENVMOTION_THROW(parse_error, source + ":" + std::to_string(frames_line.number) +
                                         ": expected 'Frames: <count>', found " + detail::quoted(frames_line.text));
    const auto& time_line = next_nonempty("'Frame Time: <seconds>'");
    auto tt = detail::split_ws(time_line.text);
    T frame_time{};
    if (tt.size() != 3 || tt[0] != "Frame" || tt[1] != "Time:" || !detail::parse_number(tt[2], frame_time) ||
        !(frame_time > T(0)))
        ENVMOTION_THROW(parse_error, source + ":" + std::to_string(time_line.number) +
                                         ": expected 'Frame Time: <seconds > 0>', found " + detail::quoted(time_line.text));

    // The clip is sized from `Frames:` before the frames are read: check the count against the
    // lines that follow first, so a short file claiming billions of frames is a parse error,
    // not a multi-gigabyte allocation.
    std::size_t frame_lines = 0;
    for (std::size_t k = li; k < lines.size(); ++k)
        if (std::any_of(lines[k].text.begin(), lines[k].text.end(), [](char c) { return !detail::is_space(c); })) ++frame_lines;
    if (frame_count > frame_lines)
        ENVMOTION_THROW(parse_error, source + ": 'Frames: " + std::to_string(frame_count) + "' but found " +
                                         std::to_string(frame_lines) + " frame lines");
    skeleton::Clip<T> clip(skel, frame_time, frame_count);
    const std::size_t C = skel->channel_count();
    // Values come in file order; the builder keeps file order for BVH (it is depth-first).
    std::vector<T> values(C);
    std::size_t f = 0;
    for (; li < lines.size(); ++li) {
        const auto toks = detail::split_ws(lines[li].text);
        if (toks.empty()) continue;
        const std::string where = source + ":" + std::to_string(lines[li].number);
        if (f == frame_count)
            ENVMOTION_THROW(parse_error, where + ": 'Frames: " + std::to_string(frame_count) +
                                             "' but found more frame lines (this is frame line " +
                                             std::to_string(f + 1) + ")");
        if (toks.size() != C)
            ENVMOTION_THROW(parse_error, where + ": expected " + std::to_string(C) +
                                             " values (the hierarchy's channels) in frame " + std::to_string(f) +
                                             ", found " + std::to_string(toks.size()));
        for (std::size_t k = 0; k < C; ++k)
            if (!detail::parse_number(toks[k], values[k]))
                ENVMOTION_THROW(parse_error, where + ": value " + std::to_string(k + 1) + " of frame " +
                                                 std::to_string(f) + ": expected a finite number, found " +
                                                 detail::quoted(toks[k]));
        detail::apply_bvh_frame(*skel, values, clip.rotations(f), clip.translations(f));
        ++f;
    }
    if (f != frame_count)
        ENVMOTION_THROW(parse_error, source + ": 'Frames: " + std::to_string(frame_count) + "' but found " +
                                         std::to_string(f) + " frame lines");
    return clip;
}

template <class T>
std::string format_bvh(const skeleton::Clip<T>& clip, const BvhWriteOptions& options) {
    const auto& s = clip.skeleton();
    std::string out = "HIERARCHY\n";
    auto num = [](T v) { return detail::format_number(static_cast<double>(v)); };
    auto vec = [&](const math::Vec3<T>& v) { return num(v.x()) + " " + num(v.y()) + " " + num(v.z()); };
    // Depth-first order means closing braces can be emitted by walking parent chains.
    std::vector<int> open;  // stack of open joints
    for (std::size_t j = 0; j < s.size(); ++j) {
        while (!open.empty() && open.back() != s.parent(j)) {
            open.pop_back();
            out += std::string(open.size() * 2, ' ') + "}\n";
        }
        const std::string ind(open.size() * 2, ' ');
        out += ind + (j == 0 ? "ROOT " : "JOINT ") + s.name(j) + "\n" + ind + "{\n";
        out += ind + "  OFFSET " + vec(s.offset(j)) + "\n";
        out += ind + "  CHANNELS " + std::to_string(s.channels(j).size());
        for (auto c : s.channels(j)) {
            out += ' ';
            out += skeleton::to_string(c);
        }
        out += "\n";
        if (s.has_end_site(j))
            out += ind + "  End Site\n" + ind + "  {\n" + ind + "    OFFSET " + vec(s.end_site(j)) + "\n" + ind + "  }\n";
        open.push_back(static_cast<int>(j));
    }
    while (!open.empty()) {
        open.pop_back();
        out += std::string(open.size() * 2, ' ') + "}\n";
    }
    out += "MOTION\nFrames: " + std::to_string(clip.frames()) + "\nFrame Time: " + num(clip.frame_time()) + "\n";

    // Euler angles per joint and frame, optionally unwrapped along time.
    const std::size_t J = s.size(), F = clip.frames();
    std::vector<math::Vec3<T>> angles(F * J);
    std::vector<math::Vec3<T>> seq(F);
    for (std::size_t j = 0; j < J; ++j) {
        if (!s.rotation_order(j)) continue;
        for (std::size_t f = 0; f < F; ++f)
            seq[f] = math::to_euler(clip.rotations(f)[j], *s.rotation_order(j), math::AngleUnit::degrees);
        if (options.unwrap_angles) math::unwrap_euler(std::span<math::Vec3<T>>(seq), math::AngleUnit::degrees);
        for (std::size_t f = 0; f < F; ++f) angles[f * J + j] = seq[f];
    }
    for (std::size_t f = 0; f < F; ++f) {
        std::string line;
        for (std::size_t j = 0; j < J; ++j) {
            const math::Vec3<T> pos = clip.translations(f)[j] - s.offset(j);
            int r = 0;
            for (auto c : s.channels(j)) {
                if (!line.empty()) line += ' ';
                line += num(skeleton::is_rotation(c) ? angles[f * J + j][r++] : pos[skeleton::channel_axis(c)]);
            }
        }
        out += line + "\n";
    }
    return out;
}

}  // namespace envmotion::io

#endif
