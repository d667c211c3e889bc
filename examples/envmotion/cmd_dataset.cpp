// `envmotion dataset build|delay|info`: training data from mocap through the virtual seated operator.
// SPDX-License-Identifier: MIT
#include "cli.hpp"

#include <envmotion/dataset/dataset.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>

using namespace envmotion_cli;
namespace em = envmotion;
namespace fs = std::filesystem;

namespace {

em::dataset::SeatedSpine spine_option(Args& a) {
    const std::string s = a.option("seated-spine").value_or("upright");
    if (s == "upright") return em::dataset::SeatedSpine::upright;
    if (s == "follow") return em::dataset::SeatedSpine::follow;
    throw usage_error("--seated-spine: expected upright or follow, found '" + s + "'");
}

std::vector<fs::path> bvh_files(const std::string& dir) {
    if (!fs::is_directory(dir)) {
        if (fs::is_regular_file(dir)) return {dir};
        throw usage_error("--bvh: '" + dir + "' is neither a folder nor a file");
    }
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
        if (e.is_regular_file() && e.path().extension() == ".bvh") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    if (files.empty()) throw usage_error("--bvh: no .bvh files in '" + dir + "'");
    return files;
}

/// A whole-number option >= 1 (given as text, so "0", "1.5" and "-2" are named as found).
std::size_t at_least_one(Args& a, const std::string& name, std::size_t fallback) {
    const auto text = a.option(name);
    if (!text) return fallback;
    const double v = Args::to_number(*text, "--" + name);
    if (!(v >= 1.0) || v != std::floor(v) || v > 1e12)
        throw usage_error("--" + name + ": expected a whole number >= 1, found '" + *text + "'");
    return static_cast<std::size_t>(v);
}

int dataset_build(Args& a) {
    em::dataset::DatasetOptions o;
    const std::string dir = a.required("bvh");
    const std::string out = a.required("out");
    o.scale = a.positive("scale", o.scale);
    o.fps = a.positive("fps", o.fps);
    o.crouch_fraction = a.number("crouch-fraction", o.crouch_fraction);
    if (!(o.crouch_fraction >= 0.0 && o.crouch_fraction <= 1.0)) throw usage_error("--crouch-fraction: expected a number in [0, 1]");
    o.dev_fraction = a.number("dev-fraction", o.dev_fraction);
    o.mirror = a.flag("mirror");
    if (auto w = a.option("time-warp")) {  // e.g. 0.85,1.2
        o.time_warps = Args::to_numbers(*w, "--time-warp");
        for (const double f : o.time_warps)
            if (!em::dataset::is_time_warp_factor(f))
                throw usage_error("--time-warp: expected comma-separated factors in [0.5, 2] other than 1, found '" + *w + "'");
    }
    o.with_sensor = !a.flag("no-sensor");
    o.locomotion = a.flag("locomotion");
    o.ceiling_behind = a.flag("ceiling-behind");
    if (o.ceiling_behind && !o.locomotion) throw usage_error("--ceiling-behind: needs --locomotion (its 3 inputs follow the 12 locomotion inputs)");
    o.ceiling_drop = a.flag("ceiling-drop");
    if (o.ceiling_drop && !o.locomotion) throw usage_error("--ceiling-drop: needs --locomotion (its 4 inputs follow the 12 locomotion inputs)");
    if (o.ceiling_drop) o.crouch_for_lowest_ceiling = false;  // the inputs say how low: crouch just enough for each slab
    o.crouch_ceiling_margin = a.number("crouch-margin", 0.0);
    if (!(o.crouch_ceiling_margin >= 0.0 && o.crouch_ceiling_margin <= 0.2))
        throw usage_error("--crouch-margin: expected metres in [0, 0.2], found " + std::to_string(o.crouch_ceiling_margin));
    o.contacts = a.flag("contacts");
    o.seed = static_cast<std::uint64_t>(a.number("seed", 1.0));
    o.spine = spine_option(a);
    if (auto e = a.option("encoding")) {
        auto enc = em::math::parse_rotation_encoding(*e);
        if (!enc) throw usage_error("--encoding: expected expmap, euler or rot6d, found '" + *e + "'");
        o.encoding = *enc;
    }
    if (auto m = a.option("sensor-mode")) {
        if (*m == "binary") o.sensor_mode = em::sensor::ValueMode::binary;
        else if (*m == "graded") o.sensor_mode = em::sensor::ValueMode::graded;
        else throw usage_error("--sensor-mode: expected binary or graded, found '" + *m + "'");
    }
    o.threads = at_least_one(a, "threads", o.threads);
    const std::size_t shard_frames = a.option("shard-frames") ? at_least_one(a, "shard-frames", 1) : 0;
    const auto report_path = a.option("report");
    a.finish();
    const auto files = bvh_files(dir);
    const auto built = em::dataset::build_dataset_files(files, o, out, shard_frames);
    const auto& ds = built.header;
    const auto report = em::dataset::dataset_report(built);
    if (report_path) {
        std::ofstream f(*report_path);
        if (!f) throw em::io_error(*report_path + ": cannot open for writing");
        f << report.dump(2) << "\n";
    }
    std::cerr << "wrote " << (built.manifest.empty() ? out : built.manifest.string() + " and " + std::to_string(built.files.size()) + " shards")
              << ": " << built.totals.frames << " frames (" << report["minutes"].get<double>() << " min) from " << files.size()
              << " files, " << ds.takes.size() << " takes, inputs " << ds.input_dim << ", targets " << ds.target_dim << ", crouch share "
              << report["crouch_share"].get<double>() << ", delays recovered within one frame "
              << report["delay_recovered_within_one_frame"].get<double>() << ", "
              << report["build"]["build_seconds"].get<double>() << " s on " << o.threads << " thread" << (o.threads == 1 ? "" : "s") << "\n";
    return 0;
}

int dataset_delay(Args& a) {
    const std::string clip_path = a.required("bvh");
    const double scale = a.positive("scale", 0.056444);
    const double delay = a.number("delay-ms", 0.0);
    if (!(delay >= 0.0) || delay > 1500.0) throw usage_error("--delay-ms: expected 0..1500, found " + std::to_string(delay));
    em::dataset::OperatorOptions op;
    op.seed = static_cast<std::uint64_t>(a.number("seed", 1.0));
    op.spine = spine_option(a);
    a.finish();
    const auto clip = em::dataset::prepare_clip<double>(clip_path, scale, 30.0);
    auto ideal = op;
    ideal.jitter_m = 0;
    ideal.dropout_probability = 0;
    const auto ref = em::dataset::simulate_operator(clip, ideal);
    op.delay_ms = delay;
    const auto rec = em::dataset::simulate_operator(clip, op);
    const auto e = em::dataset::estimate_delay<double>(em::dataset::kinect_upper_body_speed<double>(ref.positions, ref.states),
                                                       em::dataset::kinect_upper_body_speed<double>(rec.positions, rec.states), 30.0);
    nlohmann::ordered_json j;
    j["injected_ms"] = delay;
    j["estimated_ms"] = e.lag_seconds * 1000.0;
    j["correlation"] = e.correlation;
    std::cout << j.dump() << "\n";
    return 0;
}

int dataset_info(Args& a) {
    const std::string file = a.positional(0, "FILE");
    a.finish();
    // A shard manifest (.shards.json) stands for the whole dataset.
    const auto ds = fs::path(file).extension() == ".json" ? em::dataset::read_datasets({fs::path(file)}) : em::dataset::read_dataset(file);
    auto r = em::dataset::dataset_report(ds);
    r.erase("takes");
    std::cout << r.dump(2) << "\n";
    return 0;
}

const Register r_build{{"dataset build", "build training data (.emds) from a folder of BVH clips",
                        "usage: envmotion dataset build --bvh DIR --out data.emds [--scale 0.056444] [--fps 30]\n"
                        "         [--crouch-fraction 0.5] [--mirror] [--time-warp F,F,...] [--seed 1] [--report report.json] [--dev-fraction 0.2]\n"
                        "         [--seated-spine upright|follow] [--encoding expmap|euler|rot6d] [--no-sensor] [--sensor-mode binary|graded]\n"
                        "         [--locomotion [--ceiling-behind] [--ceiling-drop]] [--crouch-margin M] [--contacts] [--threads N] [--shard-frames N]\n\n"
                        "Reads every .bvh in DIR, drops T-pose/zero frames, scales to metres, resamples, adds crouched copies with a\n"
                        "ceiling over their walking middle (share --crouch-fraction of the takes), runs the virtual seated operator\n"
                        "(random 100-400 ms reaction delay, then estimated and corrected), generates a scene per take, and writes\n"
                        "inputs (17 x 3 pose values + 50 sensor cells) and targets (31 x 3 joint rotations in the heading frame + root\n"
                        "height) with train/dev splits by source file and normalisation statistics. --report writes the build report.\n"
                        "--locomotion appends 12 path inputs (speed forward / sideways and turn rate over 0.2 s, root positions\n"
                        "0.25 / 0.5 / 1 s ahead in the heading frame, ceiling ahead at those points); --ceiling-behind then appends 3\n"
                        "more (ceiling over the points 0.25 / 0.5 / 0.75 m back along the path travelled); --ceiling-drop appends 4 (how far\n"
                        "below the standing head top the ceiling over the root and over the 3 look-ahead points is, metres) and makes each\n"
                        "crouch copy crouch just enough for its own slab instead of the lowest one; --crouch-margin M: the crouch targets\n"
                        "clear a ceiling M metres lower than that (default 0); --contacts appends two foot-contact\n"
                        "targets (ankle or toe within 5 cm of its floor and slower than 0.3 m/s, 5-frame majority vote).\n"
                        "--time-warp 0.85,1.2: one more copy of every take (and mirror) per factor, played that many times as fast\n"
                        "(cadence, speed and arm swing scale together; factors in [0.5, 2], not 1), named e.g. 07_01/speed0.85.\n"
                        "--threads N: threads over source files (default: every core); the output is the same bytes for any N.\n"
                        "Takes are streamed to disk as they are made (part files beside the output, removed at the end), so memory\n"
                        "holds about 2 x N source files, not the dataset. --shard-frames N: write shards data-00000.emds,\n"
                        "data-00001.emds, ... beside --out data.emds (takes kept whole, a new shard once one has >= N frames, every\n"
                        "shard with the whole dataset's statistics) and the manifest data.shards.json that `envmotion train --data`\n"
                        "and the Python trainer read.",
                        {"mirror", "no-sensor", "locomotion", "ceiling-behind", "ceiling-drop", "contacts"}, dataset_build}};
const Register r_delay{{"dataset delay", "inject a reaction delay into the virtual operator and estimate it back",
                        "usage: envmotion dataset delay --bvh CLIP --scale S --delay-ms D [--seed 1] [--seated-spine upright|follow]\n\n"
                        "Prints {\"injected_ms\": D, \"estimated_ms\": E, \"correlation\": c}.",
                        {}, dataset_delay}};
const Register r_dataset_info{{"dataset info", "print the report of an .emds dataset file",
                       "usage: envmotion dataset info FILE.emds|FILE.shards.json\n\n"
                       "A shard manifest (dataset build --shard-frames) reports the whole dataset.", {}, dataset_info}};

}  // namespace
