// `envmotion view`: the interactive 3D page (view.html, docs/viewer.md) for any BVH clip.
// SPDX-License-Identifier: MIT
#include "cli.hpp"
#include "viewer_page.hpp"

#include <envmotion/io/bvh.hpp>
#include <envmotion/io/scene_json.hpp>
#include <envmotion/skeleton/clip_ops.hpp>

#include <filesystem>
#include <iostream>

using namespace envmotion_cli;

namespace {

int view_cmd(Args& a) {
    const std::string input = a.positional(0, "MOTION.bvh");
    const auto scene_file = a.option("scene");
    const auto out_opt = a.option("out");
    const double scale = a.positive("scale", 1.0);
    a.finish();
    const auto three = viewer::load_three_bundle();  // before any work: a missing bundle fails fast
    auto clip = envmotion::io::read_bvh<double>(input);
    if (scale != 1.0) clip = envmotion::skeleton::scaled(clip, scale);
    const std::filesystem::path out = out_opt ? std::filesystem::path(*out_opt) : std::filesystem::path(input).parent_path() / "view.html";
    viewer::Page page;
    page.title = std::filesystem::path(input).filename().string() + (scene_file ? " in " + std::filesystem::path(*scene_file).filename().string() : std::string());
    page.fps = clip.fps();
    viewer::Run run;
    run.label = std::filesystem::path(input).filename().string();
    if (scene_file) run.scene = envmotion::io::read_scene_json<double>(*scene_file);
    run.figures.push_back(viewer::clip_figure(clip, "motion", false));
    viewer::fill_head_and_ceiling(run);
    page.runs.push_back(std::move(run));
    if (!out.parent_path().empty()) std::filesystem::create_directories(out.parent_path());
    viewer::write_view_html(out, page, three);
    std::cout << "wrote " << out.string() << ": " << clip.frames() << " frames x " << clip.joints() << " joints at "
              << clip.fps() << " fps (three.js " << three.version << ", " << std::filesystem::file_size(out) / 1024 << " KiB)\n";
    return 0;
}

const Register r_view{{"view", "write view.html: an interactive 3D page (three.js, offline) of a BVH clip over a scene",
                       "usage: envmotion view MOTION.bvh [--scene S.json] [--out FILE.html] [--scale S]\n\n"
                       "Writes one self-contained page (default: view.html next to MOTION.bvh) that opens from file://\n"
                       "with no network: the figure in 3D over the floor and the scene boxes, an orbit camera, play /\n"
                       "pause / step / scrub / speed and a head-height timeline with the ceiling underside (docs/viewer.md).\n"
                       "`envmotion drive|figure --html` write the same page with the sensor cells, the crouched frames\n"
                       "and the ground truth. three.js comes from tools/install_deps.sh (or $ENVMOTION_THREE_BUNDLE).\n\n"
                       "--scene S.json     envmotion scene JSON (named boxes, metres); default: empty\n"
                       "--out FILE.html    where to write the page\n"
                       "--scale S          BVH units -> metres (default 1: envmotion's own motion.bvh; 0.056444 for CMU clips)\n",
                       {}, view_cmd}};

}  // namespace
