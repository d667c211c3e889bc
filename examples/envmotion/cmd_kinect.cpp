// `envmotion kinect info|convert`: inspect Kinect v2 recordings and turn them into the model's 51 input values.
// SPDX-License-Identifier: MIT
#include "cli.hpp"

#include <envmotion/input/camera_to_avatar.hpp>
#include <envmotion/input/kinect_adapter.hpp>
#include <envmotion/io/csv.hpp>
#include <envmotion/io/kinect_csv.hpp>
#include <envmotion/io/ntu_skeleton.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <string>

using namespace envmotion_cli;
namespace em = envmotion;

namespace {

// .skeleton -> NTU RGB+D text; anything else -> KinectReader CSV. --format overrides.
std::string resolve_format(const std::string& file, const std::string& format) {
    if (format == "auto") return std::filesystem::path(file).extension() == ".skeleton" ? "ntu" : "csv";
    if (format == "ntu" || format == "csv") return format;
    throw usage_error("--format: expected auto, csv or ntu, found '" + format + "'");
}

em::io::KinectRecording<double> read_recording(const std::string& file, const std::string& format) {
    return resolve_format(file, format) == "ntu" ? em::io::read_ntu_skeleton<double>(file)
                                                 : em::io::read_kinect_csv<double>(file);
}

int kinect_info(Args& a) {
    const std::string file = a.positional(0, "FILE");
    const std::string format = a.option("format").value_or("auto");
    a.finish();
    const auto rec = read_recording(file, format);
    const auto t = em::io::kinect_timing(rec.timestamps);
    nlohmann::ordered_json j;
    j["file"] = file;
    j["format"] = resolve_format(file, format) == "ntu" ? "ntu_skeleton" : "kinect_csv";
    j["frames"] = rec.frames();
    j["duration"] = rec.duration() + t.median_step;
    j["span"] = rec.duration();
    j["fps"] = t.fps;
    j["median_step"] = t.median_step;
    j["max_step"] = t.max_step;
    j["dropped_frames"] = t.dropped_frames;
    j["timestamps_synthesized"] = rec.timestamps_synthesized;
    j["has_orientations"] = rec.has_orientations;
    j["empty_frames"] = rec.empty_frames;
    nlohmann::ordered_json tracked, inferred;
    for (std::size_t k = 0; k < 25; ++k) {
        std::size_t nt = 0, ni = 0;
        for (const auto& b : rec.bodies) {
            nt += b.states[k] == em::skeleton::TrackingState::tracked ? 1 : 0;
            ni += b.states[k] == em::skeleton::TrackingState::inferred ? 1 : 0;
        }
        const std::string name(em::skeleton::joint_sets::kinect_v2.names[k]);
        tracked[name] = static_cast<double>(nt) / static_cast<double>(rec.frames());
        inferred[name] = static_cast<double>(ni) / static_cast<double>(rec.frames());
    }
    j["tracked_share"] = tracked;
    j["inferred_share"] = inferred;
    std::cout << j.dump() << "\n";
    return 0;
}

int kinect_convert(Args& a) {
    const std::string file = a.positional(0, "FILE");
    const std::string out = a.required("out");
    const std::string format = a.option("format").value_or("auto");
    const std::string enc_name = a.option("encoding").value_or("expmap");
    const double pitch_deg = a.number("sensor-pitch", 0.0);
    const std::string min_state = a.option("min-state").value_or("inferred");
    const bool no_orient = a.flag("no-orientations");
    a.finish();
    const auto enc = em::math::parse_rotation_encoding(enc_name);
    if (!enc) throw usage_error("--encoding: expected expmap, euler or rot6d, found '" + enc_name + "'");
    if (!std::isfinite(pitch_deg) || std::abs(pitch_deg) > 90.0)
        throw usage_error("--sensor-pitch: expected degrees in [-90, 90], found " + std::to_string(pitch_deg));
    em::input::KinectAdapterConfig<double> cfg;
    if (min_state == "tracked") cfg.min_state = em::skeleton::TrackingState::tracked;
    else if (min_state != "inferred") throw usage_error("--min-state: expected inferred or tracked, found '" + min_state + "'");
    cfg.use_orientations = !no_orient;
    const auto rec = read_recording(file, format);

    em::input::KinectAdapter<double> adapter(em::skeleton::kinect_upper::BoneLengths<double>::defaults(), cfg);
    const auto cam = em::input::CameraToAvatar<double>::from_sensor_pose(em::math::deg_to_rad(pitch_deg),
                                                                         em::math::Vec3<double>::Zero());
    const std::size_t per = em::math::values_per_joint(*enc);
    const auto& names = em::skeleton::joint_sets::kinect_v2_upper.names;
    em::io::CsvTable t;
    t.columns = {"frame", "time"};
    for (std::size_t j = 0; j < 17; ++j)
        for (std::size_t k = 0; k < per; ++k) t.columns.push_back(std::string(names[j]) + "_r" + std::to_string(k));
    for (std::size_t j = 0; j < 17; ++j) t.columns.push_back(std::string(names[j]) + "_conf");
    em::skeleton::KinectBody<double> scratch;
    em::input::UpperBodyPose<double> pose;
    std::vector<double> values(em::input::upper_body_value_count(*enc));
    for (std::size_t f = 0; f < rec.frames(); ++f) {
        adapter.solve_camera(cam, rec.bodies[f], scratch, pose);
        em::input::encode_upper_body<double>(pose.rotations, values, *enc);
        std::vector<double> row{static_cast<double>(f), static_cast<double>(rec.timestamps[f] - rec.timestamps[0]) * 1e-7};
        row.insert(row.end(), values.begin(), values.end());
        row.insert(row.end(), pose.confidence.begin(), pose.confidence.end());
        t.rows.push_back(std::move(row));
    }
    em::io::write_csv_table(t, out);
    std::cerr << "wrote " << out << ": " << rec.frames() << " frames x " << values.size() << " values ("
              << em::math::to_string(*enc) << ", 17 joints) + 17 confidences\n";
    return 0;
}

const Register r_kinect_info{{"kinect info", "print a Kinect v2 recording's frames, timing and tracking as JSON",
                       "usage: envmotion kinect info FILE [--format auto|csv|ntu]\n\n"
                       "FILE is a KinectReader CSV (timestamp + 25 x (x, y, z, state) per line) or, with the\n"
                       "extension .skeleton or --format ntu, an NTU RGB+D skeleton file (first body id followed).\n"
                       "Prints {\"file\", \"format\", \"frames\", \"duration\" (s, last - first timestamp + one median\n"
                       "step), \"span\" (s, last - first), \"fps\" (1 / median step), \"median_step\", \"max_step\",\n"
                       "\"dropped_frames\" (steps > 1.5 x median count round(step / median) - 1),\n"
                       "\"timestamps_synthesized\" (NTU: 30 fps), \"has_orientations\", \"empty_frames\",\n"
                       "\"tracked_share\": {joint: share of frames with state 2}, \"inferred_share\": {... state 1}}.",
                       {}, kinect_info}};
const Register r_convert{{"kinect convert", "write the model's 17-joint input values (+ confidences) per frame to CSV",
                          "usage: envmotion kinect convert FILE --out OUT.csv [--format auto|csv|ntu]\n"
                          "                                [--encoding expmap|euler|rot6d] [--sensor-pitch DEG]\n"
                          "                                [--min-state inferred|tracked] [--no-orientations]\n\n"
                          "Solves every frame with the Kinect adapter (docs/kinect.md) and writes\n"
                          "frame,time,<Joint>_r0,<Joint>_r1,<Joint>_r2,...,<Joint>_conf,... with the 17 joints in\n"
                          "joint_sets::kinect_v2_upper order (51 values for expmap/euler, 102 for rot6d), time in\n"
                          "seconds from the first frame.\n"
                          "--encoding E       rotation encoding (default expmap: axis * angle, radians)\n"
                          "--sensor-pitch DEG the sensor's downward tilt in degrees (default 0: level)\n"
                          "--min-state S      joints below S count as missing (default inferred)\n"
                          "--no-orientations  ignore joint orientations (NTU files) and use positions only",
                          {"no-orientations"}, kinect_convert}};

}  // namespace
