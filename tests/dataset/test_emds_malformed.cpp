// .emds reader: header values that used to overflow, wrap or hit undefined behaviour (fuzz findings).
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/dataset.hpp>

#include "test_support.hpp"

#include <cstdint>
#include <cstring>
#include <limits>
#include <string>

using namespace envmotion;

namespace {

/// A valid 2-frame dataset (2 inputs, 3 targets, 2 joints), written by hand.
dataset::Dataset tiny() {
    dataset::Dataset ds;
    ds.input_dim = 2;
    ds.target_dim = 3;
    ds.with_sensor = false;
    ds.input_names = {"Head_r0", "Head_r1"};
    ds.target_names = {"Hips_r0", "Spine_r0", "root_height"};
    ds.target_joints = {"Hips", "Spine"};
    ds.target_parents = {-1, 0};
    ds.target_offsets = {{{0.0, 0.0, 0.0}}, {{0.0, 0.1, 0.0}}};
    ds.inputs = {0.1f, 0.2f, 0.3f, 0.4f};
    ds.targets = {1.0f, 2.0f, 0.9f, 1.5f, 2.5f, 0.8f};
    ds.input_mean = {0.2f, 0.3f};
    ds.input_std = {0.1f, 0.1f};
    ds.target_mean = {1.25f, 2.25f, 0.85f};
    ds.target_std = {0.25f, 0.25f, 0.05f};
    ds.build_info = nlohmann::ordered_json::object();
    dataset::TakeInfo t;
    t.name = "x";
    t.source = "x.bvh";
    t.variant = "upright";
    t.split = "train";
    t.frames = 2;
    ds.takes = {t};
    return ds;
}

/// The .emds bytes of a header (edited JSON) followed by `data`.
std::string emds(const nlohmann::ordered_json& header, const std::string& data) {
    const std::string text = header.dump();
    std::string out = "EMDS";
    const std::uint32_t version = 1;
    const std::uint64_t n = text.size();
    out.append(reinterpret_cast<const char*>(&version), 4);
    out.append(reinterpret_cast<const char*>(&n), 8);
    return out + text + data;
}

std::string data_of(const dataset::Dataset& ds) {
    std::string d(reinterpret_cast<const char*>(ds.inputs.data()), ds.inputs.size() * sizeof(float));
    d.append(reinterpret_cast<const char*>(ds.targets.data()), ds.targets.size() * sizeof(float));
    return d;
}

}  // namespace

TEST_CASE("emds: the hand-made file reads back (the baseline of the malformed cases below)") {
    const auto ds = tiny();
    const auto back = dataset::parse_dataset(emds(dataset::dataset_header(ds), data_of(ds)), "t.emds");
    CHECK(back.frames() == 2);
    CHECK(back.targets == ds.targets);
    CHECK(back.target_parents == std::vector<int>{-1, 0});
    REQUIRE(back.takes.size() == 1);
    CHECK(back.takes[0].frames == 2);
}

TEST_CASE("emds: a frame count whose byte size wraps around 2^64 is refused before allocating (fuzz finding)") {
    // frames = 2^62 with 2 + 3 floats per row: 2^62 * 20 bytes wrapped to 0, the size check passed
    // for a file with no data and resize() threw std::length_error (not an envmotion::error).
    auto ds = tiny();
    auto h = dataset::dataset_header(ds);
    h["frames"] = std::uint64_t{1} << 62;
    h["takes"] = nlohmann::ordered_json::array();
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::parse_dataset(emds(h, ""), "t.emds"),
                                       "[envmotion.parse_error] t.emds: expected more than the 0 bytes after the header for "
                                       "4611686018427387904 frames of 2 + 3 floats (header field 'frames' too large for the file)");
    // One frame too many for the data is the same error.
    h["frames"] = 3;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::parse_dataset(emds(h, data_of(ds)), "t.emds"),
                                       "t.emds: expected more than the 40 bytes after the header for 3 frames of 2 + 3 floats");
}

TEST_CASE("emds: a take whose first + frames wraps around is outside the rows (fuzz finding)") {
    auto ds = tiny();
    auto h = dataset::dataset_header(ds);
    h["takes"][0]["first"] = std::numeric_limits<std::uint64_t>::max();  // + 2 frames wrapped to 1 <= 2 and was accepted
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::parse_dataset(emds(h, data_of(ds)), "t.emds"),
                                       "t.emds: take 'x': rows [18446744073709551615, first + 2) outside the 2 frames");
    h["takes"][0]["first"] = 1;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::parse_dataset(emds(h, data_of(ds)), "t.emds"),
                                       "t.emds: take 'x': rows [1, first + 2) outside the 2 frames");
}

TEST_CASE("emds: take counts and parents that are not integers in range are parse errors, not undefined behaviour (fuzz finding)") {
    // nlohmann's get<std::size_t>() / get<int>() of 1e300 is a float-to-integer overflow (UBSan).
    auto ds = tiny();
    auto h = dataset::dataset_header(ds);
    h["takes"][0]["first"] = 1e300;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::parse_dataset(emds(h, data_of(ds)), "t.emds"),
                                       "t.emds: take 'x' field 'first': expected a non-negative integer, found 1e+300");
    h = dataset::dataset_header(ds);
    h["takes"][0]["sensor_on_frames"] = -1;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::parse_dataset(emds(h, data_of(ds)), "t.emds"),
                                       "t.emds: take 'x' field 'sensor_on_frames': expected a non-negative integer, found -1");
    h = dataset::dataset_header(ds);
    h["target_parents"] = {-1, 1e30};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::parse_dataset(emds(h, data_of(ds)), "t.emds"),
                                       "t.emds: header field 'target_parents[1]': expected -1 (root) or a joint index below 1, found 1e+30");
    h["target_parents"] = {-1, 1};  // a joint cannot be its own parent (parents come first)
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::parse_dataset(emds(h, data_of(ds)), "t.emds"),
                                       "t.emds: header field 'target_parents[1]': expected -1 (root) or a joint index below 1, found 1");
    h["target_parents"] = {-1};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::parse_dataset(emds(h, data_of(ds)), "t.emds"),
                                       "t.emds: header field 'target_parents': expected an array of 2 parent indices (one per target joint), found 1 values");
}
