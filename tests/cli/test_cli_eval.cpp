// `envmotion eval` rows (model + driver options), recorded-input takes and the config file, on
// the bundled recording only (no BVH folder: seconds, also under ASan); errors name the row.
// SPDX-License-Identifier: MIT
#include "cli_runner.hpp"
#include "test_support.hpp"

#include <nlohmann/json.hpp>

#include <fstream>
#include <string>

using envmotion::test::run_cli;

TEST_CASE("eval: rows with driver options on a recorded take that walks 3 m into the corridor and stops under its ceiling") {
    const auto dir = envmotion::test::temp_dir("cli_eval_rows");
    const std::string take = envmotion::test::repo_path("examples/data/wavehand_upper.csv") + "|" + envmotion::test::repo_path("examples/scenes/corridor.json") + "|polyline:1.0:0,0;0,3";
    // A row whose PATH:OPTIONS is longer than a file name may be (255 bytes): the library's own
    // values of ten foot-lock fields default.emw does not declare and of two safety-net fields, so it
    // drives as "default" does.
    const std::string same = "foot-lock.max_root_distance=0.6,foot-lock.contact_off=0.4,foot-lock.height_on=0.035,foot-lock.height_off=0.06,"
                             "foot-lock.ground_rise=0.05,foot-lock.speed_on=0.8,foot-lock.speed_off=1.6,foot-lock.blend_in_frames=2,"
                             "foot-lock.step_frames=6,foot-lock.step_lift_share=0.2,clearance.max_rate=0.6,clearance.lookahead_seconds=1";
    const auto r = run_cli("eval --no-dev --model 'net=" + envmotion::test::repo_path("examples/models/default.emw") + ":network-only,no-ground' --model " +
                           envmotion::test::repo_path("examples/models/default.emw") + " --model 'long=" +
                           envmotion::test::repo_path("examples/models/default.emw") + ":" + same + "' --recorded '" + take + "' --out " + dir.string());
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    const auto j = nlohmann::json::parse(envmotion::test::read_text(dir / "report.json"));
    REQUIRE(j["rows"].size() == 3);  // no BVH folder: no baselines
    CHECK(j["rows"][0]["name"] == "net");
    CHECK(j["rows"][0]["options"] == nlohmann::json::array({"network-only", "no-ground"}));
    CHECK(j["rows"][1]["name"] == "default");
    CHECK(j["rows"][2]["name"] == "long");
    CHECK(j["rows"][2]["options"].size() == 12);
    CHECK(same.size() + envmotion::test::repo_path("examples/models/default.emw").size() > 255);
    REQUIRE(j["recorded"].size() == 1);
    const auto& t = j["recorded"][0];
    // The CSV's 154 rows span 5.1669 s (29.4 fps): resampled to 30 fps, floor(5.1669 * 30) + 1 =
    // 156 frames. The path reaches z = 3 m at frame 90 and stays; the corridor's ceiling covers
    // z = 1.6 .. 3.2 m: frames 48 (z = 1.6) to the end, 108 frames.
    CHECK(t["frames"] == 156);
    CHECK(t["stop_frame"] == 90);
    CHECK(t["ceiling_frames"] == 108);
    for (const char* row : {"net", "default"}) {
        const auto& d = t["methods"][row]["definitions"];
        CHECK(d["foot_skating"]["predicted"]["frames"] == 155);
        CHECK(d["ceiling_penetration"]["predicted"]["ceiling_frames"] == 108);
        CHECK(d["stop_toe_speed_m_per_s"]["takes"] == 1);
        CHECK(d["stop_toe_speed_m_per_s"]["predicted"]["samples"] == 36);  // pairs ending at frames 120..155
        CHECK(d["path_speed_m_per_s"]["samples"] == 155);
        CHECK(d["takes"]["ceiling"] == 1);
        CHECK(d["foot_skating"]["ground_truth"]["frames"] == 0);  // recorded input has no ground truth
        CHECK(t["methods"][row]["mpjpe_cm"]["all"].is_null());
    }
    CHECK(t["methods"]["long"]["definitions"] == t["methods"]["default"]["definitions"]);
    // The path moves 90 of 155 frame pairs at 1 m/s: median 1 m/s.
    CHECK(t["methods"]["net"]["definitions"]["path_speed_m_per_s"]["median"].get<double>() == doctest::Approx(1.0).epsilon(1e-4));
    const auto md = envmotion::test::read_text(dir / "report.md");
    CHECK(md.find("## Recorded input (no ground truth)") != std::string::npos);
    CHECK(md.find("| method | path speed (m/s) | toe speed (m/s) |") != std::string::npos);
    CHECK(md.find("**net** = `") != std::string::npos);
    CHECK(md.find("with `network-only` `no-ground`") != std::string::npos);
}

TEST_CASE("eval: a config file's rows and takes; optional rows without a model file are skipped and listed") {
    const auto dir = envmotion::test::temp_dir("cli_eval_config");
    const auto cfg = dir / "rows.json";
    std::ofstream(cfg) << R"({"rows": [
        {"name": "missing", "model": "no_such_model.emw", "optional": true},
        {"name": "no sensor", "model": ")" << envmotion::test::repo_path("examples/models/nosensor.emw") << R"(", "options": ["no-smoothing"]}],
      "recorded": [{"name": "open, 0.5 m/s", "input": ")" << envmotion::test::repo_path("examples/data/wavehand_upper.csv") << R"(", "path": "straight:0.5"}]})";
    const auto r = run_cli("eval --no-dev --config " + cfg.string() + " --out " + (dir / "out").string());
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    const auto j = nlohmann::json::parse(envmotion::test::read_text(dir / "out" / "report.json"));
    REQUIRE(j["rows"].size() == 1);
    CHECK(j["rows"][0]["name"] == "no sensor");
    REQUIRE(j["skipped_rows"].size() == 1);
    CHECK(j["skipped_rows"][0].get<std::string>().find("missing") == 0);
    const auto& t = j["recorded"][0];
    CHECK(t["take"] == "open, 0.5 m/s");
    CHECK(t["ceiling_frames"] == 0);
    CHECK(t["stop_frame"].is_null());  // a straight path never stops
    const auto& d = t["methods"]["no sensor"]["definitions"];
    CHECK(d["path_speed_m_per_s"]["median"].get<double>() == doctest::Approx(0.5).epsilon(1e-4));
    CHECK(d["stop_toe_speed_m_per_s"]["takes"] == 0);
    CHECK(d["takes"]["ceiling"] == 0);
    CHECK(d["takes"]["open"] == 1);
}

TEST_CASE("eval: errors name the row, the option and the field") {
    const std::string m = envmotion::test::repo_path("examples/models/default.emw");
    auto r = run_cli("eval --no-dev --model 'x=" + m + ":foot-lok' --out /tmp/unused");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("--model 'x=" + m + ":foot-lok': unknown driver option 'foot-lok' (known: foot-lock,") != std::string::npos);
    r = run_cli("eval --no-dev --model 'x=" + m + ":ground=maybe' --out /tmp/unused");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("driver option 'ground': expected ground=clamp or ground=none, found 'ground=maybe'") != std::string::npos);
    r = run_cli("eval --no-dev --model 'x=" + m + ":height-dcutoff=0' --out /tmp/unused");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("driver option 'height-dcutoff': expected a number in [0.001, 1000], found '0'") != std::string::npos);
    r = run_cli("eval --no-dev --model 'x=" + m + ":height-beta=-1' --out /tmp/unused");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("driver option 'height-beta': expected a number in [0, 1000], found '-1'") != std::string::npos);
    // Safety-net fields by their C++ name: unknown, out of range, without a value.
    const std::pair<const char*, const char*> clearance_errors[] = {
        {"clearance.max_rat=0.4",
         "driver option 'clearance.max_rat': unknown safety-net field 'max_rat' (known: head_radius, body_radius, margin, lookahead_seconds, max_rate,"},
        {"clearance.max_rate=0", "driver option 'clearance.max_rate': expected a number in [0.001, 10], found '0'"},
        {"clearance.margin", "driver option 'clearance.margin': expected clearance.margin=NUMBER"}};
    for (const auto& e : clearance_errors) {  // (not a structured binding: clang 14 cannot capture one in INFO)
        const std::string option = e.first, message = e.second;
        r = run_cli("eval --no-dev --model 'x=" + m + ":" + option + "' --out /tmp/unused");
        INFO(option << ": " << r.err);
        CHECK(r.exit_code == 2);
        CHECK(r.err.find(message) != std::string::npos);
    }
    r = run_cli("eval --no-dev --model a=" + m + " --model a=" + m + " --out /tmp/unused");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("a second row named 'a'") != std::string::npos);
    r = run_cli("eval --model " + m + " --out /tmp/unused");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("missing --bvh DIR") != std::string::npos);
    r = run_cli("eval --no-dev --model " + m + " --recorded '" + envmotion::test::repo_path("examples/data/wavehand_upper.csv") + "||zigzag:1' --out /tmp/unused");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("--path 'zigzag:1': expected straight:SPEED") != std::string::npos);
    const auto dir = envmotion::test::temp_dir("cli_eval_errors");
    std::ofstream(dir / "bad.json") << R"({"rows": [{"name": "a"}]})";
    r = run_cli("eval --no-dev --config " + (dir / "bad.json").string() + " --out /tmp/unused");
    CHECK(r.exit_code != 0);
    CHECK(r.err.find("bad.json: rows[0]: expected a field 'model' (a string), found none") != std::string::npos);
    std::ofstream(dir / "bad2.json") << R"({"rows": [], "recorde": []})";
    r = run_cli("eval --no-dev --config " + (dir / "bad2.json").string() + " --out /tmp/unused");
    CHECK(r.exit_code != 0);
    CHECK(r.err.find("bad2.json: unknown field 'recorde'") != std::string::npos);
    // Manifests: a quoted field left open, a header without the category column.
    std::ofstream(dir / "open.csv") << "file,description,category\ncmu/07_04.bvh,\"slow, walk,upright-walk\n";
    r = run_cli("eval --no-dev --model " + m + " --manifest " + (dir / "open.csv").string() + " --out /tmp/unused");
    CHECK(r.exit_code != 0);
    CHECK(r.err.find("open.csv:2: expected a closing '\"', found the end of the line") != std::string::npos);
    std::ofstream(dir / "nocat.csv") << "file,kind\ncmu/07_04.bvh,walk\n";
    r = run_cli("eval --no-dev --model " + m + " --manifest " + (dir / "nocat.csv").string() + " --out /tmp/unused");
    CHECK(r.exit_code != 0);
    CHECK(r.err.find("nocat.csv:1: expected a header with the columns 'file' and 'category', found no 'category'") != std::string::npos);
}
