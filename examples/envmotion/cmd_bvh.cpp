// `envmotion bvh info|positions|convert`: inspect, export positions from, and resample BVH clips.
// SPDX-License-Identifier: MIT
#include "cli.hpp"

#include <envmotion/io/bvh.hpp>
#include <envmotion/io/csv.hpp>
#include <envmotion/skeleton/clip_ops.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <iostream>

using namespace envmotion_cli;
namespace em = envmotion;

namespace {

int bvh_info(Args& a) {
    const std::string file = a.positional(0, "FILE");
    a.finish();
    const auto clip = em::io::read_bvh<double>(file);
    nlohmann::ordered_json j;
    j["joints"] = clip.joints();
    j["frames"] = clip.frames();
    j["frame_time"] = clip.frame_time();
    j["duration"] = clip.duration();
    j["names"] = clip.skeleton().names();
    std::cout << j.dump() << "\n";
    return 0;
}

int bvh_positions(Args& a) {
    const std::string file = a.positional(0, "FILE");
    const double scale = a.positive("scale", 1.0);
    const std::string out = a.required("out");
    a.finish();
    const auto clip = em::io::read_bvh<double>(file);
    em::io::write_csv_table(em::io::positions_table(clip, scale), out);
    std::cerr << "wrote " << out << ": " << clip.frames() << " frames x " << clip.joints() << " joints (metres = units x " << scale << ")\n";
    return 0;
}

int bvh_convert(Args& a) {
    const std::string in = a.positional(0, "IN");
    const std::string out = a.positional(1, "OUT");
    const double fps = a.positive("fps", 30.0);
    const bool drop_first = a.flag("drop-first-frame");
    const bool drop_zero = a.flag("drop-zero-frames");
    const double scale = a.positive("scale", 1.0);
    if (!a.option("fps")) throw usage_error("missing required option --fps");
    a.finish();
    auto clip = em::io::read_bvh<double>(in);
    const std::size_t before = clip.frames();
    if (drop_first) clip = em::skeleton::drop_first_frame(clip);
    std::size_t zeros = 0;
    if (drop_zero) clip = em::skeleton::drop_zero_frames(clip, &zeros);
    if (scale != 1.0) clip = em::skeleton::scaled(clip, scale);
    clip = em::skeleton::resample(clip, fps);
    em::io::write_bvh(clip, out);
    std::cerr << "wrote " << out << ": " << before << " frames at " << 1.0 / clip.frame_time() << " fps -> " << clip.frames()
              << " frames" << (drop_first ? ", first frame dropped" : "")
              << (drop_zero ? ", " + std::to_string(zeros) + " all-zero frames dropped" : std::string()) << "\n";
    return 0;
}

const Register r_bvh_info{{"bvh info", "print a BVH file's joints, frames and timing as JSON",
                       "usage: envmotion bvh info FILE\n\n"
                       "Prints {\"joints\": N, \"frames\": N, \"frame_time\": s, \"duration\": s, \"names\": [...]}\n"
                       "(duration = frames x frame_time, joint names in skeleton order).",
                       {}, bvh_info}};
const Register r_pos{{"bvh positions", "write world joint positions of every frame to CSV",
                      "usage: envmotion bvh positions FILE --out OUT.csv [--scale S]\n\n"
                      "Writes frame,time,<Joint>_x,<Joint>_y,<Joint>_z,... for every joint in skeleton order;\n"
                      "positions in metres = BVH units x S (S = 0.056444 for the CMU files; default 1).",
                      {}, bvh_positions}};
const Register r_conv{{"bvh convert", "resample (slerp) and rewrite a BVH clip",
                       "usage: envmotion bvh convert IN OUT --fps F [--drop-first-frame] [--drop-zero-frames] [--scale S]\n\n"
                       "--fps F              output frame rate (e.g. 30 for 120 fps CMU clips)\n"
                       "--drop-first-frame   drop frame 0 (the T-pose the CMU converter adds)\n"
                       "--drop-zero-frames   drop frames whose channels are all zero (capture artefacts)\n"
                       "--scale S            multiply offsets and translations by S (e.g. 0.056444: CMU units -> metres)",
                       {"drop-first-frame", "drop-zero-frames"}, bvh_convert}};

}  // namespace
