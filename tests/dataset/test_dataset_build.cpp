// Dataset build on real clips: dimensions, splits, ceilings only over crouch segments, targets, file round trip, malformed files.
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/dataset.hpp>

#include "cli_runner.hpp"

#include <algorithm>
#include <set>

using namespace envmotion;

namespace {
std::vector<std::filesystem::path> some_clips() {
    std::vector<std::filesystem::path> files;
    for (const char* n : {"07_01", "07_03", "07_06", "07_08", "05_01", "02_01"}) {
        auto p = test::data_file(std::string("mocap/cmu/") + n + ".bvh");
        if (!p) return {};
        files.push_back(*p);
    }
    return files;
}
constexpr std::size_t overhead_cell = (0 * 5 + 2) * 5 + 2;  // layer 0, middle row, middle column
}  // namespace

TEST_CASE("dataset: build on real walks: dims, splits, crouch copies under ceilings, targets") {
    const auto files = some_clips();
    if (files.empty()) return;
    dataset::DatasetOptions o;
    o.crouch_fraction = 1.0;
    o.dev_fraction = 0.34;
    o.seed = 3;
    const auto ds = dataset::build_dataset(files, o);
    CHECK(ds.input_dim == 101);
    CHECK(ds.target_dim == 31 * 3 + 1);
    CHECK(ds.input_names.size() == 101);
    CHECK(ds.input_names[0] == "SpineBase_r0");
    CHECK(ds.input_names[51] == "cell_l0_r0_c0");
    CHECK(ds.target_names.back() == "root_height");
    CHECK(ds.standing_head_top > 1.3);
    CHECK(ds.standing_head_top < 1.6);
    // Every source has an upright take and (all walks here) a crouched copy; splits by source.
    std::set<std::string> dev_sources, train_sources;
    std::size_t crouch_takes = 0, within_one_frame = 0;
    for (const auto& t : ds.takes) (t.split == "dev" ? dev_sources : train_sources).insert(t.source);
    for (const auto& s : dev_sources) CHECK(train_sources.count(s) == 0);
    CHECK(dev_sources.size() == 2);
    // The overhead cell is on only where a ceiling was placed: crouch segments, never upright takes.
    for (const auto& t : ds.takes) {
        std::size_t overhead_on = 0;
        for (std::size_t r = t.first; r < t.first + t.frames; ++r) overhead_on += ds.inputs[r * 101 + 51 + overhead_cell] > 0.5f;
        if (t.variant == "upright") {
            CHECK_MESSAGE(overhead_on == 0, t.name);
            CHECK(t.crouch_frames == 0);
        } else {
            ++crouch_takes;
            CHECK_MESSAGE(t.crouch_frames > 0, t.name);
            CHECK_MESSAGE(overhead_on >= t.crouch_frames / 2, t.name << " overhead " << overhead_on << " crouch " << t.crouch_frames);
        }
        // The estimate (which trimmed the rows) is within a frame for nearly every take.
        within_one_frame += std::abs(t.estimated_delay_ms - t.injected_delay_ms) <= 1000.0 / 30.0 + 1e-9 ? 1 : 0;
    }
    // The per-side pose-channel estimator recovers every take of the shared set within a frame
    // (docs/dataset.md; the speed form it replaced missed periodic walks by half a gait cycle).
    CHECK(within_one_frame == ds.takes.size());
    CHECK(crouch_takes == files.size());
    // Targets: root height in metres; under a crouch the root is lower than the same take upright.
    double upright_h = 0, crouch_h = 0;
    std::size_t nu = 0, nc = 0;
    for (const auto& t : ds.takes)
        for (std::size_t r = t.first; r < t.first + t.frames; ++r) {
            const float h = ds.targets[r * ds.target_dim + ds.target_dim - 1];
            CHECK(h > 0.3f);
            CHECK(h < 1.3f);
            if (t.variant == "upright") {
                upright_h += h;
                ++nu;
            } else {
                crouch_h += h;
                ++nc;
            }
        }
    CHECK(crouch_h / static_cast<double>(nc) < upright_h / static_cast<double>(nu) - 0.05);
    // Root rotation in the heading frame: its yaw is small (heading removed).
    for (std::size_t r = 0; r < ds.frames(); r += 7) {
        const auto q = math::decode_rotation(std::span<const float>(ds.targets.data() + r * ds.target_dim, 3), ds.encoding);
        const math::Vec3<float> fwd = q * math::Vec3<float>::UnitZ();
        CHECK(std::abs(std::atan2(fwd.x(), fwd.z())) < 0.6f);
    }
    // Normalisation statistics from the train split.
    REQUIRE(ds.input_mean.size() == 101);
    for (float s : ds.input_std) CHECK(s > 0.0f);
}

namespace {
/// Head joint heights (metres above the floor) of a take's targets, by forward kinematics of the
/// decoded rotations from the root height (the root's yaw does not change heights).
std::vector<double> target_head_heights(const dataset::Dataset& ds, const dataset::TakeInfo& t) {
    const std::size_t J = ds.target_joints.size();
    std::size_t head = J;
    for (std::size_t j = 0; j < J; ++j)
        if (ds.target_joints[j] == "Head") head = j;
    REQUIRE(head < J);
    std::vector<double> out;
    std::vector<math::Quat<double>> rot(J);
    std::vector<math::Vec3<double>> pos(J);
    for (std::size_t r = t.first; r < t.first + t.frames; ++r) {
        const float* row = ds.targets.data() + r * ds.target_dim;
        for (std::size_t j = 0; j < J; ++j) {
            const auto q = math::decode_rotation(std::span<const float>(row + 3 * j, 3), ds.encoding).cast<double>();
            const int p = ds.target_parents[j];
            const math::Vec3<double> off(ds.target_offsets[j][0], ds.target_offsets[j][1], ds.target_offsets[j][2]);
            rot[j] = p < 0 ? q : rot[static_cast<std::size_t>(p)] * q;
            pos[j] = p < 0 ? math::Vec3<double>(0.0, row[3 * J], 0.0) : pos[static_cast<std::size_t>(p)] + rot[static_cast<std::size_t>(p)] * off;
        }
        out.push_back(pos[head].y());
    }
    return out;
}
}  // namespace

TEST_CASE("dataset: crouch copies clear the lowest ceiling of the range; none on uneven ground; a window where the path comes back near the slab") {
    std::vector<std::filesystem::path> files;
    for (const char* n : {"07_01", "03_01", "09_12", "07_04"}) {
        auto p = test::data_file(std::string("mocap/cmu/") + n + ".bvh");
        if (!p) return;
        files.push_back(*p);
    }
    dataset::DatasetOptions o;
    o.crouch_fraction = 1.0;
    o.seed = 5;
    const auto ds = dataset::build_dataset(files, o);
    o.crouch_for_lowest_ceiling = false;
    const auto exact = dataset::build_dataset(files, o);
    std::set<std::string> crouch_sources;
    for (const auto& t : ds.takes)
        if (t.variant == "crouch") crouch_sources.insert(t.source);
    // 03_01 walks on uneven ground: no copy; 09_12 wanders back near its slab: a window around it.
    CHECK(crouch_sources == std::set<std::string>{"07_01.bvh", "07_04.bvh", "09_12.bvh"});
    const auto notes = ds.build_info.at("notes").dump();
    CAPTURE(notes);
    CHECK(notes.find("03_01: no crouch copy (") != std::string::npos);
    CHECK(notes.find("cannot clear the ceiling") != std::string::npos);
    CHECK(notes.find("09_12/crouch: frames ") != std::string::npos);
    for (const auto& t : ds.takes)
        if (t.name == "09_12/crouch") {
            const auto upright = std::find_if(ds.takes.begin(), ds.takes.end(), [](const auto& u) { return u.name == "09_12"; });
            REQUIRE(upright != ds.takes.end());
            CHECK(t.frames < upright->frames);
        }
    // Under the slab (the overhead cell on), the head joint is 10 cm below the lowest ceiling of
    // the range, standing head top - 25 cm, whichever slab the take has; crouching for each
    // take's own slab leaves it higher there.
    const double lowest_ceiling = ds.standing_head_top - o.ceiling_below_head_max;
    double on_sum = 0, exact_sum = 0;
    std::size_t on_n = 0, exact_n = 0;
    for (const auto* d : {&ds, &exact})
        for (const auto& t : d->takes) {
            if (t.variant != "crouch") continue;
            const auto head = target_head_heights(*d, t);
            for (std::size_t i = 0; i < t.frames; ++i) {
                if (!(d->inputs[(t.first + i) * d->input_dim + 51 + overhead_cell] > 0.5f)) continue;
                if (d == &ds) {
                    CHECK_MESSAGE(head[i] + 0.10 <= lowest_ceiling + 1e-3, t.name << " frame " << i << " head " << head[i]);
                    on_sum += head[i];
                    ++on_n;
                } else {
                    exact_sum += head[i];
                    ++exact_n;
                }
            }
        }
    REQUIRE(on_n > 30);
    REQUIRE(exact_n > 30);
    CHECK(on_sum / static_cast<double>(on_n) < exact_sum / static_cast<double>(exact_n) - 0.02);
}

TEST_CASE("dataset: deterministic for a seed; the no-sensor variant has 51 inputs") {
    const auto files = some_clips();
    if (files.empty()) return;
    std::vector<std::filesystem::path> two(files.begin(), files.begin() + 2);
    dataset::DatasetOptions o;
    const auto a = dataset::build_dataset(two, o);
    const auto b = dataset::build_dataset(two, o);
    CHECK(a.inputs == b.inputs);
    CHECK(a.targets == b.targets);
    o.with_sensor = false;
    const auto n = dataset::build_dataset(two, o);
    CHECK(n.input_dim == 51);
    CHECK(n.sensor.is_null());
}

TEST_CASE("dataset: mirror swaps sides (left hand motion becomes right hand motion)") {
    auto p = test::data_file("mocap/cmu/07_01.bvh");
    if (!p) return;
    const auto clip = dataset::prepare_clip<double>(*p, 0.056444, 30.0);
    const auto m = dataset::mirror_clip(clip);
    std::vector<math::Vec3<double>> a(clip.frames() * 31), b(clip.frames() * 31);
    skeleton::clip_positions(clip, std::span(a));
    skeleton::clip_positions(m, std::span(b));
    const auto lh = *clip.skeleton().find("LeftHand"), rh = *clip.skeleton().find("RightHand"), hips = 0UL;
    double worst = 0.0;
    for (std::size_t f = 0; f < clip.frames(); ++f) {
        math::Vec3<double> l = a[f * 31 + lh] - a[f * 31 + hips], r = b[f * 31 + rh] - b[f * 31 + hips];
        l.x() = -l.x();
        worst = std::max(worst, (l - r).norm());
    }
    CHECK(worst < 0.05);  // bone lengths differ a little between the sides of a CMU subject
}

TEST_CASE("dataset: time warp plays a clip faster or slower at the same fps; time_warps adds one take per factor and side") {
    auto p = test::data_file("mocap/cmu/07_01.bvh");
    if (!p) return;
    const auto clip = dataset::prepare_clip<double>(*p, 0.056444, 30.0);
    REQUIRE(clip.frames() > 60);  // 79 frames at 30 fps
    // 1.25 x as fast: frame k of the warp is the source's time 1.25 k, slerped between frames.
    const auto fast = dataset::time_warped(clip, 1.25, 30.0);
    CHECK(fast.fps() == doctest::Approx(30.0));
    CHECK(fast.frames() == static_cast<std::size_t>(std::floor((clip.frames() - 1) / 1.25 + 1e-6)) + 1);
    const std::size_t k = 40;  // source time 50 frames: exactly a source frame
    CHECK((fast.translations(k)[0] - clip.translations(50)[0]).norm() < 1e-12);
    CHECK(fast.rotations(k)[3].angularDistance(clip.rotations(50)[3]) < 1e-12);
    const std::size_t k2 = 41;  // source time 51.25: a quarter of the way from frame 51 to 52
    const math::Vec3<double> mid = clip.translations(51)[0] * 0.75 + clip.translations(52)[0] * 0.25;
    CHECK((fast.translations(k2)[0] - mid).norm() < 1e-9);
    CHECK(fast.rotations(k2)[3].angularDistance(clip.rotations(51)[3].slerp(0.25, clip.rotations(52)[3])) < 1e-9);
    // Slower: 0.8 x has 1 / 0.8 as many frames.
    CHECK(dataset::time_warped(clip, 0.8, 30.0).frames() == static_cast<std::size_t>(std::floor((clip.frames() - 1) / 0.8 + 1e-6)) + 1);
    CHECK_THROWS_AS(dataset::time_warped(clip, 0.0, 30.0), invalid_argument);

    // In a build: the source, its mirror, and per factor one copy of each, same split.
    dataset::DatasetOptions o;
    o.mirror = true;
    o.crouch_fraction = 0.0;
    o.time_warps = {0.85, 1.2};
    const auto ds = dataset::build_dataset({*p}, o);
    std::set<std::string> names;
    for (const auto& t : ds.takes) names.insert(t.name);
    CHECK(names == std::set<std::string>{"07_01", "07_01/mirror", "07_01/speed0.85", "07_01/speed0.85/mirror", "07_01/speed1.2",
                                         "07_01/speed1.2/mirror"});
    std::size_t base_frames = 0, fast_frames = 0;
    for (const auto& t : ds.takes) {
        CHECK(t.split == ds.takes.front().split);
        if (t.name == "07_01") base_frames = t.frames;
        if (t.name == "07_01/speed1.2") fast_frames = t.frames;
    }
    // The delay correction trims each take by its own drawn delay (100-400 ms: up to 12 frames).
    const std::size_t fast_clip = dataset::time_warped(clip, 1.2, 30.0).frames();
    CHECK(fast_clip == 66);  // (79 - 1) / 1.2 + 1
    CHECK(fast_frames <= fast_clip);
    CHECK(fast_frames + 13 >= fast_clip);
    CHECK(base_frames <= clip.frames());
    CHECK(base_frames + 13 >= clip.frames());
    CHECK(ds.build_info.at("time_warps") == nlohmann::ordered_json({0.85, 1.2}));
    o.time_warps = {1.0};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::build_dataset({*p}, o), "time_warps: expected factors in [0.5, 2] other than 1, found 1");
}

TEST_CASE("dataset: a build record gives back its options (options_from_build_record): the same frames; bad fields named") {
    auto p = test::data_file("mocap/cmu/07_01.bvh");
    if (!p) return;
    dataset::DatasetOptions o;  // every recorded option off its default
    o.mirror = true;
    o.time_warps = {0.85};
    o.crouch_fraction = 1.0;
    o.locomotion = true;
    o.ceiling_drop = true;
    o.crouch_for_lowest_ceiling = false;
    o.crouch_ceiling_margin = 0.05;
    o.spine = dataset::SeatedSpine::follow;
    o.delay_min_ms = 50.0;
    o.delay_max_ms = 150.0;
    o.contacts = true;
    o.contact_height = 0.04;
    o.contact_speed = 0.25;
    o.contact_smooth_radius = 1;
    const auto ds = dataset::build_dataset({*p}, o);
    const auto record = nlohmann::json::parse(ds.build_info.dump());
    // Over the defaults, with the layout (locomotion, ceiling drop, contacts) the caller's.
    dataset::DatasetOptions base;
    base.locomotion = base.ceiling_drop = base.contacts = true;
    const auto back = dataset::options_from_build_record(record, base, "m.emw: metadata field 'training.dataset'");
    CHECK(back.mirror);
    CHECK(back.time_warps == std::vector<double>{0.85});
    CHECK(back.crouch_fraction == 1.0);
    CHECK_FALSE(back.crouch_for_lowest_ceiling);
    CHECK(back.crouch_ceiling_margin == 0.05);
    CHECK(back.spine == dataset::SeatedSpine::follow);
    CHECK(back.delay_min_ms == 50.0);
    CHECK(back.delay_max_ms == 150.0);
    CHECK(back.contact_height == 0.04);
    CHECK(back.contact_speed == 0.25);
    CHECK(back.contact_smooth_radius == 1);
    // Rebuilt with them: the same takes and values, bit for bit.
    const auto again = dataset::build_dataset({*p}, back);
    REQUIRE(again.takes.size() == ds.takes.size());
    CHECK(again.inputs == ds.inputs);
    CHECK(again.targets == ds.targets);
    // An older record without the newer fields keeps the base's; a wrong field is named.
    auto old = record;
    old.erase("crouch_ceiling_margin_m");
    old.erase("time_warps");
    CHECK(dataset::options_from_build_record(old, base, "x").crouch_ceiling_margin == 0.0);
    CHECK(dataset::options_from_build_record(old, base, "x").time_warps.empty());
    auto bad = record;
    bad["time_warps"] = {1.0};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::options_from_build_record(bad, base, "m.emw: metadata field 'training.dataset'"),
                                       "m.emw: metadata field 'training.dataset': field 'time_warps': expected factors in [0.5, 2] other than 1, found [1.0]");
    bad = record;
    bad["spine"] = "sideways";
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::options_from_build_record(bad, base, "r"), "r: field 'spine': expected \"upright\" or \"follow\", found \"sideways\"");
    bad = record;
    bad["crouch_ceiling_margin_m"] = 0.5;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::options_from_build_record(bad, base, "r"), "r: field 'crouch_ceiling_margin_m': expected metres in [0, 0.2], found 0.5");
    bad = record;
    bad["contact_thresholds"]["smooth_radius_frames"] = -1;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::options_from_build_record(bad, base, "r"),
                                       "r: field 'contact_thresholds.smooth_radius_frames': expected a non-negative integer, found -1");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::options_from_build_record(nlohmann::json::array(), base, "r"), "r: expected an object, found []");
}

TEST_CASE("dataset: .emds round trip and malformed files with exact messages") {
    const auto files = some_clips();
    if (files.empty()) return;
    dataset::DatasetOptions o;
    const auto ds = dataset::build_dataset(std::vector<std::filesystem::path>(files.begin(), files.begin() + 2), o);
    const auto dir = test::temp_dir("emds");
    dataset::write_dataset(ds, dir / "d.emds");
    const auto back = dataset::read_dataset(dir / "d.emds");
    CHECK(back.inputs == ds.inputs);
    CHECK(back.targets == ds.targets);
    CHECK(back.input_names == ds.input_names);
    CHECK(back.takes.size() == ds.takes.size());
    CHECK(back.takes[1].name == ds.takes[1].name);
    CHECK(back.input_std == ds.input_std);
    CHECK(nlohmann::json::parse(back.sensor.dump()) == nlohmann::json::parse(ds.sensor.dump()));
    const std::string bytes = test::read_text(dir / "d.emds");
    auto parse = [](const std::string& b) { return dataset::parse_dataset(b, "x.emds"); };
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse("EMDS"), "x.emds: expected at least 16 bytes (magic, version, header size), found 4");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse("EMDX" + bytes.substr(4)), "x.emds: bytes 0-3: expected magic 'EMDS', found 'EMDX'");
    std::string v2 = bytes;
    v2[4] = 2;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(v2), "x.emds: bytes 4-7: expected version 1, found 2");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(bytes.substr(0, bytes.size() - 4)), "for " + std::to_string(ds.frames()) + " frames of 101 + 94 floats");
    std::string huge = bytes;
    huge[15] = 1;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(huge), "exceeds the file");
    std::string nan = bytes;
    const float q = std::numeric_limits<float>::quiet_NaN();
    std::memcpy(nan.data() + nan.size() - 4, &q, 4);
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(nan), "target row " + std::to_string(ds.frames() - 1) + ", column 'root_height': expected a finite value");
    // Header edits: keep the length by replacing same-size text.
    std::string bad_enc = bytes;
    const auto at = bad_enc.find("\"encoding\":\"expmap\"");
    REQUIRE(at != std::string::npos);
    bad_enc.replace(at, 19, "\"encoding\":\"quat66\"");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(bad_enc), "header field 'encoding': expected expmap, euler or rot6d, found \"quat66\"");
    std::string bad_type = bytes;
    const auto fps = bad_type.find("\"fps\":30.0");
    REQUIRE(fps != std::string::npos);
    bad_type.replace(fps, 10, "\"fps\":\"30\"");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(bad_type), "x.emds: header: [json.exception.type_error");
    std::string missing = bytes;
    const auto fr = missing.find("\"format\"");
    missing.replace(fr, 8, "\"formit\"");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(missing), "x.emds: header: missing field 'format'");
}

TEST_CASE("cli: dataset build, info and delay") {
    auto p = test::data_file("mocap/cmu/07_06.bvh");
    if (!p) return;
    const auto dir = test::temp_dir("cli_dataset");
    const auto r = test::run_cli("dataset build --bvh '" + p->string() + "' --out '" + (dir / "d.emds").string() + "' --report '" +
                                 (dir / "r.json").string() + "' --crouch-fraction 1 --dev-fraction 0");
    REQUIRE_MESSAGE(r.exit_code == 0, r.err);
    const auto rep = nlohmann::json::parse(test::read_text(dir / "r.json"));
    CHECK(rep["input_dim"] == 101);
    CHECK(rep["takes"].size() == 2);
    CHECK(rep["crouch_share"].get<double>() > 0.2);
    const auto info = test::run_cli("dataset info '" + (dir / "d.emds").string() + "'");
    REQUIRE(info.exit_code == 0);
    CHECK(nlohmann::json::parse(info.out)["frames"] == rep["frames"]);
    const auto d = test::run_cli("dataset delay --bvh '" + p->string() + "' --scale 0.056444 --delay-ms 250");
    REQUIRE_MESSAGE(d.exit_code == 0, d.err);
    const auto j = nlohmann::json::parse(d.out);
    CHECK(j["injected_ms"] == 250.0);
    CHECK(std::abs(j["estimated_ms"].get<double>() - 250.0) < 1000.0 / 30.0);
    const auto bad = test::run_cli("dataset build --bvh /nonexistent --out x.emds");
    CHECK(bad.exit_code == 2);
    CHECK(bad.err.find("--bvh: '/nonexistent' is neither a folder nor a file") != std::string::npos);
    const auto bad2 = test::run_cli("dataset delay --bvh x.bvh --delay-ms 5000");
    CHECK(bad2.exit_code == 2);
    CHECK(bad2.err.find("--delay-ms: expected 0..1500") != std::string::npos);
}
