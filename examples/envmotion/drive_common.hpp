// Shared by `envmotion drive`, `envmotion figure` and `envmotion eval`: loading inputs, scenes
// and paths from command-line options, and writing a driven sequence's files.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_CLI_DRIVE_COMMON_HPP
#define ENVMOTION_CLI_DRIVE_COMMON_HPP

#include "cli.hpp"

#include <envmotion/io/bvh.hpp>
#include <envmotion/io/csv.hpp>
#include <envmotion/io/gltf.hpp>
#include <envmotion/io/scene_json.hpp>
#include <envmotion/runtime/drive.hpp>
#include <envmotion/runtime/filmstrip.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>

namespace envmotion_cli {

namespace em = envmotion;

/// Options every driving command shares (registered on `a`; call before a.finish()).
struct DriveInputOptions {
    em::runtime::BvhInputOptions bvh;
    em::math::RotationEncoding csv_encoding = em::math::RotationEncoding::expmap;
    double kinect_pitch_rad = 0.0;
    std::optional<std::string> path_spec;
    em::runtime::DriverOptions driver;
    std::size_t max_frames = static_cast<std::size_t>(-1);
    std::size_t every = 10;
    bool gltf = false;
    bool html = false;  ///< --html: also write DIR/view.html (viewer_page.hpp)

    static DriveInputOptions from(Args& a) {
        DriveInputOptions o;
        o.gltf = a.flag("gltf");
        o.html = a.flag("html");
        o.bvh.scale = a.positive("scale", 0.056444);
        o.path_spec = a.option("path");
        const std::string spine = a.option("seated-spine").value_or("upright");
        if (spine == "follow") o.bvh.op.spine = em::dataset::SeatedSpine::follow;
        else if (spine != "upright") throw usage_error("--seated-spine: expected upright or follow, found '" + spine + "'");
        o.bvh.op.seed = static_cast<std::uint64_t>(a.number("seed", 1.0));
        const std::string enc = a.option("csv-encoding").value_or("expmap");
        const auto e = em::math::parse_rotation_encoding(enc);
        if (!e) throw usage_error("--csv-encoding: expected expmap, euler or rot6d, found '" + enc + "'");
        o.csv_encoding = *e;
        const double pitch = a.number("kinect-pitch", 0.0);
        if (!std::isfinite(pitch) || std::abs(pitch) > 90.0) throw usage_error("--kinect-pitch: expected degrees in [-90, 90]");
        o.kinect_pitch_rad = em::math::deg_to_rad(pitch);
        const std::string ground = a.option("ground").value_or("clamp");
        if (ground == "none") o.driver.ground = em::runtime::GroundContact::none;
        else if (ground != "clamp") throw usage_error("--ground: expected clamp or none, found '" + ground + "'");
        // Post-network stages (docs/runtime.md), each on by default.
        const std::pair<const char*, bool*> stages[] = {
            {"smoothing", &o.driver.smoothing.enabled}, {"foot-lock", &o.driver.foot_lock.enabled}, {"clearance", &o.driver.clearance.enabled}};
        for (const auto& [name, flag] : stages) {
            const std::string v = a.option(name).value_or("on");
            if (v != "on" && v != "off") throw usage_error("--" + std::string(name) + ": expected on or off, found '" + v + "'");
            *flag = v == "on";
        }
        if (auto f = a.option("frames")) {
            const double n = Args::to_number(*f, "--frames");
            if (!(n >= 1.0)) throw usage_error("--frames: expected a positive count, found " + *f);
            o.max_frames = static_cast<std::size_t>(n);
        }
        const double threads = a.positive("network-threads", 1.0);
        if (threads != std::floor(threads) || threads > 64.0)
            throw usage_error("--network-threads: expected a whole number of threads in 1..64, found " + std::to_string(threads));
        o.driver.network_threads = static_cast<std::size_t>(threads);
        const double k = a.positive("every", 10.0);
        o.every = static_cast<std::size_t>(k);
        return o;
    }
};

inline const char* drive_input_help() {
    return "--input FILE       a BVH clip (imitated by the virtual seated operator, spine upright), a recorded\n"
           "                   upper-body CSV (README \"Recorded input\": what `envmotion kinect convert` writes),\n"
           "                   a Kinect v2 KinectReader CSV or an NTU RGB+D .skeleton file\n"
           "--path SPEC        straight:SPEED[:HEADING_DEG] or polyline:SPEED:X,Z;X,Z;... (metres, m/s); default:\n"
           "                   the BVH clip's own root trajectory, straight:1.0 for other inputs\n"
           "--scale S          BVH units -> metres (default 0.056444, CMU)\n"
           "--seated-spine S   upright (default: a seated user cannot crouch) or follow (the operator copies the spine)\n"
           "--seed N           the virtual operator's noise seed (default 1)\n"
           "--csv-encoding E   rotations of a recorded upper-body CSV: expmap (default), euler or rot6d\n"
           "--kinect-pitch DEG the Kinect's downward tilt for Kinect recordings (default 0)\n"
           "--ground G         clamp (default: lowest foot joint kept 0-10 cm above the floor) or none\n"
           "--smoothing S      on (default: One-Euro smoothing of the network output, 0 frames latency) or off\n"
           "--foot-lock S      on (default: planted feet locked where they landed, two-bone IK) or off\n"
           "--clearance S      on (default: ceiling safety net lowers pelvis / flexes spine just enough) or off\n"
           "--frames N         drive at most N frames\n"
           "--network-threads N the network step on N threads (default 1; 2 pays off for the paper-size LSTM 1000,\n"
           "                   same results bit for bit; docs/inference.md)\n"
           "--every K          filmstrip: a figure every K frames (default 10)\n"
           "--gltf             also write DIR/motion.gltf (glTF 2.0: skinned bone mesh + animation, docs/gltf.md)\n"
           "--html             also write DIR/view.html: interactive 3D page, offline (three.js inlined, docs/viewer.md)\n";
}

inline em::runtime::RecordedPoseSource load_input(const std::string& file, const DriveInputOptions& o, double model_fps) {
    auto bvh = o.bvh;
    bvh.fps = model_fps;
    return em::runtime::load_pose_source(file, bvh, o.csv_encoding, o.kinect_pitch_rad);
}

inline em::runtime::RootPath choose_path(const DriveInputOptions& o, const em::runtime::PoseSource& src) {
    if (o.path_spec) {
        try {
            return em::runtime::parse_path_spec(*o.path_spec);
        } catch (const em::invalid_argument& e) {
            throw usage_error(e.what());
        }
    }
    if (const auto* p = src.root_path()) return *p;
    return em::runtime::RootPath::straight(1.0);
}

inline em::sensor::Scene<double> load_scene(const std::optional<std::string>& file) {
    if (!file) return em::sensor::Scene<double>{};
    return em::io::read_scene_json<double>(*file);
}

/// The scene in float (the driven motion's scalar) for drawing.
inline em::sensor::Scene<float> scene_float(const em::sensor::Scene<double>& s) {
    em::sensor::Scene<float> out;
    for (std::size_t i = 0; i < s.size(); ++i)
        out.add(s.name(i), em::math::Aabb<float>::from_min_max(s.box(i).min.cast<float>(), s.box(i).max.cast<float>()));
    if (s.floor_height()) out.set_floor_height(static_cast<float>(*s.floor_height()));
    return out;
}

/// motion.csv: frame, time, then per joint <J>_qw,_qx,_qy,_qz (local rotation; the root's in world
/// space), then per joint <J>_x,_y,_z (world position, metres).
inline em::io::CsvTable motion_table(const em::runtime::DriveResult& r) {
    em::io::CsvTable t;
    const auto& s = r.motion.skeleton();
    t.columns = {"frame", "time"};
    for (std::size_t j = 0; j < s.size(); ++j)
        for (const char* c : {"_qw", "_qx", "_qy", "_qz"}) t.columns.push_back(s.name(j) + c);
    for (std::size_t j = 0; j < s.size(); ++j)
        for (const char* c : {"_x", "_y", "_z"}) t.columns.push_back(s.name(j) + c);
    for (std::size_t f = 0; f < r.frame_count(); ++f) {
        std::vector<double> row{static_cast<double>(f), r.frames[f].time};
        for (const auto& q : r.motion.rotations(f))
            for (double v : {q.w(), q.x(), q.y(), q.z()}) row.push_back(v);
        for (const auto& p : r.frame_positions(f))
            for (double v : {p.x(), p.y(), p.z()}) row.push_back(v);
        t.rows.push_back(std::move(row));
    }
    return t;
}

/// Writes DIR/motion.bvh, motion.csv, filmstrip.svg, summary.json (and motion.gltf); returns the summary.
inline nlohmann::ordered_json write_drive_outputs(const std::filesystem::path& dir, const em::runtime::DriveResult& r,
                                                  const em::runtime::DriverModel& m, const em::sensor::Scene<double>& scene,
                                                  const std::string& title, std::size_t every, bool gltf = false) {
    std::filesystem::create_directories(dir);
    em::io::write_bvh(r.motion, dir / "motion.bvh");
    if (gltf) em::io::write_gltf(r.motion, dir / "motion.gltf");
    em::io::write_csv_table(motion_table(r), dir / "motion.csv");
    em::runtime::FilmstripOptions fo;
    fo.every_k = every;
    fo.title = title;
    const auto drawn = scene_float(scene);
    std::ofstream(dir / "filmstrip.svg") << em::runtime::filmstrip_svg(r.motion.skeleton(), std::span<const em::math::Vec3<float>>(r.positions),
                                                                       r.frame_count(), drawn, fo);
    auto summary = em::runtime::drive_summary(r, m);
    std::ofstream(dir / "summary.json") << summary.dump(1) << "\n";
    return summary;
}

}  // namespace envmotion_cli

#endif
