// bin/envmotion dataset crouch: output checked against the library on a real walk, report, errors and exit codes.
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/crouch.hpp>
#include <envmotion/io/bvh.hpp>
#include <envmotion/skeleton/clip_ops.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>

#include "cli_runner.hpp"

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

using namespace envmotion;
using envmotion::test::run_cli;

TEST_CASE("cli: dataset crouch --help") {
    const auto h = run_cli("dataset crouch --help");
    CHECK(h.exit_code == 0);
    CHECK(h.out.find("usage: envmotion dataset crouch --bvh IN --scale S --depth METRES --out OUT.bvh") != std::string::npos);
    const auto list = run_cli("--help");
    CHECK(list.out.find("dataset crouch") != std::string::npos);
}

TEST_CASE("cli: dataset crouch on a real walk equals the library and writes its report") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/07_01.bvh");
    const auto dir = envmotion::test::temp_dir("cli_crouch");
    const auto out = dir / "crouch.bvh", report = dir / "report.json";
    const auto r = run_cli("dataset crouch --bvh '" + path.string() + "' --scale 0.056444 --depth 0.2 --ceiling 1.15 --blend 0.25 --range 0.5:2.0 --out '" +
                           out.string() + "' --report '" + report.string() + "'");
    REQUIRE_MESSAGE(r.exit_code == 0, r.err);
    CHECK(r.err.find("dropped the T-pose frame 0 and 0 all-zero frame(s) -> 316 frames") != std::string::npos);
    CHECK(r.err.find("wrote " + out.string() + ": 316 frames") != std::string::npos);

    // The file is in the input's units; scaled to metres it is the library's crouch of the same clip.
    const auto written = skeleton::scaled(io::read_bvh<double>(out), 0.056444);
    const auto clip = skeleton::scaled(skeleton::drop_first_frame(io::read_bvh<double>(path)), 0.056444);
    dataset::CrouchOptions<double> opt;
    opt.depth = 0.2;
    opt.ceiling = 1.15;
    opt.blend_in_seconds = opt.blend_out_seconds = 0.25;
    opt.lead_distance = opt.lag_distance = 0.0;  // the CLI's default: exactly the ranges at full depth
    opt.head_joint_margin = 0.0;                  // and only the head-top --margin
    opt.segments = {{60, 240}};  // 0.5 s and 2.0 s at 120 fps
    const auto lib = dataset::crouch_clip(clip, opt);
    REQUIRE(written.frames() == lib.clip.frames());
    std::vector<math::Vec3<double>> pa(clip.frames() * clip.joints()), pb(pa.size());
    skeleton::clip_positions(written, std::span<math::Vec3<double>>(pa));
    skeleton::clip_positions(lib.clip, std::span<math::Vec3<double>>(pb));
    double worst = 0;
    for (std::size_t i = 0; i < pa.size(); ++i) worst = std::max(worst, (pa[i] - pb[i]).norm());
    CHECK(worst < 1e-6);
    CHECK(clip.root_position(150).y() - written.root_position(150).y() == doctest::Approx(0.2).epsilon(1e-6));
    CHECK(clip.root_position(10).y() - written.root_position(10).y() == doctest::Approx(0.0));

    const auto j = nlohmann::json::parse(envmotion::test::read_text(report));
    CHECK(j["frames"] == 316);
    CHECK(j["full_frames"] == 180);
    CHECK(j["knee_flips"] == 0);
    CHECK(j["max_foot_position_error_m"].get<double>() < 0.005);
    CHECK(j["max_foot_position_error_m"].get<double>() == doctest::Approx(lib.report.max_foot_position_error).epsilon(1e-6));
    CHECK(j["min_head_clearance_m"].get<double>() >= 0.05 - 1e-9);
    CHECK(j["ceiling_unmet_frames"] == 0);
}

TEST_CASE("cli: dataset crouch --keep-tpose --metres writes frame 0 unchanged in metres") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/07_12.bvh");  // has one all-zero frame after the T-pose
    const auto dir = envmotion::test::temp_dir("cli_crouch_tpose");
    const auto out = dir / "c.bvh";
    const auto r = run_cli("dataset crouch --bvh '" + path.string() + "' --scale 0.056444 --depth 0.15 --keep-tpose --metres --out '" +
                           out.string() + "'");
    REQUIRE_MESSAGE(r.exit_code == 0, r.err);
    CHECK(r.err.find("and 1 all-zero frame(s) -> 262 frames") != std::string::npos);
    const auto written = io::read_bvh<double>(out);
    const auto original = skeleton::scaled(io::read_bvh<double>(path), 0.056444);
    REQUIRE(written.frames() == 263);
    CHECK((written.root_position(0) - original.root_position(0)).norm() < 1e-9);
    CHECK(original.root_position(2).y() - written.root_position(1).y() == doctest::Approx(0.15).epsilon(1e-9));
}

TEST_CASE("cli: dataset crouch rejects bad input with clear messages") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/07_01.bvh");
    const auto dir = envmotion::test::temp_dir("cli_crouch_bad");
    const std::string in = "--bvh '" + path.string() + "' ";
    const std::string out = " --out '" + (dir / "x.bvh").string() + "'";
    struct Case {
        std::string args;
        int code;
        std::string message;
    };
    const std::vector<Case> cases = {
        {in + "--scale 0.056444" + out, 2, "missing required option --depth"},
        {in + "--depth 0.2" + out, 2, "missing required option --scale"},
        {in + "--scale 0.056444 --depth 0.2", 2, "missing required option --out"},
        {in + "--scale 0.056444 --depth -1" + out, 2, "--depth: expected metres >= 0"},
        {in + "--scale 0.056444 --depth abc" + out, 2, "--depth: expected a number, found 'abc'"},
        {in + "--scale 0 --depth 0.2" + out, 2, "--scale: expected a positive number"},
        {in + "--scale 0.056444 --depth 0.2 --range 2:1" + out, 2, "--range 2:1: expected 0 <= A < B"},
        {in + "--scale 0.056444 --depth 0.2 --range 1-2" + out, 2, "--range: expected A:B in seconds"},
        {in + "--scale 0.056444 --depth 0.2 --range 50:60" + out, 2, "starts after the clip ends"},
        {in + "--scale 0.056444 --depth 0.2 --frobnicate 1" + out, 2, "unknown option --frobnicate"},
        {in + "--scale 1 --depth 0.2" + out, 1, "scale the clip to metres first"},
        {"--bvh '" + (dir / "missing.bvh").string() + "' --scale 0.056444 --depth 0.2" + out, 1, "missing.bvh"},
    };
    for (const auto& c : cases) {
        CAPTURE(c.args);
        const auto r = run_cli("dataset crouch " + c.args);
        CHECK(r.exit_code == c.code);
        CHECK_MESSAGE(r.err.find(c.message) != std::string::npos, r.err);
    }
}

TEST_CASE("cli: dataset crouch warns when the feet cannot be kept (uneven terrain, deep crouch)") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/03_03.bvh");
    const auto dir = envmotion::test::temp_dir("cli_crouch_terrain");
    const auto report = dir / "r.json";
    const auto r = run_cli("dataset crouch --bvh '" + path.string() + "' --scale 0.056444 --depth 0.25 --out '" +
                           (dir / "c.bvh").string() + "' --report '" + report.string() + "'");
    REQUIRE_MESSAGE(r.exit_code == 0, r.err);
    CHECK(r.err.find("warning: a foot misses its original position by") != std::string::npos);
    const auto j = nlohmann::json::parse(envmotion::test::read_text(report));
    CHECK(j["max_foot_position_error_m"].get<double>() > 0.005);
    CHECK(j["clamped_frames"].get<int>() > 0);
    CHECK(j["knee_flips"] == 0);
    CHECK(j["max_knee_flexion_deg"].get<double>() <= 160.0 + 1e-6);
}
