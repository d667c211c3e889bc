// `envmotion drive` and `envmotion figure`: drive an avatar from recorded upper-body input
// through a scene and write its motion, a filmstrip and a summary.
// SPDX-License-Identifier: MIT
#include "drive_common.hpp"
#include "viewer_page.hpp"

#include <envmotion/runtime/filmstrip.hpp>

#include <cstdio>
#include <fstream>
#include <iostream>

using namespace envmotion_cli;

namespace {

std::string fmt(double v, int digits = 2) {
    char b[64];
    std::snprintf(b, sizeof b, "%.*f", digits, v);
    return b;
}

void print_summary(const std::string& label, const nlohmann::ordered_json& s, const std::filesystem::path& dir) {
    std::cout << label << ": " << s["frames"].get<std::size_t>() << " frames, " << s["crouch_frames"].get<std::size_t>()
              << " crouched, sensor on in " << s["sensor_on_frames"].get<std::size_t>() << ", step median "
              << fmt(s["step_us"]["median"].get<double>(), 1) << " us (" << s["kernel"].get<std::string>() << ")\n"
              << "  " << (dir / "motion.bvh").string() << "\n  " << (dir / "motion.csv").string() << "\n  "
              << (dir / "filmstrip.svg").string() << "\n  " << (dir / "summary.json").string() << "\n";
    if (std::filesystem::exists(dir / "motion.gltf")) std::cout << "  " << (dir / "motion.gltf").string() << "\n";
}

int drive_cmd(Args& a) {
    const std::string model_file = a.required("model");
    const std::string input = a.required("input");
    const auto scene_file = a.option("scene");
    const std::string out = a.required("out");
    const bool sensor_off = a.flag("sensor-off");
    const auto network_csv = a.option("network-csv");
    auto o = DriveInputOptions::from(a);
    a.finish();
    const auto three = o.html ? std::optional<viewer::ThreeBundle>(viewer::load_three_bundle()) : std::nullopt;
    const auto model = em::runtime::DriverModel::load(model_file);
    auto src = load_input(input, o, model->fps);
    const auto path = choose_path(o, src);
    const auto scene = load_scene(scene_file);
    em::runtime::AvatarDriver driver(model, o.driver);
    driver.set_scene(std::make_shared<const em::runtime::SceneIndex>(scene));
    if (sensor_off) driver.force_sensor(0.0f);
    em::runtime::DriveOptions dopt;
    dopt.max_frames = o.max_frames;
    // --network-csv: per frame the network's normalised inputs and de-normalised outputs (%.9g:
    // float round trip), for checks against another implementation (tests/python).
    std::ofstream net;
    if (network_csv) {
        net.open(*network_csv);
        if (!net) throw em::io_error(*network_csv + ": cannot open for writing");
        net << "frame";
        for (std::size_t k = 0; k < model->input_size(); ++k) net << ",in_" << k;
        for (std::size_t k = 0; k < model->output_size(); ++k) net << ",out_" << k;
        net << "\n";
        dopt.after_step = [&net](std::size_t f, const em::runtime::AvatarDriver& d) {
            char b[32];
            net << f;
            for (float v : d.network_input()) net << (std::snprintf(b, sizeof b, ",%.9g", static_cast<double>(v)), b);
            for (float v : d.output()) net << (std::snprintf(b, sizeof b, ",%.9g", static_cast<double>(v)), b);
            net << "\n";
        };
    }
    const auto r = em::runtime::drive(driver, src, path, dopt);
    if (network_csv && !net.flush()) throw em::io_error(*network_csv + ": write failed");
    const std::string title = std::filesystem::path(input).filename().string() + " through " +
                              (scene_file ? std::filesystem::path(*scene_file).filename().string() : std::string("an empty scene")) +
                              (sensor_off ? " (sensor forced off)" : "");
    const auto s = write_drive_outputs(out, r, *model, scene, title, o.every, o.gltf);
    print_summary("drove " + std::filesystem::path(input).filename().string() + " with " + std::filesystem::path(model_file).filename().string(), s, out);
    if (three) viewer::write_drive_view(out, title, model->fps, {viewer::drive_run("drive", r, *model, scene, viewer::truth_clip(src, o.path_spec.has_value()))}, *three);
    return 0;
}

int figure_cmd(Args& a) {
    const std::string model_file = a.required("model");
    const std::string input = a.required("input");
    const std::string open_file = a.required("open");
    const std::string obstacle_file = a.required("obstacle");
    const std::string out = a.required("out");
    auto o = DriveInputOptions::from(a);
    a.finish();
    const auto three = o.html ? std::optional<viewer::ThreeBundle>(viewer::load_three_bundle()) : std::nullopt;
    const auto model = em::runtime::DriverModel::load(model_file);
    const auto src0 = load_input(input, o, model->fps);
    std::vector<viewer::Run> view_runs;
    const auto path = choose_path(o, src0);
    std::vector<em::runtime::DriveResult> runs;
    std::vector<em::sensor::Scene<double>> scenes;
    std::vector<std::string> titles;
    for (const auto& [name, file] : {std::pair<std::string, std::string>{"open", open_file}, {"obstacle", obstacle_file}}) {
        auto src = src0;
        scenes.push_back(load_scene(file));
        em::runtime::AvatarDriver driver(model, o.driver);
        driver.set_scene(std::make_shared<const em::runtime::SceneIndex>(scenes.back()));
        em::runtime::DriveOptions dopt;
        dopt.max_frames = o.max_frames;
        runs.push_back(em::runtime::drive(driver, src, path, dopt));
        titles.push_back(name + " scene (" + std::filesystem::path(file).filename().string() + ")");
        const auto dir = std::filesystem::path(out) / name;
        const auto s = write_drive_outputs(dir, runs.back(), *model, scenes.back(), titles.back(), o.every, o.gltf);
        print_summary(name, s, dir);
        if (three) view_runs.push_back(viewer::drive_run(titles.back(), runs.back(), *model, scenes.back(), viewer::truth_clip(src0, o.path_spec.has_value())));
    }
    std::vector<em::sensor::Scene<float>> drawn;
    for (const auto& s : scenes) drawn.push_back(scene_float(s));
    std::vector<em::runtime::FilmstripPanel<float>> panels;
    for (std::size_t i = 0; i < runs.size(); ++i)
        panels.push_back({runs[i].motion.skeleton(), std::span<const em::math::Vec3<float>>(runs[i].positions), runs[i].frame_count(), drawn[i], titles[i]});
    em::runtime::FilmstripOptions fo;
    fo.every_k = o.every;
    fo.title = "The same seated upper-body input (" + std::filesystem::path(input).filename().string() + "), model " +
               std::filesystem::path(model_file).filename().string();
    const auto fig = std::filesystem::path(out) / "figure.svg";
    std::ofstream(fig) << em::runtime::filmstrip_stack_svg(std::span<const em::runtime::FilmstripPanel<float>>(panels), fo);
    std::cout << "figure (both filmstrips, one above the other): " << fig.string() << "\n";
    if (three) viewer::write_drive_view(out, fo.title, model->fps, std::move(view_runs), *three);
    return 0;
}

const Register r_drive{{"drive", "drive the avatar from recorded upper-body input through a scene; write motion, filmstrip, summary",
                        std::string("usage: envmotion drive --model M.emw --input FILE --out DIR [--scene S.json] [--path SPEC]\n"
                                    "                       [--scale S] [--sensor-off] [options]\n\n"
                                    "Per frame: upper-body input -> sensor around the avatar (at its path position and heading) ->\n"
                                    "network -> decoded rotations -> forward kinematics with the root height from the network and\n"
                                    "ground contact. Writes DIR/motion.bvh (full body, metres, the model's joint names), DIR/motion.csv\n"
                                    "(frame, time, per joint qw qx qy qz (local; root in world) then x y z (world, metres)),\n"
                                    "DIR/filmstrip.svg (side view: a stick figure every K frames over the scene boxes) and\n"
                                    "DIR/summary.json (frames, fps, per-frame head height, posture, sensor state, step time, flags and\n"
                                    "foot lock weights).\n\n"
                                    "--model M.emw      a model written by `envmotion train` (e.g. examples/models/default.emw)\n"
                                    "--scene S.json     the scene (envmotion scene JSON: named boxes, metres); default: empty\n"
                                    "--out DIR          output folder (created)\n"
                                    "--sensor-off       feed the network an all-zero sensor (counterfactual)\n"
                                    "--network-csv F    also write F: per frame the network's normalised inputs and de-normalised outputs\n") +
                            drive_input_help(),
                        {"sensor-off", "gltf", "html"}, drive_cmd}};

const Register r_figure{{"figure", "the paper's figure: the same input through an open scene and under an overhead obstacle",
                         std::string("usage: envmotion figure --model M.emw --input FILE --open OPEN.json --obstacle LOW.json --out DIR [options]\n\n"
                                     "Drives the same upper-body input twice, through OPEN.json and through LOW.json (a scene with\n"
                                     "an overhead obstacle), writes each run like `envmotion drive` into DIR/open and DIR/obstacle,\n"
                                     "and both filmstrips one above the other into DIR/figure.svg (like the paper's Figs. 2-3).\n"
                                     "Example: envmotion figure --model examples/models/default.emw --input ../shared/data/mocap/cmu/05_01.bvh\n"
                                     "         --open examples/scenes/open.json --obstacle examples/scenes/corridor.json --out out/figure\n\n") +
                             drive_input_help(),
                         {"gltf", "html"}, figure_cmd}};

}  // namespace
