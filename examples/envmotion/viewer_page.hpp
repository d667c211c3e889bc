// view.html: one self-contained interactive 3D page (three.js inlined) for a driven run, a figure's
// two runs or any BVH clip — written by `envmotion drive|figure --html` and `envmotion view`.
// SPDX-License-Identifier: MIT
//
// Lives with the CLI, not in include/envmotion/io: the page embeds a three.js bundle found on
// disk at write time (tools/viewer, installed by tools/install_deps.sh) and ~20 kB of page script;
// neither belongs in the header-only core or its single header. docs/viewer.md describes the page.
#ifndef ENVMOTION_CLI_VIEWER_PAGE_HPP
#define ENVMOTION_CLI_VIEWER_PAGE_HPP

#include <envmotion/error.hpp>
#include <envmotion/io/detail/text.hpp>
#include <envmotion/runtime/drive.hpp>
#include <envmotion/runtime/evaluation.hpp>
#include <envmotion/runtime/pose_source.hpp>
#include <envmotion/sensor/cube_grid.hpp>
#include <envmotion/sensor/scene.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#ifndef ENVMOTION_DEFAULT_THREE_BUNDLE
#define ENVMOTION_DEFAULT_THREE_BUNDLE "tools/viewer/dist/three-viewer.js"
#endif
#ifndef ENVMOTION_THREE_PINNED_VERSION
#define ENVMOTION_THREE_PINNED_VERSION "0.187.0"
#endif

namespace envmotion_cli::viewer {

namespace em = envmotion;

/// One stick figure: joint names and parents (parent < child, -1 = root) and world joint
/// positions (metres, +Y up), frames x joints, frame-major.
struct Figure {
    std::string label;
    bool truth = false;  ///< drawn fainter and toggleable (the ground-truth clip of a BVH input)
    std::vector<std::string> names;
    std::vector<int> parents;
    std::vector<em::math::Vec3<float>> positions;
};

/// The sensor as the page draws it: the 50 cells' centres and half extents in the avatar frame
/// (x = left, y = up, z = forward, relative to the root on the floor), the root per frame
/// (world x, z and heading about +Y, radians) and each cell's value per frame (0..1).
struct SensorTrack {
    std::vector<em::math::Vec3<float>> centers, halves;
    std::vector<float> root_xzh;  ///< frames x 3
    std::vector<float> values;    ///< frames x cells
};

/// One panel of the page: the figures, the scene and the per-frame timeline.
struct Run {
    std::string label;
    std::vector<Figure> figures;  ///< figures[0] is the one data-joints and position() report
    em::sensor::Scene<double> scene;
    std::vector<float> head;     ///< head height above the floor per frame (metres)
    std::vector<float> ceiling;  ///< ceiling underside over the head per frame (world y), NaN = none
    std::vector<std::uint8_t> crouched;  ///< per frame; empty = unknown (plain BVH)
    std::optional<SensorTrack> sensor;
};

struct Page {
    std::string title;
    double fps = 30.0;
    std::vector<Run> runs;  ///< all with the same frame count; shown side by side, synchronised
};

/// The three.js bundle (tools/viewer/dist/three-viewer.js) and where it came from.
struct ThreeBundle {
    std::filesystem::path path;
    std::string text;
    std::string version;
};

/// Finds and reads the three.js bundle: $ENVMOTION_THREE_BUNDLE when set, else the path CMake
/// configured (the source tree's tools/viewer/dist/three-viewer.js). Throws io_error naming the
/// path and what to run when it is missing, invalid_argument when its version is not the pinned one.
inline ThreeBundle load_three_bundle() {
    ThreeBundle b;
    const char* env = std::getenv("ENVMOTION_THREE_BUNDLE");
    const bool from_env = env != nullptr && *env != '\0';
    b.path = from_env ? std::filesystem::path(env) : std::filesystem::path(ENVMOTION_DEFAULT_THREE_BUNDLE);
    const std::string how = std::string("view.html embeds three.js ") + ENVMOTION_THREE_PINNED_VERSION +
                            " bundled by tools/install_deps.sh (npm ci + npm run bundle in tools/viewer); run it, or set "
                            "ENVMOTION_THREE_BUNDLE to such a bundle";
    if (!std::filesystem::is_regular_file(b.path))
        ENVMOTION_THROW(io_error, b.path.string() + (from_env ? " (ENVMOTION_THREE_BUNDLE)" : "") + ": not found; " + how);
    b.text = em::io::detail::read_file(b.path);
    const std::string tag = "envmotion viewer bundle: three@";
    const auto at = b.text.substr(0, 400).find(tag);
    if (at == std::string::npos)
        ENVMOTION_THROW(invalid_argument, b.path.string() + ": expected the banner '/* " + tag + "<version> ...' of tools/viewer/bundle.mjs; " + how);
    const auto v0 = at + tag.size();
    b.version = b.text.substr(v0, b.text.find_first_of(" +", v0) - v0);
    if (b.version != ENVMOTION_THREE_PINNED_VERSION)
        ENVMOTION_THROW(invalid_argument, b.path.string() + ": three.js " + b.version + " found, expected the pinned " +
                                              ENVMOTION_THREE_PINNED_VERSION + " (tools/viewer/package.json); " + how);
    // Inlined into a <script> element: these sequences would end or re-mode the element early.
    for (const char* bad : {"</script", "</SCRIPT", "<!--"})
        if (b.text.find(bad) != std::string::npos)
            ENVMOTION_THROW(invalid_argument, b.path.string() + ": contains '" + bad + "', which cannot be inlined into a <script> element");
    return b;
}

namespace detail {

inline std::string base64(const std::vector<std::uint8_t>& bytes) {
    static const char* abc = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    out.reserve((bytes.size() + 2) / 3 * 4);
    for (std::size_t i = 0; i < bytes.size(); i += 3) {
        const std::uint32_t n = (std::uint32_t(bytes[i]) << 16) | (i + 1 < bytes.size() ? std::uint32_t(bytes[i + 1]) << 8 : 0u) |
                                (i + 2 < bytes.size() ? std::uint32_t(bytes[i + 2]) : 0u);
        out += abc[(n >> 18) & 63];
        out += abc[(n >> 12) & 63];
        out += i + 1 < bytes.size() ? abc[(n >> 6) & 63] : '=';
        out += i + 2 < bytes.size() ? abc[n & 63] : '=';
    }
    return out;
}

/// float32 little-endian, base64: the page reads the exact floats the CLI holds.
inline std::string f32_base64(const std::vector<float>& v) {
    std::vector<std::uint8_t> bytes;
    bytes.reserve(v.size() * 4);
    for (float f : v) {
        const auto u = std::bit_cast<std::uint32_t>(f);
        for (int k = 0; k < 4; ++k) bytes.push_back(static_cast<std::uint8_t>(u >> (8 * k)));
    }
    return base64(bytes);
}

inline std::vector<float> flatten(const std::vector<em::math::Vec3<float>>& v) {
    std::vector<float> out;
    out.reserve(v.size() * 3);
    for (const auto& p : v)
        for (int k = 0; k < 3; ++k) out.push_back(p[k]);
    return out;
}

inline nlohmann::ordered_json vec(const em::math::Vec3<float>& v) { return nlohmann::ordered_json::array({v.x(), v.y(), v.z()}); }

inline std::size_t head_joint(const Figure& f) {
    for (std::size_t j = 0; j < f.names.size(); ++j)
        if (f.names[j] == "Head" || f.names[j] == "head") return j;
    std::size_t best = 0;  // no joint called Head: the highest joint at frame 0
    for (std::size_t j = 1; j < f.names.size(); ++j)
        if (f.positions[j].y() > f.positions[best].y()) best = j;
    return best;
}

}  // namespace detail

/// Head height above the floor and the ceiling underside over the head joint per frame
/// (runtime::overhead_ceiling: lowest box bottom 0.5-3 m above the floor covering its x, z).
inline void fill_head_and_ceiling(Run& run) {
    const Figure& f = run.figures.at(0);
    const std::size_t J = f.names.size(), F = f.positions.size() / J, h = detail::head_joint(f);
    const double floor = run.scene.floor_height().value_or(0.0);
    run.ceiling.assign(F, std::numeric_limits<float>::quiet_NaN());
    if (run.head.empty())
        for (std::size_t i = 0; i < F; ++i) run.head.push_back(static_cast<float>(f.positions[i * J + h].y() - floor));
    for (std::size_t i = 0; i < F; ++i) {
        const auto& p = f.positions[i * J + h];
        const double c = em::runtime::overhead_ceiling(run.scene, p.x(), p.z());
        if (!std::isnan(c)) run.ceiling[i] = static_cast<float>(c);
    }
}

/// A figure from a clip (FK of every frame), at most `max_frames` frames.
template <class T>
Figure clip_figure(const em::skeleton::Clip<T>& clip, std::string label, bool truth,
                   std::size_t max_frames = std::numeric_limits<std::size_t>::max()) {
    Figure f;
    f.label = std::move(label);
    f.truth = truth;
    const auto& s = clip.skeleton();
    for (std::size_t j = 0; j < s.size(); ++j) {
        f.names.push_back(s.name(j));
        f.parents.push_back(s.parent(j));
    }
    std::vector<em::math::Vec3<T>> p(clip.frames() * s.size());
    em::skeleton::clip_positions(clip, std::span<em::math::Vec3<T>>(p));
    const std::size_t n = std::min(clip.frames(), max_frames) * s.size();
    for (std::size_t i = 0; i < n; ++i) f.positions.push_back(p[i].template cast<float>());
    return f;
}

/// The panel of a driven run: the driven figure (the exact positions motion.csv holds), the
/// ground truth when `truth` is the clip the input was made from (BVH input along its own path),
/// the scene, head height, crouched frames and the sensor as the driver placed and read it.
inline Run drive_run(std::string label, const em::runtime::DriveResult& r, const em::runtime::DriverModel& m,
                     const em::sensor::Scene<double>& scene, const em::skeleton::Clip<double>* truth) {
    Run run;
    run.label = std::move(label);
    run.scene = scene;
    Figure f;
    f.label = "envmotion";
    const auto& s = r.motion.skeleton();
    for (std::size_t j = 0; j < s.size(); ++j) {
        f.names.push_back(s.name(j));
        f.parents.push_back(s.parent(j));
    }
    f.positions = r.positions;
    run.figures.push_back(std::move(f));
    const std::size_t F = r.frame_count();
    if (truth && truth->frames() >= F) run.figures.push_back(clip_figure(*truth, "ground truth (input clip)", true, F));
    for (const auto& d : r.frames) {
        run.head.push_back(d.head_height);
        run.crouched.push_back(d.crouched ? 1 : 0);
    }
    if (m.with_sensor) {
        SensorTrack t;
        const em::runtime::Sensor grid(m.sensor_layout);
        for (std::size_t i = 0; i < em::runtime::Sensor::cell_count; ++i) {
            t.centers.push_back(grid.local_center(i));
            t.halves.push_back(grid.half_extents(i));
        }
        for (std::size_t i = 0; i < F; ++i) {
            t.root_xzh.insert(t.root_xzh.end(), {r.frames[i].root.position.x(), r.frames[i].root.position.z(), r.frames[i].root.heading});
            t.values.insert(t.values.end(), r.sensor[i].begin(), r.sensor[i].end());
        }
        run.sensor = std::move(t);
    }
    fill_head_and_ceiling(run);
    return run;
}

/// The page's embedded data (JSON, see docs/viewer.md "Data").
inline nlohmann::ordered_json page_json(const Page& p, const std::string& three_version) {
    if (p.runs.empty()) ENVMOTION_THROW(invalid_argument, "view.html: expected at least one run");
    const Figure& f0 = p.runs[0].figures.at(0);
    const std::size_t frames = f0.positions.size() / f0.names.size();
    nlohmann::ordered_json j;
    j["format"] = "envmotion-view 1";
    j["title"] = p.title;
    j["fps"] = p.fps;
    j["frames"] = frames;
    j["three"] = three_version;
    j["runs"] = nlohmann::ordered_json::array();
    for (const auto& run : p.runs) {
        nlohmann::ordered_json r;
        r["label"] = run.label;
        r["floor"] = run.scene.floor_height().value_or(0.0);
        r["boxes"] = nlohmann::ordered_json::array();
        for (std::size_t b = 0; b < run.scene.size(); ++b)
            r["boxes"].push_back({{"name", run.scene.name(b)},
                                  {"min", {run.scene.box(b).min.x(), run.scene.box(b).min.y(), run.scene.box(b).min.z()}},
                                  {"max", {run.scene.box(b).max.x(), run.scene.box(b).max.y(), run.scene.box(b).max.z()}}});
        r["figures"] = nlohmann::ordered_json::array();
        for (const auto& f : run.figures) {
            if (f.names.empty() || f.parents.size() != f.names.size() || f.positions.size() != frames * f.names.size())
                ENVMOTION_THROW(dimension_error, "view.html: figure '" + f.label + "' of run '" + run.label + "': expected " +
                                                     std::to_string(frames) + " frames x " + std::to_string(f.names.size()) +
                                                     " joints, found " + std::to_string(f.positions.size()) + " positions");
            r["figures"].push_back({{"label", f.label}, {"truth", f.truth}, {"names", f.names}, {"parents", f.parents},
                                    {"positions", detail::f32_base64(detail::flatten(f.positions))}});
        }
        if (run.head.size() != frames || run.ceiling.size() != frames || (!run.crouched.empty() && run.crouched.size() != frames))
            ENVMOTION_THROW(dimension_error, "view.html: run '" + run.label + "': expected " + std::to_string(frames) + " frames of head height, ceiling and posture");
        r["head"] = detail::f32_base64(run.head);
        r["ceiling"] = detail::f32_base64(run.ceiling);
        r["crouched"] = run.crouched.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(detail::base64(run.crouched));
        if (run.sensor) {
            const auto& s = *run.sensor;
            nlohmann::ordered_json c = nlohmann::ordered_json::array(), h = nlohmann::ordered_json::array();
            for (std::size_t i = 0; i < s.centers.size(); ++i) {
                c.push_back(detail::vec(s.centers[i]));
                h.push_back(detail::vec(s.halves[i]));
            }
            if (s.root_xzh.size() != frames * 3 || s.values.size() != frames * s.centers.size())
                ENVMOTION_THROW(dimension_error, "view.html: run '" + run.label + "': sensor track does not have " + std::to_string(frames) + " frames");
            std::vector<std::uint8_t> q;  // values 0..1 quantised to 1/255 (binary mode is exact)
            for (float v : s.values) q.push_back(static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)));
            r["sensor"] = {{"centers", c}, {"halves", h}, {"root", detail::f32_base64(s.root_xzh)}, {"values", detail::base64(q)}};
        } else {
            r["sensor"] = nullptr;
        }
        j["runs"].push_back(std::move(r));
    }
    return j;
}

inline const char* page_css();
inline const char* page_script();

inline std::string html_escape(const std::string& s) {
    std::string o;
    for (char c : s) {
        if (c == '&') o += "&amp;";
        else if (c == '<') o += "&lt;";
        else if (c == '>') o += "&gt;";
        else if (c == '"') o += "&quot;";
        else o += c;
    }
    return o;
}

/// The whole page as text.
inline std::string page_html(const Page& p, const ThreeBundle& three) {
    std::string data = page_json(p, three.version).dump();
    // In a <script> element "</" could end it early; "<\/" is the same JSON string.
    for (std::size_t at = data.find("</"); at != std::string::npos; at = data.find("</", at + 3)) data.replace(at, 2, "<\\/");
    for (std::size_t at = data.find("<!--"); at != std::string::npos; at = data.find("<!--", at + 6)) data.replace(at, 4, "<\\u0021--");
    std::string h;
    h.reserve(three.text.size() + data.size() + 40000);
    h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width\">\n";
    h += "<meta name=\"generator\" content=\"envmotion (three.js " + three.version + ")\">\n<title>" + html_escape(p.title) + "</title>\n";
    h += "<style>\n";
    h += page_css();
    h += "</style>\n</head>\n<body>\n";
    h += "<div id=\"view\"></div>\n<div id=\"bar\"><button id=\"play\" title=\"play / pause (space)\">pause</button>"
         "<button id=\"prev\" title=\"one frame back (left arrow)\">&#9664;</button><button id=\"next\" title=\"one frame on (right arrow)\">&#9654;</button>"
         "<input id=\"scrub\" type=\"range\" min=\"0\" value=\"0\" step=\"1\"><span id=\"flabel\"></span>"
         "<label>speed <select id=\"speed\"><option>0.1</option><option>0.25</option><option>0.5</option><option selected>1</option><option>2</option></select></label>"
         "<label><input id=\"t_truth\" type=\"checkbox\" checked> ground truth</label><label><input id=\"t_sensor\" type=\"checkbox\" checked> sensor</label>"
         "<label><input id=\"t_body\" type=\"checkbox\" checked> body</label><label><input id=\"t_follow\" type=\"checkbox\" checked> follow</label></div>\n"
         "<canvas id=\"timeline\" height=\"110\"></canvas>\n<div id=\"title\">" + html_escape(p.title) + "</div>\n";
    h += "<script id=\"envmotion-data\" type=\"application/json\">";
    h += data;
    h += "</script>\n<script>\n";
    h += three.text;
    h += "\n</script>\n<script>\n";
    h += page_script();
    h += "</script>\n</body>\n</html>\n";
    return h;
}

/// Writes the page to `path` (io_error naming it when it cannot be written).
inline void write_view_html(const std::filesystem::path& path, const Page& p, const ThreeBundle& three) {
    em::io::detail::write_file(path, page_html(p, three));
}

/// The clip a BVH input was made from, when the avatar walks its own path (no --path): the
/// ground-truth figure; nullptr otherwise.
inline const em::skeleton::Clip<double>* truth_clip(const em::runtime::RecordedPoseSource& src, bool path_given) {
    return !path_given && src.source_clip() ? &*src.source_clip() : nullptr;
}

/// Writes DIR/view.html for driven runs (one panel each) and prints its path and size.
inline void write_drive_view(const std::filesystem::path& dir, std::string title, double fps, std::vector<Run> runs, const ThreeBundle& three) {
    Page p;
    p.title = std::move(title);
    p.fps = fps;
    p.runs = std::move(runs);
    const auto file = dir / "view.html";
    write_view_html(file, p, three);
    std::cout << "view (interactive 3D, three.js " << three.version << ", " << std::filesystem::file_size(file) / 1024 << " KiB): " << file.string() << "\n";
}

inline const char* page_css() {
    return R"CSS(html,body{margin:0;height:100%;background:#1b2130;color:#dde3ee;font:13px system-ui,sans-serif;overflow:hidden}
body{display:flex;flex-direction:column}
#view{flex:1;position:relative;min-height:200px}
#view canvas{display:block}
.plabel{position:absolute;top:6px;padding:2px 8px;background:rgba(0,0,0,.45);border-radius:4px;pointer-events:none}
#title{position:absolute;left:8px;bottom:152px;opacity:.75;pointer-events:none}
#bar{display:flex;gap:10px;align-items:center;padding:4px 8px;background:#141924}
#bar button{min-width:34px}
#scrub{flex:1}
#flabel{font-variant-numeric:tabular-nums;min-width:150px}
#timeline{width:100%;height:110px;display:block;background:#141924;cursor:crosshair}
)CSS";
}

inline const char* page_script() {
    return R"JS('use strict';
// Any failure is shown on the page (and in data-error), not only in the console.
function envmotionShowError(e) {
  const d = document.createElement('div');
  d.id = 'error';
  d.textContent = 'view.html could not start: ' + (e && e.message ? e.message : String(e));
  d.style.cssText = 'position:fixed;left:0;right:0;top:0;padding:12px;background:#a01818;color:#fff;font:14px sans-serif;z-index:9';
  document.body.appendChild(d);
  document.body.dataset.error = d.textContent;
}
try {
(function () {
const T = EnvmotionThree;
const data = JSON.parse(document.getElementById('envmotion-data').textContent);
const F = data.frames, fps = data.fps;
function bytes(b64) { const s = atob(b64), u = new Uint8Array(s.length); for (let i = 0; i < s.length; ++i) u[i] = s.charCodeAt(i); return u; }
function f32(b64) {
  const u = bytes(b64), dv = new DataView(u.buffer), out = new Float32Array(u.length / 4);
  for (let i = 0; i < out.length; ++i) out[i] = dv.getFloat32(4 * i, true);
  return out;
}
const BG = 0x1b2130;
const view = document.getElementById('view');
const renderer = new T.WebGLRenderer({ antialias: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
renderer.setClearColor(BG, 1);
renderer.setScissorTest(true);
view.appendChild(renderer.domElement);
const camera = new T.PerspectiveCamera(45, 1, 0.05, 300);
const controls = new T.OrbitControls(camera, renderer.domElement);
controls.enableDamping = false;
const layers = { figures: true, truth: true, sensor: true, body: true, boxes: true, follow: true };

function radiusOf(name) {
  if (/Hips|Spine|Chest|LowerBack/i.test(name)) return 0.075;
  if (/Neck/i.test(name)) return 0.045;
  if (/UpLeg|Thigh/i.test(name)) return 0.065;
  if (/Leg|Knee|Shin/i.test(name)) return 0.05;
  if (/Shoulder|Clavicle/i.test(name)) return 0.045;
  if (/ForeArm/i.test(name)) return 0.035;
  if (/Arm/i.test(name)) return 0.042;
  if (/Foot|Toe|Ankle/i.test(name)) return 0.035;
  return 0.022;
}
const cyl = new T.CylinderGeometry(1, 1, 1, 12, 1);
const sph = new T.SphereGeometry(1, 14, 10);
const up = new T.Vector3(0, 1, 0);

function makeFigure(fd) {
  const names = fd.names, parents = fd.parents, J = names.length, pos = f32(fd.positions);
  if (pos.length !== F * J * 3) throw new Error('figure ' + fd.label + ': expected ' + F * J * 3 + ' position values, found ' + pos.length);
  const truth = !!fd.truth, group = new T.Group();
  const boneMat = new T.MeshStandardMaterial({ color: truth ? 0x8fd0ff : 0xfff2dd, roughness: 0.5, transparent: truth, opacity: truth ? 0.45 : 1, depthWrite: !truth });
  const jointMat = new T.MeshStandardMaterial({ color: truth ? 0x8fd0ff : 0xffa040, roughness: 0.5, transparent: truth, opacity: truth ? 0.45 : 1, depthWrite: !truth });
  const bodyMat = new T.MeshStandardMaterial({ color: 0xff8a3d, roughness: 0.7, transparent: true, opacity: 0.6, depthWrite: false });
  const joints = [], bones = [], body = [], bodyGroup = new T.Group();
  for (let j = 0; j < J; ++j) {
    const m = new T.Mesh(sph, jointMat);
    const r = /Head/i.test(names[j]) ? 0.045 : 0.024;
    m.scale.set(r, r, r);
    group.add(m); joints.push(m);
  }
  for (let j = 0; j < J; ++j) {
    if (parents[j] < 0) continue;
    const b = new T.Mesh(cyl, boneMat);
    group.add(b); bones.push({ j, p: parents[j], m: b, r: 0.012 });
    if (!truth) {
      const s = new T.Mesh(cyl, bodyMat);
      bodyGroup.add(s); body.push({ j, p: parents[j], m: s, r: radiusOf(names[j]) });
    }
  }
  let headBody = null;
  const hj = names.findIndex((n) => /^head$/i.test(n));
  if (!truth && hj >= 0) { headBody = new T.Mesh(sph, bodyMat); headBody.scale.set(0.1, 0.12, 0.1); bodyGroup.add(headBody); }
  group.add(bodyGroup);
  const a = new T.Vector3(), c = new T.Vector3(), d = new T.Vector3();
  function at(f, j, out) { const o = (f * J + j) * 3; return out.set(pos[o], pos[o + 1], pos[o + 2]); }
  function placeBone(e, f) {
    at(f, e.p, a); at(f, e.j, c); d.subVectors(c, a);
    const len = d.length();
    e.m.visible = len > 1e-5;
    if (!e.m.visible) return;
    e.m.position.addVectors(a, c).multiplyScalar(0.5);
    e.m.quaternion.setFromUnitVectors(up, d.multiplyScalar(1 / len));
    e.m.scale.set(e.r, len, e.r);
  }
  function pose(f) {
    for (let j = 0; j < J; ++j) at(f, j, joints[j].position);
    for (const e of bones) placeBone(e, f);
    for (const e of body) placeBone(e, f);
    if (headBody) { at(f, hj, headBody.position); headBody.position.y += 0.06; }
  }
  return { fd, J, truth, group, bodyGroup, joints, pos, pose,
           position(f, j) { const o = (f * J + j) * 3; return [pos[o], pos[o + 1], pos[o + 2]]; } };
}

function makeSensor(sd) {
  const group = new T.Group(), cells = [];
  const root = f32(sd.root), vals = bytes(sd.values), N = sd.centers.length;
  if (root.length !== F * 3 || vals.length !== F * N) throw new Error('sensor: expected ' + F + ' frames');
  const box = new T.BoxGeometry(1, 1, 1), edges = new T.EdgesGeometry(box);
  const edgeMat = new T.LineBasicMaterial({ color: 0x7fb8ff, transparent: true, opacity: 0.22, depthWrite: false });
  const onEdgeMat = new T.LineBasicMaterial({ color: 0xff6060, transparent: true, opacity: 0.9, depthWrite: false });
  for (let i = 0; i < N; ++i) {
    const g = new T.Group();
    g.position.set(sd.centers[i][0], sd.centers[i][1], sd.centers[i][2]);
    g.scale.set(2 * sd.halves[i][0] * 0.96, 2 * sd.halves[i][1] * 0.96, 2 * sd.halves[i][2] * 0.96);
    const on = new T.Mesh(box, new T.MeshBasicMaterial({ color: 0xff3b3b, transparent: true, opacity: 0.3, depthWrite: false }));
    const onEdges = new T.LineSegments(edges, onEdgeMat);
    on.add(onEdges);
    g.add(new T.LineSegments(edges, edgeMat)); g.add(on);
    group.add(g); cells.push(on);
  }
  return { group, pose(f, floor) {
    group.position.set(root[3 * f], floor, root[3 * f + 1]);
    group.rotation.set(0, root[3 * f + 2], 0);
    for (let i = 0; i < N; ++i) { const v = vals[f * N + i] / 255; cells[i].visible = v > 0; cells[i].material.opacity = 0.08 + 0.17 * v; }
  }, on(f) { let n = 0; for (let i = 0; i < N; ++i) n += vals[f * N + i] > 0 ? 1 : 0; return n; } };
}

const runs = data.runs.map((rd, ri) => {
  const scene = new T.Scene();
  scene.add(new T.HemisphereLight(0xdde8ff, 0x30343c, 1.6));
  const sun = new T.DirectionalLight(0xffffff, 1.8); sun.position.set(3, 6, 2); scene.add(sun);
  const floorY = rd.floor || 0;
  const floor = new T.Mesh(new T.PlaneGeometry(60, 60), new T.MeshLambertMaterial({ color: 0x262d3d }));
  floor.rotation.x = -Math.PI / 2; floor.position.y = floorY - 0.001; scene.add(floor);
  const grid = new T.GridHelper(60, 120, 0x4a5670, 0x343c50); grid.position.y = floorY; scene.add(grid);
  const boxes = new T.Group();
  for (const b of rd.boxes) {
    const sx = b.max[0] - b.min[0], sy = b.max[1] - b.min[1], sz = b.max[2] - b.min[2];
    const g = new T.BoxGeometry(Math.max(sx, 1e-4), Math.max(sy, 1e-4), Math.max(sz, 1e-4));
    const m = new T.Mesh(g, new T.MeshStandardMaterial({ color: /ceiling/i.test(b.name) ? 0xc9a15a : 0x7d8aa8, transparent: true, opacity: 0.33, depthWrite: false, side: T.DoubleSide }));
    const e = new T.LineSegments(new T.EdgesGeometry(g), new T.LineBasicMaterial({ color: 0xc8d2e6, transparent: true, opacity: 0.6 }));
    for (const o of [m, e]) { o.position.set((b.min[0] + b.max[0]) / 2, (b.min[1] + b.max[1]) / 2, (b.min[2] + b.max[2]) / 2); boxes.add(o); }
  }
  scene.add(boxes);
  const figures = rd.figures.map(makeFigure);
  for (const f of figures) scene.add(f.group);
  const sensor = rd.sensor ? makeSensor(rd.sensor) : null;
  if (sensor) scene.add(sensor.group);
  const label = document.createElement('div'); label.className = 'plabel'; label.textContent = rd.label; view.appendChild(label);
  return { rd, ri, scene, boxes, figures, sensor, floorY, label, head: f32(rd.head), ceiling: f32(rd.ceiling),
           crouched: rd.crouched ? bytes(rd.crouched) : null };
});

let frame = 0, playing = true, speed = 1, clockT = 0, last = null;
const hash = new URLSearchParams(location.hash.slice(1));
if (hash.has('frame')) { frame = Math.max(0, Math.min(F - 1, parseInt(hash.get('frame'), 10) || 0)); playing = false; }
if (hash.has('paused')) playing = false;
clockT = frame / fps;

// Camera: behind and beside the first figure's root (it walks along +Z), following it (the offset is kept while orbiting).
const target = new T.Vector3();
function rootOf(f) { const p = runs[0].figures[0].position(f, 0); return new T.Vector3(p[0], runs[0].floorY + 0.9, p[2]); }
target.copy(rootOf(frame));
controls.target.copy(target);
camera.position.copy(target).add(new T.Vector3(1.3, 0.7, -3.4));
controls.update();

function apply(f) {
  for (const r of runs) {
    for (const fig of r.figures) { fig.pose(f); fig.group.visible = layers.figures && (!fig.truth || layers.truth); fig.bodyGroup.visible = layers.body; }
    if (r.sensor) { r.sensor.pose(f, r.floorY); r.sensor.group.visible = layers.sensor; }
    r.boxes.visible = layers.boxes;
  }
  if (layers.follow) {
    const t = rootOf(f), d = t.clone().sub(controls.target);
    controls.target.add(d); camera.position.add(d); controls.update();
  }
}
const timeline = document.getElementById('timeline'), tctx = timeline.getContext('2d');
const colors = ['#ffa040', '#7fd0ff', '#b0ff7f', '#ff7fd0'];
let hmax = 0.5;
for (const r of runs) for (let f = 0; f < F; ++f) { hmax = Math.max(hmax, r.head[f]); if (!Number.isNaN(r.ceiling[f])) hmax = Math.max(hmax, r.ceiling[f] - r.floorY); }
hmax *= 1.1;
function drawTimeline() {
  const w = timeline.clientWidth, h = timeline.clientHeight, dpr = window.devicePixelRatio || 1;
  if (timeline.width !== Math.round(w * dpr)) { timeline.width = Math.round(w * dpr); timeline.height = Math.round(h * dpr); }
  const c = tctx; c.setTransform(dpr, 0, 0, dpr, 0, 0); c.clearRect(0, 0, w, h);
  const L = 44, R = 8, top = 8, bot = 18, x = (f) => L + (w - L - R) * (F > 1 ? f / (F - 1) : 0), y = (v) => top + (h - top - bot) * (1 - v / hmax);
  c.fillStyle = '#8a94a8'; c.font = '10px sans-serif';
  for (let v = 0; v <= hmax; v += 0.5) { c.fillText(v.toFixed(1) + ' m', 2, y(v) + 3); c.fillRect(L, y(v), w - L - R, 0.5); }
  c.fillText('head height; ceiling underside (dashed); crouched frames (bands)', L + 4, h - 5);
  runs.forEach((r, ri) => {
    const col = colors[ri % colors.length];
    if (r.crouched) { c.fillStyle = col + '40'; for (let f = 0; f < F; ++f) if (r.crouched[f]) c.fillRect(x(f) - 0.5, top + ri * 6, Math.max(1, x(1) - x(0)) + 1, 5); }
    c.strokeStyle = '#ff5555'; c.setLineDash([4, 3]); c.lineWidth = 1.5; c.beginPath(); let pen = false;
    for (let f = 0; f < F; ++f) { const v = r.ceiling[f]; if (Number.isNaN(v)) { pen = false; continue; } const yy = y(v - r.floorY); if (pen) c.lineTo(x(f), yy); else c.moveTo(x(f), yy); pen = true; }
    c.stroke(); c.setLineDash([]);
    c.strokeStyle = col; c.lineWidth = 1.5; c.beginPath();
    for (let f = 0; f < F; ++f) { if (f) c.lineTo(x(f), y(r.head[f])); else c.moveTo(x(f), y(r.head[f])); }
    c.stroke();
  });
  c.strokeStyle = '#ffffff'; c.lineWidth = 1; c.beginPath(); c.moveTo(x(frame), top); c.lineTo(x(frame), h - bot); c.stroke();
}
function timelineFrame(ev) {
  const rect = timeline.getBoundingClientRect(), L = 44, R = 8;
  const u = (ev.clientX - rect.left - L) / (rect.width - L - R);
  setFrame(Math.round(Math.max(0, Math.min(1, u)) * (F - 1))); pause();
}
let dragging = false;
timeline.addEventListener('pointerdown', (e) => { dragging = true; timeline.setPointerCapture(e.pointerId); timelineFrame(e); });
timeline.addEventListener('pointermove', (e) => { if (dragging) timelineFrame(e); });
timeline.addEventListener('pointerup', () => { dragging = false; });

const $ = (id) => document.getElementById(id);
const scrub = $('scrub'); scrub.max = String(F - 1);
function updateBar() {
  scrub.value = String(frame);
  const s = runs.map((r) => (r.sensor ? r.sensor.on(frame) + '/50 cells on' : '') + (r.crouched ? (r.crouched[frame] ? ' crouched' : ' upright') : '')).filter((t) => t).join(' | ');
  $('flabel').textContent = 'frame ' + frame + ' / ' + (F - 1) + '  ' + (frame / fps).toFixed(2) + ' s  ' + s;
  $('play').textContent = playing ? 'pause' : 'play';
}
function setFrame(f) { frame = Math.max(0, Math.min(F - 1, Math.round(f))); clockT = frame / fps; render(); }
function play() { playing = true; last = null; updateBar(); }
function pause() { playing = false; updateBar(); }
$('play').onclick = () => (playing ? pause() : play());
$('prev').onclick = () => { pause(); setFrame(frame - 1); };
$('next').onclick = () => { pause(); setFrame(frame + 1); };
scrub.oninput = () => { pause(); setFrame(Number(scrub.value)); };
$('speed').onchange = () => { speed = Number($('speed').value); };
const hasTruth = runs.some((r) => r.figures.some((f) => f.truth)), hasSensor = runs.some((r) => r.sensor);
if (!hasTruth) $('t_truth').parentNode.style.display = 'none';
if (!hasSensor) $('t_sensor').parentNode.style.display = 'none';
for (const [id, key] of [['t_truth', 'truth'], ['t_sensor', 'sensor'], ['t_body', 'body'], ['t_follow', 'follow']])
  $(id).onchange = () => { layers[key] = $(id).checked; render(); };
window.addEventListener('keydown', (e) => {
  if (e.target && e.target.tagName === 'SELECT') return;
  if (e.key === ' ') { e.preventDefault(); playing ? pause() : play(); }
  else if (e.key === 'ArrowLeft') { pause(); setFrame(frame - 1); }
  else if (e.key === 'ArrowRight') { pause(); setFrame(frame + 1); }
  else if (e.key === 't' || e.key === 'g') { $('t_truth').checked = layers.truth = !layers.truth; render(); }
});

function viewports() {
  const w = view.clientWidth, h = view.clientHeight, n = runs.length, out = [];
  for (let i = 0; i < n; ++i) out.push({ x: Math.floor(i * w / n), w: Math.floor((i + 1) * w / n) - Math.floor(i * w / n), h });
  return out;
}
function render() {
  const w = view.clientWidth, h = view.clientHeight;
  const size = renderer.getSize(new T.Vector2());
  if (size.x !== w || size.y !== h) renderer.setSize(w, h, true);
  apply(frame);
  viewports().forEach((v, i) => {
    camera.aspect = v.w / v.h; camera.updateProjectionMatrix();
    renderer.setViewport(v.x, 0, v.w, v.h); renderer.setScissor(v.x, 0, v.w, v.h);
    renderer.render(runs[i].scene, camera);
    runs[i].label.style.left = (v.x + 8) + 'px';
  });
  drawTimeline(); updateBar();
  dirty = false; drawn = frame;
}
// Renders only when something changed (software WebGL in a headless test browser is slow).
let dirty = true, drawn = -1;
controls.addEventListener('change', () => { dirty = true; });
function loop(now) {
  if (playing) {
    if (last !== null) clockT += (now - last) / 1000 * speed;
    last = now;
    if (clockT * fps >= F) clockT -= F / fps;
    frame = Math.min(F - 1, Math.floor(clockT * fps));
  } else { last = null; }
  if (dirty || frame !== drawn) render();
  requestAnimationFrame(loop);
}

// Test hook (docs/viewer.md): the positions the figures are drawn from, and the drawn ones.
const wp = new T.Vector3();
window.envmotionViewer = {
  frames: F, fps, runs: runs.length, three: T.REVISION,
  joints(run = 0, figure = 0) { return runs[run].figures[figure].J; },
  names(run = 0, figure = 0) { return runs[run].figures[figure].fd.names.slice(); },
  figures(run = 0) { return runs[run].figures.map((f) => ({ label: f.fd.label, truth: f.truth })); },
  position(f, j, run = 0, figure = 0) { return runs[run].figures[figure].position(f, j); },
  drawnPosition(j, run = 0, figure = 0) { runs[run].figures[figure].joints[j].getWorldPosition(wp); return [wp.x, wp.y, wp.z]; },
  frame: () => frame, setFrame, play, pause, playing: () => playing, render,
  setLayers(o) { Object.assign(layers, o); render(); return Object.assign({}, layers); },
  sensorOn(f, run = 0) { return runs[run].sensor ? runs[run].sensor.on(f) : 0; },
  // Screen box (CSS pixels from the page's top left) of run `run`'s figure 0 joints at the current frame.
  screenBox(run = 0) {
    const v = viewports()[run], fig = runs[run].figures[0], b = { x0: Infinity, y0: Infinity, x1: -Infinity, y1: -Infinity };
    apply(frame); camera.aspect = v.w / v.h; camera.updateProjectionMatrix(); camera.updateMatrixWorld();
    const rect = view.getBoundingClientRect();
    for (let j = 0; j < fig.J; ++j) {
      fig.joints[j].getWorldPosition(wp).project(camera);
      const sx = rect.left + v.x + (wp.x + 1) / 2 * v.w, sy = rect.top + (1 - wp.y) / 2 * v.h;
      b.x0 = Math.min(b.x0, sx); b.x1 = Math.max(b.x1, sx); b.y0 = Math.min(b.y0, sy); b.y1 = Math.max(b.y1, sy);
    }
    return b;
  },
};
window.addEventListener('resize', () => { dirty = true; });
render();
document.body.dataset.frames = String(F);
document.body.dataset.joints = String(runs[0].figures[0].J);
document.body.dataset.runs = String(runs.length);
document.body.dataset.ready = '1';
requestAnimationFrame(loop);
})();
} catch (e) { envmotionShowError(e); throw e; }
)JS";
}

}  // namespace envmotion_cli::viewer

#endif
