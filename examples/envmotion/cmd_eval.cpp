// `envmotion eval`: the model and its baselines on held-out clips through the virtual seated
// operator and generated scenes; writes report.md and report.json.
// SPDX-License-Identifier: MIT
#include "drive_common.hpp"

#include <envmotion/dataset/dataset.hpp>
#include <envmotion/runtime/evaluation.hpp>
#include <envmotion/runtime/metrics.hpp>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

using namespace envmotion_cli;
namespace rt = envmotion::runtime;

namespace {

struct Method {
    std::string name;
    std::shared_ptr<const rt::DriverModel> model;  ///< null: mean lower body
    bool counterfactual = false;
};

std::vector<std::string> split_list(const std::string& s) {
    std::vector<std::string> out;
    std::stringstream ss(s);
    for (std::string item; std::getline(ss, item, ',');)
        if (!item.empty()) out.push_back(item);
    return out;
}

int eval_cmd(Args& a) {
    const std::string model_file = a.required("model");
    const std::string bvh_dir = a.required("bvh");
    const std::string out = a.required("out");
    const auto baselines = a.options("baseline");
    const double scale = a.positive("scale", 0.056444);
    const std::string split = a.option("split").value_or("dev");
    const auto seed = static_cast<std::uint64_t>(a.number("seed", 1.0));
    const double dev_fraction = a.number("dev-fraction", 0.2);
    const auto clips_opt = a.option("clips");
    const auto scenes_dir = a.option("scenes");
    const bool no_crouch = a.flag("no-crouch");
    const bool no_nn = a.flag("no-nearest-neighbour");
    a.finish();
    if (split != "dev" && split != "train" && split != "all") throw usage_error("--split: expected dev, train or all, found '" + split + "'");
    if (!(dev_fraction >= 0.0 && dev_fraction < 1.0)) throw usage_error("--dev-fraction: expected a share in [0, 1)");
    const auto t0 = std::chrono::steady_clock::now();

    // Clips: the folder's BVH files sorted (as `envmotion dataset build` sorts them), then the split.
    std::vector<std::filesystem::path> files;
    if (!std::filesystem::is_directory(bvh_dir)) throw em::io_error(bvh_dir + ": not a folder of BVH files");
    for (const auto& e : std::filesystem::directory_iterator(bvh_dir))
        if (e.path().extension() == ".bvh") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    if (files.empty()) throw em::io_error(bvh_dir + ": no .bvh files");
    const auto splits = em::dataset::file_splits(files.size(), seed, dev_fraction);
    std::vector<std::filesystem::path> chosen;
    if (clips_opt) {
        for (const auto& c : split_list(*clips_opt)) {
            const auto it = std::find_if(files.begin(), files.end(), [&](const auto& p) { return p.stem() == c; });
            if (it == files.end()) throw usage_error("--clips: no " + c + ".bvh in " + bvh_dir);
            chosen.push_back(*it);
        }
    } else {
        for (std::size_t i = 0; i < files.size(); ++i)
            if (split == "all" || splits[i] == split) chosen.push_back(files[i]);
    }

    // Methods.
    const auto model = rt::DriverModel::load(model_file);
    std::vector<Method> methods{{std::filesystem::path(model_file).stem().string(), model, model->with_sensor}};
    for (const auto& b : baselines) {
        auto m = rt::DriverModel::load(b);
        if (m->fps != model->fps) throw usage_error("--baseline " + b + ": its frame rate differs from the model's");
        methods.push_back({std::filesystem::path(b).stem().string(), m, m->with_sensor});
    }
    if (!no_nn) {
        // The model's training data (same split and defaults as `envmotion dataset build`), train rows only.
        em::dataset::DatasetOptions dso;
        dso.scale = scale;
        dso.fps = model->fps;
        dso.seed = seed;
        dso.dev_fraction = dev_fraction;
        dso.encoding = model->encoding;
        dso.with_sensor = model->with_sensor;
        std::cerr << "nearest neighbour: building the training frames from " << files.size() << " files...\n";
        const auto ds = em::dataset::build_dataset(files, dso);
        methods.push_back({"nearest neighbour", model->with_network(rt::nearest_neighbour_network(*model, ds), "nearest neighbour"), false});
    }
    methods.push_back({"mean lower body", nullptr, false});

    rt::EvalTakeOptions to;
    const auto mf = em::io::read_model_file(model_file);
    if (mf.metadata.extra.contains("standing_head_top") && mf.metadata.extra["standing_head_top"].is_number())
        to.standing_head_top = mf.metadata.extra["standing_head_top"].get<double>();
    to.crouch_copies = !no_crouch;
    to.seed = seed;
    rt::BvhInputOptions op;
    op.fps = model->fps;
    op.scale = scale;

    rt::EvalOptions eo;
    eo.standing_head_top = to.standing_head_top;
    std::map<std::string, std::vector<rt::EvalMetrics>> per_method, per_method_upright, per_method_crouch;
    nlohmann::ordered_json takes_json = nlohmann::ordered_json::array();
    std::size_t total_frames = 0;
    for (std::size_t ci = 0; ci < chosen.size(); ++ci) {
        const auto& file = chosen[ci];
        auto clip = em::dataset::align_path_to_z(em::dataset::prepare_clip<double>(file, scale, model->fps));
        std::optional<em::sensor::Scene<double>> given;
        if (scenes_dir) {
            const auto sf = std::filesystem::path(*scenes_dir) / (file.stem().string() + ".json");
            if (std::filesystem::exists(sf)) given = em::io::read_scene_json<double>(sf);
        }
        auto tko = to;
        tko.seed = seed * 1000003 + ci;
        const auto takes = rt::make_eval_takes(clip, file.stem().string(), tko, given ? &*given : nullptr);
        for (const auto& take : takes) {
            const auto gt = rt::motion_from_clip(take.target);
            const auto& s = take.target.skeleton();
            const auto groups = rt::cmu31_joint_groups(s);
            rt::EvalContext ctx;
            ctx.fps = take.target.fps();
            ctx.expected_crouch = take.expected_crouch;
            ctx.ceiling = take.ceiling;
            nlohmann::ordered_json tj;
            tj["take"] = take.name;
            tj["variant"] = take.variant;
            tj["frames"] = take.target.frames();
            tj["scene_boxes"] = take.scene.size();
            nlohmann::ordered_json mj = nlohmann::ordered_json::object();
            for (const auto& m : methods) {
                const auto pred = m.model ? rt::run_model_on_take(*m.model, take, op) : rt::mean_lower_body_on_take(*model, take);
                auto metrics = rt::evaluate(s, groups, pred.view(), gt.view(), ctx, eo);
                if (m.counterfactual) {
                    const auto off = rt::run_model_on_take(*m.model, take, op, true);
                    metrics.counterfactual = rt::counterfactual(s, groups, pred.view(), off.view(), gt.view(), ctx.ceiling, eo.head);
                }
                mj[m.name] = rt::to_json(metrics);
                per_method[m.name].push_back(metrics);
                (take.variant == "crouch" ? per_method_crouch : per_method_upright)[m.name].push_back(metrics);
            }
            tj["methods"] = mj;
            takes_json.push_back(tj);
            total_frames += take.target.frames();
            std::cerr << "  " << take.name << ": " << take.target.frames() << " frames\n";
        }
    }
    auto table = [&](const std::map<std::string, std::vector<rt::EvalMetrics>>& src) {
        std::vector<rt::NamedMetrics> named;
        for (const auto& m : methods) {
            const auto it = src.find(m.name);
            if (it == src.end() || it->second.empty()) continue;
            named.push_back({m.name, rt::combine(std::span<const rt::EvalMetrics>(it->second))});
        }
        return named;
    };
    const auto all = table(per_method), upright = table(per_method_upright), crouch = table(per_method_crouch);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    std::filesystem::create_directories(out);
    nlohmann::ordered_json report;
    report["model"] = model_file;
    report["baselines"] = baselines;
    report["bvh"] = bvh_dir;
    report["split"] = clips_opt ? std::string("--clips") : split;
    report["seed"] = seed;
    report["dev_fraction"] = dev_fraction;
    nlohmann::ordered_json cl = nlohmann::ordered_json::array();
    for (const auto& c : chosen) cl.push_back(c.filename().string());
    report["clips"] = cl;
    report["frames"] = total_frames;
    report["standing_head_top_m"] = to.standing_head_top;
    report["all"] = rt::to_json(std::span<const rt::NamedMetrics>(all));
    report["upright_takes"] = rt::to_json(std::span<const rt::NamedMetrics>(upright));
    report["crouch_takes"] = rt::to_json(std::span<const rt::NamedMetrics>(crouch));
    report["takes"] = takes_json;
    report["seconds"] = seconds;
    std::ofstream(std::filesystem::path(out) / "report.json") << report.dump(1) << "\n";

    std::ostringstream md;
    md << "# envmotion eval\n\n"
       << "- model: `" << model_file << "` (" << model->network->kernel() << ")\n"
       << "- clips: " << chosen.size() << " from `" << bvh_dir << "` (" << (clips_opt ? std::string("--clips") : "split " + split)
       << ", seed " << seed << ", dev fraction " << dev_fraction << "): ";
    for (std::size_t i = 0; i < chosen.size(); ++i) md << (i ? ", " : "") << chosen[i].stem().string();
    md << "\n- takes: " << takes_json.size() << " (" << total_frames << " frames at " << model->fps << " fps); each clip upright in a generated scene"
       << (no_crouch ? "" : " and, when it walks >= 1.5 s, a crouched copy under a ceiling " + rt::detail::cell(to.ceiling_below_head) + " m below the standing head top") << "\n"
       << "- input: the virtual seated operator (spine upright, 4 mm jitter, dropouts, seed 1), no delay; path = the target's root trajectory\n"
       << "- predictions are retargeted onto each clip's own skeleton (errors measure pose, not body proportions)\n"
       << "- methods: the model; baselines: ";
    for (std::size_t i = 1; i < methods.size(); ++i) md << (i > 1 ? ", " : "") << methods[i].name;
    md << " (mean lower body = upper body from the ground truth, lower body, root rotation and height from the training mean)\n\n"
       << "## All takes\n\n" << rt::markdown_table(std::span<const rt::NamedMetrics>(all)) << "\n";
    md << "## Per take: MPJPE all (cm) and posture accuracy (%)\n\n| take | frames |";
    for (const auto& m : methods) md << " " << m.name << " |";
    md << " posture " << methods[0].name << " | posture ground truth |\n|---|---:|";
    for (std::size_t i = 0; i < methods.size() + 2; ++i) md << "---:|";
    md << "\n";
    for (const auto& t : takes_json) {
        md << "| " << t["take"].get<std::string>() << " | " << t["frames"].get<std::size_t>() << " |";
        for (const auto& m : methods) md << " " << rt::detail::cell(t["methods"][m.name]["mpjpe_cm"]["all"].get<double>()) << " |";
        const auto& p = t["methods"][methods[0].name]["posture"];
        auto pct = [](const nlohmann::ordered_json& v) { return v.is_number() ? rt::detail::cell(100.0 * v.get<double>(), 1.0, 1) : std::string("n/a"); };
        md << " " << pct(p["predicted"]["accuracy"]) << " | " << pct(p["ground_truth"]["accuracy"]) << " |\n";
    }
    md << "\n";
    if (!crouch.empty()) md << "## Crouch takes (ceiling over the walking middle)\n\n" << rt::markdown_table(std::span<const rt::NamedMetrics>(crouch)) << "\n";
    if (!upright.empty()) md << "## Upright takes\n\n" << rt::markdown_table(std::span<const rt::NamedMetrics>(upright)) << "\n";
    md << "Evaluated in " << rt::detail::cell(seconds) << " s.\n";
    std::ofstream(std::filesystem::path(out) / "report.md") << md.str();
    std::cout << md.str() << "\nwrote " << (std::filesystem::path(out) / "report.md").string() << " and "
              << (std::filesystem::path(out) / "report.json").string() << "\n";
    return 0;
}

const Register r_eval{{"eval", "evaluate a model and baselines on held-out clips (MPJRE, MPJPE, skating, posture, penetration, counterfactual)",
                       "usage: envmotion eval --model M.emw --bvh DIR --out REPORT_DIR [--baseline M2.emw ...] [--scale S]\n"
                       "                      [--split dev|train|all] [--seed N] [--dev-fraction F] [--clips A,B,...]\n"
                       "                      [--scenes DIR] [--no-crouch] [--no-nearest-neighbour]\n\n"
                       "For each clip of DIR in the split (`envmotion dataset build`'s split by file: sorted names, --seed,\n"
                       "--dev-fraction; default the dev clips of seed 1): the virtual seated operator's input (spine upright),\n"
                       "an upright take in a generated scene and a crouched copy under a ceiling over its walking middle\n"
                       "(or one take in DIR_SCENES/<clip>.json when --scenes has it). Every method drives the same input:\n"
                       "the model, each --baseline model (e.g. examples/models/nosensor.emw), nearest neighbour over the\n"
                       "training frames, and mean lower body. Metrics: MPJRE (geodesic, degrees), MPJPE (cm; all, upper,\n"
                       "lower, root), jitter, foot skating (foot below 5 cm moving > 2.5 cm per frame; ground truth alongside),\n"
                       "posture accuracy (head top below standing - 0.10 m = crouch, against the ceiling state), head\n"
                       "penetration under ceilings, and the counterfactual (sensor forced off vs on) for sensor models.\n"
                       "Writes REPORT_DIR/report.md and REPORT_DIR/report.json (per take and combined).",
                       {"no-crouch", "no-nearest-neighbour"}, eval_cmd}};

}  // namespace
