// `envmotion dataset crouch`: writes a procedurally crouched version of a real walk as BVH.
// SPDX-License-Identifier: MIT
#include "cli.hpp"

#include <envmotion/dataset/crouch.hpp>
#include <envmotion/io/bvh.hpp>
#include <envmotion/io/detail/text.hpp>
#include <envmotion/skeleton/clip_ops.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>
#include <string>

using namespace envmotion_cli;
namespace em = envmotion;

namespace {

const char* const crouch_usage =
    "usage: envmotion dataset crouch --bvh IN --scale S --depth METRES --out OUT.bvh\n"
    "                                [--ceiling H] [--margin M] [--blend SECONDS] [--lead METRES] [--range A:B]...\n"
    "                                [--report report.json] [--metres] [--keep-tpose]\n\n"
    "Makes a crouched version of a real clip: the pelvis is lowered by METRES (with smooth ramps),\n"
    "the legs are re-solved by two-bone IK so the feet keep their world paths and orientations, and\n"
    "with --ceiling the spine and neck flex forward so the top of the head stays below H - M.\n"
    "Frame 0 (the CMU converter's T-pose) and all-zero frames are dropped first.\n\n"
    "--bvh IN             input BVH clip (e.g. a CMU walk)\n"
    "--scale S            metres per BVH unit (0.056444 for the CMU files)\n"
    "--depth METRES       how far the pelvis is lowered at full crouch (>= 0)\n"
    "--out OUT.bvh        output clip, in the input's units (see --metres), same skeleton\n"
    "--ceiling H          world height in metres (+Y) the head top must clear in full-crouch frames\n"
    "--margin M           clearance below the ceiling, metres (default 0.05)\n"
    "--blend SECONDS      ramp in and out around each range (default 0.5; 0 = a step)\n"
    "--lead METRES        also hold full depth over this much root path before and after each\n"
    "                     range (default 0: exactly the ranges; the dataset builder uses 0.5)\n"
    "--range A:B          full crouch from A to B seconds (time 0 = first frame after the drops);\n"
    "                     repeatable; without it the whole clip is crouched, no ramps\n"
    "--report FILE.json   write the measured report (foot errors, knee flips, clamped frames, clearance)\n"
    "--metres             write the output in metres instead of the input's units\n"
    "--keep-tpose         put the input's frame 0 (unchanged) back in front, so the file is laid out\n"
    "                     like the CMU originals";

double finite_number(Args& a, const std::string& name, double fallback) {
    const double v = a.number(name, fallback);
    if (!std::isfinite(v)) throw usage_error("--" + name + ": expected a finite number");
    return v;
}

em::dataset::CrouchSegment parse_range(const std::string& text, double frame_time, std::size_t frames) {
    const auto colon = text.find(':');
    if (colon == std::string::npos)
        throw usage_error("--range: expected A:B in seconds (e.g. 0.5:2.0), found '" + text + "'");
    const double a = Args::to_number(text.substr(0, colon), "--range start");
    const double b = Args::to_number(text.substr(colon + 1), "--range end");
    const double duration = static_cast<double>(frames) * frame_time;
    if (!(a >= 0.0) || !(b > a))
        throw usage_error("--range " + text + ": expected 0 <= A < B (seconds)");
    if (a >= duration)
        throw usage_error("--range " + text + ": starts after the clip ends (" + std::to_string(duration) + " s after the drops)");
    em::dataset::CrouchSegment s;
    s.first = static_cast<std::size_t>(std::llround(a / frame_time));
    s.end = std::min(frames, static_cast<std::size_t>(std::llround(b / frame_time)));
    if (s.end <= s.first) s.end = std::min(frames, s.first + 1);
    return s;
}

nlohmann::ordered_json report_json(const em::dataset::CrouchReport<double>& r, const std::string& in,
                                   const std::string& out, double scale) {
    auto finite_or_null = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
    nlohmann::ordered_json j;
    j["input"] = in;
    j["output"] = out;
    j["scale"] = scale;
    j["frames"] = r.frames;
    j["modified_frames"] = r.modified_frames;
    j["full_frames"] = r.full_frames;
    j["depth_m"] = r.depth;
    j["max_foot_position_error_m"] = r.max_foot_position_error;
    j["max_foot_orientation_error_rad"] = r.max_foot_orientation_error;
    j["max_toe_orientation_error_rad"] = r.max_toe_orientation_error;
    j["max_pelvis_drop_error_m"] = r.max_pelvis_drop_error;
    j["knee_flips"] = r.knee_flips;
    j["min_knee_flexion_deg"] = em::math::rad_to_deg(r.min_knee_flexion);
    j["max_knee_flexion_deg"] = em::math::rad_to_deg(r.max_knee_flexion);
    j["clamped_legs"] = r.clamped_legs;
    j["clamped_frames"] = r.clamped_frames;
    j["ceiling_m"] = r.ceiling_requested ? nlohmann::json(r.ceiling) : nlohmann::json(nullptr);
    j["min_head_clearance_m"] = finite_or_null(r.min_head_clearance);
    j["ceiling_unmet_frames"] = r.ceiling_unmet_frames;
    j["max_spine_flexion_deg"] = em::math::rad_to_deg(r.max_spine_flexion);
    return j;
}

int dataset_crouch(Args& a) {
    const std::string in = a.required("bvh");
    const std::string out = a.required("out");
    if (!a.option("scale")) throw usage_error("missing required option --scale");
    const double scale = finite_number(a, "scale", 1.0);
    if (!(scale > 0.0)) throw usage_error("--scale: expected a positive number, found " + std::to_string(scale));
    if (!a.option("depth")) throw usage_error("missing required option --depth");
    const double depth = finite_number(a, "depth", 0.0);
    if (!(depth >= 0.0)) throw usage_error("--depth: expected metres >= 0, found " + std::to_string(depth));
    const auto ceiling = a.option("ceiling");
    const double margin = finite_number(a, "margin", 0.05);
    if (!(margin >= 0.0)) throw usage_error("--margin: expected metres >= 0, found " + std::to_string(margin));
    const double blend = finite_number(a, "blend", 0.5);
    if (!(blend >= 0.0)) throw usage_error("--blend: expected seconds >= 0, found " + std::to_string(blend));
    const double lead = finite_number(a, "lead", 0.0);
    if (!(lead >= 0.0)) throw usage_error("--lead: expected metres >= 0, found " + std::to_string(lead));
    const auto ranges = a.options("range");
    const auto report_path = a.option("report");
    const bool metres = a.flag("metres");
    const bool keep_tpose = a.flag("keep-tpose");
    a.finish();

    const auto original = em::io::read_bvh<double>(in);
    if (original.frames() < 2)
        throw em::invalid_argument(in + ": expected a T-pose frame plus at least one frame, found " +
                                   std::to_string(original.frames()) + " frame(s)");
    std::size_t zeros = 0;
    const auto kept = em::skeleton::drop_zero_frames(em::skeleton::drop_first_frame(original), &zeros);
    if (kept.frames() == 0) throw em::invalid_argument(in + ": no frames left after dropping the T-pose and all-zero frames");
    const auto clip = em::skeleton::scaled(kept, scale);

    em::dataset::CrouchOptions<double> opt;
    opt.depth = depth;
    opt.blend_in_seconds = opt.blend_out_seconds = blend;
    opt.lead_distance = opt.lag_distance = lead;
    opt.head_joint_margin = 0.0;  // --margin is the only clearance this command promises (head top)
    opt.ceiling_margin = margin;
    if (ceiling) opt.ceiling = Args::to_number(*ceiling, "--ceiling");
    for (const auto& r : ranges) opt.segments.push_back(parse_range(r, clip.frame_time(), clip.frames()));
    const auto result = em::dataset::crouch_clip(clip, opt);
    const auto& rep = result.report;

    // Output: back in the input's units unless --metres, optionally behind the original frame 0.
    const auto body = metres ? result.clip : em::skeleton::scaled(result.clip, 1.0 / scale);
    em::skeleton::Clip<double> written = body;
    if (keep_tpose) {
        const auto tpose = metres ? em::skeleton::scaled(em::skeleton::slice(original, 0, 1), scale)
                                  : em::skeleton::slice(original, 0, 1);
        written = em::skeleton::Clip<double>(body.skeleton_ptr(), body.frame_time(), body.frames() + 1);
        std::copy(tpose.all_rotations().begin(), tpose.all_rotations().end(), written.rotations(0).begin());
        std::copy(tpose.all_translations().begin(), tpose.all_translations().end(), written.translations(0).begin());
        std::copy(body.all_rotations().begin(), body.all_rotations().end(), written.rotations(1).begin());
        std::copy(body.all_translations().begin(), body.all_translations().end(), written.translations(1).begin());
    }
    em::io::write_bvh(written, out);

    std::cerr << "read " << in << ": " << original.frames() << " frames; dropped the T-pose frame 0 and " << zeros
              << " all-zero frame(s) -> " << clip.frames() << " frames\n"
              << "crouched " << rep.modified_frames << " frames (" << rep.full_frames << " at full depth " << depth
              << " m)";
    if (ceiling) std::cerr << ", ceiling " << *ceiling << " m - margin " << margin << " m";
    std::cerr
              << "\nfeet: max position error " << rep.max_foot_position_error << " m, max orientation error "
              << rep.max_foot_orientation_error << " rad; knee flips " << rep.knee_flips << "; IK reach limited in "
              << rep.clamped_frames << " frame(s)";
    if (ceiling)
        std::cerr << "; min head clearance " << rep.min_head_clearance << " m (" << rep.ceiling_unmet_frames
                  << " frame(s) below the margin), max spine flexion " << em::math::rad_to_deg(rep.max_spine_flexion) << " deg";
    if (rep.max_foot_position_error > 0.005)
        std::cerr << "\nwarning: a foot misses its original position by " << rep.max_foot_position_error
                  << " m (> 5 mm) where the IK reach was limited (legs folded to the flexion limit or straight);"
                     " a smaller --depth avoids it";
    if (rep.ceiling_unmet_frames > 0)
        std::cerr << "\nwarning: " << rep.ceiling_unmet_frames << " full-crouch frame(s) keep the head above the ceiling - margin"
                     " even at the flexion limit; a larger --depth or a higher --ceiling avoids it";
    std::cerr << "\nwrote " << out << ": " << written.frames() << " frames"
              << (keep_tpose ? " (frame 0 = the input's T-pose)" : "") << ", units "
              << (metres ? "metres" : "of the input (metres / " + std::to_string(scale) + ")") << "\n";
    if (report_path) {
        em::io::detail::write_file(*report_path, report_json(rep, in, out, scale).dump(2) + "\n");
        std::cerr << "wrote " << *report_path << "\n";
    }
    return 0;
}

const Register r_crouch{{"dataset crouch", "write a crouched version of a clip (pelvis lowered, feet kept) as BVH",
                         crouch_usage, {"metres", "keep-tpose"}, dataset_crouch}};

}  // namespace
