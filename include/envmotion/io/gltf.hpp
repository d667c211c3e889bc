// glTF 2.0 export of a motion clip: joint nodes, a skin, a small skinned bone mesh, one animation.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_IO_GLTF_HPP
#define ENVMOTION_IO_GLTF_HPP

#include <envmotion/error.hpp>
#include <envmotion/io/detail/text.hpp>
#include <envmotion/math/vec3.hpp>
#include <envmotion/skeleton/pose.hpp>
#include <envmotion/skeleton/skeleton.hpp>
#include <envmotion/version.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace envmotion::io {

/// What write_gltf / format_gltf emit besides the joints and the animation.
struct GltfOptions {
    /// Multiplies every offset and translation: clip units -> metres (0.056444 for CMU BVH).
    double scale = 1.0;
    /// Emit a skinned mesh (a flat-shaded octahedron along every bone, bound rigidly to the
    /// bone's parent joint) so viewers draw a figure. Without it the file holds the joint nodes,
    /// the skin's joints and inverse bind matrices, and the animation, but no mesh node uses the
    /// skin (glTF only binds a skin through a mesh node), so viewers show an empty scene.
    bool mesh = true;
    /// Octahedron half-width as a fraction of the bone's length.
    double bone_width = 0.12;
    /// Name of the animation, the scene and (suffixed) the skin and mesh.
    std::string name = "envmotion";
};

namespace detail {

/// The JSON part of a glTF document (buffers[0] not yet set) and its binary buffer.
struct GltfDocument {
    nlohmann::ordered_json json;
    std::string bin;
};

/// Standard base64 (RFC 4648, with '=' padding).
inline std::string base64(std::string_view bytes) {
    static constexpr char k[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    out.reserve((bytes.size() + 2) / 3 * 4);
    std::size_t i = 0;
    for (; i + 2 < bytes.size(); i += 3) {
        const std::uint32_t v = (std::uint32_t(static_cast<unsigned char>(bytes[i])) << 16) |
                                (std::uint32_t(static_cast<unsigned char>(bytes[i + 1])) << 8) |
                                std::uint32_t(static_cast<unsigned char>(bytes[i + 2]));
        out += k[(v >> 18) & 63];
        out += k[(v >> 12) & 63];
        out += k[(v >> 6) & 63];
        out += k[v & 63];
    }
    const std::size_t rest = bytes.size() - i;
    if (rest > 0) {
        std::uint32_t v = std::uint32_t(static_cast<unsigned char>(bytes[i])) << 16;
        if (rest == 2) v |= std::uint32_t(static_cast<unsigned char>(bytes[i + 1])) << 8;
        out += k[(v >> 18) & 63];
        out += k[(v >> 12) & 63];
        out += rest == 2 ? k[(v >> 6) & 63] : '=';
        out += '=';
    }
    return out;
}

/// Little-endian binary buffer writer (glTF buffers are little-endian whatever the host is).
class GltfBin {
public:
    std::string bytes;

    void u32(std::uint32_t v) {
        for (int s = 0; s < 32; s += 8) bytes += static_cast<char>((v >> s) & 0xFFu);
    }
    void u16(std::uint16_t v) {
        bytes += static_cast<char>(v & 0xFFu);
        bytes += static_cast<char>((v >> 8) & 0xFFu);
    }
    void f32(float v) {
        std::uint32_t u = 0;
        std::memcpy(&u, &v, sizeof u);
        u32(u);
    }
    void align4() {
        while (bytes.size() % 4 != 0) bytes += '\0';
    }
};

/// Builds the document; `F` frames at times f * frame_time, translations scaled by opt.scale.
template <class T>
GltfDocument build_gltf(const skeleton::Clip<T>& clip, const GltfOptions& opt) {
    using json = nlohmann::ordered_json;
    using V = math::Vec3<double>;
    if (!(opt.scale > 0.0) || !std::isfinite(opt.scale))
        ENVMOTION_THROW(invalid_argument, "gltf: scale must be a finite number > 0, found " + std::to_string(opt.scale));
    if (!(opt.bone_width > 0.0) || !std::isfinite(opt.bone_width))
        ENVMOTION_THROW(invalid_argument,
                        "gltf: bone_width must be a finite number > 0, found " + std::to_string(opt.bone_width));
    if (clip.joints() == 0) ENVMOTION_THROW(invalid_argument, "gltf: the clip has no skeleton (0 joints)");
    const auto& skel = clip.skeleton();
    const std::size_t J = skel.size();
    const std::size_t F = clip.frames();
    if (J > 65535) ENVMOTION_THROW(invalid_argument, "gltf: " + std::to_string(J) + " joints, at most 65535 fit JOINTS_0 (u16)");
    const double s = opt.scale;
    auto scaled = [s](const math::Vec3<T>& v) { return V(double(v.x()) * s, double(v.y()) * s, double(v.z()) * s); };

    GltfDocument doc;
    json& g = doc.json;
    GltfBin bin;
    json buffer_views = json::array();
    json accessors = json::array();

    // A buffer view over bytes appended by `fill`, 4-byte aligned; returns its index.
    auto add_view = [&](auto&& fill, bool vertex_attribute) {
        bin.align4();
        const std::size_t begin = bin.bytes.size();
        fill();
        json v;
        v["buffer"] = 0;
        v["byteOffset"] = begin;
        v["byteLength"] = bin.bytes.size() - begin;
        if (vertex_attribute) v["target"] = 34962;  // ARRAY_BUFFER
        buffer_views.push_back(v);
        return buffer_views.size() - 1;
    };
    auto add_accessor = [&](std::size_t view, std::size_t byte_offset, int component, std::size_t count,
                            const char* type) {
        json a;
        a["bufferView"] = view;
        if (byte_offset != 0) a["byteOffset"] = byte_offset;
        a["componentType"] = component;
        a["count"] = count;
        a["type"] = type;
        accessors.push_back(a);
        return accessors.size() - 1;
    };
    auto min_max = [](const std::vector<std::array<float, 3>>& pts) {
        std::array<double, 3> lo{}, hi{};
        for (int k = 0; k < 3; ++k) {
            lo[static_cast<std::size_t>(k)] = std::numeric_limits<double>::infinity();
            hi[static_cast<std::size_t>(k)] = -std::numeric_limits<double>::infinity();
        }
        for (const auto& p : pts)
            for (std::size_t k = 0; k < 3; ++k) {
                lo[k] = std::min(lo[k], double(p[k]));
                hi[k] = std::max(hi[k], double(p[k]));
            }
        return std::array<json, 2>{json(lo), json(hi)};
    };

    g["asset"] = {{"version", "2.0"}, {"generator", std::string("envmotion ") + ENVMOTION_VERSION_STRING},
                  {"extras", {{"scale", s}, {"frame_time", double(clip.frame_time())}, {"frames", F}}}};

    // Joint nodes: TRS of the rest pose (translation = offset x scale, identity rotation).
    json nodes = json::array();
    for (std::size_t j = 0; j < J; ++j) {
        json n;
        n["name"] = skel.name(j);
        const V t = scaled(skel.offset(j));
        n["translation"] = {float(t.x()), float(t.y()), float(t.z())};
        const auto kids = skel.children(j);
        if (!kids.empty()) n["children"] = kids;
        nodes.push_back(n);
    }
    // World rest positions (rotations are identity at rest, so world = sum of offsets), computed
    // from the float node translations so the inverse bind matrices match the nodes exactly.
    std::vector<V> rest(J);
    for (std::size_t j = 0; j < J; ++j) {
        const auto& tr = nodes[j]["translation"];
        const V t(tr[0].get<double>(), tr[1].get<double>(), tr[2].get<double>());
        rest[j] = skel.parent(j) < 0 ? t : rest[static_cast<std::size_t>(skel.parent(j))] + t;
    }

    // Skin: joints = the joint nodes, inverse bind matrices = inverse rest world transforms
    // (pure translations), column-major MAT4.
    const std::size_t ibm_view = add_view(
        [&] {
            for (std::size_t j = 0; j < J; ++j) {
                for (int c = 0; c < 3; ++c)
                    for (int r = 0; r < 4; ++r) bin.f32(r == c ? 1.0f : 0.0f);
                bin.f32(float(-rest[j].x()));
                bin.f32(float(-rest[j].y()));
                bin.f32(float(-rest[j].z()));
                bin.f32(1.0f);
            }
        },
        false);
    const std::size_t ibm_acc = add_accessor(ibm_view, 0, 5126, J, "MAT4");
    json joint_list = json::array();
    for (std::size_t j = 0; j < J; ++j) joint_list.push_back(j);
    g["skins"] = json::array({{{"name", opt.name + "_skin"}, {"inverseBindMatrices", ibm_acc}, {"skeleton", 0}, {"joints", joint_list}}});

    // Bone mesh: one octahedron per bone segment (joint -> child, joint -> End Site) in bind space,
    // 8 flat triangles (24 vertices, non-indexed), every vertex bound to the segment's joint.
    std::vector<std::array<float, 3>> pos, nrm;
    std::vector<std::uint16_t> owner;
    if (opt.mesh) {
        auto octahedron = [&](std::size_t j, const V& a, const V& seg) {
            const double len = seg.norm();
            if (!(len > 1e-9 * s) || !std::isfinite(len)) return;
            const V d = seg / len;
            V u = (std::abs(d.x()) < 0.9 ? V(1, 0, 0) : V(0, 1, 0)).cross(d).normalized();
            const V v = d.cross(u);
            const double w = opt.bone_width * len;
            const V tip = a + seg;
            const V mid = a + d * (0.2 * len);
            const std::array<V, 4> ring{mid + u * w, mid + v * w, mid - u * w, mid - v * w};
            const V centre = mid;
            auto tri = [&](V p0, V p1, V p2) {
                V n = (p1 - p0).cross(p2 - p0);
                if (n.dot((p0 + p1 + p2) / 3.0 - centre) < 0) {
                    std::swap(p1, p2);
                    n = -n;
                }
                n.normalize();
                for (const V* p : {&p0, &p1, &p2}) {
                    pos.push_back({float(p->x()), float(p->y()), float(p->z())});
                    nrm.push_back({float(n.x()), float(n.y()), float(n.z())});
                    owner.push_back(static_cast<std::uint16_t>(j));
                }
            };
            for (std::size_t i = 0; i < 4; ++i) {
                tri(a, ring[i], ring[(i + 1) % 4]);
                tri(tip, ring[(i + 1) % 4], ring[i]);
            }
        };
        for (std::size_t j = 0; j < J; ++j) {
            for (std::size_t c : skel.children(j)) octahedron(j, rest[j], rest[c] - rest[j]);
            if (skel.has_end_site(j)) octahedron(j, rest[j], scaled(skel.end_site(j)));
        }
    }
    json scene_nodes = json::array({0});
    if (!pos.empty()) {
        const std::size_t nv = pos.size();
        const std::size_t pv = add_view([&] { for (const auto& p : pos) for (float x : p) bin.f32(x); }, true);
        const std::size_t nvw = add_view([&] { for (const auto& p : nrm) for (float x : p) bin.f32(x); }, true);
        const std::size_t jv = add_view([&] { for (auto o : owner) { bin.u16(o); bin.u16(0); bin.u16(0); bin.u16(0); } }, true);
        const std::size_t wv = add_view([&] { for (std::size_t i = 0; i < nv; ++i) { bin.f32(1); bin.f32(0); bin.f32(0); bin.f32(0); } }, true);
        const std::size_t pa = add_accessor(pv, 0, 5126, nv, "VEC3");
        const auto mm = min_max(pos);
        accessors[pa]["min"] = mm[0];
        accessors[pa]["max"] = mm[1];
        const std::size_t na = add_accessor(nvw, 0, 5126, nv, "VEC3");
        const std::size_t ja = add_accessor(jv, 0, 5123, nv, "VEC4");
        const std::size_t wa = add_accessor(wv, 0, 5126, nv, "VEC4");
        json prim;
        prim["attributes"] = {{"POSITION", pa}, {"NORMAL", na}, {"JOINTS_0", ja}, {"WEIGHTS_0", wa}};
        prim["material"] = 0;
        prim["mode"] = 4;  // TRIANGLES
        g["materials"] = json::array({{{"name", opt.name + "_bones"},
                                       {"pbrMetallicRoughness",
                                        {{"baseColorFactor", {0.8, 0.8, 0.8, 1.0}}, {"metallicFactor", 0.0}, {"roughnessFactor", 0.7}}}}});
        g["meshes"] = json::array({{{"name", opt.name + "_bones"}, {"primitives", json::array({prim})}}});
        nodes.push_back({{"name", opt.name + "_mesh"}, {"mesh", 0}, {"skin", 0}});
        scene_nodes.push_back(nodes.size() - 1);
    }

    // Animation: frame times, per joint a rotation (x, y, z, w; sign-continuous over time so that
    // shortest-path and naive slerp agree), translations for the root and position-channel joints.
    if (F > 0) {
        std::vector<float> times(F);
        for (std::size_t f = 0; f < F; ++f) times[f] = float(double(f) * double(clip.frame_time()));
        const std::size_t tv = add_view([&] { for (float t : times) bin.f32(t); }, false);
        const std::size_t ta = add_accessor(tv, 0, 5126, F, "SCALAR");
        accessors[ta]["min"] = {double(times.front())};
        accessors[ta]["max"] = {double(times.back())};
        std::vector<std::size_t> translated;
        for (std::size_t j = 0; j < J; ++j)
            if (j == 0 || skel.parent(j) < 0 || skel.has_position_channels(j)) translated.push_back(j);
        std::size_t out_view = 0;
        out_view = add_view(
            [&] {
                for (std::size_t j = 0; j < J; ++j) {
                    std::array<double, 4> prev{0, 0, 0, 1};
                    for (std::size_t f = 0; f < F; ++f) {
                        const auto q = clip.rotations(f)[j];
                        const double n = std::sqrt(double(q.x()) * double(q.x()) + double(q.y()) * double(q.y()) +
                                                   double(q.z()) * double(q.z()) + double(q.w()) * double(q.w()));
                        if (!(n > 0) || !std::isfinite(n))
                            ENVMOTION_THROW(invalid_argument, "gltf: frame " + std::to_string(f) + ", joint '" + skel.name(j) +
                                                                  "': rotation is not a finite non-zero quaternion");
                        std::array<double, 4> c{double(q.x()) / n, double(q.y()) / n, double(q.z()) / n, double(q.w()) / n};
                        const double dot = c[0] * prev[0] + c[1] * prev[1] + c[2] * prev[2] + c[3] * prev[3];
                        if (f > 0 && dot < 0)
                            for (auto& x : c) x = -x;
                        prev = c;
                        for (double x : c) bin.f32(float(x));
                    }
                }
                for (std::size_t j : translated)
                    for (std::size_t f = 0; f < F; ++f) {
                        const V t = scaled(clip.translations(f)[j]);
                        bin.f32(float(t.x()));
                        bin.f32(float(t.y()));
                        bin.f32(float(t.z()));
                    }
            },
            false);
        json samplers = json::array();
        json channels = json::array();
        auto add_channel = [&](std::size_t node, const char* path, std::size_t output) {
            samplers.push_back({{"input", ta}, {"interpolation", "LINEAR"}, {"output", output}});
            channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", node}, {"path", path}}}});
        };
        for (std::size_t j = 0; j < J; ++j)
            add_channel(j, "rotation", add_accessor(out_view, j * F * 16, 5126, F, "VEC4"));
        for (std::size_t k = 0; k < translated.size(); ++k)
            add_channel(translated[k], "translation", add_accessor(out_view, J * F * 16 + k * F * 12, 5126, F, "VEC3"));
        g["animations"] = json::array({{{"name", opt.name}, {"channels", channels}, {"samplers", samplers}}});
    }

    g["scene"] = 0;
    g["scenes"] = json::array({{{"name", opt.name}, {"nodes", scene_nodes}}});
    g["nodes"] = std::move(nodes);
    g["accessors"] = std::move(accessors);
    g["bufferViews"] = std::move(buffer_views);
    bin.align4();
    doc.bin = std::move(bin.bytes);
    return doc;
}

}  // namespace detail

/// The clip as a self-contained .gltf (JSON; the binary buffer embedded as a base64 data URI).
///
/// Layout: nodes 0..J-1 are the joints in skeleton order (name = joint name, translation = rest
/// offset x scale, identity rotation, children = the skeleton's children; node 0 is the root and
/// the scene's first node); skin 0 lists them with inverse bind matrices of the rest pose; with
/// `opt.mesh` node J holds a skinned bone mesh. Animation 0 has, per joint, a LINEAR rotation
/// channel (x, y, z, w: the clip's local rotations, sign-continuous over frames) and, for the root
/// and joints with position channels, a translation channel (the clip's local translations x
/// scale); sampler input = frame times f x frame_time seconds. glTF and envmotion agree on
/// conventions (metres, +Y up, right-handed, local rotation then translation in the parent's
/// frame), so FK over the nodes gives skeleton::clip_positions x scale.
template <class T>
std::string format_gltf(const skeleton::Clip<T>& clip, const GltfOptions& opt = {}) {
    auto doc = detail::build_gltf(clip, opt);
    doc.json["buffers"] = nlohmann::ordered_json::array(
        {{{"byteLength", doc.bin.size()}, {"uri", "data:application/octet-stream;base64," + detail::base64(doc.bin)}}});
    return doc.json.dump() + "\n";
}

/// The same document as a binary .glb (12-byte header, JSON chunk padded with spaces, BIN chunk
/// padded with zeros), returned as bytes.
template <class T>
std::string format_glb(const skeleton::Clip<T>& clip, const GltfOptions& opt = {}) {
    auto doc = detail::build_gltf(clip, opt);
    doc.json["buffers"] = nlohmann::ordered_json::array({{{"byteLength", doc.bin.size()}}});
    std::string text = doc.json.dump();
    while (text.size() % 4 != 0) text += ' ';
    detail::GltfBin out;
    const std::size_t total = 12 + 8 + text.size() + 8 + doc.bin.size();
    if (total > std::numeric_limits<std::uint32_t>::max())
        ENVMOTION_THROW(invalid_argument, "gltf: the .glb would be " + std::to_string(total) + " bytes, more than 4 GiB");
    out.u32(0x46546C67u);  // "glTF"
    out.u32(2);
    out.u32(static_cast<std::uint32_t>(total));
    out.u32(static_cast<std::uint32_t>(text.size()));
    out.u32(0x4E4F534Au);  // "JSON"
    out.bytes += text;
    out.u32(static_cast<std::uint32_t>(doc.bin.size()));
    out.u32(0x004E4942u);  // "BIN\0"
    out.bytes += doc.bin;
    return std::move(out.bytes);
}

/// Writes format_glb when `out` ends in ".glb" (any case), else format_gltf. Throws io_error
/// when the file cannot be written.
template <class T>
void write_gltf(const skeleton::Clip<T>& clip, const std::filesystem::path& out, const GltfOptions& opt = {}) {
    std::string ext = out.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    detail::write_file(out, ext == ".glb" ? format_glb(clip, opt) : format_gltf(clip, opt));
}

}  // namespace envmotion::io

#endif
