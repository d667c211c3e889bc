// Scene JSON: round trips, the committed example scene, and malformed files with exact messages.
// SPDX-License-Identifier: MIT
#include <envmotion/io/scene_json.hpp>

#include "test_support.hpp"

#include <string>

using namespace envmotion;
using Vf = math::Vec3<float>;

namespace {
std::string fixture(const std::string& name) {
    return (std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / "data" / "sensor" / name).string();
}
/// what() of the error reading a fixture, or "" when it reads fine.
std::string error_of(const std::string& name) {
    try {
        static_cast<void>(io::read_scene_json<float>(fixture(name)));
    } catch (const parse_error& e) {
        return e.what();
    }
    return "";
}
}  // namespace

TEST_CASE("scene json: the example room reads with names, corners and floor height") {
    const auto s = io::read_scene_json<float>(fixture("room.json"));
    REQUIRE(s.size() == 5);
    CHECK(s.name(1) == "low_ceiling");
    CHECK(s.box(1).min == Vf(-1.5f, 1.6f, 0.6f));
    CHECK(s.box(1).max == Vf(1.5f, 2.0f, 4.0f));
    REQUIRE(s.floor_height());
    CHECK(*s.floor_height() == 0.0f);
    CHECK(s.find("shelf") == std::size_t(4));
    CHECK(!s.find("door"));
}

TEST_CASE("scene json: write -> read is exact (float and double), with and without floor height") {
    sensor::Scene<float> s;
    s.add("ceiling", {Vf(-1.1f, 1.6f, -0.3f), Vf(1.0f / 3.0f, 3.0f, 2.5e-3f)});
    s.add("wall \"west\"", {Vf(-5, 0, -5), Vf(-4.9f, 2.5f, 5)});
    s.set_floor_height(0.05f);
    const auto dir = test::temp_dir("scene_json");
    io::write_scene_json(dir / "s.json", s);
    const auto r = io::read_scene_json<float>(dir / "s.json");
    REQUIRE(r.size() == 2);
    for (std::size_t i = 0; i < 2; ++i) {
        CHECK(r.name(i) == s.name(i));
        CHECK(r.box(i).min == s.box(i).min);
        CHECK(r.box(i).max == s.box(i).max);
    }
    CHECK(*r.floor_height() == 0.05f);
    // Floats are written in their shortest form.
    CHECK(test::read_text(dir / "s.json").find("[-1.1,1.6,-0.3]") != std::string::npos);

    sensor::Scene<double> d;
    d.add("x", {{0.1, 0.2, 0.3}, {0.7, 0.8, 0.9}});
    io::write_scene_json(dir / "d.json", d);
    const auto rd = io::read_scene_json<double>(dir / "d.json");
    CHECK(rd.box(0).min == d.box(0).min);
    CHECK(rd.box(0).max == d.box(0).max);
    CHECK(!rd.floor_height());
    const auto empty = io::parse_scene_json<float>("{\"boxes\": []}", "mem");
    CHECK(empty.empty());
}

TEST_CASE("scene json: malformed files give exact messages naming file, path, expected and found") {
    const auto msg = [](const std::string& name, const std::string& rest) {
        return "[envmotion.parse_error] " + fixture(name) + ": " + rest;
    };
    CHECK(error_of("syntax_error.json") ==
          msg("syntax_error.json",
              "line 3, column 55: invalid JSON: syntax error while parsing value - unexpected ','; expected '[', '{', or a literal"));
    CHECK(error_of("root_array.json") ==
          msg("root_array.json", "(root): expected an object with \"boxes\", found an array of 1 element"));
    CHECK(error_of("missing_boxes.json") == msg("missing_boxes.json", "boxes: missing (expected an array of boxes)"));
    CHECK(error_of("boxes_not_array.json") ==
          msg("boxes_not_array.json", "boxes: expected an array of boxes, found an object"));
    CHECK(error_of("box_not_object.json") ==
          msg("box_not_object.json", "boxes[1]: expected an object with name, min, max, found number 7"));
    CHECK(error_of("missing_name.json") == msg("missing_name.json", "boxes[0].name: missing (expected a non-empty string)"));
    CHECK(error_of("name_not_string.json") ==
          msg("name_not_string.json", "boxes[0].name: expected a non-empty string, found number 12"));
    CHECK(error_of("min_wrong_length.json") ==
          msg("min_wrong_length.json", "boxes[1].min: expected an array of 3 numbers, found an array of 2 elements"));
    CHECK(error_of("min_not_number.json") ==
          msg("min_not_number.json", "boxes[3].min[1]: expected a finite number, found string \"1.5\""));
    CHECK(error_of("overflow.json") ==
          msg("overflow.json", "boxes[0].max[2]: expected a finite number, found 1e999 (out of range) at line 1, column 58"));
    CHECK(error_of("float_overflow.json") ==
          msg("float_overflow.json", "boxes[0].max[1]: expected a finite number, found 1e+39 (out of range for float)"));
    CHECK(error_of("min_ge_max.json") ==
          msg("min_ge_max.json", "boxes[1]: expected min < max on every axis, found min[1] = 2.5 >= max[1] = 2.5"));
    CHECK(error_of("unknown_box_key.json") ==
          msg("unknown_box_key.json", "boxes[0].colour: unknown key (expected one of: name, min, max)"));
    CHECK(error_of("unknown_root_key.json") ==
          msg("unknown_root_key.json", "ceiling: unknown key (expected one of: boxes, floor_height)"));
    CHECK(error_of("duplicate_name.json") ==
          msg("duplicate_name.json", "boxes[2].name: expected a unique name, found \"wall\" again (first at boxes[0])"));
    CHECK(error_of("floor_not_number.json") ==
          msg("floor_not_number.json", "floor_height: expected a finite number, found string \"0\""));
    // 1e39 fits a double: the same file reads as Scene<double>.
    CHECK(io::read_scene_json<double>(fixture("float_overflow.json")).box(0).max.y() == 1e39);
}

TEST_CASE("scene json: in-memory text, nested paths and missing files") {
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_scene_json<float>("", "empty.json"),
                                       "empty.json: line 1, column 1: invalid JSON: syntax error while parsing value - unexpected end of input");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(
        io::parse_scene_json<float>("{\"boxes\": [{\"name\": \"a\", \"min\": [0, 0, [1]], \"max\": [1, 1, 1]}]}", "m.json"),
        "m.json: boxes[0].min[2]: expected a finite number, found an array of 1 element");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(
        io::parse_scene_json<float>("{\"boxes\": [{\"name\": \"\", \"min\": [0, 0, 0], \"max\": [1, 1, 1]}]}", "m.json"),
        "m.json: boxes[0].name: expected a non-empty string, found string \"\"");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(
        io::parse_scene_json<float>("{\"boxes\": [{\"name\": \"a\", \"max\": [1, 1, 1]}]}", "m.json"),
        "m.json: boxes[0].min: missing (expected an array of 3 numbers)");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(
        io::parse_scene_json<float>("{\"boxes\": [{\"name\": \"a\", \"min\": [0, 0, 0], \"max\": [1, null, 1]}]}", "m.json"),
        "m.json: boxes[0].max[1]: expected a finite number, found null");
    // Overflow deep in the second box: the path counts array elements correctly.
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(
        io::parse_scene_json<float>("{\"boxes\": [{\"name\": \"a\", \"min\": [0, 0, 0], \"max\": [1, 1, 1]},\n"
                                    "{\"name\": \"b\", \"min\": [0, -1e400, 0], \"max\": [1, 1, 1]}]}",
                                    "m.json"),
        "m.json: boxes[1].min[1]: expected a finite number, found -1e400 (out of range) at line 2, column 26");
    try {
        static_cast<void>(io::read_scene_json<float>("/nonexistent/scene.json"));
        FAIL("no error");
    } catch (const io_error& e) {
        CHECK(std::string(e.what()) == "[envmotion.io_error] cannot open scene file '/nonexistent/scene.json' for reading");
    }
}

TEST_CASE("scene: programmatic boxes are validated") {
    sensor::Scene<float> s;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(s.add("", {Vf(0, 0, 0), Vf(1, 1, 1)}), "expected a non-empty box name");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(s.add("flat", {Vf(0, 0, 0), Vf(1, 0, 1)}),
                                       "box 'flat': expected finite corners with min < max on every axis, found min = (0, 0, 0), max = (1, 0, 1)");
    s.add("ok", {Vf(0, 0, 0), Vf(1, 1, 1)});
    CHECK(s.bounds().max == Vf(1, 1, 1));
}
