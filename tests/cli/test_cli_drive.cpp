// `envmotion drive`, `figure`, `eval` and `nn smoothing` end to end: outputs parse back and agree
// with each other; errors are clear.
// SPDX-License-Identifier: MIT
#include <envmotion/io/bvh.hpp>
#include <envmotion/io/csv.hpp>
#include <envmotion/io/weights.hpp>
#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>

#include "cli_runner.hpp"
#include "test_support.hpp"

#include <nlohmann/json.hpp>

#include <array>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <span>
#include <string>
#include <utility>

using envmotion::test::run_cli;
namespace em = envmotion;

namespace {

/// The JSON a successful run printed (the run's stderr on failure).
nlohmann::json json_of(const envmotion::test::CliResult& r) {
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    return nlohmann::json::parse(r.out);
}

/// Each case (arguments after `command`, message) fails and names the message on stderr.
void check_usage_errors(const std::string& command, std::span<const std::pair<std::string, std::string>> cases) {
    for (const auto& c : cases) {
        const std::string& args = c.first;  // (not a structured binding: CAPTURE takes it into a lambda)
        const std::string& message = c.second;
        const auto e = run_cli(command + args);
        CAPTURE(args);
        CHECK(e.exit_code != 0);
        CHECK(e.err.find(message) != std::string::npos);
    }
}

std::size_t count(const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (auto p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
    return n;
}

/// Well-formed XML: tags nest and close (a small check; comments, declarations and
/// self-closing tags understood).
bool well_formed(const std::string& x) {
    std::vector<std::string> stack;
    for (std::size_t i = x.find('<'); i != std::string::npos; i = x.find('<', i + 1)) {
        if (x.compare(i, 4, "<!--") == 0) {
            i = x.find("-->", i);
            if (i == std::string::npos) return false;
            continue;
        }
        if (x.compare(i, 2, "<?") == 0 || x.compare(i, 2, "<!") == 0) continue;
        const auto end = x.find('>', i);
        if (end == std::string::npos) return false;
        const std::string tag = x.substr(i + 1, end - i - 1);
        if (tag.empty()) return false;
        if (tag[0] == '/') {
            if (stack.empty() || stack.back() != tag.substr(1)) return false;
            stack.pop_back();
        } else if (tag.back() != '/') {
            stack.push_back(tag.substr(0, tag.find_first_of(" \t\n")));
        }
        i = end;
    }
    return stack.empty();
}
}  // namespace

TEST_CASE("drive: a real clip through the bundled corridor; the BVH, CSV, SVG and summary agree") {
    ENVMOTION_REQUIRE_DATA(bvh, "mocap/cmu/05_01.bvh");
    const auto dir = envmotion::test::temp_dir("cli_drive");
    const auto r = run_cli("drive --model " + envmotion::test::repo_path("examples/models/default.emw") + " --input " + bvh.string() + " --scene " +
                           envmotion::test::repo_path("examples/scenes/corridor.json") + " --out " + (dir / "run").string() + " --every 10");
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK(r.out.find((dir / "run" / "motion.bvh").string()) != std::string::npos);  // says where the outputs are
    const auto summary = nlohmann::json::parse(envmotion::test::read_text(dir / "run" / "summary.json"));
    const std::size_t frames = summary["frames"];
    CHECK(frames == 150);  // 4.98 s at 30 fps after the T-pose frame
    CHECK(summary["per_frame"]["head_height_m"].size() == frames);
    CHECK(summary["sensor_on_frames"].get<std::size_t>() > 30);
    CHECK(summary["crouch_frames"].get<std::size_t>() > 5);  // the low ceiling makes the seated input crouch
    // Every flag bit a frame can carry is named (values as runtime::DriverFlag); the lock weights
    // agree with the foot_locked bits frame by frame, and a walk locks both feet at some point.
    const auto& bits = summary["flag_bits"];
    CHECK(bits["foot_locked_left"] == 512);
    CHECK(bits["foot_locked_right"] == 1024);
    CHECK(bits["smoothed"] == 256);
    std::uint32_t named = 0;
    for (const auto& [k, v] : bits.items()) named |= v.get<std::uint32_t>();
    const auto& lock = summary["per_frame"]["foot_lock_weight"];
    REQUIRE(lock.size() == frames);
    std::array<std::size_t, 2> locked{};
    for (std::size_t f = 0; f < frames; ++f) {
        const auto fl = summary["per_frame"]["flags"][f].get<std::uint32_t>();
        CHECK((fl & ~named) == 0u);
        for (std::size_t side = 0; side < 2; ++side) {
            const double w = lock[f][side];
            CHECK(w >= 0.0);
            CHECK(w <= 1.0);
            CHECK((w > 0.0) == ((fl & (side == 0 ? 512u : 1024u)) != 0u));
            locked[side] += w > 0.0 ? 1 : 0;
        }
    }
    CHECK(locked[0] > 0);
    CHECK(locked[1] > 0);
    // BVH read back: the model's joints, metres, the frames of the summary, FK = motion.csv positions.
    const auto clip = em::io::read_bvh<double>(dir / "run" / "motion.bvh");
    CHECK(clip.frames() == frames);
    CHECK(clip.skeleton().find("Head").has_value());
    CHECK(clip.skeleton().name(0) == "Hips");
    const auto csv = em::io::read_csv_table(dir / "run" / "motion.csv");
    REQUIRE(csv.rows.size() == frames);
    std::vector<em::math::Vec3<double>> pos(clip.frames() * clip.joints());
    em::skeleton::clip_positions(clip, std::span(pos));
    const auto& s = clip.skeleton();
    double worst = 0;
    for (std::size_t f = 0; f < frames; ++f)
        for (std::size_t j = 0; j < s.size(); ++j) {
            const auto c = std::find(csv.columns.begin(), csv.columns.end(), s.name(j) + "_x") - csv.columns.begin();
            const em::math::Vec3<double> p(csv.rows[f][static_cast<std::size_t>(c)], csv.rows[f][static_cast<std::size_t>(c) + 1],
                                           csv.rows[f][static_cast<std::size_t>(c) + 2]);
            worst = std::max(worst, (p - pos[f * s.size() + j]).norm());
        }
    CHECK(worst < 1e-4);
    // The filmstrip: well-formed, one figure per sampled frame (0, 10, ..., 140).
    const auto svg = envmotion::test::read_text(dir / "run" / "filmstrip.svg");
    CHECK(well_formed(svg));
    CHECK(count(svg, "class=\"figure\"") == 15);
    if (std::system("python3 -c 'import xml.etree.ElementTree' > /dev/null 2>&1") == 0) {
        const std::string cmd = "python3 -c 'import sys, xml.etree.ElementTree as E; E.parse(sys.argv[1])' " + (dir / "run" / "filmstrip.svg").string();
        CHECK(std::system(cmd.c_str()) == 0);
    }
}

TEST_CASE("figure: the same input through the open and the low-ceiling corridor; only the ceiling makes it crouch") {
    ENVMOTION_REQUIRE_DATA(bvh, "mocap/cmu/05_01.bvh");
    const auto dir = envmotion::test::temp_dir("cli_figure");
    const auto r = run_cli("figure --model " + envmotion::test::repo_path("examples/models/default.emw") + " --input " + bvh.string() + " --open " +
                           envmotion::test::repo_path("examples/scenes/open.json") + " --obstacle " + envmotion::test::repo_path("examples/scenes/corridor.json") + " --out " + dir.string());
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    const auto open = nlohmann::json::parse(envmotion::test::read_text(dir / "open" / "summary.json"));
    const auto low = nlohmann::json::parse(envmotion::test::read_text(dir / "obstacle" / "summary.json"));
    CHECK(open["sensor_on_frames"] == 0);
    CHECK(open["crouch_frames"] == 0);
    CHECK(low["crouch_frames"].get<std::size_t>() > 5);
    double min_open = 9, min_low = 9;
    for (double h : open["per_frame"]["head_height_m"]) min_open = std::min(min_open, h);
    for (double h : low["per_frame"]["head_height_m"]) min_low = std::min(min_low, h);
    CHECK(min_low < min_open - 0.1);  // crouch-walk under the ceiling, upright in the open
    const auto fig = envmotion::test::read_text(dir / "figure.svg");
    CHECK(well_formed(fig));
    CHECK(count(fig, "class=\"figure\"") == 30);  // two strips of 15
}

TEST_CASE("drive: a recorded upper-body CSV written by `kinect convert` from a real recording") {
    ENVMOTION_REQUIRE_DATA(kin, "kinect/microsoft_labanotationsuite/Ges01_wavehand.csv");
    const auto dir = envmotion::test::temp_dir("cli_drive_csv");
    REQUIRE(run_cli("kinect convert " + kin.string() + " --out " + (dir / "upper.csv").string()).exit_code == 0);
    const auto r = run_cli("drive --model " + envmotion::test::repo_path("examples/models/default.emw") + " --input " + (dir / "upper.csv").string() +
                           " --path straight:0.8 --out " + (dir / "run").string());
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    const auto in = em::io::read_csv_table(dir / "upper.csv");
    const auto summary = nlohmann::json::parse(envmotion::test::read_text(dir / "run" / "summary.json"));
    CHECK(summary["frames"].get<double>() == doctest::Approx(static_cast<double>(in.rows.size())).epsilon(0.02));
    // The bundled sample is the same kind of file.
    const auto s = run_cli("drive --model " + envmotion::test::repo_path("examples/models/default.emw") + " --input " + envmotion::test::repo_path("examples/data/wavehand_upper.csv") +
                           " --scene " + envmotion::test::repo_path("examples/scenes/corridor.json") + " --path straight:1.0 --gltf --out " + (dir / "sample").string());
    INFO(s.err);
    REQUIRE(s.exit_code == 0);
    // --gltf: a glTF 2.0 document with one animation and the model's 31 joints.
    const auto g = nlohmann::json::parse(envmotion::test::read_text(dir / "sample" / "motion.gltf"));
    CHECK(g["asset"]["version"] == "2.0");
    CHECK(g["animations"].size() == 1);
    CHECK(g["skins"][0]["joints"].size() == 31);
}

TEST_CASE("drive --network-threads 2: the paper-size model on two threads writes the same motion as on one") {
    ENVMOTION_REQUIRE_DATA(bvh, "mocap/cmu/05_01.bvh");
    const auto dir = envmotion::test::temp_dir("cli_drive_threads");
    const std::string base = "drive --model " + envmotion::test::repo_path("examples/models/paper.emw") + " --input " + bvh.string() + " --scene " +
                             envmotion::test::repo_path("examples/scenes/corridor.json") + " --frames 40 --out ";
    const auto one = run_cli(base + (dir / "one").string());
    const auto two = run_cli(base + (dir / "two").string() + " --network-threads 2");
    INFO(one.err << two.err);
    REQUIRE(one.exit_code == 0);
    REQUIRE(two.exit_code == 0);
    const auto a = envmotion::test::read_text(dir / "one" / "motion.csv"), b = envmotion::test::read_text(dir / "two" / "motion.csv");
    CHECK(a.size() > 1000);
    CHECK(a == b);
    for (const char* bad : {"0", "1.5", "x"}) {
        const auto r = run_cli(base + (dir / "bad").string() + " --network-threads " + bad);
        CHECK(r.exit_code == 2);
        CHECK(r.err.find("--network-threads") != std::string::npos);
    }
}

TEST_CASE("drive: usage and input errors") {
    const auto m = envmotion::test::repo_path("examples/models/default.emw");
    auto r = run_cli("drive --input x.bvh --out /tmp/x");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("missing required option --model") != std::string::npos);
    r = run_cli("drive --model " + m + " --input nowhere.bvh --out /tmp/x");
    CHECK(r.exit_code == 1);
    CHECK(r.err.find("nowhere.bvh") != std::string::npos);
    ENVMOTION_REQUIRE_DATA(bvh, "mocap/cmu/07_01.bvh");
    r = run_cli("drive --model " + m + " --input " + bvh.string() + " --path zigzag:1 --out /tmp/x");
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("--path 'zigzag:1': expected straight:SPEED") != std::string::npos);
    r = run_cli("drive --model " + bvh.string() + " --input " + bvh.string() + " --out /tmp/x");
    CHECK(r.exit_code == 1);
    CHECK(r.err.find("07_01.bvh") != std::string::npos);
}

TEST_CASE("eval: every method on a dev clip; the oracle upper body of 'mean lower body' has zero upper-body rotation error") {
    ENVMOTION_REQUIRE_DATA(dir_probe, "mocap/cmu/07_09.bvh");
    const auto dir = envmotion::test::temp_dir("cli_eval");
    const auto r = run_cli("eval --model " + envmotion::test::repo_path("examples/models/default.emw") + " --baseline " + envmotion::test::repo_path("examples/models/nosensor.emw") +
                           " --bvh " + dir_probe.parent_path().string() + " --clips 07_09 --out " + dir.string());
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    const auto j = nlohmann::json::parse(envmotion::test::read_text(dir / "report.json"));
    const auto& methods = j["all"]["methods"];
    REQUIRE(methods.size() == 4);
    CHECK(methods[0]["name"] == "default");
    CHECK(methods[1]["name"] == "nosensor");
    CHECK(methods[2]["name"] == "nearest neighbour");
    CHECK(methods[3]["name"] == "mean lower body");
    CHECK(methods[3]["metrics"]["mpjre_deg"]["upper"].get<double>() == doctest::Approx(0.0).epsilon(1e-9));
    CHECK(methods[0]["metrics"]["mpjre_deg"]["all"].get<double>() > 0.5);
    CHECK(j["takes"].size() == 2);  // upright + crouch copy
    CHECK(j["takes"][1]["variant"] == "crouch");
    // The shared data's manifest beside the BVH folder says 07_09 is an upright walk: its upright
    // take is the "upright walks" set.
    CHECK(j["walk_clips"] == nlohmann::json::array({"07_09"}));
    CHECK(j["manifest"].get<std::string>().find("manifest.csv") != std::string::npos);
    CHECK(j["upright_walk_takes"]["methods"][0]["metrics"]["definitions"]["lower_mpjpe_hips_cm"] ==
          j["upright_takes"]["methods"][0]["metrics"]["definitions"]["lower_mpjpe_hips_cm"]);
    CHECK(methods[0]["metrics"].contains("counterfactual"));
    // The nearest neighbour (from default.emw, the first row: neither model takes the paper's 101
    // inputs) is rebuilt with the dataset options the file records (training.dataset, stop 41).
    REQUIRE(j["baselines_from"] == "default");
    const auto& nn = j["nearest_neighbour"];
    CHECK(nn["dataset_options"] == "recorded in the model file (training.dataset)");
    CHECK(nn["mirror"] == true);
    CHECK(nn["time_warps"] == nlohmann::json::array({0.75, 0.87, 1.15, 1.3}));
    CHECK(nn["crouch_for_lowest_ceiling"] == false);
    CHECK(nn["crouch_ceiling_margin_m"] == 0.04);
    CHECK(nn["train_frames"].get<std::size_t>() > 100000);  // the train split, each take 10 times (mirror x speeds)
    const auto md = envmotion::test::read_text(dir / "report.md");
    CHECK(md.find("| metric | default | nosensor | nearest neighbour | mean lower body | ground truth |") != std::string::npos);
}

TEST_CASE("nn smoothing: prints, writes and clears the filter a model declares; eval and the driver run it") {
    const auto dir = envmotion::test::temp_dir("cli_nn_smoothing");
    const std::string plain = envmotion::test::repo_path("examples/models/nosensor.emw");
    const std::string tuned = (dir / "tuned.emw").string(), cleared = (dir / "cleared.emw").string();
    const auto p = json_of(run_cli("nn smoothing --model " + plain));
    CHECK(p["declared"] == false);  // the library's defaults
    CHECK(p["smoothing"]["rotations"]["min_cutoff"] == 10.0);
    CHECK(p["smoothing"]["rotations"]["lag_compensation"] == 0.5);
    const auto t = json_of(run_cli("nn smoothing --model " + plain + " --out " + tuned + " --rotations lag_compensation=0.25,min_cutoff=8"));
    CHECK(t["declared"] == true);
    CHECK(t["smoothing"]["rotations"]["lag_compensation"] == 0.25);
    CHECK(t["smoothing"]["rotations"]["min_cutoff"] == 8.0);
    CHECK(t["smoothing"]["rotations"]["beta"] == 0.3);  // kept
    CHECK(t["smoothing"]["root_height"]["min_cutoff"] == 3.0);
    CHECK(json_of(run_cli("nn smoothing --model " + tuned)) == t);
    // Fields given later go over what the file declares.
    const auto t2 = json_of(run_cli("nn smoothing --model " + tuned + " --out " + cleared + " --root-height two_tap=false,beta=1.5"));
    CHECK(t2["smoothing"]["rotations"] == t["smoothing"]["rotations"]);
    CHECK(t2["smoothing"]["root_height"]["two_tap"] == false);
    CHECK(t2["smoothing"]["root_height"]["beta"] == 1.5);
    // The weights and the self-test are the file's own: nn verify passes, the network is the same.
    CHECK(run_cli("nn verify --model " + tuned).exit_code == 0);
    const auto a = em::io::read_model_file(plain), b = em::io::read_model_file(tuned);
    CHECK(a.params.shape_string() == b.params.shape_string());
    REQUIRE(a.self_test.has_value());
    REQUIRE(b.self_test.has_value());
    CHECK(a.self_test->outputs == b.self_test->outputs);
    const auto m = em::runtime::DriverModel::load(tuned);
    REQUIRE(m->smoothing.has_value());
    CHECK(m->smoothing->rotations.lag_compensation == 0.25f);
    CHECK(m->smoothing->rotations.min_cutoff == 8.0f);
    // eval: the declared filter is the row's starting point, as if given as row options.
    ENVMOTION_REQUIRE_DATA(clip, "mocap/cmu/07_09.bvh");
    const auto r = run_cli("eval --model tuned=" + tuned + " --model spelt=" + plain + ":smooth-lag=0.25,smooth-cutoff=8" +
                           " --model tuned_lag1=" + tuned + ":smooth-lag=1 --model spelt_lag1=" + plain + ":smooth-lag=1,smooth-cutoff=8" +
                           " --no-nearest-neighbour --no-mean-lower-body --no-recorded --bvh " + clip.parent_path().string() +
                           " --clips 07_09 --out " + (dir / "eval").string());
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    const auto j = nlohmann::json::parse(envmotion::test::read_text(dir / "eval" / "report.json"));
    const auto& rows = j["all"]["methods"];
    REQUIRE(rows.size() == 4);
    CHECK(rows[0]["metrics"] == rows[1]["metrics"]);
    // The report says which file declares a filter and which filter each row ran.
    REQUIRE(j["rows"].size() == 4);
    CHECK(j["rows"][0]["model_declares_filter"] == true);
    CHECK(j["rows"][1]["model_declares_filter"] == false);
    CHECK(j["rows"][0]["smoothing"] == j["rows"][1]["smoothing"]);
    CHECK(j["rows"][2]["smoothing"]["rotations"]["lag_compensation"] == 1.0);
    CHECK(j["rows"][2]["smoothing"]["rotations"]["min_cutoff"] == 8.0);
    CHECK(rows[2]["metrics"] == rows[3]["metrics"]);
    CHECK(rows[0]["metrics"] != rows[2]["metrics"]);
    // drive's summary.json says which filter ran and whether the file declares it.
    const std::string csv = envmotion::test::repo_path("examples/data/wavehand_upper.csv");
    for (const char* smoothing : {"on", "off"}) {
        const auto out_dir = dir / (std::string("drive_") + smoothing);
        const auto dr = run_cli("drive --model " + tuned + " --input " + csv + " --path straight:1.0 --frames 12 --smoothing " + smoothing +
                                " --out " + out_dir.string());
        INFO(dr.err);
        REQUIRE(dr.exit_code == 0);
        const auto sj = nlohmann::json::parse(envmotion::test::read_text(out_dir / "summary.json"));
        CHECK(sj["stages"]["smoothing"] == (std::string(smoothing) == "on"));
        CHECK(sj["stages"]["foot_lock"] == true);
        CHECK(sj["smoothing"]["model_declares_filter"] == true);
        CHECK(sj["smoothing"]["filter"]["rotations"] == t["smoothing"]["rotations"]);
    }
    // --clear writes the model without it.
    CHECK(json_of(run_cli("nn smoothing --model " + tuned + " --out " + cleared + " --clear"))["declared"] == false);
    CHECK_FALSE(em::runtime::DriverModel::load(cleared)->smoothing.has_value());
    // Errors name the flag, the field and the value; nothing is written.
    const std::pair<std::string, std::string> bad[] = {
        {" --out " + (dir / "x.emw").string() + " --rotations lag_compensation=2", "--rotations: lag_compensation: expected a number in [0, 1], found 2"},
        {" --out " + (dir / "x.emw").string() + " --root-height cutoff=2", "--root-height: cutoff: unknown field"},
        {" --out " + (dir / "x.emw").string() + " --rotations beta", "--rotations: expected FIELD=VALUE pairs"},
        {" --out " + (dir / "x.emw").string() + " --rotations two_tap=yes", "--rotations: two_tap: expected true, false, 1 or 0, found 'yes'"},
        {" --rotations beta=1", "give --out"},
        {" --out " + (dir / "x.emw").string() + " --clear --rotations beta=1", "not with --rotations"},
    };
    check_usage_errors("nn smoothing --model " + plain, bad);
    CHECK_FALSE(std::filesystem::exists(dir / "x.emw"));
}

TEST_CASE("nn foot-lock: prints, writes and clears the foot-lock settings a model declares; eval and the driver run them") {
    const auto dir = envmotion::test::temp_dir("cli_nn_foot_lock");
    const std::string plain = envmotion::test::repo_path("examples/models/nosensor.emw");
    const std::string tuned = (dir / "tuned.emw").string(), cleared = (dir / "cleared.emw").string();
    const auto p = json_of(run_cli("nn foot-lock --model " + plain));
    CHECK(p["declared"].is_null());  // the library's defaults
    CHECK(p["foot_lock"]["blend_out_frames"] == 5);
    CHECK(p["foot_lock"]["step_land"] == true);
    CHECK(p["foot_lock"]["max_root_distance"] == 0.6);
    const auto t = json_of(run_cli("nn foot-lock --model " + plain + " --out " + tuned + " --set blend_out_frames=2,step_land=false"));
    CHECK(t["declared"] == nlohmann::json{{"blend_out_frames", 2}, {"step_land", false}});
    CHECK(t["foot_lock"]["blend_out_frames"] == 2);
    CHECK(t["foot_lock"]["max_root_distance"] == 0.6);  // not declared: the default
    CHECK(json_of(run_cli("nn foot-lock --model " + tuned)) == t);
    // Fields given later go over what the file declares.
    const auto t2 = json_of(run_cli("nn foot-lock --model " + tuned + " --out " + cleared + " --set max_root_distance=0.8"));
    CHECK(t2["declared"] == nlohmann::json{{"blend_out_frames", 2}, {"step_land", false}, {"max_root_distance", 0.8}});
    // The weights and the self-test are the file's own.
    CHECK(run_cli("nn verify --model " + tuned).exit_code == 0);
    const auto a = em::io::read_model_file(plain), b = em::io::read_model_file(tuned);
    REQUIRE(a.self_test.has_value());
    REQUIRE(b.self_test.has_value());
    CHECK(a.self_test->outputs == b.self_test->outputs);
    // eval: the declared settings are the row's starting point, as if given as row options.
    ENVMOTION_REQUIRE_DATA(clip, "mocap/cmu/07_09.bvh");
    const auto r = run_cli("eval --model tuned=" + tuned + " --model spelt=" + plain + ":lock-blend-out=2,no-step-land --model plain=" + plain +
                           " --model generic=" + plain + ":foot-lock.blend_out_frames=2,foot-lock.step_land=false" +
                           " --no-nearest-neighbour --no-mean-lower-body --no-recorded --bvh " + clip.parent_path().string() +
                           " --clips 07_09 --out " + (dir / "eval").string());
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    const auto j = nlohmann::json::parse(envmotion::test::read_text(dir / "eval" / "report.json"));
    const auto& rows = j["all"]["methods"];
    REQUIRE(rows.size() == 4);
    CHECK(rows[0]["metrics"] == rows[1]["metrics"]);
    CHECK(rows[0]["metrics"] != rows[2]["metrics"]);
    CHECK(rows[0]["metrics"] == rows[3]["metrics"]);  // foot-lock.FIELD=VALUE: any field by its C++ name
    CHECK(j["rows"][3]["foot_lock"] == j["rows"][0]["foot_lock"]);
    CHECK(j["rows"][0]["model_declares_foot_lock"] == t["declared"]);
    CHECK(j["rows"][1]["model_declares_foot_lock"].is_null());
    CHECK(j["rows"][0]["foot_lock"] == j["rows"][1]["foot_lock"]);
    CHECK(j["rows"][0]["foot_lock"]["blend_out_frames"] == 2);
    // drive's summary.json says which settings ran and what the file declares.
    const std::string csv = envmotion::test::repo_path("examples/data/wavehand_upper.csv");
    const auto dr = run_cli("drive --model " + tuned + " --input " + csv + " --path straight:1.0 --frames 12 --out " + (dir / "drive").string());
    INFO(dr.err);
    REQUIRE(dr.exit_code == 0);
    const auto sj = nlohmann::json::parse(envmotion::test::read_text(dir / "drive" / "summary.json"));
    CHECK(sj["foot_lock"]["model_declares"] == t["declared"]);
    CHECK(sj["foot_lock"]["use_model_settings"] == true);
    CHECK(sj["foot_lock"]["settings"] == t["foot_lock"]);
    // --clear writes the model without them.
    CHECK(json_of(run_cli("nn foot-lock --model " + tuned + " --out " + cleared + " --clear"))["declared"].is_null());
    CHECK_FALSE(em::runtime::DriverModel::load(cleared)->foot_lock.has_value());
    // Errors name the flag, the field and the value; nothing is written.
    const std::pair<std::string, std::string> bad[] = {
        {" --out " + (dir / "x.emw").string() + " --set blend_out_frames=2.5", "--set: blend_out_frames: expected an integer in [0, 60], found 2.5"},
        {" --out " + (dir / "x.emw").string() + " --set blend_out=2", "--set: blend_out: unknown field (expected one of contact_on"},
        {" --out " + (dir / "x.emw").string() + " --set heel_off=1", "--set: heel_off: expected true or false, found 1"},
        {" --out " + (dir / "x.emw").string() + " --set step_frames", "--set: expected FIELD=VALUE pairs"},
        {" --set step_frames=3", "give --out"},
        {" --out " + (dir / "x.emw").string() + " --clear --set step_frames=3", "not with --set"},
    };
    check_usage_errors("nn foot-lock --model " + plain, bad);
    CHECK_FALSE(std::filesystem::exists(dir / "x.emw"));
    const auto e = run_cli("eval --model x=" + plain + ":foot-lock.contact_on=2 --no-recorded --bvh " + clip.parent_path().string() +
                           " --clips 07_09 --out " + (dir / "eval_bad").string());
    CHECK(e.exit_code != 0);
    CHECK(e.err.find("driver option 'foot-lock.contact_on': expected a number in [0, 1], found 2") != std::string::npos);
}
