// glTF export: document structure, buffer sizes, sample values and FK round trips on real clips.
// SPDX-License-Identifier: MIT
#include <envmotion/io/bvh.hpp>
#include <envmotion/io/gltf.hpp>
#include <envmotion/skeleton/clip_ops.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>

#include "test_support.hpp"

#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <string>
#include <vector>

using namespace envmotion;
using json = nlohmann::json;
using V = math::Vec3<double>;
using Q = math::Quat<double>;

namespace {

const char* kTinyGltfSource =
    "HIERARCHY\n"
    "ROOT root\n"
    "{\n"
    "  OFFSET 0 0 0\n"
    "  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
    "  JOINT arm\n"
    "  {\n"
    "    OFFSET 1 0 0\n"
    "    CHANNELS 3 Zrotation Yrotation Xrotation\n"
    "    End Site\n"
    "    {\n"
    "      OFFSET 2 0 0\n"
    "    }\n"
    "  }\n"
    "}\n"
    "MOTION\n"
    "Frames: 3\n"
    "Frame Time: 0.5\n"
    "0 0 0 0 0 0 0 0 0\n"
    "10 20 30 90 0 0 0 0 90\n"
    "10 20 30 -90 0 0 0 0 0\n";

// An independent base64 decoder (the writer's encoder is not reused).
std::string unbase64(const std::string& text) {
    auto val = [](char c) -> int {
        if (c >= 'A' && c <= 'Z') return c - 'A';
        if (c >= 'a' && c <= 'z') return c - 'a' + 26;
        if (c >= '0' && c <= '9') return c - '0' + 52;
        if (c == '+') return 62;
        if (c == '/') return 63;
        return -1;
    };
    REQUIRE(text.size() % 4 == 0);
    std::string out;
    bool valid = true;
    for (std::size_t i = 0; i < text.size(); i += 4) {
        int v[4];
        int n = 0;
        for (int k = 0; k < 4; ++k) {
            const char c = text[i + static_cast<std::size_t>(k)];
            if (c == '=') {
                v[k] = 0;
            } else {
                v[k] = val(c);
                valid = valid && v[k] >= 0;
                ++n;
            }
        }
        const std::uint32_t w = (std::uint32_t(v[0]) << 18) | (std::uint32_t(v[1]) << 12) | (std::uint32_t(v[2]) << 6) | std::uint32_t(v[3]);
        out += static_cast<char>((w >> 16) & 0xFF);
        if (n > 2) out += static_cast<char>((w >> 8) & 0xFF);
        if (n > 3) out += static_cast<char>(w & 0xFF);
    }
    REQUIRE_MESSAGE(valid, "not base64 text");
    return out;
}

std::uint32_t le32(const std::string& b, std::size_t at) {
    if (at + 4 > b.size()) FAIL("read past the end: byte " << at << " of " << b.size());
    std::uint32_t v = 0;
    for (int k = 3; k >= 0; --k) v = (v << 8) | static_cast<unsigned char>(b[at + static_cast<std::size_t>(k)]);
    return v;
}

/// A parsed .gltf with its decoded buffer and typed accessor reads.
struct Gltf {
    json j;
    std::string bin;

    explicit Gltf(const std::string& text) : j(json::parse(text)) {
        REQUIRE(j["buffers"].size() == 1);
        const std::string uri = j["buffers"][0]["uri"].get<std::string>();
        const std::string prefix = "data:application/octet-stream;base64,";
        REQUIRE(uri.rfind(prefix, 0) == 0);
        bin = unbase64(uri.substr(prefix.size()));
        REQUIRE(bin.size() == j["buffers"][0]["byteLength"].get<std::size_t>());
    }
    Gltf(json doc, std::string b) : j(std::move(doc)), bin(std::move(b)) {}

    static std::size_t components(const std::string& type) {
        static const std::map<std::string, std::size_t> n{{"SCALAR", 1}, {"VEC3", 3}, {"VEC4", 4}, {"MAT4", 16}};
        return n.at(type);
    }
    /// Accessor a as doubles (float or u16 components), row per element.
    std::vector<std::vector<double>> read(std::size_t a) const {
        const json& acc = j["accessors"][a];
        const json& view = j["bufferViews"][acc["bufferView"].get<std::size_t>()];
        const std::size_t comp = acc["componentType"].get<int>() == 5126 ? 4 : 2;
        const std::size_t nc = components(acc["type"].get<std::string>());
        const std::size_t count = acc["count"].get<std::size_t>();
        const std::size_t start = view["byteOffset"].get<std::size_t>() + acc.value("byteOffset", std::size_t(0));
        CHECK(start % comp == 0);
        CHECK(acc.value("byteOffset", std::size_t(0)) + count * nc * comp <= view["byteLength"].get<std::size_t>());
        REQUIRE(start + count * nc * comp <= bin.size());
        std::vector<std::vector<double>> rows(count, std::vector<double>(nc));
        for (std::size_t e = 0; e < count; ++e)
            for (std::size_t c = 0; c < nc; ++c) {
                const std::size_t at = start + (e * nc + c) * comp;
                if (comp == 4) {
                    const std::uint32_t u = le32(bin, at);
                    float f = 0;
                    std::memcpy(&f, &u, 4);
                    rows[e][c] = f;
                } else {
                    rows[e][c] = static_cast<unsigned char>(bin[at]) | (static_cast<unsigned char>(bin[at + 1]) << 8);
                }
            }
        return rows;
    }
    /// Animation channel output accessor for (node, path), or -1.
    long channel(std::size_t node, const std::string& path) const {
        const json& an = j["animations"][0];
        for (const auto& c : an["channels"])
            if (c["target"]["node"].get<std::size_t>() == node && c["target"]["path"] == path)
                return an["samplers"][c["sampler"].get<std::size_t>()]["output"].get<long>();
        return -1;
    }
};

/// World transforms of the joint nodes at frame f, from the glTF nodes and animation alone.
std::vector<Eigen::Affine3d> gltf_fk(const Gltf& g, std::size_t joints, std::size_t f) {
    std::vector<int> parent(g.j["nodes"].size(), -1);
    for (std::size_t n = 0; n < g.j["nodes"].size(); ++n)
        for (const auto& c : g.j["nodes"][n].value("children", json::array())) parent[c.get<std::size_t>()] = static_cast<int>(n);
    std::vector<Eigen::Affine3d> world(joints);
    for (std::size_t n = 0; n < joints; ++n) {
        const json& node = g.j["nodes"][n];
        V t(node["translation"][0].get<double>(), node["translation"][1].get<double>(), node["translation"][2].get<double>());
        Q q = Q::Identity();
        if (long a = g.channel(n, "translation"); a >= 0) {
            const auto r = g.read(static_cast<std::size_t>(a))[f];
            t = V(r[0], r[1], r[2]);
        }
        if (long a = g.channel(n, "rotation"); a >= 0) {
            const auto r = g.read(static_cast<std::size_t>(a))[f];
            q = Q(r[3], r[0], r[1], r[2]);  // glTF x, y, z, w; Eigen's constructor takes w first
        }
        Eigen::Affine3d local = Eigen::Translation3d(t) * q.normalized();
        REQUIRE(parent[n] < static_cast<int>(n));
        world[n] = parent[n] < 0 ? local : world[static_cast<std::size_t>(parent[n])] * local;
    }
    return world;
}

}  // namespace

TEST_CASE("gltf: base64 encoder, RFC 4648 test vectors") {
    CHECK(io::detail::base64("") == "");
    CHECK(io::detail::base64("f") == "Zg==");
    CHECK(io::detail::base64("fo") == "Zm8=");
    CHECK(io::detail::base64("foo") == "Zm9v");
    CHECK(io::detail::base64("foob") == "Zm9vYg==");
    CHECK(io::detail::base64("fooba") == "Zm9vYmE=");
    CHECK(io::detail::base64("foobar") == "Zm9vYmFy");
    const std::string all = [] { std::string s; for (int i = 0; i < 256; ++i) s += static_cast<char>(i); return s; }();
    CHECK(unbase64(io::detail::base64(all)) == all);
}

TEST_CASE("gltf: tiny clip, structure, accessor sizes and known samples") {
    const auto clip = io::parse_bvh<double>(kTinyGltfSource, "tiny.bvh");
    io::GltfOptions opt;
    opt.scale = 0.5;
    const Gltf g(io::format_gltf(clip, opt));
    const json& j = g.j;
    CHECK(j["asset"]["version"] == "2.0");
    CHECK(j["asset"]["generator"].get<std::string>().rfind("envmotion", 0) == 0);

    // Nodes: root, arm, mesh node; hierarchy and rest TRS.
    REQUIRE(j["nodes"].size() == 3);
    CHECK(j["nodes"][0]["name"] == "root");
    CHECK(j["nodes"][1]["name"] == "arm");
    CHECK(j["nodes"][0]["children"] == json::array({1}));
    CHECK(j["nodes"][1]["translation"] == json::array({0.5, 0.0, 0.0}));
    CHECK(j["nodes"][2]["skin"] == 0);
    CHECK(j["nodes"][2]["mesh"] == 0);
    CHECK(j["scenes"][j["scene"].get<std::size_t>()]["nodes"] == json::array({0, 2}));

    // Skin: joints = nodes 0, 1; inverse bind matrices translate by minus the rest positions.
    const json& skin = j["skins"][0];
    CHECK(skin["joints"] == json::array({0, 1}));
    const auto ibm = g.read(skin["inverseBindMatrices"].get<std::size_t>());
    REQUIRE(ibm.size() == 2);
    CHECK(ibm[1] == std::vector<double>{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, -0.5, 0, 0, 1});

    // Buffer views 4-byte aligned and inside the buffer.
    for (const auto& v : j["bufferViews"]) {
        CHECK(v["byteOffset"].get<std::size_t>() % 4 == 0);
        CHECK(v["byteLength"].get<std::size_t>() % 4 == 0);
        CHECK(v["byteOffset"].get<std::size_t>() + v["byteLength"].get<std::size_t>() <= g.bin.size());
    }

    // Mesh: two bones (root -> arm, arm -> End Site), 8 triangles each; POSITION min/max match.
    const json& prim = j["meshes"][0]["primitives"][0];
    const auto pos = g.read(prim["attributes"]["POSITION"].get<std::size_t>());
    CHECK(pos.size() == 2 * 8 * 3);
    const json& pa = j["accessors"][prim["attributes"]["POSITION"].get<std::size_t>()];
    for (std::size_t k = 0; k < 3; ++k) {
        double lo = 1e30, hi = -1e30;
        for (const auto& p : pos) { lo = std::min(lo, p[k]); hi = std::max(hi, p[k]); }
        CHECK(pa["min"][k].get<double>() == lo);
        CHECK(pa["max"][k].get<double>() == hi);
    }
    CHECK(pa["max"][0].get<double>() == doctest::Approx(1.5));  // End Site tip: (1 + 2) x 0.5
    const auto joints0 = g.read(prim["attributes"]["JOINTS_0"].get<std::size_t>());
    const auto weights0 = g.read(prim["attributes"]["WEIGHTS_0"].get<std::size_t>());
    CHECK(j["accessors"][prim["attributes"]["JOINTS_0"].get<std::size_t>()]["componentType"] == 5123);
    for (std::size_t v = 0; v < joints0.size(); ++v) {
        CHECK(joints0[v][0] == (v < 24 ? 0 : 1));
        CHECK(weights0[v] == std::vector<double>{1, 0, 0, 0});
    }
    for (const auto& n : g.read(prim["attributes"]["NORMAL"].get<std::size_t>()))
        CHECK(std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) == doctest::Approx(1.0).epsilon(1e-6));

    // Animation: 3 channels (2 rotations, root translation), times 0, 0.5, 1 with min/max.
    const json& an = j["animations"][0];
    CHECK(an["channels"].size() == 3);
    const std::size_t in = an["samplers"][0]["input"].get<std::size_t>();
    CHECK(g.read(in) == std::vector<std::vector<double>>{{0.0}, {0.5}, {1.0}});
    CHECK(j["accessors"][in]["min"] == json::array({0.0}));
    CHECK(j["accessors"][in]["max"] == json::array({1.0}));
    for (const auto& s : an["samplers"]) CHECK(s["interpolation"] == "LINEAR");
    CHECK(g.channel(1, "translation") == -1);
    const auto root_t = g.read(static_cast<std::size_t>(g.channel(0, "translation")));
    CHECK(root_t[1] == std::vector<double>{5, 10, 15});
    // Root frame 1: Z 90 degrees -> (0, 0, sin 45, cos 45); frame 2: Z -90 -> (0, 0, -sin 45, cos 45)
    // (dot with frame 1 is 0, so its sign is kept).
    const auto root_q = g.read(static_cast<std::size_t>(g.channel(0, "rotation")));
    const double h = std::sqrt(0.5);
    CHECK(root_q[0] == std::vector<double>{0, 0, 0, 1});
    CHECK(root_q[1][2] == doctest::Approx(h));
    CHECK(root_q[1][3] == doctest::Approx(h));
    CHECK(root_q[2][2] == doctest::Approx(-h));
    CHECK(root_q[2][3] == doctest::Approx(h));
}

TEST_CASE("gltf: rotation signs are kept continuous across frames") {
    auto clip = io::parse_bvh<double>(kTinyGltfSource, "tiny.bvh");
    // Frame 2's arm = -(frame 1's arm): the same rotation, opposite sign.
    clip.rotations(2)[1] = Q(-clip.rotations(1)[1].coeffs());
    const Gltf g(io::format_gltf(clip));
    const auto q = g.read(static_cast<std::size_t>(g.channel(1, "rotation")));
    for (std::size_t k = 0; k < 4; ++k) CHECK(q[2][k] == doctest::Approx(q[1][k]));
}

TEST_CASE("gltf: a float clip gives the same document as a double clip") {
    const Gltf d(io::format_gltf(io::parse_bvh<double>(kTinyGltfSource, "tiny.bvh")));
    const Gltf f(io::format_gltf(io::parse_bvh<float>(kTinyGltfSource, "tiny.bvh")));
    json a = d.j, b = f.j;
    a.erase("buffers");
    b.erase("buffers");
    CHECK(a == b);
    REQUIRE(d.bin.size() == f.bin.size());
    for (std::size_t acc = 0; acc < d.j["accessors"].size(); ++acc) {
        const auto x = d.read(acc), y = f.read(acc);
        for (std::size_t e = 0; e < x.size(); ++e)
            for (std::size_t c = 0; c < x[e].size(); ++c) CHECK(x[e][c] == doctest::Approx(y[e][c]).epsilon(1e-6));
    }
}

TEST_CASE("gltf: a clip without frames gives the skeleton, skin and mesh but no animation") {
    const auto tiny = io::parse_bvh<double>(kTinyGltfSource, "tiny.bvh");
    const skeleton::Clip<double> empty(tiny.skeleton_ptr(), 0.5, 0);
    const Gltf g(io::format_gltf(empty));
    CHECK_FALSE(g.j.contains("animations"));
    CHECK(g.j["nodes"].size() == 3);
    CHECK(g.j["skins"][0]["joints"] == json::array({0, 1}));
    CHECK(g.j["asset"]["extras"]["frames"] == 0);
}

TEST_CASE("gltf: glb container holds the same JSON and buffer") {
    const auto clip = io::parse_bvh<double>(kTinyGltfSource, "tiny.bvh");
    const std::string glb = io::format_glb(clip);
    const Gltf text(io::format_gltf(clip));
    CHECK(le32(glb, 0) == 0x46546C67u);
    CHECK(le32(glb, 4) == 2u);
    CHECK(le32(glb, 8) == glb.size());
    const std::uint32_t jlen = le32(glb, 12);
    CHECK(jlen % 4 == 0);
    CHECK(le32(glb, 16) == 0x4E4F534Au);
    const json j = json::parse(glb.substr(20, jlen));
    const std::uint32_t blen = le32(glb, 20 + jlen);
    CHECK(blen % 4 == 0);
    CHECK(le32(glb, 24 + jlen) == 0x004E4942u);
    CHECK(28 + jlen + blen == glb.size());
    CHECK(glb.substr(28 + jlen, blen) == text.bin);
    CHECK_FALSE(j["buffers"][0].contains("uri"));
    json a = j, b = text.j;
    a.erase("buffers");
    b.erase("buffers");
    CHECK(a == b);
}

TEST_CASE("gltf: write_gltf picks the container from the extension; errors") {
    const auto clip = io::parse_bvh<double>(kTinyGltfSource, "tiny.bvh");
    const auto dir = test::temp_dir("gltf");
    io::write_gltf(clip, dir / "a.gltf");
    io::write_gltf(clip, dir / "a.GLB");
    auto slurp = [](const std::filesystem::path& p) {
        std::ifstream f(p, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(f), {});
    };
    CHECK(slurp(dir / "a.gltf") == io::format_gltf(clip));
    CHECK(slurp(dir / "a.GLB") == io::format_glb(clip));

    io::GltfOptions bad;
    bad.scale = 0;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::format_gltf(clip, bad), "scale must be a finite number > 0");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::write_gltf(clip, dir / "missing" / "x.gltf"), "cannot open for writing");

    io::GltfOptions no_mesh;
    no_mesh.mesh = false;
    const Gltf g(io::format_gltf(clip, no_mesh));
    CHECK(g.j["nodes"].size() == 2);
    CHECK_FALSE(g.j.contains("meshes"));
    CHECK(g.j["skins"][0]["joints"] == json::array({0, 1}));
}

TEST_CASE("gltf: CMU clip, rotations equal the clip's, FK over the nodes equals clip_positions") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/07_01.bvh");
    const auto full = io::read_bvh<double>(path);
    const auto clip = skeleton::slice(full, 0, 120);  // one second at 120 fps keeps the test quick
    const double scale = 0.056444;
    io::GltfOptions opt;
    opt.scale = scale;
    const Gltf g(io::format_gltf(clip, opt));
    const std::size_t J = clip.joints(), F = clip.frames();
    REQUIRE(g.j["nodes"].size() == J + 1);
    for (std::size_t n = 0; n < J; ++n) CHECK(g.j["nodes"][n]["name"] == clip.skeleton().name(n));

    // Rotation samples: the clip's local rotations in x, y, z, w order (up to sign, float precision).
    double worst_q = 0;
    for (std::size_t n = 0; n < J; ++n) {
        const long a = g.channel(n, "rotation");
        REQUIRE(a >= 0);
        const auto rows = g.read(static_cast<std::size_t>(a));
        REQUIRE(rows.size() == F);
        for (std::size_t f = 0; f < F; ++f) {
            const auto& c = clip.rotations(f)[n].coeffs();  // Eigen stores x, y, z, w
            double plus = 0, minus = 0;
            for (int k = 0; k < 4; ++k) {
                plus = std::max(plus, std::abs(rows[f][static_cast<std::size_t>(k)] - c[k]));
                minus = std::max(minus, std::abs(rows[f][static_cast<std::size_t>(k)] + c[k]));
            }
            worst_q = std::max(worst_q, std::min(plus, minus));
            if (f > 0) {
                double dot = 0;
                for (std::size_t k = 0; k < 4; ++k) dot += rows[f][k] * rows[f - 1][k];
                CHECK(dot >= 0);
            }
        }
    }
    MESSAGE("max |glTF rotation sample - clip rotation| = " << worst_q);
    CHECK(worst_q < 1e-7);

    // Joints with translation channels: the root and every joint with position channels.
    for (std::size_t n = 0; n < J; ++n)
        CHECK((g.channel(n, "translation") >= 0) == (n == 0 || clip.skeleton().has_position_channels(n)));

    // FK over the glTF node TRS vs envmotion's FK, and skinning: a bone-tip vertex bound to joint j
    // goes through world_j x inverseBind_j to the child's world position.
    std::vector<V> pos(F * J);
    skeleton::clip_positions(clip, std::span<V>(pos));
    const auto ibm = g.read(g.j["skins"][0]["inverseBindMatrices"].get<std::size_t>());
    const json& prim = g.j["meshes"][0]["primitives"][0];
    const auto verts = g.read(prim["attributes"]["POSITION"].get<std::size_t>());
    const auto owner = g.read(prim["attributes"]["JOINTS_0"].get<std::size_t>());
    std::vector<V> rest(J);
    for (std::size_t n = 0; n < J; ++n) {
        const json& t = g.j["nodes"][n]["translation"];
        const V o(t[0].get<double>(), t[1].get<double>(), t[2].get<double>());
        rest[n] = clip.skeleton().parent(n) < 0 ? o : rest[static_cast<std::size_t>(clip.skeleton().parent(n))] + o;
    }
    double worst = 0, worst_skin = 0;
    std::size_t tips = 0;
    for (std::size_t f = 0; f < F; f += 7) {
        const auto world = gltf_fk(g, J, f);
        for (std::size_t n = 0; n < J; ++n) worst = std::max(worst, (world[n].translation() - pos[f * J + n] * scale).norm());
        for (std::size_t v = 0; v < verts.size(); ++v) {
            const V p(verts[v][0], verts[v][1], verts[v][2]);
            const auto j = static_cast<std::size_t>(owner[v][0]);
            for (std::size_t c : clip.skeleton().children(j)) {
                if ((p - rest[c]).norm() > 1e-9 || (rest[c] - rest[j]).norm() < 1e-6) continue;
                Eigen::Matrix4d m;
                for (int col = 0; col < 4; ++col)
                    for (int row = 0; row < 4; ++row) m(row, col) = ibm[j][static_cast<std::size_t>(col * 4 + row)];
                const Eigen::Vector4d skinned = world[j].matrix() * m * Eigen::Vector4d(p.x(), p.y(), p.z(), 1.0);
                worst_skin = std::max(worst_skin, (skinned.head<3>() - pos[f * J + c] * scale).norm());
                ++tips;
            }
        }
    }
    MESSAGE("glTF FK vs clip_positions: max " << worst << " m; skinned bone tips (" << tips << "): max " << worst_skin << " m");
    CHECK(tips > 0);
    CHECK(worst < 1e-4 * scale);
    CHECK(worst_skin < 1e-4 * scale);
}
