// BVH reader/writer: known answers, layouts, round trips on real clips, clip utilities, errors.
// SPDX-License-Identifier: MIT
#include <envmotion/io/bvh.hpp>
#include <envmotion/io/csv.hpp>
#include <envmotion/skeleton/clip_ops.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>

#include "test_support.hpp"

#include <string>
#include <vector>

using namespace envmotion;
using V = math::Vec3<double>;
using Q = math::Quat<double>;

namespace {
const char* kTiny =
    "HIERARCHY\n"
    "ROOT root\n"
    "{\n"
    "  OFFSET 0 0 0\n"
    "  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
    "  JOINT arm\n"
    "  {\n"
    "    OFFSET 1 0 0\n"
    "    CHANNELS 3 Zrotation Yrotation Xrotation\n"
    "    End Site\n"
    "    {\n"
    "      OFFSET 2 0 0\n"
    "    }\n"
    "  }\n"
    "}\n"
    "MOTION\n"
    "Frames: 2\n"
    "Frame Time: 0.5\n"
    "0 0 0 0 0 0 0 0 0\n"
    "10 20 30 90 0 0 0 0 90\n";

std::vector<V> positions(const skeleton::Clip<double>& c) {
    std::vector<V> p(c.frames() * c.joints());
    skeleton::clip_positions(c, std::span(p));
    return p;
}
std::string replace(std::string s, const std::string& from, const std::string& to) {
    const auto pos = s.find(from);
    REQUIRE_MESSAGE(pos != std::string::npos, from);
    return s.replace(pos, from.size(), to);
}
}  // namespace

TEST_CASE("bvh: tiny file, known FK answers") {
    const auto clip = io::parse_bvh<double>(kTiny, "tiny.bvh");
    REQUIRE(clip.frames() == 2);
    CHECK(clip.frame_time() == 0.5);
    CHECK(clip.duration() == 1.0);
    const auto& s = clip.skeleton();
    REQUIRE(s.size() == 2);
    CHECK(s.has_end_site(1));
    const auto p = positions(clip);
    CHECK((p[0] - V(0, 0, 0)).norm() < 1e-12);
    CHECK((p[1] - V(1, 0, 0)).norm() < 1e-12);
    // Frame 1: root at (10,20,30), turned 90 deg about Z (+X -> +Y): arm at (10,21,30).
    CHECK((p[2] - V(10, 20, 30)).norm() < 1e-12);
    CHECK((p[3] - V(10, 21, 30)).norm() < 1e-12);
    // The arm's own Xrotation 90 does not move its End Site (it points along the arm's X axis).
    std::vector<math::Transform<double>> w(2);
    skeleton::forward_kinematics(s, clip.rotations(1), clip.translations(1), std::span(w));
    CHECK((skeleton::end_site_position(s, std::span<const math::Transform<double>>(w), 1) - V(10, 23, 30)).norm() < 1e-12);
}

TEST_CASE("bvh: tabs, CRLF, CR-only and blank lines parse the same") {
    std::string crlf, tabs, cr;
    for (char c : std::string(kTiny)) {
        crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
        cr += c == '\n' ? '\r' : c;
        tabs += c == ' ' ? '\t' : c;
    }
    const auto ref = positions(io::parse_bvh<double>(kTiny));
    for (const auto& text : {crlf, tabs, cr, replace(kTiny, "MOTION\n", "\n\nMOTION\n\n")}) {
        const auto p = positions(io::parse_bvh<double>(text));
        REQUIRE(p.size() == ref.size());
        for (std::size_t i = 0; i < p.size(); ++i) CHECK((p[i] - ref[i]).norm() < 1e-12);
    }
}

TEST_CASE("bvh: 6 channels on every joint, any orders, write -> read round trip") {
    const std::string text =
        "HIERARCHY\nROOT a\n{\n OFFSET 0 1 0\n CHANNELS 6 Yrotation Xposition Xrotation Zposition Zrotation Yposition\n"
        " JOINT b\n {\n  OFFSET 0 2 0\n  CHANNELS 6 Zposition Yposition Xposition Xrotation Yrotation Zrotation\n"
        "  JOINT c\n  {\n   OFFSET 1 0 0\n   CHANNELS 6 Xposition Yposition Zposition Yrotation Zrotation Xrotation\n"
        "   End Site\n   {\n    OFFSET 0 0 1\n   }\n  }\n }\n}\n"
        "MOTION\nFrames: 3\nFrame Time: 0.0333333\n"
        "10 1 20 2 30 3 0.1 0.2 0.3 40 50 60 70 0 0 0 80 -170\n"
        "-100 1.5 200 2.5 300 3.5 0.4 0.5 0.6 -40 -50 -60 1 2 3 89.9 -90 179\n"
        "5 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0\n";
    const auto clip = io::parse_bvh<double>(text, "six.bvh");
    const auto& s = clip.skeleton();
    REQUIRE(s.channel_count() == 18);
    CHECK(s.rotation_order(0) == math::EulerOrder::YXZ);
    CHECK(s.rotation_order(1) == math::EulerOrder::XYZ);
    CHECK(s.rotation_order(2) == math::EulerOrder::YZX);
    // Root: Xposition=1, Zposition=2, Yposition=3 on top of OFFSET (0,1,0).
    CHECK((clip.translations(0)[0] - V(1, 4, 2)).norm() < 1e-12);
    // b: Zposition 0.1, Yposition 0.2, Xposition 0.3 on top of (0,2,0).
    CHECK((clip.translations(0)[1] - V(0.3, 2.2, 0.1)).norm() < 1e-12);
    // Root rotation: Y(10) then X(20) then Z(30), left to right.
    const Q expected = Q(Eigen::AngleAxisd(math::deg_to_rad(10.0), V::UnitY())) *
                       Q(Eigen::AngleAxisd(math::deg_to_rad(20.0), V::UnitX())) *
                       Q(Eigen::AngleAxisd(math::deg_to_rad(30.0), V::UnitZ()));
    ENVMOTION_CHECK_QUAT_EQ(clip.rotations(0)[0], expected, 1e-12);

    const auto again = io::parse_bvh<double>(io::format_bvh(clip), "rewritten.bvh");
    REQUIRE(again.skeleton().same_hierarchy(s));
    const auto p0 = positions(clip), p1 = positions(again);
    for (std::size_t i = 0; i < p0.size(); ++i) CHECK((p0[i] - p1[i]).norm() < 1e-9);
}

TEST_CASE("bvh: real CMU clip, header values and read -> write -> read FK within 1e-6 of the scale") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/09_12.bvh");
    const auto clip = io::read_bvh<double>(path);
    CHECK(clip.frames() == 1919);  // manifest.csv
    CHECK(clip.joints() == 31);
    CHECK(clip.skeleton().channel_count() == 96);
    CHECK(clip.frame_time() == doctest::Approx(0.0083333));
    const auto again = io::parse_bvh<double>(io::format_bvh(clip), "09_12 rewritten");
    const double scale = 0.056444;
    const auto a = positions(clip), b = positions(again);
    double worst = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, (a[i] - b[i]).norm() * scale);
    CHECK(worst < 1e-6 * scale);
    // And without unwrapping: same positions.
    io::BvhWriteOptions raw;
    raw.unwrap_angles = false;
    const auto c = positions(io::parse_bvh<double>(io::format_bvh(clip, raw)));
    for (std::size_t i = 0; i < a.size(); ++i) CHECK((a[i] - c[i]).norm() < 1e-6);
}

TEST_CASE("bvh: unwrapped output has no 360-degree jumps on a clip whose angles drift") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/03_03.bvh");
    const auto clip = skeleton::slice(io::read_bvh<double>(path), 1, 1500);
    const auto text = io::format_bvh(clip);
    const auto t = io::parse_csv_table("x\n0\n");  // parser smoke: table API available here too
    CHECK(t.rows.size() == 1);
    // Read the frame lines back as numbers and check consecutive rotation channels.
    const auto motion = text.substr(text.find("Frame Time:"));
    std::vector<std::vector<double>> rows;
    std::size_t pos = motion.find('\n') + 1;
    while (pos < motion.size()) {
        const auto end = motion.find('\n', pos);
        std::vector<double> row;
        for (auto tok : io::detail::split_ws(std::string_view(motion).substr(pos, end - pos))) {
            double v = 0;
            REQUIRE(io::detail::parse_number(tok, v));
            row.push_back(v);
        }
        rows.push_back(row);
        pos = end + 1;
    }
    REQUIRE(rows.size() == 1500);
    double max_jump = 0.0;
    for (std::size_t f = 1; f < rows.size(); ++f)
        for (std::size_t k = 3; k < rows[f].size(); ++k) max_jump = std::max(max_jump, std::abs(rows[f][k] - rows[f - 1][k]));
    CHECK(max_jump < 180.0);
}

TEST_CASE("clip ops: drop T-pose and zero frames, resample 120 -> 30 fps, scale") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/09_10.bvh");
    const auto raw = io::read_bvh<double>(path);
    REQUIRE(raw.frames() == 133);
    const auto no_tpose = skeleton::drop_first_frame(raw);
    CHECK(no_tpose.frames() == 132);
    std::size_t dropped = 0;
    const auto clean = skeleton::drop_zero_frames(no_tpose, &dropped);
    CHECK(dropped == 4);  // README: 4 all-zero frames right after the T-pose
    CHECK(clean.frames() == 128);
    CHECK(!skeleton::is_zero_frame(clean, 0));

    const auto r30 = skeleton::resample(clean, 30.0);
    CHECK(r30.frame_time() == doctest::Approx(1.0 / 30.0));
    // 128 frames at 1/120 s span 127/120 s; at 30 fps that is frames 0..31 (31.75 -> 31).
    CHECK(r30.frames() == 32);
    // With a 120 fps source of frame time 0.0083333 (not exactly 1/120), frame k lies within a
    // tiny fraction of source frame 4k: compare positions.
    const auto pc = positions(clean), pr = positions(r30);
    const std::size_t J = clean.joints();
    for (std::size_t k = 0; k < r30.frames(); ++k)
        for (std::size_t j = 0; j < J; ++j) CHECK((pr[k * J + j] - pc[4 * k * J + j]).norm() < 0.05);

    const auto m = skeleton::scaled(clean, 0.056444);
    const auto pm = positions(m);
    for (std::size_t i = 0; i < pm.size(); i += 97) CHECK((pm[i] - pc[i] * 0.056444).norm() < 1e-12);
    CHECK(m.skeleton().offset(3).norm() == doctest::Approx(clean.skeleton().offset(3).norm() * 0.056444));
}

TEST_CASE("clip ops: resample interpolates rotations by slerp at the midpoint") {
    std::string text = kTiny;
    text = replace(text, "10 20 30 90 0 0 0 0 90", "0 0 0 90 0 0 0 0 0");
    const auto clip = io::parse_bvh<double>(text);  // 2 frames, 0.5 s apart
    const auto up = skeleton::resample(clip, 4.0);  // 0, 0.25, 0.5 s
    REQUIRE(up.frames() == 3);
    ENVMOTION_CHECK_QUAT_EQ(up.rotations(1)[0], Q(Eigen::AngleAxisd(math::deg_to_rad(45.0), V::UnitZ())), 1e-12);
    ENVMOTION_CHECK_QUAT_EQ(up.rotations(2)[0], clip.rotations(1)[0], 1e-12);
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(skeleton::resample(clip, 0.0), "resample: fps must be a positive number");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(skeleton::scaled(clip, -1.0), "scaled: scale must be a positive number");
}

TEST_CASE("bvh: malformed files give the exact error (file, line, expected, found)") {
    const std::string t = kTiny;
    struct Case {
        std::string text;
        std::string message;
    };
    const std::vector<Case> cases = {
        {"", "[envmotion.parse_error] bad.bvh:1: expected 'HIERARCHY', found end of file"},
        {"HIERARCHI\n", "bad.bvh:1: expected 'HIERARCHY', found 'HIERARCHI'"},
        {replace(t, "ROOT root", "JOINT root"), "bad.bvh:2: expected 'ROOT', found 'JOINT'"},
        {replace(t, "OFFSET 1 0 0", "OFFSET 1 zero 0"), "bad.bvh:8: expected OFFSET y of joint 'arm' (a number), found 'zero'"},
        {replace(t, "OFFSET 1 0 0", "OFFSET 1 nan 0"), "bad.bvh:8: expected OFFSET y of joint 'arm' (a number), found 'nan'"},
        {replace(t, "CHANNELS 3 Zrotation", "CHANNELS 7 Zrotation"), "bad.bvh:9: expected channel count 0..6 of joint 'arm', found '7'"},
        {replace(t, "Yrotation Xrotation\n    End", "Yrotation Wrotation\n    End"),
         "bad.bvh:9: expected channel name (Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation), found 'Wrotation'"},
        {replace(t, "CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Zrotation Xrotation"),
         "bad.bvh:9: joint 'arm': channel Zrotation listed twice"},
        {replace(t, "CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 2 Zrotation Yrotation"),
         "bad.bvh:9: joint 'arm': expected 0 or 3 rotation channels, found 2"},
        {replace(t, "JOINT arm", "JOINT root"), "bad.bvh:9: duplicate joint name 'root'"},
        {replace(t, "  JOINT arm", "  JOIN arm"), "bad.bvh:6: expected 'JOINT', 'End Site' or '}', found 'JOIN'"},
        {replace(t, "}\nMOTION", "MOTION"), "bad.bvh:15: expected 'JOINT', 'End Site' or '}', found 'MOTION'"},
        {replace(t, "}\nMOTION", "}\n}\nMOTION"), "bad.bvh:16: expected 'MOTION', found '}'"},
        {replace(t, "Frames: 2", "Frames: two"), "bad.bvh:17: expected 'Frames: <count>', found 'Frames: two'"},
        {replace(t, "Frame Time: 0.5", "Frame Time: 0"), "bad.bvh:18: expected 'Frame Time: <seconds > 0>', found 'Frame Time: 0'"},
        {replace(t, "Frames: 2", "Frames: 3"), "bad.bvh: 'Frames: 3' but found 2 frame lines"},
        {replace(t, "Frames: 2", "Frames: 1"), "bad.bvh:20: 'Frames: 1' but found more frame lines (this is frame line 2)"},
        {replace(t, "10 20 30 90 0 0 0 0 90", "10 20 30 90 0 0 0 0"),
         "bad.bvh:20: expected 9 values (the hierarchy's channels) in frame 1, found 8"},
        {replace(t, "10 20 30 90 0 0 0 0 90", "10 20 30 90 0 0 0 0 1e999"),
         "bad.bvh:20: value 9 of frame 1: expected a finite number, found '1e999'"},
        {replace(t, "10 20 30 90 0 0 0 0 90", "10 20 30 90 0 0 0 0 9O"),
         "bad.bvh:20: value 9 of frame 1: expected a finite number, found '9O'"},
        {replace(t, "}\nMOTION", "}\nROOT other\nMOTION"), "bad.bvh:16: expected 'MOTION' (only one ROOT is supported), found 'ROOT'"},
        {replace(t, "      OFFSET 2 0 0\n    }\n", "      OFFSET 2 0 0\n    }\n    End Site\n    {\n      OFFSET 2 0 0\n    }\n"),
         "bad.bvh:14: expected one End Site per joint, found 'End'"},
        {t.substr(0, t.find("MOTION")), "bad.bvh:15: expected 'MOTION', found end of file"},
    };
    CHECK(cases.size() >= 15);
    for (const auto& c : cases) {
        CAPTURE(c.message);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_bvh<double>(c.text, "bad.bvh"), c.message);
    }
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::read_bvh<double>("/nonexistent/x.bvh"), "[envmotion.io_error] /nonexistent/x.bvh: cannot open for reading");
}

TEST_CASE("bvh: a Frames: count beyond the file's lines is an error before the clip is allocated (fuzz finding)") {
    // The reader sized the clip from `Frames:` before reading the frames: a 20-line file saying
    // "Frames: 4000000000" asked for ~400 GB. It now counts the frame lines first.
    const std::string huge = replace(kTiny, "Frames: 2", "Frames: 4000000000");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_bvh<double>(huge, "big.bvh"),
                                       "[envmotion.parse_error] big.bvh: 'Frames: 4000000000' but found 2 frame lines");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_bvh<float>(replace(kTiny, "Frames: 2", "Frames: 18446744073709551615"), "big.bvh"),
                                       "big.bvh: 'Frames: 18446744073709551615' but found 2 frame lines");
    // Blank lines between frames are not frame lines; the count still matches.
    const auto clip = io::parse_bvh<double>(replace(kTiny, "0 0 0 0 0 0 0 0 0\n", "0 0 0 0 0 0 0 0 0\n \t\n\n"), "ok.bvh");
    CHECK(clip.frames() == 2);
    CHECK(clip.translations(1)[0].x() == 10.0);
}

TEST_CASE("bvh: nesting deeper than bvh_max_depth is a parse error, not a stack overflow (fuzz finding)") {
    // The joint reader recurses once per level: 50,000 nested JOINTs (2 MB) overflowed the stack.
    auto nested = [](std::size_t depth) {
        std::string s = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 0\n";
        for (std::size_t i = 0; i < depth; ++i) s += "JOINT j" + std::to_string(i) + "\n{\nOFFSET 0 1 0\nCHANNELS 0\n";
        for (std::size_t i = 0; i <= depth; ++i) s += "}\n";
        return s + "MOTION\nFrames: 0\nFrame Time: 1\n";
    };
    const std::size_t max = io::detail::bvh_max_depth;
    // Exactly the limit still reads.
    const auto ok = io::parse_bvh<double>(nested(max), "deep.bvh");
    CHECK(ok.skeleton().size() == max + 1);
    CHECK(ok.skeleton().parent(max) == static_cast<int>(max - 1));
    // One more level is refused at the JOINT that goes too deep (line 5 + 4 * max + 1).
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_bvh<double>(nested(max + 1), "deep.bvh"),
                                       "[envmotion.parse_error] deep.bvh:" + std::to_string(5 + 4 * max + 1) +
                                           ": expected at most 1000 levels of nested JOINTs, found 'JOINT'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_bvh<float>(nested(50000), "deep.bvh"), "levels of nested JOINTs");
}
