// Kinect v2 CSV and NTU RGB+D skeleton readers: real recordings, round trips, exact error messages.
// SPDX-License-Identifier: MIT
#include <envmotion/io/kinect_csv.hpp>
#include <envmotion/io/ntu_skeleton.hpp>

#include "test_support.hpp"

#include <string>
#include <vector>

using namespace envmotion;
using skeleton::TrackingState;

namespace {

struct RealFile {
    const char* name;
    std::size_t frames;
    double duration;  // seconds, README rounded to 0.01 (first to last frame + one step)
};
// Frame counts and durations from shared/data/kinect/README.md.
constexpr RealFile real_files[] = {
    {"Ges01_wavehand.csv", 154, 5.17},     {"Ges02_balancinghands.csv", 161, 5.40}, {"Ges03_drawlines.csv", 213, 7.23},
    {"Ges04_comehere.csv", 172, 5.87},     {"Ges05_demopoint.csv", 190, 6.37},      {"Ges06_chickenwing.csv", 160, 5.33},
    {"KinectReader_joints.csv", 371, 12.40},
};

double tracked_share(const io::KinectRecording<double>& r) {
    std::size_t n = 0;
    for (const auto& b : r.bodies)
        for (auto s : b.states) n += s == TrackingState::tracked ? 1 : 0;
    return static_cast<double>(n) / static_cast<double>(25 * r.frames());
}

// A hand-written one-frame body line set for NTU tests: joint j at (j/100, 1 + j/100, 2.5).
std::string ntu_joint_lines(int state = 2, const char* orient = "0.5 0.5 0.5 0.5") {
    std::string s = "25\n";
    for (int j = 0; j < 25; ++j)
        s += std::to_string(j / 100.0) + " " + std::to_string(1 + j / 100.0) + " 2.5 100 200 300 400 " + orient + " " +
             std::to_string(state) + "\n";
    return s;
}

const std::string body_line = "72057594037931101 0 1 1 0 1 0 0.05 -0.02 2\n";

}  // namespace

TEST_CASE("kinect csv: every real recording reads with the README's frames, durations and tracking shares") {
    for (const auto& rf : real_files) {
        ENVMOTION_REQUIRE_DATA(path, std::string("kinect/microsoft_labanotationsuite/") + rf.name);
        INFO(rf.name);
        const auto rec = io::read_kinect_csv<double>(path);
        CHECK(rec.frames() == rf.frames);
        CHECK_FALSE(rec.has_orientations);
        CHECK_FALSE(rec.timestamps_synthesized);
        const auto t = io::kinect_timing(rec.timestamps);
        CHECK(t.median_step == doctest::Approx(0.0333).epsilon(0.02));
        CHECK(rec.duration() + t.median_step == doctest::Approx(rf.duration).epsilon(0.01));
        // SpineBase depth: ~2.7 m in Ges01..06, ~1.2 m in the KinectReader session (README).
        const double z = rec.bodies[rec.frames() / 2].positions[0].z();
        if (std::string(rf.name).rfind("Ges", 0) == 0) CHECK(z == doctest::Approx(2.7).epsilon(0.1));
        else CHECK((z > 0.9 && z < 1.5));
        // Person faces the sensor: their left shoulder is at camera -X of the right one.
        CHECK(rec.bodies[0].positions[4].x() < rec.bodies[0].positions[8].x());
        const double share = tracked_share(rec);
        if (std::string(rf.name) == "Ges06_chickenwing.csv") CHECK(share == doctest::Approx(0.92).epsilon(0.02));
        else if (std::string(rf.name) == "KinectReader_joints.csv") CHECK(share == doctest::Approx(0.68).epsilon(0.03));
        else CHECK(share > 0.995);  // the README says "every joint is 2"; in fact a few joints per file are inferred
        // Round trip through the writer is exact.
        const auto back = io::parse_kinect_csv<double>(io::format_kinect_csv(rec), "roundtrip");
        REQUIRE(back.frames() == rec.frames());
        for (std::size_t f = 0; f < rec.frames(); ++f) {
            CHECK(back.timestamps[f] == rec.timestamps[f]);
            CHECK(back.bodies[f].positions == rec.bodies[f].positions);
            CHECK(back.bodies[f].states == rec.bodies[f].states);
        }
    }
}

TEST_CASE("kinect csv: parsed values and timing on a hand-made file") {
    std::string line1 = "10000000", line2 = "10333333", line3 = "11000000";
    for (int j = 0; j < 25; ++j) {
        line1.append(",").append(std::to_string(j)).append(",-1.5,2.25,").append(std::to_string(j % 3));
        line2 += ",0,0,0,2";
        line3 += ",0,0,0,2";
    }
    const auto rec = io::parse_kinect_csv<double>(line1 + ",\r\n\n" + line2 + "\n" + line3 + ",", "h.csv");
    REQUIRE(rec.frames() == 3);
    CHECK(rec.timestamps[1] == 10333333);
    CHECK(rec.bodies[0].positions[7] == math::Vec3<double>(7, -1.5, 2.25));
    CHECK(rec.bodies[0].states[7] == TrackingState::inferred);
    CHECK(rec.bodies[0].states[9] == TrackingState::not_tracked);
    const auto t = io::kinect_timing(rec.timestamps);
    CHECK(t.median_step == doctest::Approx((0.0333333 + 0.0666667) / 2));
    CHECK(rec.duration() == doctest::Approx(0.1));
    const std::vector<std::int64_t> ts{0, 333333, 666667, 1333333, 1666667, 2666667};
    const auto t2 = io::kinect_timing(ts);
    CHECK(t2.fps == doctest::Approx(30.0).epsilon(1e-3));
    CHECK(t2.dropped_frames == 3);  // one 2-step gap (1 dropped) and one 3-step gap (2 dropped)
}

TEST_CASE("kinect csv: malformed input names file, line, field, expected and found") {
    std::string good = "100";
    for (int j = 0; j < 25; ++j) good += ",0.1,0.2,0.3,2";
    auto with = [&](std::size_t field, const std::string& v) {
        auto f = io::detail::split_commas(good);
        std::string out;
        for (std::size_t i = 0; i < f.size(); ++i) {
            if (i) out.push_back(',');
            out.append(i == field ? v : std::string(f[i]));
        }
        return out;
    };
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_kinect_csv<double>(good + "\n" + "200,1,2\n", "k.csv"),
                                       "[envmotion.parse_error] k.csv:2: expected 101 comma-separated fields (timestamp, then 25 x (x, y, z, state)), found 3");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_kinect_csv<double>(with(0, "1.5e3"), "k.csv"),
                                       "k.csv:1:1: field 'timestamp': expected a non-negative integer (100 ns ticks), found '1.5e3'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_kinect_csv<double>(with(1 + 4 * 9 + 1, "abc"), "k.csv"),
                                       "k.csv:1:39: field 'ElbowRight.y': expected a finite number (metres), found 'abc'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_kinect_csv<double>(with(4 + 4 * 7, "3"), "k.csv"),
                                       "k.csv:1:33: field 'HandLeft.state': expected 0, 1 or 2 (not tracked, inferred, tracked), found '3'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_kinect_csv<double>(good + "\n" + with(0, "100"), "k.csv"),
                                       "k.csv:2:1: field 'timestamp': expected greater than the previous frame's 100, found 100");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_kinect_csv<double>(with(3, "nan"), "k.csv"),
                                       "k.csv:1:4: field 'SpineBase.z': expected a finite number (metres), found 'nan'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_kinect_csv<double>("\n  \n", "k.csv"),
                                       "k.csv: expected at least one frame line, found none");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::read_kinect_csv<double>("/nonexistent/x.csv"),
                                       "[envmotion.io_error] /nonexistent/x.csv: cannot open for reading");
}

TEST_CASE("ntu skeleton: hand-written file with two bodies, an empty frame and w-first orientations") {
    const std::string text = "3\n"
                             "2\n" + body_line + ntu_joint_lines(2, "0.5 0.5 0.5 0.5") +
                             "72057594037931999 0 0 0 0 0 0 0 0 2\n" + ntu_joint_lines(1, "0 0 0 0") +
                             "0\n"
                             "1\n72057594037931999 0 0 0 0 0 0 0 0 2\n" + ntu_joint_lines(0, "1 0 0 0");
    const auto file = io::parse_ntu_skeleton_bodies<double>(text, "t.skeleton");
    REQUIRE(file.frames.size() == 3);
    REQUIRE(file.frames[0].size() == 2);
    CHECK(file.frames[1].empty());
    CHECK(file.frames[0][0].id == "72057594037931101");
    CHECK(file.frames[0][0].info[1] == 1.0);   // handLeftConfidence
    CHECK(file.frames[0][0].info[6] == 0.05);  // leanX
    const auto& j3 = file.frames[0][0].joints;
    CHECK(j3.positions[3].x() == doctest::Approx(0.03));
    CHECK(j3.positions[3].y() == doctest::Approx(1.03));
    CHECK(j3.orientations[3].w() == 0.5);
    CHECK(j3.states[3] == TrackingState::tracked);
    CHECK(file.frames[0][1].joints.states[0] == TrackingState::inferred);
    const auto w = io::parse_ntu_skeleton<double>(text, "t.skeleton");
    REQUIRE(w.frames() == 3);
    CHECK(w.timestamps_synthesized);
    CHECK(w.has_orientations);
    CHECK(w.timestamps[2] == 666667);
    // The first-seen body id is followed: frame 3 holds only the other body -> empty.
    CHECK(w.empty_frames == 2);
    CHECK(w.bodies[0].states[5] == TrackingState::tracked);
    CHECK(w.bodies[2].states[5] == TrackingState::not_tracked);
    const math::Quat<double> q = w.bodies[0].orientations[0];
    CHECK(q.w() == 0.5);
    CHECK(q.x() == 0.5);
    // Writer -> reader keeps positions, states and orientations.
    const auto again = io::parse_ntu_skeleton<double>(io::format_ntu_skeleton(w), "again");
    REQUIRE(again.frames() == 3);
    CHECK(again.bodies[0].positions == w.bodies[0].positions);
    CHECK(again.bodies[0].orientations[7].coeffs() == w.bodies[0].orientations[7].coeffs());
    CHECK(again.empty_frames == 2);
}

TEST_CASE("ntu skeleton: a real Kinect recording written as NTU text reads back identically") {
    ENVMOTION_REQUIRE_DATA(path, "kinect/microsoft_labanotationsuite/Ges06_chickenwing.csv");
    const auto rec = io::read_kinect_csv<double>(path);
    const auto dir = test::temp_dir("ntu_from_csv");
    test::write_text(dir / "ges06.skeleton", io::format_ntu_skeleton(rec));
    const auto ntu = io::read_ntu_skeleton<double>(dir / "ges06.skeleton");
    REQUIRE(ntu.frames() == rec.frames());
    CHECK(ntu.empty_frames == 0);
    for (std::size_t f = 0; f < rec.frames(); ++f) {
        CHECK(ntu.bodies[f].positions == rec.bodies[f].positions);
        CHECK(ntu.bodies[f].states == rec.bodies[f].states);
        for (const auto& q : ntu.bodies[f].orientations) CHECK(q.coeffs().squaredNorm() == 0.0);
    }
}

TEST_CASE("ntu skeleton: malformed input names file, line, field, expected and found") {
    const std::string head = "1\n1\n" + body_line;
    const std::string joints = ntu_joint_lines();
    auto replace_line = [](const std::string& text, std::size_t line, const std::string& with) {
        auto lines = io::detail::split_lines(text);
        std::string out;
        for (const auto& l : lines) out += (l.number == line ? with : std::string(l.text)) + "\n";
        return out;
    };
    const std::string good = head + joints;
    CHECK_NOTHROW(io::parse_ntu_skeleton<double>(good, "n.skeleton"));
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_ntu_skeleton<double>("two\n", "n.skeleton"),
                                       "[envmotion.parse_error] n.skeleton:1: field 'frame count': expected one non-negative integer, found 'two'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_ntu_skeleton<double>("1\n-1\n", "n.skeleton"),
                                       "n.skeleton:2: field 'body count' of frame 1 (of 1): expected one non-negative integer, found '-1'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_ntu_skeleton<double>(replace_line(good, 3, "7 0 0 0 0 0 0 0 2"), "n.skeleton"),
                                       "n.skeleton:3: body-info line of body 1 of frame 1 (of 1): expected 10 values (bodyID clipedEdges "
                                       "handLeftConfidence handLeftState handRightConfidence handRightState isRestricted leanX leanY "
                                       "trackingState), found 9");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_ntu_skeleton<double>(replace_line(good, 4, "20"), "n.skeleton"),
                                       "n.skeleton:4: field 'joint count' of body 1 of frame 1 (of 1): expected 25 (Kinect v2), found 20");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(
        io::parse_ntu_skeleton<double>(replace_line(good, 8, "0 1 2.5 100 200 300 400 0.5 0.5 0.5 2"), "n.skeleton"),
        "n.skeleton:8: joint line of joint Head (3) of body 1 of frame 1 (of 1): expected 12 values (x y z depthX depthY colorX "
        "colorY orientationW orientationX orientationY orientationZ trackingState), found 11");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(
        io::parse_ntu_skeleton<double>(replace_line(good, 10, "0 1 2.5 100 200 300 400 0.5 0.5 zero 0.5 2"), "n.skeleton"),
        "n.skeleton:10:10: field 'orientationY' of joint ElbowLeft (5) of body 1 of frame 1 (of 1): expected a finite number, found 'zero'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(
        io::parse_ntu_skeleton<double>(replace_line(good, 5, "0 1 2.5 100 200 300 400 0.5 0.5 0.5 0.5 7"), "n.skeleton"),
        "n.skeleton:5:12: field 'trackingState' of joint SpineBase (0) of body 1 of frame 1 (of 1): expected 0, 1 or 2 (not "
        "tracked, inferred, tracked), found '7'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(
        io::parse_ntu_skeleton<double>(replace_line(good, 6, "0 1 2.5 100 200 300 400 0.5 0.5 0.5 0 2"), "n.skeleton"),
        "n.skeleton:6:8: field 'orientationW..Z' of joint SpineMid (1) of body 1 of frame 1 (of 1): expected a unit quaternion or "
        "all zeros, found norm 0.8660254037844386");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_ntu_skeleton<double>("2\n" + good.substr(2), "n.skeleton"),
                                       "n.skeleton: expected body count of frame 2 (of 2), found end of file");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_ntu_skeleton<double>(good.substr(0, good.rfind('\n', good.size() - 2) + 1), "n.skeleton"),
                                       "n.skeleton: expected a joint line of joint ThumbRight (24) of body 1 of frame 1 (of 1), found end of file");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_ntu_skeleton<double>(good + "0\n", "n.skeleton"),
                                       "n.skeleton:30: expected end of file after 1 frames (frame count on the first line), found '0'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_ntu_skeleton<double>(replace_line(good, 3, "id 0 1 1 0 1 0 0.05 -0.02 2"), "n.skeleton"),
                                       "n.skeleton:3:1: field 'bodyID' of body 1 of frame 1 (of 1): expected a non-negative integer, found 'id'");
}

TEST_CASE("ntu skeleton: a frame count larger than the file is an error before anything is allocated (fuzz finding)") {
    // Found by tests/fuzz/fuzz_ntu: "2002200200\n" made the reader size its frame list from the
    // count (48 GB) before reading a single frame.
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_ntu_skeleton<double>("2002200200\n", "n.skeleton"),
                                       "[envmotion.parse_error] n.skeleton:1: field 'frame count': expected at most 0 (each frame needs a "
                                       "body-count line and 0 lines follow), found 2002200200");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_ntu_skeleton<double>("18446744073709551615\n0\n\n0\n", "n.skeleton"),
                                       "n.skeleton:1: field 'frame count': expected at most 2 (each frame needs a body-count line and 2 "
                                       "lines follow), found 18446744073709551615");
    // As many frames as lines is still read (every frame empty).
    const auto rec = io::parse_ntu_skeleton<double>("3\n0\n0\n0\n", "n.skeleton");
    CHECK(rec.frames() == 3);
    CHECK(rec.empty_frames == 3);
}
