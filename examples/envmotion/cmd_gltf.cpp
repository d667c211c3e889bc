// `envmotion gltf`: export a BVH clip as glTF 2.0 (.gltf with an embedded buffer, or .glb).
// SPDX-License-Identifier: MIT
#include "cli.hpp"

#include <envmotion/io/bvh.hpp>
#include <envmotion/io/gltf.hpp>
#include <envmotion/skeleton/clip_ops.hpp>

#include <filesystem>
#include <iostream>

using namespace envmotion_cli;
namespace em = envmotion;

namespace {

int gltf_export(Args& a) {
    const std::string in = a.positional(0, "FILE");
    const std::string out = a.required("out");
    em::io::GltfOptions opt;
    opt.scale = a.positive("scale", 1.0);
    opt.mesh = !a.flag("no-mesh");
    const bool resample = a.option("fps").has_value();
    const double fps = a.positive("fps", 30.0);
    const bool drop_first = a.flag("drop-first-frame");
    a.finish();
    auto clip = em::io::read_bvh<double>(in);
    if (drop_first) clip = em::skeleton::drop_first_frame(clip);
    if (resample) clip = em::skeleton::resample(clip, fps);
    opt.name = std::filesystem::path(in).stem().string();
    em::io::write_gltf(clip, out, opt);
    std::cerr << "wrote " << out << " (" << std::filesystem::file_size(out) << " bytes): " << clip.joints() << " joints, "
              << clip.frames() << " frames at " << clip.fps() << " fps (metres = units x " << opt.scale << ")"
              << (opt.mesh ? ", bone mesh" : ", no mesh") << "\n";
    return 0;
}

const Register r_gltf{{"gltf", "export a BVH clip as glTF 2.0 (skeleton, skin, bone mesh, animation)",
                       "usage: envmotion gltf FILE.bvh --out OUT.gltf|OUT.glb [--scale S] [--fps F] [--drop-first-frame] [--no-mesh]\n\n"
                       "Writes one node per joint (rest offsets), a skin with the rest pose's inverse bind matrices,\n"
                       "a small skinned octahedron per bone, and one animation (per joint a rotation channel, the\n"
                       "root and position-channel joints a translation channel; LINEAR, times in seconds).\n"
                       "OUT ending in .glb gives the binary container, anything else a .gltf with the buffer\n"
                       "embedded as a base64 data URI.\n\n"
                       "--scale S            metres = BVH units x S (0.056444 for the CMU files; default 1)\n"
                       "--fps F              resample (slerp) to F frames per second first\n"
                       "--drop-first-frame   drop frame 0 (the T-pose the CMU converter adds)\n"
                       "--no-mesh            joints, skin and animation only (viewers then draw nothing)",
                       {"drop-first-frame", "no-mesh"}, gltf_export}};

}  // namespace
