// `envmotion eval`: models (each with driver options) and baselines on held-out clips through the
// virtual seated operator and generated scenes, plus recorded-input takes; the ablation table;
// writes report.md and report.json.
// SPDX-License-Identifier: MIT
#include "drive_common.hpp"

#include <envmotion/dataset/dataset.hpp>
#include <envmotion/runtime/evaluation.hpp>
#include <envmotion/runtime/metrics.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

using namespace envmotion_cli;
namespace rt = envmotion::runtime;

namespace {

/// One row of the evaluation: a model file with driver options, or a baseline.
struct Method {
    std::string name;
    std::string model_file;                 ///< empty for the baselines
    std::vector<std::string> options;       ///< as given (for the report)
    std::shared_ptr<const rt::DriverModel> model;  ///< null: mean lower body
    rt::DriverOptions driver;
    bool sensor_off = false;                ///< drive with every sensor cell forced to 0
    bool counterfactual = false;
    bool recorded = true;                   ///< also drive the recorded takes
    double seconds = 0;                     ///< wall time spent driving this row
};

/// A row as declared (command line or config), before loading.
struct RowSpec {
    std::string name, model;
    std::vector<std::string> options;
    bool optional = false;
    std::string where;  ///< "--model 'x'" or "config.json: rows[2]"
};

struct RecordedSpec {
    std::string name, input, scene, path;
    std::string where;
};

std::vector<std::string> split_list(const std::string& s, char sep = ',') {
    std::vector<std::string> out;
    std::stringstream ss(s);
    for (std::string item; std::getline(ss, item, sep);)
        if (!item.empty()) out.push_back(item);
    return out;
}

/// The safety net's numeric fields (runtime::ClearanceOptions) a row may set as clearance.FIELD=VALUE, with the
/// range each accepts (metres, seconds, m/s, radians).
struct ClearanceField {
    const char* name;
    float rt::ClearanceOptions::*member;
    double lo, hi;
};
constexpr ClearanceField clearance_fields[] = {
    {"head_radius", &rt::ClearanceOptions::head_radius, 0.0, 1.0},
    {"body_radius", &rt::ClearanceOptions::body_radius, 0.0, 1.0},
    {"margin", &rt::ClearanceOptions::margin, 0.0, 0.5},
    {"lookahead_seconds", &rt::ClearanceOptions::lookahead_seconds, 0.0, 5.0},
    {"max_rate", &rt::ClearanceOptions::max_rate, 0.001, 10.0},
    {"release_rate", &rt::ClearanceOptions::release_rate, 0.001, 10.0},
    {"pelvis_share", &rt::ClearanceOptions::pelvis_share, 0.0, 1.0},
    {"max_pelvis_drop", &rt::ClearanceOptions::max_pelvis_drop, 0.0, 2.0},
    {"hard_max_pelvis_drop", &rt::ClearanceOptions::hard_max_pelvis_drop, 0.0, 2.0},
    {"max_spine_flexion", &rt::ClearanceOptions::max_spine_flexion, 0.0, 3.15},
    {"max_root_speed", &rt::ClearanceOptions::max_root_speed, 0.01, 20.0},
};

std::string clearance_field_list() {
    std::string out;
    for (const auto& f : clearance_fields) out += (out.empty() ? "" : ", ") + std::string(f.name);
    return out;
}

/// The driver options a row can set, by name: NAME, no-NAME, NAME=VALUE. The names are those of
/// runtime::DriverOptions (avatar_driver.hpp) plus the row's own switches.
std::string known_options() {
    return "foot-lock, no-foot-lock, safety-net (= clearance), no-safety-net, smoothing, no-smoothing, network-only (all three off), "
           "ground=clamp|none (no-ground = none), min-confidence=X, crouch-below=M, smooth-cutoff=HZ, smooth-beta=B, smooth-lag=X, smooth-dcutoff=HZ, no-two-tap, height-cutoff=HZ, height-beta=B, height-dcutoff=HZ, "
           "lock-blend-in=N, lock-blend-out=N, swing-clearance=M, lock-max-stretch=X, lock-max-root-distance=M, step-frames=N, step-height=M, step-lift-share=X, no-step-land, support-speed=V, no-support-during-step, no-support-fallback, no-heel-off, "
           "foot-lock.FIELD=VALUE (any foot-lock field by its C++ name: " + rt::detail::foot_lock_field_list() + "), "
           "clearance.FIELD=VALUE (a safety-net field by its C++ name: " + clearance_field_list() + "), sensor-off, no-counterfactual, no-recorded";
}

std::string fmt_number(double x) {
    std::ostringstream os;
    os << x;
    return os.str();
}

void apply_option(Method& m, const std::string& token, const std::string& where) {
    const auto eq = token.find('=');
    const std::string key = token.substr(0, eq);
    const std::optional<std::string> value = eq == std::string::npos ? std::nullopt : std::optional<std::string>(token.substr(eq + 1));
    const auto number = [&]() {
        if (!value) throw usage_error(where + ": driver option '" + key + "': expected " + key + "=NUMBER");
        return Args::to_number(*value, where + ": driver option '" + key + "'");
    };
    // A number in [lo, hi] (integral when asked): bad values are usage errors, not NaN poses.
    const auto bounded = [&](double lo, double hi, bool integral = false) {
        const double x = number();
        if (!(x >= lo && x <= hi) || (integral && x != std::floor(x)))
            throw usage_error(where + ": driver option '" + key + "': expected " + (integral ? "an integer" : "a number") + " in [" +
                              fmt_number(lo) + ", " + fmt_number(hi) + "], found '" + *value + "'");
        return x;
    };
    const auto no_value = [&]() {
        if (value) throw usage_error(where + ": driver option '" + key + "' takes no value, found '" + token + "'");
    };
    // The post-network stages (DriverOptions::foot_lock / clearance / smoothing, each on by default).
    const std::pair<const char*, bool*> stages[] = {{"foot-lock", &m.driver.foot_lock.enabled},
                                                    {"safety-net", &m.driver.clearance.enabled},
                                                    {"clearance", &m.driver.clearance.enabled},
                                                    {"smoothing", &m.driver.smoothing.enabled}};
    for (const auto& [name, field] : stages) {
        if (key == name || key == std::string("no-") + name) {
            no_value();
            *field = key == name;
            return;
        }
    }
    if (key.rfind("foot-lock.", 0) == 0) {  // any FootLockOptions field by its C++ name (runtime::foot_lock_fields)
        const std::string field = key.substr(10);
        if (!value) throw usage_error(where + ": driver option '" + key + "': expected " + key + "=VALUE");
        rt::DeclaredFootLock d;
        const std::string error = rt::detail::set_foot_lock_field(d, field, Args::to_field_value(*value, where + ": driver option '" + key + "'"));
        if (!error.empty()) throw usage_error(where + ": driver option '" + key + "': " + error);
        m.driver.foot_lock = d.applied_to(m.driver.foot_lock);
        return;
    }
    if (key.rfind("clearance.", 0) == 0) {  // a safety-net field by its C++ name (runtime::ClearanceOptions)
        const std::string field = key.substr(10);
        for (const auto& f : clearance_fields)
            if (field == f.name) {
                m.driver.clearance.*f.member = static_cast<float>(bounded(f.lo, f.hi));
                return;
            }
        throw usage_error(where + ": driver option '" + key + "': unknown safety-net field '" + field + "' (known: " + clearance_field_list() + ")");
    }
    if (key == "network-only") {
        no_value();
        m.driver.foot_lock.enabled = m.driver.clearance.enabled = m.driver.smoothing.enabled = false;
    } else if (key == "ground") {
        if (value == std::optional<std::string>("clamp")) m.driver.ground = rt::GroundContact::clamp;
        else if (value == std::optional<std::string>("none")) m.driver.ground = rt::GroundContact::none;
        else throw usage_error(where + ": driver option 'ground': expected ground=clamp or ground=none, found '" + token + "'");
    } else if (key == "no-ground") {
        no_value();
        m.driver.ground = rt::GroundContact::none;
    } else if (key == "min-confidence") {
        m.driver.min_confidence = static_cast<float>(number());
    } else if (key == "crouch-below") {
        m.driver.crouch_below = static_cast<float>(number());
    } else if (key == "smooth-cutoff") {  // SmoothingOptions::rotations (runtime/smoothing.hpp)
        m.driver.smoothing.rotations.min_cutoff = static_cast<float>(bounded(1e-3, 1e3));
    } else if (key == "smooth-beta") {
        m.driver.smoothing.rotations.beta = static_cast<float>(bounded(0.0, 1e3));
    } else if (key == "smooth-lag") {
        m.driver.smoothing.rotations.lag_compensation = static_cast<float>(bounded(0.0, 1.0));
    } else if (key == "smooth-dcutoff") {
        m.driver.smoothing.rotations.d_cutoff = static_cast<float>(bounded(1e-3, 1e3));
    } else if (key == "height-cutoff") {  // SmoothingOptions::root_height
        m.driver.smoothing.root_height.min_cutoff = static_cast<float>(bounded(1e-3, 1e3));
    } else if (key == "height-beta") {
        m.driver.smoothing.root_height.beta = static_cast<float>(bounded(0.0, 1e3));
    } else if (key == "height-dcutoff") {
        m.driver.smoothing.root_height.d_cutoff = static_cast<float>(bounded(1e-3, 1e3));
    } else if (key == "no-two-tap") {
        no_value();
        m.driver.smoothing.rotations.two_tap = m.driver.smoothing.root_height.two_tap = false;
    } else if (key == "lock-blend-in") {  // FootLockOptions (runtime/foot_lock.hpp)
        m.driver.foot_lock.blend_in_frames = static_cast<int>(bounded(0.0, 60.0, true));
    } else if (key == "lock-blend-out") {
        m.driver.foot_lock.blend_out_frames = static_cast<int>(bounded(0.0, 60.0, true));
    } else if (key == "no-step-land") {  // FootLockOptions::step_land
        no_value();
        m.driver.foot_lock.step_land = false;
    } else if (key == "support-speed") {
        m.driver.foot_lock.support_fallback_speed = static_cast<float>(bounded(0.0, 100.0));
    } else if (key == "no-support-during-step") {
        no_value();
        m.driver.foot_lock.support_during_step = false;
    } else if (key == "step-frames") {
        m.driver.foot_lock.step_frames = static_cast<int>(bounded(0.0, 60.0, true));
    } else if (key == "step-lift-share") {
        m.driver.foot_lock.step_lift_share = static_cast<float>(bounded(0.0, 0.45));
    } else if (key == "step-height") {
        m.driver.foot_lock.step_height = static_cast<float>(bounded(0.0, 0.5));
    } else if (key == "swing-clearance") {
        m.driver.foot_lock.swing_clearance = static_cast<float>(bounded(0.0, 0.5));
    } else if (key == "lock-max-stretch") {
        m.driver.foot_lock.max_stretch = static_cast<float>(bounded(0.5, 2.0));
    } else if (key == "lock-max-root-distance") {
        m.driver.foot_lock.max_root_distance = static_cast<float>(bounded(0.05, 5.0));
    } else if (key == "no-support-fallback") {
        no_value();
        m.driver.foot_lock.support_fallback = false;
    } else if (key == "no-heel-off") {
        no_value();
        m.driver.foot_lock.heel_off = false;
    } else if (key == "sensor-off") {
        no_value();
        m.sensor_off = true;
    } else if (key == "no-counterfactual") {
        no_value();
        m.counterfactual = false;
    } else if (key == "no-recorded") {
        no_value();
        m.recorded = false;
    } else {
        throw usage_error(where + ": unknown driver option '" + token + "' (known: " + known_options() + ")");
    }
}

/// --model [NAME=]PATH[:OPTION,OPTION...]: NAME defaults to the file's stem; the options follow
/// the last ':' unless the whole text names an existing file.
RowSpec parse_model_arg(const std::string& text) {
    RowSpec r;
    r.where = "--model '" + text + "'";
    std::string rest = text;
    if (const auto eq = rest.find('='); eq != std::string::npos && rest.substr(0, eq).find('/') == std::string::npos) {
        r.name = rest.substr(0, eq);
        rest = rest.substr(eq + 1);
    }
    // The error_code overload: a long option list is not a file name (exists() would throw "File name too long").
    std::error_code ec;
    if (const auto colon = rest.rfind(':'); colon != std::string::npos && !std::filesystem::exists(rest, ec)) {
        r.options = split_list(rest.substr(colon + 1));
        rest = rest.substr(0, colon);
    }
    r.model = rest;
    if (r.model.empty()) throw usage_error(r.where + ": expected [NAME=]PATH[:OPTION,...]");
    if (r.name.empty()) r.name = std::filesystem::path(r.model).stem().string();
    return r;
}

/// A path from the config: "$DATA/..." under the data folder, relative ones beside the config.
std::string config_path(const std::string& p, const std::filesystem::path& config_dir, const std::string& data) {
    if (p.rfind("$DATA", 0) == 0) return (std::filesystem::path(data) / p.substr(p.size() > 5 && p[5] == '/' ? 6 : 5)).lexically_normal().string();
    const std::filesystem::path q(p);
    return q.is_absolute() ? p : (config_dir / q).lexically_normal().string();
}

struct Config {
    std::optional<std::string> bvh;
    std::optional<std::string> manifest;
    std::vector<RowSpec> rows;
    std::vector<RecordedSpec> recorded;
    std::optional<std::string> nearest_neighbour;  ///< row name whose model the baselines use
    bool nn = true, mean_lower_body = true;
};

/// The fields of one CSV line: commas separate, double quotes enclose a field that may hold commas,
/// "" inside quotes is a quote. parse_error naming file:line for an unterminated quote.
std::vector<std::string> csv_fields(const std::string& line, const std::string& where) {
    std::vector<std::string> out(1);
    bool quoted = false;
    for (std::size_t i = 0; i < line.size(); ++i) {
        const char ch = line[i];
        if (quoted) {
            if (ch == '"' && i + 1 < line.size() && line[i + 1] == '"') {
                out.back() += '"';
                ++i;
            } else if (ch == '"') {
                quoted = false;
            } else {
                out.back() += ch;
            }
        } else if (ch == '"') {
            quoted = true;
        } else if (ch == ',') {
            out.emplace_back();
        } else if (ch != '\r') {
            out.back() += ch;
        }
    }
    if (quoted) throw em::parse_error(where + ": expected a closing '\"', found the end of the line");
    return out;
}

/// Clip name (file stem) -> category from a mocap manifest CSV with a header naming the columns
/// `file` and `category` (../shared/data/mocap/manifest.csv: "cmu/07_04.bvh", "upright-walk").
std::map<std::string, std::string> read_manifest(const std::string& file) {
    std::ifstream in(file);
    if (!in) throw em::io_error(file + ": cannot open for reading");
    std::string line;
    std::size_t n = 0, file_col = 0, cat_col = 0, width = 0;
    std::map<std::string, std::string> out;
    while (std::getline(in, line)) {
        ++n;
        if (line.empty() || line == "\r") continue;
        const auto f = csv_fields(line, file + ":" + std::to_string(n));
        if (width == 0) {
            const auto col = [&](const char* name) {
                const auto it = std::find(f.begin(), f.end(), name);
                if (it == f.end())
                    throw em::parse_error(file + ":" + std::to_string(n) + ": expected a header with the columns 'file' and 'category', found no '" +
                                          name + "'");
                return static_cast<std::size_t>(it - f.begin());
            };
            file_col = col("file");
            cat_col = col("category");
            width = f.size();
            continue;
        }
        if (f.size() != width)
            throw em::parse_error(file + ":" + std::to_string(n) + ": expected " + std::to_string(width) + " fields (as in the header), found " +
                                  std::to_string(f.size()));
        out[std::filesystem::path(f[file_col]).stem().string()] = f[cat_col];
    }
    if (width == 0) throw em::parse_error(file + ": expected a header line, found an empty file");
    return out;
}

Config read_config(const std::string& file, const std::string& data) {
    std::ifstream in(file);
    if (!in) throw em::io_error(file + ": cannot open for reading");
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(in);
    } catch (const nlohmann::json::parse_error& e) {
        throw em::parse_error(file + ": not JSON: " + e.what());
    }
    const auto dir = std::filesystem::path(file).parent_path();
    const auto str = [&](const nlohmann::json& o, const char* key, const std::string& where, bool required) -> std::optional<std::string> {
        if (!o.contains(key)) {
            if (required) throw em::parse_error(file + ": " + where + ": expected a field '" + key + "' (a string), found none");
            return std::nullopt;
        }
        if (!o[key].is_string()) throw em::parse_error(file + ": " + where + "." + key + ": expected a string, found " + o[key].dump());
        return o[key].get<std::string>();
    };
    if (!j.is_object()) throw em::parse_error(file + ": expected an object {\"rows\": [...], ...}, found " + std::string(j.type_name()));
    for (const auto& [key, v] : j.items())
        if (key != "bvh" && key != "manifest" && key != "rows" && key != "recorded" && key != "nearest_neighbour" && key != "mean_lower_body" &&
            key != "comment")
            throw em::parse_error(file + ": unknown field '" + key +
                                  "' (expected bvh, manifest, rows, recorded, nearest_neighbour, mean_lower_body, comment)");
    Config c;
    if (auto b = str(j, "bvh", "top level", false)) c.bvh = config_path(*b, dir, data);
    if (auto m = str(j, "manifest", "top level", false)) c.manifest = config_path(*m, dir, data);
    if (j.contains("rows")) {
        if (!j["rows"].is_array()) throw em::parse_error(file + ": rows: expected an array, found " + j["rows"].dump());
        for (std::size_t i = 0; i < j["rows"].size(); ++i) {
            const auto& r = j["rows"][i];
            const std::string where = "rows[" + std::to_string(i) + "]";
            if (!r.is_object()) throw em::parse_error(file + ": " + where + ": expected an object {name, model, options}");
            RowSpec s;
            s.where = file + ": " + where;
            s.name = *str(r, "name", where, true);
            s.model = config_path(*str(r, "model", where, true), dir, data);
            if (r.contains("options")) {
                if (!r["options"].is_array()) throw em::parse_error(file + ": " + where + ".options: expected an array of strings");
                for (const auto& o : r["options"]) {
                    if (!o.is_string()) throw em::parse_error(file + ": " + where + ".options: expected strings, found " + o.dump());
                    s.options.push_back(o.get<std::string>());
                }
            }
            if (r.contains("optional")) {
                if (!r["optional"].is_boolean()) throw em::parse_error(file + ": " + where + ".optional: expected true or false");
                s.optional = r["optional"].get<bool>();
            }
            c.rows.push_back(std::move(s));
        }
    }
    if (j.contains("recorded")) {
        if (!j["recorded"].is_array()) throw em::parse_error(file + ": recorded: expected an array, found " + j["recorded"].dump());
        for (std::size_t i = 0; i < j["recorded"].size(); ++i) {
            const auto& r = j["recorded"][i];
            const std::string where = "recorded[" + std::to_string(i) + "]";
            if (!r.is_object()) throw em::parse_error(file + ": " + where + ": expected an object {name, input, scene, path}");
            RecordedSpec s;
            s.where = file + ": " + where;
            s.input = config_path(*str(r, "input", where, true), dir, data);
            if (auto sc = str(r, "scene", where, false)) s.scene = config_path(*sc, dir, data);
            s.path = *str(r, "path", where, true);
            s.name = str(r, "name", where, false).value_or(std::filesystem::path(s.input).stem().string());
            c.recorded.push_back(std::move(s));
        }
    }
    if (j.contains("nearest_neighbour")) {
        const auto& v = j["nearest_neighbour"];
        if (v.is_boolean()) c.nn = v.get<bool>();
        else if (v.is_string()) c.nearest_neighbour = v.get<std::string>();
        else throw em::parse_error(file + ": nearest_neighbour: expected a row name or false, found " + v.dump());
    }
    if (j.contains("mean_lower_body")) {
        if (!j["mean_lower_body"].is_boolean()) throw em::parse_error(file + ": mean_lower_body: expected true or false");
        c.mean_lower_body = j["mean_lower_body"].get<bool>();
    }
    return c;
}

/// --recorded INPUT[|SCENE[|PATH]] (PATH default straight:1.0; SCENE empty = no boxes).
RecordedSpec parse_recorded_arg(const std::string& text) {
    RecordedSpec r;
    r.where = "--recorded '" + text + "'";
    std::vector<std::string> parts;
    std::size_t start = 0;
    for (std::size_t bar; (bar = text.find('|', start)) != std::string::npos; start = bar + 1) parts.push_back(text.substr(start, bar - start));
    parts.push_back(text.substr(start));
    if (parts.size() > 3 || parts[0].empty()) throw usage_error(r.where + ": expected INPUT[|SCENE[|PATH]]");
    r.input = parts[0];
    if (parts.size() > 1) r.scene = parts[1];
    r.path = parts.size() > 2 && !parts[2].empty() ? parts[2] : "straight:1.0";
    r.name = std::filesystem::path(r.input).stem().string();
    return r;
}

std::string pct(const nlohmann::ordered_json& v) {
    return v.is_number() ? rt::detail::cell(100.0 * v.get<double>(), 1.0, 1) : std::string("n/a");
}
std::string num(const nlohmann::ordered_json& v, int decimals = 2) {
    return v.is_number() ? rt::detail::cell(v.get<double>(), 1.0, decimals) : std::string("n/a");
}

int eval_cmd(Args& a) {
    const std::string data = a.option("data-dir").value_or(data_dir());
    const auto config_file = a.option("config");
    const auto model_args = a.options("model");
    const auto baselines = a.options("baseline");
    const auto recorded_args = a.options("recorded");
    auto bvh_opt = a.option("bvh");
    auto manifest_opt = a.option("manifest");
    const std::string out = a.required("out");
    const double scale = a.positive("scale", 0.056444);
    const std::string split = a.option("split").value_or("dev");
    const auto seed = static_cast<std::uint64_t>(a.number("seed", 1.0));
    const double dev_fraction = a.number("dev-fraction", 0.2);
    const auto clips_opt = a.option("clips");
    const auto scenes_dir = a.option("scenes");
    const auto nn_of = a.option("nearest-neighbour-of");
    const bool no_crouch = a.flag("no-crouch");
    const bool no_nn_flag = a.flag("no-nearest-neighbour");
    const bool no_mean_flag = a.flag("no-mean-lower-body");
    const bool no_recorded = a.flag("no-recorded");
    const bool no_dev = a.flag("no-dev");
    a.finish();
    if (split != "dev" && split != "train" && split != "all") throw usage_error("--split: expected dev, train or all, found '" + split + "'");
    if (!(dev_fraction >= 0.0 && dev_fraction < 1.0)) throw usage_error("--dev-fraction: expected a share in [0, 1)");
    const auto t0 = std::chrono::steady_clock::now();

    // Rows: --model (replacing the config's rows when given) and --baseline, or the config's.
    Config cfg;
    if (config_file) cfg = read_config(*config_file, data);
    std::vector<RowSpec> specs;
    if (!model_args.empty()) {
        for (const auto& m : model_args) specs.push_back(parse_model_arg(m));
    } else {
        specs = cfg.rows;
    }
    for (const auto& b : baselines) {
        RowSpec r;
        r.where = "--baseline '" + b + "'";
        r.model = b;
        r.name = std::filesystem::path(b).stem().string();
        specs.push_back(r);
    }
    if (specs.empty()) throw usage_error("no rows: give --model M.emw (repeatable) or --config FILE.json with \"rows\"");
    if (!bvh_opt) bvh_opt = cfg.bvh;
    if (!manifest_opt) manifest_opt = cfg.manifest;
    if (!manifest_opt && bvh_opt) {  // the shared data's layout: mocap/manifest.csv beside mocap/cmu/
        const auto beside = std::filesystem::path(*bvh_opt).parent_path() / "manifest.csv";
        if (std::filesystem::exists(beside)) manifest_opt = beside.string();
    }
    const auto categories = manifest_opt ? read_manifest(*manifest_opt) : std::map<std::string, std::string>{};
    if (!bvh_opt && !no_dev) throw usage_error("missing --bvh DIR (or \"bvh\" in the config)");
    std::vector<RecordedSpec> recorded_specs = no_recorded ? std::vector<RecordedSpec>{} : cfg.recorded;
    for (const auto& r : recorded_args) recorded_specs.push_back(parse_recorded_arg(r));

    std::vector<Method> methods;
    std::vector<std::string> skipped;
    for (const auto& s : specs) {
        if (s.optional && !std::filesystem::exists(s.model)) {
            skipped.push_back(s.name + " (" + s.model + " not found)");
            std::cerr << "skipping row '" << s.name << "': " << s.model << " not found (optional)\n";
            continue;
        }
        for (const auto& m : methods)
            if (m.name == s.name) throw usage_error(s.where + ": a second row named '" + s.name + "'");
        Method m;
        m.name = s.name;
        m.model_file = s.model;
        m.options = s.options;
        m.model = rt::DriverModel::load(s.model);
        m.counterfactual = m.model->with_sensor;
        // The row's options change the filter and the foot-lock settings the model declares
        // (metadata extra.smoothing / extra.foot_lock), if any.
        m.driver = m.model->with_model_settings(m.driver);
        for (const auto& o : s.options) apply_option(m, o, s.where);
        if (m.sensor_off) m.counterfactual = false;
        if (!methods.empty() && m.model->fps != methods.front().model->fps)
            throw usage_error(s.where + ": its frame rate (" + rt::detail::cell(m.model->fps) + " fps) differs from the first row's (" +
                              rt::detail::cell(methods.front().model->fps) + " fps)");
        methods.push_back(std::move(m));
    }
    if (methods.empty()) throw usage_error("no rows left: every optional row's model file is missing");
    // The first row gives the standing head top and the frame rate (copied: methods grows below).
    const auto ref_model = methods.front().model;
    const std::string ref_file = methods.front().model_file, ref_name = methods.front().name;

    // Baselines: from the model of a chosen row (default: the first row whose model takes the
    // paper's inputs, 17 rotations + 50 sensor cells; else the first row). The training frames
    // are rebuilt with that model's inputs (sensor, locomotion) and outputs (contacts).
    const Method* base = nullptr;
    const std::string base_name = nn_of ? *nn_of : cfg.nearest_neighbour.value_or("");
    for (const auto& m : methods) {
        if (!base_name.empty() ? m.name == base_name
                               : m.model->with_sensor && m.model->input_size() == rt::upper_joint_count * m.model->values_per_joint + rt::Sensor::cell_count) {
            base = &m;
            break;
        }
    }
    if (!base_name.empty() && !base) throw usage_error("--nearest-neighbour-of / nearest_neighbour: no row named '" + base_name + "'");
    if (!base) base = &methods.front();
    const auto base_model = base->model;
    const std::string base_file = base->model_file, base_row = base->name;

    rt::EvalTakeOptions to;
    const auto mf = em::io::read_model_file(ref_file);
    if (mf.metadata.extra.contains("standing_head_top") && mf.metadata.extra["standing_head_top"].is_number())
        to.standing_head_top = mf.metadata.extra["standing_head_top"].get<double>();
    to.crouch_copies = !no_crouch;
    to.seed = seed;
    rt::BvhInputOptions op;
    op.fps = ref_model->fps;
    op.scale = scale;

    // Clips: the folder's BVH files sorted (as `envmotion dataset build` sorts them), then the split.
    std::vector<std::filesystem::path> files, chosen;
    if (!no_dev) {
        const std::string bvh_dir = *bvh_opt;
        if (!std::filesystem::is_directory(bvh_dir)) throw em::io_error(bvh_dir + ": not a folder of BVH files");
        for (const auto& e : std::filesystem::directory_iterator(bvh_dir))
            if (e.path().extension() == ".bvh") files.push_back(e.path());
        std::sort(files.begin(), files.end());
        if (files.empty()) throw em::io_error(bvh_dir + ": no .bvh files");
        const auto splits = em::dataset::file_splits(files.size(), seed, dev_fraction);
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
    }
    const bool want_nn = !no_nn_flag && cfg.nn && !files.empty();
    nlohmann::ordered_json nn_info;  // report.json "nearest_neighbour": what its frames were built from
    std::string nn_built_from;       // the same in words (stderr, report.md)
    if (want_nn) {
        // The base model's training data (same split and defaults as `envmotion dataset build`), train rows only.
        const auto tn = std::chrono::steady_clock::now();
        em::dataset::DatasetOptions dso;
        dso.scale = scale;
        dso.fps = base_model->fps;
        dso.seed = seed;
        dso.dev_fraction = dev_fraction;
        dso.encoding = base_model->encoding;
        dso.with_sensor = base_model->with_sensor;
        dso.locomotion = !base_model->locomotion_inputs.empty();
        dso.ceiling_behind = base_model->uses_ceiling_behind;
        dso.ceiling_drop = base_model->uses_ceiling_drop;
        dso.crouch_for_lowest_ceiling = !dso.ceiling_drop;  // as `dataset build --ceiling-drop`
        dso.contacts = base_model->has_contacts;
        // A model file that records its dataset's build options (training.dataset, since stop 41)
        // gets its frames rebuilt with them (mirror, speed copies, crouch targets, ...); the split
        // stays this evaluation's, so its dev clips are not among them.
        const bool recorded_options = base_model->training_dataset.is_object();
        nn_built_from = recorded_options ? "the dataset options its model file records (training.dataset)" : "dataset build's defaults for the model's inputs";
        if (recorded_options)
            dso = em::dataset::options_from_build_record(base_model->training_dataset, dso, base->model_file + ": metadata field 'training.dataset'");
        std::cerr << "nearest neighbour: building the training frames of " << base_row << " from " << files.size() << " files ("
                  << nn_built_from << ")...\n";
        const auto ds = em::dataset::build_dataset(files, dso);
        if (ds.input_dim != base_model->input_size() || ds.target_dim != base_model->output_size()) {
            skipped.push_back("nearest neighbour (the dataset rebuilt for row '" + base->name + "' has " + std::to_string(ds.input_dim) +
                              " -> " + std::to_string(ds.target_dim) + " values, its model " + std::to_string(base_model->input_size()) +
                              " -> " + std::to_string(base_model->output_size()) + ")");
        } else {
            Method nn;
            nn.name = "nearest neighbour";
            nn.model = base_model->with_network(rt::nearest_neighbour_network(*base_model, ds), "nearest neighbour");
            nn.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tn).count();
            methods.push_back(std::move(nn));
            std::size_t nn_frames = 0;
            for (const auto& t : ds.takes) nn_frames += t.split == "train" ? t.frames : 0;
            nn_info = {{"base_row", base_row},
                       {"train_frames", nn_frames},
                       {"dataset_options", recorded_options ? "recorded in the model file (training.dataset)" : "dataset build's defaults for the model's inputs"},
                       {"mirror", dso.mirror},
                       {"time_warps", dso.time_warps},
                       {"crouch_for_lowest_ceiling", dso.crouch_for_lowest_ceiling},
                       {"crouch_ceiling_margin_m", dso.crouch_ceiling_margin}};
        }
    }
    const bool want_mean = !no_mean_flag && cfg.mean_lower_body && !chosen.empty();
    if (want_mean) {
        Method mean;
        mean.name = "mean lower body";
        mean.recorded = false;
        methods.push_back(std::move(mean));
    }

    rt::EvalOptions eo;
    eo.standing_head_top = to.standing_head_top;
    const auto timed = [](Method& m, auto&& fn) {
        const auto ts = std::chrono::steady_clock::now();
        auto r = fn();
        m.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count();
        return r;
    };
    std::map<std::string, std::vector<rt::EvalMetrics>> per_method, per_method_upright, per_method_crouch, per_method_recorded,
        per_method_walk;
    std::vector<std::string> walk_clips;
    nlohmann::ordered_json takes_json = nlohmann::ordered_json::array();
    std::size_t total_frames = 0;
    for (std::size_t ci = 0; ci < chosen.size(); ++ci) {
        const auto& file = chosen[ci];
        auto clip = em::dataset::align_path_to_z(em::dataset::prepare_clip<double>(file, scale, ref_model->fps));
        std::optional<em::sensor::Scene<double>> given;
        if (scenes_dir) {
            const auto sf = std::filesystem::path(*scenes_dir) / (file.stem().string() + ".json");
            if (std::filesystem::exists(sf)) given = em::io::read_scene_json<double>(sf);
        }
        auto tko = to;
        tko.seed = seed * 1000003 + ci;
        const auto takes = rt::make_eval_takes(clip, file.stem().string(), tko, given ? &*given : nullptr);
        const auto cat = categories.find(file.stem().string());
        const bool walk = cat != categories.end() && cat->second == "upright-walk";
        if (walk) walk_clips.push_back(file.stem().string());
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
            for (auto& m : methods) {
                const auto pred = timed(m, [&] {
                    return m.model ? rt::run_model_on_take(*m.model, take, op, m.sensor_off, m.driver) : rt::mean_lower_body_on_take(*base_model, take);
                });
                auto metrics = rt::evaluate(s, groups, pred.view(), gt.view(), ctx, eo);
                if (m.counterfactual) {
                    const auto off = timed(m, [&] { return rt::run_model_on_take(*m.model, take, op, true, m.driver); });
                    metrics.counterfactual = rt::counterfactual(s, groups, pred.view(), off.view(), gt.view(), ctx.ceiling, eo.head);
                }
                mj[m.name] = rt::to_json(metrics);
                per_method[m.name].push_back(metrics);
                (take.variant == "crouch" ? per_method_crouch : per_method_upright)[m.name].push_back(metrics);
                if (walk && take.variant != "crouch") per_method_walk[m.name].push_back(metrics);
            }
            tj["methods"] = mj;
            takes_json.push_back(tj);
            total_frames += take.target.frames();
            std::cerr << "  " << take.name << ": " << take.target.frames() << " frames\n";
        }
    }

    // Recorded-input takes: no ground truth; the model's own skeleton with a head-top End Site.
    nlohmann::ordered_json recorded_json = nlohmann::ordered_json::array();
    std::size_t recorded_frames = 0;
    DriveInputOptions dio;
    for (const auto& r : recorded_specs) {
        auto src = load_input(r.input, dio, ref_model->fps);
        auto scene = load_scene(r.scene.empty() ? std::nullopt : std::optional<std::string>(r.scene));
        em::runtime::RootPath path = em::runtime::RootPath::straight(0.0);
        try {
            path = em::runtime::parse_path_spec(r.path);
        } catch (const em::invalid_argument& e) {
            throw usage_error(r.where + ": " + e.what());
        }
        const auto take = rt::make_recorded_take(r.name, std::move(src), std::move(scene), std::move(path), to.standing_head_top);
        rt::EvalContext ctx;
        ctx.fps = take.fps;
        ctx.expected_crouch = take.expected_crouch;
        ctx.ceiling = take.ceiling;
        ctx.root = take.root;
        ctx.stop_frame = take.stop_frame;
        std::size_t under = 0;
        for (double c : take.ceiling) under += std::isfinite(c) ? 1 : 0;
        nlohmann::ordered_json tj;
        tj["take"] = r.name;
        tj["input"] = r.input;
        tj["scene"] = r.scene;
        tj["path"] = r.path;
        tj["frames"] = take.frames();
        tj["ceiling_frames"] = under;
        tj["stop_frame"] = take.stop_frame ? nlohmann::ordered_json(*take.stop_frame) : nlohmann::ordered_json(nullptr);
        nlohmann::ordered_json mj = nlohmann::ordered_json::object();
        for (auto& m : methods) {
            if (!m.model || !m.recorded) continue;
            const auto s = rt::model_skeleton_with_head_top(*m.model);
            const auto pred = timed(m, [&] {
                if (!m.sensor_off) return rt::run_model_on_recorded(*m.model, take, m.driver);
                auto src2 = take.source;
                src2.rewind();
                rt::AvatarDriver d(m.model, m.driver);
                d.set_scene(std::make_shared<const rt::SceneIndex>(take.scene));
                d.force_sensor(0.0f);
                return rt::motion_from_drive(rt::drive(d, src2, take.path));
            });
            const auto metrics = rt::evaluate_motion(s, pred.view(), ctx, eo);
            mj[m.name] = rt::to_json(metrics);
            per_method_recorded[m.name].push_back(metrics);
        }
        tj["methods"] = mj;
        recorded_json.push_back(tj);
        recorded_frames += take.frames();
        std::cerr << "  recorded " << r.name << ": " << take.frames() << " frames\n";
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
    const auto all = table(per_method), upright = table(per_method_upright), crouch = table(per_method_crouch),
               recorded = table(per_method_recorded), walks = table(per_method_walk);
    std::vector<rt::AblationRow> ablation;
    for (const auto& m : methods) {
        const auto find = [&](const std::vector<rt::NamedMetrics>& v) {
            for (const auto& x : v)
                if (x.name == m.name) return x.metrics;
            return rt::EvalMetrics{};
        };
        if (per_method.count(m.name)) ablation.push_back({m.name, find(all), find(upright), find(crouch), find(walks)});
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    std::filesystem::create_directories(out);
    nlohmann::ordered_json report;
    report["model"] = ref_file;
    nlohmann::ordered_json rows_json = nlohmann::ordered_json::array();
    for (const auto& m : methods) {
        // The filter and foot-lock settings the row ran (the model's declared ones with the row's
        // options on top), and what the model file declares (metadata extra.smoothing / foot_lock).
        const bool declares = m.model && m.model->smoothing.has_value();
        const auto* fl = m.model && m.model->foot_lock ? &*m.model->foot_lock : nullptr;
        rows_json.push_back({{"name", m.name},
                             {"model", m.model_file},
                             {"options", m.options},
                             {"model_declares_filter", declares},
                             {"smoothing", m.model && m.driver.smoothing.enabled ? nlohmann::ordered_json(rt::detail::smoothing_to_json(m.driver.smoothing))
                                                                                 : nlohmann::ordered_json(nullptr)},
                             {"model_declares_foot_lock", fl ? nlohmann::ordered_json(rt::detail::foot_lock_to_json(*fl)) : nlohmann::ordered_json(nullptr)},
                             {"foot_lock", m.model && m.driver.foot_lock.enabled ? nlohmann::ordered_json(rt::detail::foot_lock_to_json(m.driver.foot_lock))
                                                                                 : nlohmann::ordered_json(nullptr)},
                             {"seconds", std::round(m.seconds * 100) / 100}});
    }
    report["rows"] = rows_json;
    report["skipped_rows"] = skipped;
    report["baselines_from"] = base_row;
    report["nearest_neighbour"] = nn_info;
    report["config"] = config_file ? nlohmann::ordered_json(*config_file) : nlohmann::ordered_json(nullptr);
    report["bvh"] = bvh_opt ? nlohmann::ordered_json(*bvh_opt) : nlohmann::ordered_json(nullptr);
    report["split"] = clips_opt ? std::string("--clips") : split;
    report["seed"] = seed;
    report["dev_fraction"] = dev_fraction;
    nlohmann::ordered_json cl = nlohmann::ordered_json::array();
    for (const auto& c : chosen) cl.push_back(c.filename().string());
    report["clips"] = cl;
    report["frames"] = total_frames;
    report["recorded_frames"] = recorded_frames;
    report["standing_head_top_m"] = to.standing_head_top;
    report["all"] = rt::to_json(std::span<const rt::NamedMetrics>(all));
    report["upright_takes"] = rt::to_json(std::span<const rt::NamedMetrics>(upright));
    report["manifest"] = manifest_opt ? nlohmann::ordered_json(*manifest_opt) : nlohmann::ordered_json(nullptr);
    report["walk_clips"] = walk_clips;
    report["upright_walk_takes"] = rt::to_json(std::span<const rt::NamedMetrics>(walks));
    report["crouch_takes"] = rt::to_json(std::span<const rt::NamedMetrics>(crouch));
    report["recorded_takes"] = rt::to_json(std::span<const rt::NamedMetrics>(recorded));
    report["takes"] = takes_json;
    report["recorded"] = recorded_json;
    report["seconds"] = seconds;
    std::ofstream(std::filesystem::path(out) / "report.json") << report.dump(1) << "\n";

    std::ostringstream md;
    md << "# envmotion eval\n\n- rows:";
    for (std::size_t i = 0; i < methods.size(); ++i) {
        const auto& m = methods[i];
        md << (i ? "; " : " ") << "**" << m.name << "**";
        if (!m.model_file.empty()) md << " = `" << m.model_file << "`";
        if (!m.options.empty()) {
            md << " with";
            for (const auto& o : m.options) md << " `" << o << "`";
        }
        if (m.model && !m.model_file.empty())
            md << " (" << m.model->network->kernel() << (m.model->smoothing ? "; the file declares its output filter" : "")
               << (m.model->foot_lock ? "; the file declares foot-lock settings " + rt::detail::foot_lock_to_json(*m.model->foot_lock).dump() : "")
               << ")";
    }
    md << "\n";
    if (!skipped.empty()) {
        md << "- not run:";
        for (const auto& s : skipped) md << " " << s << ";";
        md << "\n";
    }
    if (!chosen.empty()) {
        md << "- clips: " << chosen.size() << " from `" << *bvh_opt << "` (" << (clips_opt ? std::string("--clips") : "split " + split) << ", seed "
           << seed << ", dev fraction " << dev_fraction << "): ";
        for (std::size_t i = 0; i < chosen.size(); ++i) md << (i ? ", " : "") << chosen[i].stem().string();
        md << "\n- upright walks (category 'upright-walk' in " << (manifest_opt ? "`" + *manifest_opt + "`" : std::string("no manifest")) << "): ";
        for (std::size_t i = 0; i < walk_clips.size(); ++i) md << (i ? ", " : "") << walk_clips[i];
        if (walk_clips.empty()) md << "none";
        md << "\n- takes: " << takes_json.size() << " (" << total_frames << " frames at " << ref_model->fps
           << " fps); each clip upright in a generated scene"
           << (no_crouch ? "" : " and, when it walks >= 1.5 s, a crouched copy under a ceiling " + rt::detail::cell(to.ceiling_below_head) + " m below the standing head top")
           << "\n- input: the virtual seated operator (spine upright, 4 mm jitter, dropouts, seed 1), no delay; path = the target's root trajectory\n"
           << "- predictions are retargeted onto each clip's own skeleton (errors measure pose, not body proportions)\n"
           << "- baselines from **" << base_row << "** (`" << base_file << "`): nearest neighbour over its training frames"
           << (nn_info.is_object() ? " (" + std::to_string(nn_info["train_frames"].get<std::size_t>()) + " frames, rebuilt with " +
                                         nn_built_from + ")"
                                   : std::string())
           << "; mean lower body = upper body from the ground truth, lower body, root rotation and height from the training mean\n";
    }
    if (!recorded_json.empty())
        md << "- recorded-input takes: " << recorded_json.size() << " (" << recorded_frames << " frames), no ground truth (table below)\n";
    md << "\n";
    if (!ablation.empty()) {
        md << "## Ablation (dev split): the issue-13 definitions\n\n"
           << rt::ablation_table(std::span<const rt::AblationRow>(ablation)) << "\n"
           << "Definitions (`runtime/metrics.hpp`): lower MPJPE = hips-relative (Hips subtracted, turned about +Y so "
              "RightUpLeg->LeftUpLeg lies on +X, prediction and ground truth alike), mean over the 8 leg joints LeftUpLeg..LeftToeBase and "
              "the right ones; skating = % of frame pairs (f-1, f) whose lower toe at frame f is within 5 cm of the clip's lowest toe "
              "height and moves > 0.3 m/s horizontally between f-1 and f; toe speed = median of that toe's speed over all pairs; jitter "
              "= mean |third difference| x 30^3 over joints and frames; ceiling penetration = % of frames under a ceiling with the head "
              "joint + 0.10 m above its underside; posture = head top below the standing head top - 0.10 m = crouched, against the "
              "take's expected label; crouched under ceiling / upright in open = takes whose label is right in more than half of their "
              "ceiling / open frames; onset lag = first frame of >= 5 crouched frames minus the first frame under the ceiling (negative = "
              "early); exit lag = first frame of >= 5 upright frames after it minus the first frame past the ceiling (positive = stays "
              "down past the edge; a take still down at its end counts its frames past the edge, the least its lag can be); lower-body lag = shift (+-10 frames) maximising the cross-correlation of the hips-relative leg "
              "positions (positive = late).\n\n";
    }
    if (!recorded.empty()) {
        md << "## Recorded input (no ground truth)\n\n" << rt::recorded_table(std::span<const rt::NamedMetrics>(recorded)) << "\n"
           << "Per take: lowest-toe median speed (m/s) / skating (%) / toe speed from 1 s after the stop (m/s) / ceiling penetration (%) "
              "/ crouched under the ceiling (c) or not (-), per row.\n\n| take | input | scene | path | frames | under ceiling | stop frame |";
        for (const auto& m : methods)
            if (m.model && m.recorded) md << " " << m.name << " |";
        md << "\n|---|---|---|---|---:|---:|---:|";
        for (const auto& m : methods)
            if (m.model && m.recorded) md << "---|";
        md << "\n";
        for (const auto& t : recorded_json) {
            md << "| " << t["take"].get<std::string>() << " | `" << std::filesystem::path(t["input"].get<std::string>()).filename().string() << "` | "
               << (t["scene"].get<std::string>().empty() ? std::string("none") : std::filesystem::path(t["scene"].get<std::string>()).stem().string())
               << " | `" << t["path"].get<std::string>() << "` | " << t["frames"].get<std::size_t>() << " | " << t["ceiling_frames"].get<std::size_t>()
               << " | " << (t["stop_frame"].is_null() ? std::string("-") : std::to_string(t["stop_frame"].get<std::size_t>())) << " |";
            for (const auto& m : methods) {
                if (!m.model || !m.recorded) continue;
                const auto& d = t["methods"][m.name]["definitions"];
                md << " " << num(d["lowest_toe_speed_m_per_s"]["predicted"]["median"]) << " / " << pct(d["foot_skating"]["predicted"]["share"])
                   << " / " << num(d["stop_toe_speed_m_per_s"]["predicted"]["median"], 3) << " / "
                   << pct(d["ceiling_penetration"]["predicted"]["share"]) << " / "
                   << (d["takes"]["ceiling"].get<std::size_t>() == 0 ? "n/a" : d["takes"]["crouched"].get<std::size_t>() ? "c" : "-") << " |";
            }
            md << "\n";
        }
        md << "\n";
    }
    if (!all.empty()) {
        md << "## All takes (the earlier measures)\n\n" << rt::markdown_table(std::span<const rt::NamedMetrics>(all)) << "\n";
        md << "## Per take: MPJPE all (cm) and posture accuracy (%)\n\n| take | frames |";
        for (const auto& m : methods) md << " " << m.name << " |";
        md << " posture " << methods[0].name << " | posture ground truth |\n|---|---:|";
        for (std::size_t i = 0; i < methods.size() + 2; ++i) md << "---:|";
        md << "\n";
        for (const auto& t : takes_json) {
            md << "| " << t["take"].get<std::string>() << " | " << t["frames"].get<std::size_t>() << " |";
            for (const auto& m : methods) md << " " << num(t["methods"][m.name]["mpjpe_cm"]["all"]) << " |";
            const auto& p = t["methods"][methods[0].name]["posture"];
            md << " " << pct(p["predicted"]["accuracy"]) << " | " << pct(p["ground_truth"]["accuracy"]) << " |\n";
        }
        md << "\n";
        if (!crouch.empty()) md << "## Crouch takes (ceiling over the walking middle)\n\n" << rt::markdown_table(std::span<const rt::NamedMetrics>(crouch)) << "\n";
        if (!upright.empty()) md << "## Upright takes\n\n" << rt::markdown_table(std::span<const rt::NamedMetrics>(upright)) << "\n";
    }
    md << "Evaluated in " << rt::detail::cell(seconds) << " s (driving per row:";
    for (std::size_t i = 0; i < methods.size(); ++i) md << (i ? ", " : " ") << methods[i].name << " " << rt::detail::cell(methods[i].seconds, 1, 1) << " s";
    md << ").\n";
    std::ofstream(std::filesystem::path(out) / "report.md") << md.str();
    std::cout << md.str() << "\nwrote " << (std::filesystem::path(out) / "report.md").string() << " and "
              << (std::filesystem::path(out) / "report.json").string() << "\n";
    return 0;
}

const Register r_eval{
    {"eval", "evaluate models (with driver options) and baselines on held-out clips and recorded input: the ablation table",
     "usage: envmotion eval --out REPORT_DIR [--config FILE.json] [--model [NAME=]M.emw[:OPTION,...] ...]\n"
     "                      [--baseline M2.emw ...] [--bvh DIR] [--recorded 'INPUT[|SCENE[|PATH]]' ...]\n"
     "                      [--scale S] [--split dev|train|all] [--seed N] [--dev-fraction F] [--clips A,B,...]\n"
     "                      [--scenes DIR] [--manifest FILE.csv] [--data-dir DIR] [--nearest-neighbour-of NAME] [--no-crouch]\n"
     "                      [--no-nearest-neighbour] [--no-mean-lower-body] [--no-recorded] [--no-dev]\n\n"
     "Rows: each --model is a model file with driver options (NAME defaults to the file's stem; options after the\n"
     "last ':', comma-separated: foot-lock, no-foot-lock, safety-net (= clearance), no-safety-net, smoothing,\n"
     "no-smoothing, network-only (the three post-network stages off; each is on by default), ground=clamp|none,\n"
     "no-ground, min-confidence=X, crouch-below=M, smooth-cutoff=HZ / smooth-beta=B / smooth-lag=X / smooth-dcutoff=HZ / no-two-tap (the One-Euro filter of the\n"
     "rotations; height-cutoff=HZ / height-beta=B / height-dcutoff=HZ the root height's), lock-blend-in=N / lock-blend-out=N / swing-clearance=M / lock-max-stretch=X /\n"
     "lock-max-root-distance=M / step-frames=N / step-height=M / step-lift-share=X / no-step-land / support-speed=V / no-support-during-step / no-support-fallback / no-heel-off (the foot lock),\n"
     "foot-lock.FIELD=VALUE (any foot-lock field by its C++ name, e.g. foot-lock.contact_on=0.5; `envmotion nn foot-lock`), clearance.FIELD=VALUE\n"
     "(a numeric safety-net field by its C++ name, e.g. clearance.max_rate=0.4), sensor-off (every sensor cell 0), no-counterfactual, no-recorded);\n"
     "each --baseline M2.emw is a row without options (the driver's defaults). Or a config\n"
     "(examples/eval/ablation.json): {\"bvh\": DIR, \"manifest\": CSV, \"rows\": [{\"name\", \"model\", \"options\": [...], \"optional\": bool}],\n"
     "\"recorded\": [{\"name\", \"input\", \"scene\", \"path\"}], \"nearest_neighbour\": ROW | false, \"mean_lower_body\": bool};\n"
     "its paths are relative to the config's folder, \"$DATA/...\" under --data-dir (default ENVMOTION_DATA_DIR or\n"
     "../shared/data); an optional row whose model file is missing is skipped (and listed). --model rows replace the\n"
     "config's rows; --recorded takes add to its takes. Baselines: nearest neighbour over the training frames and mean\n"
     "lower body, from the --nearest-neighbour-of row's model (default: the first row with the paper's 101 inputs).\n\n"
     "Dev takes: for each clip of DIR in the split (`envmotion dataset build`'s split by file: sorted names, --seed,\n"
     "--dev-fraction; default the dev clips of seed 1): the virtual seated operator's input (spine upright), an upright\n"
     "take in a generated scene and a crouched copy under a ceiling over its walking middle (or one take in\n"
     "DIR_SCENES/<clip>.json when --scenes has it). Recorded takes: INPUT (Kinect v2 recording, upper-body CSV) along\n"
     "PATH (straight:SPEED[:HEADING_DEG] or polyline:SPEED:X,Z;X,Z;...) through SCENE (none: no boxes).\n\n"
     "Upright walks: the upright takes of clips whose category is 'upright-walk' in --manifest (a CSV with the columns\n"
     "'file' and 'category'; default: manifest.csv beside the BVH folder, config \"manifest\") get their own MPJPE column.\n\n"
     "Measures: the issue-13 definitions (hips-relative lower-body MPJPE, lowest-toe skating and speed, toe speed from\n"
     "1 s after the path stops, jitter, ceiling penetration of the head joint + 0.10 m, crouch onset/exit lag, the\n"
     "lower body's cross-correlation lag, takes crouched under the ceiling / upright in the open) in the ablation table\n"
     "and the recorded-input table; and the earlier ones: MPJRE, MPJPE, foot skating (foot below 5 cm moving > 2.5 cm\n"
     "per frame), posture accuracy, head-top penetration, the sensor-off counterfactual.\n"
     "Writes REPORT_DIR/report.md and REPORT_DIR/report.json (per take and combined).",
     {"no-crouch", "no-nearest-neighbour", "no-mean-lower-body", "no-recorded", "no-dev"},
     eval_cmd}};

}  // namespace
