// Filmstrip SVG: well-formed XML (own checker and Python's parser), one group per sampled frame, known pixel mapping.
// SPDX-License-Identifier: MIT
#include <envmotion/io/bvh.hpp>
#include <envmotion/runtime/filmstrip.hpp>
#include <envmotion/runtime/metrics.hpp>
#include <envmotion/skeleton/clip_ops.hpp>
#include <envmotion/skeleton/skeleton_builder.hpp>

#include "test_support.hpp"

#include <cctype>
#include <cstdlib>
#include <set>
#include <string>
#include <vector>

using namespace envmotion;
using namespace envmotion::runtime;
using V = math::Vec3<double>;

namespace {

// A small XML well-formedness checker: one root element, properly nested and matching tags,
// quoted attributes with unique names, entities only from the XML five or numeric, no '<' in
// text or attribute values. Returns an empty string when well-formed, else what is wrong and where.
std::string xml_problem(const std::string& s) {
    std::vector<std::string> stack;
    std::size_t i = 0, roots = 0;
    const auto at = [&](std::size_t k) { return " at offset " + std::to_string(k); };
    const auto name_char = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == ':' || c == '.'; };
    const auto check_entities = [&](std::size_t a, std::size_t b) -> std::string {
        for (std::size_t k = a; k < b; ++k) {
            if (s[k] == '<') return "'<' in text or attribute" + at(k);
            if (s[k] != '&') continue;
            const auto semi = s.find(';', k);
            if (semi == std::string::npos || semi > b) return "unterminated entity" + at(k);
            const std::string ent = s.substr(k + 1, semi - k - 1);
            static const std::set<std::string> known{"amp", "lt", "gt", "quot", "apos"};
            if (!known.count(ent) && !(ent.size() > 1 && ent[0] == '#')) return "unknown entity &" + ent + ";" + at(k);
        }
        return {};
    };
    if (s.rfind("<?xml", 0) == 0) {
        i = s.find("?>");
        if (i == std::string::npos) return "unterminated XML declaration";
        i += 2;
    }
    while (i < s.size()) {
        const std::size_t lt = s.find('<', i);
        if (lt == std::string::npos) {
            if (auto e = check_entities(i, s.size()); !e.empty()) return e;
            if (s.find_first_not_of(" \n\r\t", i) != std::string::npos && stack.empty()) return "text after the root element";
            break;
        }
        if (auto e = check_entities(i, lt); !e.empty()) return e;
        if (stack.empty() && s.find_first_not_of(" \n\r\t", i) < lt) return "text outside the root element" + at(i);
        if (s.compare(lt, 4, "<!--") == 0) {
            const auto end = s.find("-->", lt);
            if (end == std::string::npos) return "unterminated comment" + at(lt);
            i = end + 3;
            continue;
        }
        std::size_t k = lt + 1;
        const bool closing = k < s.size() && s[k] == '/';
        if (closing) ++k;
        const std::size_t n0 = k;
        while (k < s.size() && name_char(s[k])) ++k;
        const std::string name = s.substr(n0, k - n0);
        if (name.empty()) return "tag without a name" + at(lt);
        if (closing) {
            while (k < s.size() && std::isspace(static_cast<unsigned char>(s[k]))) ++k;
            if (k >= s.size() || s[k] != '>') return "malformed end tag </" + name + at(lt);
            if (stack.empty() || stack.back() != name)
                return "end tag </" + name + "> does not match <" + (stack.empty() ? std::string("nothing") : stack.back()) + ">" + at(lt);
            stack.pop_back();
            i = k + 1;
            continue;
        }
        std::set<std::string> attrs;
        bool self_closing = false;
        for (;;) {
            while (k < s.size() && std::isspace(static_cast<unsigned char>(s[k]))) ++k;
            if (k >= s.size()) return "unterminated tag <" + name + at(lt);
            if (s[k] == '>') break;
            if (s[k] == '/') {
                if (k + 1 >= s.size() || s[k + 1] != '>') return "stray '/' in <" + name + at(k);
                self_closing = true;
                ++k;
                break;
            }
            const std::size_t a0 = k;
            while (k < s.size() && name_char(s[k])) ++k;
            const std::string an = s.substr(a0, k - a0);
            if (an.empty()) return "bad attribute in <" + name + at(k);
            if (!attrs.insert(an).second) return "duplicate attribute " + an + " in <" + name + at(a0);
            if (k >= s.size() || s[k] != '=') return "attribute " + an + " without '='" + at(k);
            ++k;
            if (k >= s.size() || (s[k] != '"' && s[k] != '\'')) return "unquoted attribute " + an + at(k);
            const char q = s[k];
            const auto end = s.find(q, k + 1);
            if (end == std::string::npos) return "unterminated attribute " + an + at(k);
            if (auto e = check_entities(k + 1, end); !e.empty()) return e;
            k = end + 1;
            if (k < s.size() && !std::isspace(static_cast<unsigned char>(s[k])) && s[k] != '>' && s[k] != '/')
                return "no space after attribute " + an + at(k);
        }
        if (stack.empty()) {
            if (++roots > 1) return "second root element <" + name + ">" + at(lt);
        }
        if (!self_closing) stack.push_back(name);
        i = k + 1;
    }
    if (!stack.empty()) return "unclosed element <" + stack.back() + ">";
    if (roots != 1) return "no root element";
    return {};
}

std::size_t count(const std::string& s, const std::string& needle) {
    std::size_t n = 0;
    for (auto p = s.find(needle); p != std::string::npos; p = s.find(needle, p + 1)) ++n;
    return n;
}

/// The figure group for frame f: the text from its opening tag to its closing tag.
std::string figure_group(const std::string& doc, std::size_t f, std::size_t from = 0) {
    const std::string open = "<g class=\"figure\" data-frame=\"" + std::to_string(f) + "\">";
    const auto a = doc.find(open, from);
    if (a == std::string::npos) return {};
    return doc.substr(a, doc.find("</g>", a) - a);
}

// Hips 0.9 m high walking along +Z at 0.05 m per frame; Spine 0.5 m above, Neck zero length, Head 0.3 m above; one leg.
struct Walker {
    skeleton::Skeleton<double> skel;
    std::vector<V> positions;
    std::size_t frames;
};

Walker walker(std::size_t frames) {
    skeleton::SkeletonBuilder<double> b;
    const auto hips = b.add_joint("Hips", std::nullopt, V::Zero(), {});
    const auto spine = b.add_joint("Spine", hips, V(0, 0.5, 0), {});
    const auto neck = b.add_joint("Neck", spine, V::Zero(), {});
    b.add_joint("Head", neck, V(0, 0.3, 0), {});
    const auto leg = b.add_joint("LeftLeg", hips, V(0.1, -0.5, 0), {});
    b.add_joint("LeftFoot", leg, V(0, -0.4, 0), {});
    Walker w{b.build(), {}, frames};
    for (std::size_t f = 0; f < frames; ++f) {
        const V root(0, 0.9, 0.05 * double(f));
        for (std::size_t j = 0; j < w.skel.size(); ++j) {
            V p = root;
            for (int k = static_cast<int>(j); k > 0; k = w.skel.parent(static_cast<std::size_t>(k))) p += w.skel.offset(static_cast<std::size_t>(k));
            w.positions.push_back(p);
        }
    }
    return w;
}

FilmstripOptions fixed_options() {
    FilmstripOptions o;
    o.every_k = 5;
    o.px_per_m = 100;
    o.title_px = 30;
    o.side_px = 20;
    o.footer_px = 34;
    o.height_range = std::array<double, 2>{-0.1, 2.0};
    o.distance_range = std::array<double, 2>{-0.5, 2.0};
    o.title = "open & closed <scene>";
    return o;
}

void check_python_parses(const std::string& doc, const std::string& name) {
    if (std::system("python3 -c 'import xml.etree.ElementTree' > /dev/null 2>&1") != 0) {
        MESSAGE("skipping the Python XML check: python3 not available");
        return;
    }
    const auto dir = test::temp_dir("filmstrip_" + name);
    const auto file = dir / "f.svg";
    test::write_text(file, doc);
    const std::string cmd = "python3 -c 'import sys, xml.etree.ElementTree as E; r = E.parse(sys.argv[1]).getroot(); "
                            "n = sum(1 for g in r.iter(\"{http://www.w3.org/2000/svg}g\") if g.get(\"class\") == \"figure\"); print(n)' '" +
                            file.string() + "' > '" + (dir / "n.txt").string() + "' 2>&1";
    REQUIRE(std::system(cmd.c_str()) == 0);
    CHECK(std::stoul(test::read_text(dir / "n.txt")) == count(doc, "class=\"figure\""));
}

}  // namespace

TEST_CASE("filmstrip: the XML checker itself rejects what it should") {
    CHECK(xml_problem("<a><b x=\"1\"/>t &amp; u</a>").empty());
    CHECK(xml_problem("<?xml version=\"1.0\"?>\n<a>\n</a>\n").empty());
    CHECK(!xml_problem("<a><b></a></b>").empty());
    CHECK(!xml_problem("<a>").empty());
    CHECK(!xml_problem("<a x=1/>").empty());
    CHECK(!xml_problem("<a x=\"1\" x=\"2\"/>").empty());
    CHECK(!xml_problem("<a>x & y</a>").empty());
    CHECK(!xml_problem("<a/><b/>").empty());
    CHECK(!xml_problem("<a t=\"<\"/>").empty());
}

TEST_CASE("filmstrip: one figure group per sampled frame, known pixel mapping, boxes across the path only") {
    const auto w = walker(23);
    sensor::Scene<double> scene;
    scene.add("low & beam", {{-1, 1.6, 1}, {1, 2.5, 2}});  // over the path
    scene.add("wall", {{2, 0, -1}, {2.2, 3, 5}});          // beside it
    const auto o = fixed_options();
    const std::string doc = filmstrip_svg(w.skel, std::span<const V>(w.positions), w.frames, scene, o);
    INFO(doc.substr(0, 2000));
    CHECK(xml_problem(doc) == "");
    CHECK(count(doc, "class=\"figure\"") == 5);
    for (std::size_t f : {0, 5, 10, 15, 20}) CHECK(!figure_group(doc, f).empty());
    CHECK(figure_group(doc, 1).empty());
    CHECK(figure_group(doc, 22).empty());
    CHECK(doc.find("open &amp; closed &lt;scene&gt;") != std::string::npos);

    // Hips at height 0.9, distance 0: x = 20 + (0 + 0.5) * 100 = 70, y = 30 + (2.0 - 0.9) * 100 = 140;
    // Spine at 1.4 m: y = 90. Frame 10: distance 0.5 -> x = 120.
    const auto g0 = figure_group(doc, 0);
    CHECK(g0.find("<line x1=\"70.00\" y1=\"140.00\" x2=\"70.00\" y2=\"90.00\"") != std::string::npos);
    // Leg: Hips -> LeftLeg (0.1 m to the side, 0.4 m high: same distance, y = 30 + 160 = 190).
    CHECK(g0.find("<line x1=\"70.00\" y1=\"140.00\" x2=\"70.00\" y2=\"190.00\"") != std::string::npos);
    // 4 bones (Hips-Spine, Head-Neck, Hips-LeftLeg, LeftLeg-LeftFoot); zero-length Spine-Neck skipped.
    CHECK(count(g0, "<line") == 4);
    // Head joint at 1.7 m, circle centre one radius above it along Neck->Head: 1.8 m -> y = 50, r = 10 px.
    CHECK(g0.find("<circle cx=\"70.00\" cy=\"50.00\" r=\"10.00\"") != std::string::npos);
    CHECK(figure_group(doc, 10).find("<line x1=\"120.00\" y1=\"140.00\" x2=\"120.00\" y2=\"90.00\"") != std::string::npos);

    // The beam: distance 1..2 -> x 170..270, height 1.6..2.5 -> y -20..70. The wall is not drawn.
    CHECK(doc.find("data-name=\"low &amp; beam\"") != std::string::npos);
    CHECK(doc.find("<rect x=\"170.00\" y=\"-20.00\" width=\"100.00\" height=\"90.00\"") != std::string::npos);
    CHECK(doc.find("data-name=\"wall\"") == std::string::npos);
    // Floor line at y = 0 -> pixel 230 across the plot (x 20 .. 270).
    CHECK(doc.find("<line x1=\"20.00\" y1=\"230.00\" x2=\"270.00\" y2=\"230.00\"") != std::string::npos);
    // Scale bar: 1 m = 100 px from the plot's left edge.
    CHECK(doc.find("<line x1=\"20.00\" y1=\"255.30\" x2=\"120.00\" y2=\"255.30\"") != std::string::npos);
    CHECK(doc.find(">1 m</text>") != std::string::npos);
    // Document size: 250 + 2 * 20 wide, 30 + 210 + 34 high.
    CHECK(doc.find("width=\"290.00\" height=\"274.00\"") != std::string::npos);

    // The layout says the same.
    const std::array<FilmstripPanel<double>, 1> panel{{{w.skel, std::span<const V>(w.positions), w.frames, scene, ""}}};
    const auto l = filmstrip_layout(std::span<const FilmstripPanel<double>>(panel), o);
    CHECK(l.sampled_frames == std::vector<std::size_t>{0, 5, 10, 15, 20});
    CHECK(l.viewport.map(0.0, 0.9)[0] == doctest::Approx(70));
    CHECK(l.viewport.map(0.0, 0.9)[1] == doctest::Approx(140));
    CHECK(l.forward[0] == doctest::Approx(0));
    CHECK(l.forward[1] == doctest::Approx(1));
    check_python_parses(doc, "single");
}

TEST_CASE("filmstrip: automatic ranges contain every figure; k = 1 and k > frames") {
    const auto w = walker(12);
    sensor::Scene<double> scene;
    auto o = FilmstripOptions{};
    o.every_k = 1;
    const std::string doc = filmstrip_svg(w.skel, std::span<const V>(w.positions), w.frames, scene, o);
    CHECK(xml_problem(doc) == "");
    CHECK(count(doc, "class=\"figure\"") == 12);
    const std::array<FilmstripPanel<double>, 1> panel{{{w.skel, std::span<const V>(w.positions), w.frames, scene, ""}}};
    const auto l = filmstrip_layout(std::span<const FilmstripPanel<double>>(panel), o);
    for (const auto& p : w.positions) {
        const auto px = l.viewport.map(l.distance(p), p.y());
        CHECK(px[0] >= l.viewport.x);
        CHECK(px[0] <= l.viewport.x + l.viewport.width);
        CHECK(px[1] >= l.viewport.y);
        CHECK(px[1] <= l.viewport.y + l.viewport.height);
    }
    CHECK(l.viewport.scale() == doctest::Approx(o.px_per_m));
    o.every_k = 100;
    CHECK(count(filmstrip_svg(w.skel, std::span<const V>(w.positions), w.frames, scene, o), "class=\"figure\"") == 1);

    o.every_k = 0;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(filmstrip_svg(w.skel, std::span<const V>(w.positions), w.frames, scene, o), "every_k must be >= 1");
    o.every_k = 2;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(filmstrip_svg(w.skel, std::span<const V>(w.positions).first(10), w.frames, scene, o),
                                       "expected 72 positions (frames x joints = 12 x 6), found 10");
}

TEST_CASE("filmstrip: two strips stacked share one layout, each with its own title") {
    const auto w = walker(20);
    auto crouched = w;
    for (std::size_t f = 8; f < 14; ++f)
        for (std::size_t j = 0; j < w.skel.size(); ++j) crouched.positions[f * w.skel.size() + j].y() -= 0.3;
    sensor::Scene<double> open_scene, obstacle;
    obstacle.add("overhead", {{-1, 1.5, 0.4}, {1, 2.4, 0.65}});
    auto o = fixed_options();
    o.title = "same input, two scenes";
    const std::vector<FilmstripPanel<double>> panels{{w.skel, std::span<const V>(w.positions), w.frames, open_scene, "open scene"},
                                                     {w.skel, std::span<const V>(crouched.positions), crouched.frames, obstacle,
                                                      "overhead obstacle"}};
    const std::string doc = filmstrip_stack_svg(std::span<const FilmstripPanel<double>>(panels), o);
    CHECK(xml_problem(doc) == "");
    CHECK(count(doc, "class=\"filmstrip\"") == 2);
    CHECK(count(doc, "class=\"figure\"") == 8);
    CHECK(doc.find(">open scene</text>") != std::string::npos);
    CHECK(doc.find(">overhead obstacle</text>") != std::string::npos);
    CHECK(doc.find(">same input, two scenes</text>") != std::string::npos);
    // Panel 1 starts below the document title (30 px) and panel 0 (274 px): its frame-0 hips are
    // at y = 30 + 274 + 140; panel 0's at 30 + 140. Frame 10 of panel 1 is crouched 0.3 m: +30 px.
    const auto p1 = doc.find("data-panel=\"1\"");
    REQUIRE(p1 != std::string::npos);
    CHECK(figure_group(doc, 0).find("<line x1=\"70.00\" y1=\"170.00\"") != std::string::npos);
    CHECK(figure_group(doc, 0, p1).find("<line x1=\"70.00\" y1=\"444.00\"") != std::string::npos);
    CHECK(figure_group(doc, 10, p1).find("<line x1=\"120.00\" y1=\"474.00\"") != std::string::npos);
    CHECK(doc.find("height=\"578.00\"") != std::string::npos);
    CHECK(count(doc, "data-name=\"overhead\"") == 1);
    check_python_parses(doc, "stack");
}

TEST_CASE("filmstrip: a real CMU walk") {
    ENVMOTION_REQUIRE_DATA(path, "mocap/cmu/07_01.bvh");
    const auto clip = skeleton::resample(skeleton::scaled(skeleton::drop_first_frame(io::read_bvh<double>(path)), 0.056444), 30.0);
    const auto m = motion_from_clip(clip);
    sensor::Scene<double> scene;
    FilmstripOptions o;
    o.every_k = 8;
    o.title = "07_01";
    const std::string doc = filmstrip_svg(clip.skeleton(), std::span<const V>(m.positions), m.frames, scene, o);
    CHECK(xml_problem(doc) == "");
    CHECK(count(doc, "class=\"figure\"") == (m.frames + 7) / 8);
    // 30 bones minus the zero-length ones (10 zero-length joints in CMU-31) per figure.
    CHECK(count(figure_group(doc, 0), "<line") == 20);
    CHECK(count(figure_group(doc, 0), "<circle") == 1);
    check_python_parses(doc, "cmu");
}

TEST_CASE("filmstrip: float positions (the driver's scalar) draw the same pixels") {
    const auto w = walker(23);
    skeleton::SkeletonBuilder<float> b;
    for (std::size_t j = 0; j < w.skel.size(); ++j)
        b.add_joint(w.skel.name(j), w.skel.parent(j) < 0 ? std::nullopt : std::optional<std::size_t>(static_cast<std::size_t>(w.skel.parent(j))),
                    w.skel.offset(j).cast<float>(), {});
    const auto sf = b.build();
    std::vector<math::Vec3<float>> pf;
    for (const auto& p : w.positions) pf.push_back(p.cast<float>());
    sensor::Scene<float> scene;
    scene.add("beam", {{-1, 1.6f, 1}, {1, 2.5f, 2}});
    const std::string doc = filmstrip_svg(sf, std::span<const math::Vec3<float>>(pf), w.frames, scene, fixed_options());
    CHECK(xml_problem(doc) == "");
    CHECK(count(doc, "class=\"figure\"") == 5);
    CHECK(figure_group(doc, 0).find("<line x1=\"70.00\" y1=\"140.00\" x2=\"70.00\" y2=\"90.00\"") != std::string::npos);
    CHECK(doc.find("<rect x=\"170.00\" y=\"-20.00\" width=\"100.00\" height=\"90.00\"") != std::string::npos);
}
