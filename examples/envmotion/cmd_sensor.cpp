// `envmotion sensor`: evaluate the environment sensor in a scene (JSON, table, SVG) or along a BVH clip (CSV).
// SPDX-License-Identifier: MIT
#include "cli.hpp"

#include <envmotion/io/bvh.hpp>
#include <envmotion/io/csv.hpp>
#include <envmotion/io/scene_json.hpp>
#include <envmotion/sensor/broad_phase.hpp>
#include <envmotion/sensor/cube_grid.hpp>
#include <envmotion/sensor/scene_view.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

using namespace envmotion_cli;
namespace em = envmotion;

namespace {

using Grid = em::sensor::DefaultGrid;
using V = em::math::Vec3<float>;

V parse_vec3(const std::string& text, const std::string& name) {
    const auto v = Args::to_numbers(text, "--" + name);
    if (v.size() != 3) throw usage_error("--" + name + ": expected x,y,z, found '" + text + "'");
    return V(float(v[0]), float(v[1]), float(v[2]));
}

V vec3_option(Args& a, const std::string& name, const V& fallback) {
    const auto o = a.option(name);
    return o ? parse_vec3(*o, name) : fallback;
}

Grid::Layout layout_options(Args& a) {
    Grid::Layout l;
    l.cell_edge = float(a.number("cell-edge", double(l.cell_edge)));
    l.center_offset = vec3_option(a, "offset", l.center_offset);
    if (const auto o = a.option("layers")) {
        std::vector<std::string> parts;
        std::size_t b = 0;
        while (true) {
            const std::size_t e = o->find(',', b);
            parts.push_back(o->substr(b, e == std::string::npos ? std::string::npos : e - b));
            if (e == std::string::npos) break;
            b = e + 1;
        }
        if (parts.size() != Grid::layers)
            throw usage_error("--layers: expected " + std::to_string(Grid::layers) + " ranges BOTTOM:TOP, found '" + *o + "'");
        for (std::size_t i = 0; i < parts.size(); ++i) {
            const auto r = Args::to_numbers(parts[i], "--layers", ':');
            if (r.size() != 2) throw usage_error("--layers: expected BOTTOM:TOP, found '" + parts[i] + "'");
            l.layers[i] = {float(r[0]), float(r[1])};
        }
    }
    try {
        l.validate();
    } catch (const em::invalid_argument& e) {
        throw usage_error(e.what());
    }
    return l;
}

em::sensor::ValueMode mode_option(Args& a) {
    const std::string m = a.option("mode").value_or("binary");
    if (m == "binary") return em::sensor::ValueMode::binary;
    if (m == "graded") return em::sensor::ValueMode::graded;
    throw usage_error("--mode: expected binary or graded, found '" + m + "'");
}

/// A float as the shortest decimal that reads back to it (so 0.4f prints as 0.4).
nlohmann::ordered_json num(float v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", double(v));
    for (int p = 1; p <= 9; ++p) {
        char t[32];
        std::snprintf(t, sizeof t, "%.*g", p, double(v));
        if (std::strtof(t, nullptr) == v) {
            std::snprintf(buf, sizeof buf, "%s", t);
            break;
        }
    }
    return nlohmann::ordered_json::parse(buf);
}

nlohmann::ordered_json layout_json(const Grid& g, em::sensor::ValueMode mode) {
    const auto& l = g.layout();
    nlohmann::ordered_json j;
    j["grid"] = {Grid::columns, Grid::rows, Grid::layers};
    j["cell_edge"] = num(l.cell_edge);
    j["center_offset"] = {num(l.center_offset.x()), num(l.center_offset.y()), num(l.center_offset.z())};
    nlohmann::ordered_json layers = nlohmann::ordered_json::array();
    for (const auto& r : l.layers) layers.push_back({num(r.bottom), num(r.top)});
    j["layers"] = layers;
    j["mode"] = std::string(em::sensor::to_string(mode));
    j["order"] = "index = (layer * rows + row) * columns + column; column 0 = avatar's right (-x), "
                 "row 0 = rear (-z), layer 0 = bottom";
    return j;
}

void print_table(const Grid& g, const std::array<float, Grid::cell_count>& values) {
    for (std::size_t layer = Grid::layers; layer-- > 0;) {
        const auto& r = g.layout().layers[layer];
        std::printf("layer %zu (%.2f-%.2f m above the root), seen from above: front row at the top, "
                    "the avatar's left on the left\n",
                    layer, double(r.bottom), double(r.top));
        for (std::size_t row = Grid::rows; row-- > 0;) {
            std::printf("  ");
            for (std::size_t col = Grid::columns; col-- > 0;)  // column 0 is the avatar's right
                std::printf(" %4.2f", double(values[Grid::index(col, row, layer)]));
            std::printf("\n");
        }
    }
}

int sensor_cmd(Args& a) {
    const std::string scene_path = a.required("scene");
    const auto root_opt = a.option("root");
    const auto heading_opt = a.option("heading");
    const double heading = a.number("heading", 0.0);
    const auto mode = mode_option(a);
    const bool json = a.flag("json");
    const auto svg = a.option("svg");
    const auto bvh = a.option("bvh");
    const auto out = a.option("out");
    const double scale = a.number("scale", 1.0);
    const auto layout = layout_options(a);
    a.finish();
    if (!std::isfinite(heading)) throw usage_error("--heading: expected a finite number of degrees");
    if (!(scale > 0.0) || !std::isfinite(scale)) throw usage_error("--scale: expected a positive number");
    if (bvh && (root_opt || heading_opt || json || svg))
        throw usage_error("--bvh takes the root path from the clip: do not combine it with --root, --heading, --json or --svg");
    if (bvh && !out) throw usage_error("--bvh needs --out values.csv");
    if (!bvh && out) throw usage_error("--out writes per-frame values along a clip: it needs --bvh");

    const auto scene = em::io::read_scene_json<float>(scene_path);
    const em::sensor::BoxBvh<float> broad(scene.boxes());
    Grid grid(layout);
    std::array<float, Grid::cell_count> values{};
    const float floor_y = scene.floor_height().value_or(0.0f);

    if (bvh) {
        const auto clip = em::io::read_bvh<double>(*bvh);
        const auto& sk = clip.skeleton();
        const auto need = [&](const char* name) {
            const auto j = sk.find(name);
            if (!j)
                ENVMOTION_THROW(invalid_argument, *bvh + ": expected joints Hips, LeftUpLeg and RightUpLeg for the root path, "
                                                         "found no joint '" + name + "'");
            return *j;
        };
        const std::size_t hips = need("Hips"), lul = need("LeftUpLeg"), rul = need("RightUpLeg");
        const std::size_t J = clip.joints(), F = clip.frames();
        std::vector<em::math::Vec3<double>> pos(F * J);
        em::skeleton::clip_positions(clip, std::span<em::math::Vec3<double>>(pos));
        em::io::CsvTable t;
        t.columns = {"frame", "time", "root_x", "root_y", "root_z", "heading_deg"};
        // Appended rather than "c" + std::to_string(i): GCC 12 at -O3 reports that operator+ as a
        // memcpy overflow (-Wstringop-overflow / -Warray-bounds false positive) once this file is
        // inlined together with others in the CLI's unity batch.
        for (std::size_t i = 0; i < Grid::cell_count; ++i) t.columns.push_back(std::string(1, 'c').append(std::to_string(i)));
        for (std::size_t f = 0; f < F; ++f) {
            const auto h = pos[f * J + hips] * scale;
            const auto across = (pos[f * J + lul] - pos[f * J + rul]) * scale;  // the avatar's left
            const em::math::Vec3<double> fwd = across.cross(em::math::Vec3<double>::UnitY());
            const double hd = std::atan2(fwd.x(), fwd.z());
            const V root(float(h.x()), floor_y, float(h.z()));
            grid.place(em::sensor::Placement<float>::from_heading(root, float(hd)));
            grid.update(broad, values, mode);
            std::vector<double> row{double(f), double(f) * clip.frame_time(), double(root.x()), double(root.y()),
                                    double(root.z()), hd * 180.0 / em::math::pi<double>};
            for (float v : values) row.push_back(double(v));
            t.rows.push_back(std::move(row));
        }
        em::io::write_csv_table(t, *out);
        std::cerr << "wrote " << *out << ": " << F << " frames x " << Grid::cell_count << " cells (" << to_string(mode)
                  << "), root on the floor at y = " << floor_y << ", heading from the hips\n";
        return 0;
    }

    if (!root_opt) throw usage_error("missing required option --root (or --bvh)");
    const V root = parse_vec3(*root_opt, "root");
    const auto placement = em::sensor::Placement<float>::from_heading_deg(root, float(heading));
    grid.place(placement);
    grid.update(broad, values, mode);

    if (svg) {
        em::sensor::scene_view_svg(scene, grid, std::span<const float, Grid::cell_count>(values)).save(*svg);
        std::cerr << "wrote " << *svg << "\n";
    }
    if (json) {
        nlohmann::ordered_json j;
        j["layout"] = layout_json(grid, mode);
        j["root"] = {num(root.x()), num(root.y()), num(root.z())};
        j["heading"] = heading;
        nlohmann::ordered_json cells = nlohmann::ordered_json::array();
        for (std::size_t i = 0; i < Grid::cell_count; ++i) {
            const auto o = grid.cell(i);
            nlohmann::ordered_json c;
            c["center"] = {num(o.center.x()), num(o.center.y()), num(o.center.z())};
            c["half"] = {num(o.half.x()), num(o.half.y()), num(o.half.z())};
            c["heading"] = heading;
            c["value"] = num(values[i]);
            cells.push_back(std::move(c));
        }
        j["cells"] = std::move(cells);
        std::cout << j.dump() << "\n";
    } else if (!svg) {
        print_table(grid, values);
    }
    return 0;
}

const Register r_sensor{
    {"sensor", "evaluate the environment sensor in a scene (JSON, table, SVG, or CSV along a BVH clip)",
     "usage: envmotion sensor --scene S.json --root x,y,z [--heading DEG] [--mode binary|graded] [--json] [--svg OUT.svg]\n"
     "       envmotion sensor --scene S.json --bvh CLIP.bvh [--scale S] --out values.csv [--mode binary|graded]\n\n"
     "--scene S.json       scene of named boxes in metres (see docs/sensor.md)\n"
     "--root x,y,z         avatar root on the floor, metres, world frame (+Y up)\n"
     "--heading DEG        yaw about +Y in degrees; 0 faces +Z, 90 faces +X (default 0)\n"
     "--mode M             binary (1 = cell overlaps a box, touching counts) or graded (1 - d/r); default binary\n"
     "--json               print {\"layout\":{...},\"root\":[...],\"heading\":deg,\"cells\":[{\"center\",\"half\",\"heading\",\"value\"}...]}\n"
     "                     in world frame and cell order (index = (layer*5 + row)*5 + column)\n"
     "--svg OUT.svg        draw top views (one per layer) and a side view along the heading\n"
     "--bvh CLIP.bvh       per-frame values along the clip's root path: Hips projected to the floor\n"
     "                     (scene floor_height, else 0), heading from the hips (LeftUpLeg - RightUpLeg) x +Y\n"
     "--scale S            BVH units -> metres (0.056444 for the CMU files; default 1)\n"
     "--out values.csv     with --bvh: frame,time,root_x,root_y,root_z,heading_deg,c0..c49\n"
     "--cell-edge E        cell edge in metres (default 0.4)\n"
     "--layers A:B,C:D     the two layers' height ranges above the root (default 1.1:1.5,1.5:1.9)\n"
     "--offset x,y,z       grid centre offset from the root in the avatar frame (default 0,0,0)\n\n"
     "Without --json or --svg, prints the values as a table per layer.",
     {"json"},
     sensor_cmd}};

}  // namespace
