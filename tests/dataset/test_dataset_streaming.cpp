// Dataset build with threads, streamed to disk and in shards: the same bytes for 1, 2 and 3 threads, shards that add up to the dataset.
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/dataset.hpp>

#include "cli_runner.hpp"

#include <set>

using namespace envmotion;

namespace {
/// Three short real clips that exercise every stage: a straight walk (crouch copy), a wandering
/// take (crouch copy cut to a window, 09_12) and uneven ground (no crouch copy, 03_01).
std::vector<std::filesystem::path> streaming_clips() {
    std::vector<std::filesystem::path> files;
    for (const char* n : {"07_01", "09_12", "03_01"}) {
        auto p = test::data_file(std::string("mocap/cmu/") + n + ".bvh");
        if (!p) return {};
        files.push_back(*p);
    }
    return files;
}

dataset::DatasetOptions streaming_options() {
    dataset::DatasetOptions o;
    o.crouch_fraction = 1.0;
    o.mirror = true;
    o.locomotion = true;
    o.contacts = true;
    o.dev_fraction = 0.34;
    o.seed = 11;
    return o;
}

/// An .emds file's bytes with the header's build.build_seconds (the wall time, the one field that
/// differs between two builds) taken out: the header re-dumped without it, then every byte after it.
std::string bytes_but_build_seconds(const std::filesystem::path& p) {
    const std::string b = test::read_text(p);
    REQUIRE(b.size() >= 16);
    std::uint64_t hsize = 0;
    std::memcpy(&hsize, b.data() + 8, 8);
    auto h = nlohmann::ordered_json::parse(b.substr(16, hsize));
    REQUIRE(h["build"].contains("build_seconds"));
    h["build"].erase("build_seconds");
    return b.substr(0, 8) + h.dump() + b.substr(16 + hsize);
}

bool no_part_files(const std::filesystem::path& dir) {
    for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.path().extension() == ".part") return false;
    return true;
}
}  // namespace

TEST_CASE("dataset: threads 1, 2 and 3 write the same bytes, streamed or from memory, with or without pass 1's clip cache") {
    const auto files = streaming_clips();
    if (files.empty()) return;
    const auto dir = test::temp_dir("ds_threads");
    auto o = streaming_options();
    std::string one;
    // The last build keeps no clip from pass 1 (clip_cache_bytes 0): each file is loaded again.
    for (std::size_t threads : {1, 2, 3, 0}) {
        o.threads = threads == 0 ? 2 : threads;
        o.clip_cache_bytes = threads == 0 ? 0 : dataset::DatasetOptions{}.clip_cache_bytes;
        const auto path = dir / ("t" + std::to_string(threads) + ".emds");
        const auto f = dataset::build_dataset_files(files, o, path);
        REQUIRE(f.files == std::vector<std::filesystem::path>{path});
        CHECK(f.manifest.empty());
        const auto bytes = bytes_but_build_seconds(path);
        if (threads == 1) {
            one = bytes;
            // The takes the stages are there for: crouch copies, a window, mirrored takes.
            const auto back = dataset::read_dataset(path);
            std::set<std::string> names;
            for (const auto& t : back.takes) names.insert(t.name);
            CHECK(names.count("07_01/crouch") == 1);
            CHECK(names.count("07_01/mirror/crouch") == 1);
            CHECK(names.count("03_01/crouch") == 0);
            CHECK(back.build_info["notes"].dump().find("09_12/crouch: frames ") != std::string::npos);
            CHECK(f.totals.frames == back.frames());
            CHECK(back.takes.size() == f.header.takes.size());
        } else {
            CHECK_MESSAGE(bytes == one, "threads " << o.threads << ", cache " << o.clip_cache_bytes << ": " << bytes.size() << " bytes vs " << one.size());
        }
    }
    CHECK(no_part_files(dir));
    o.clip_cache_bytes = dataset::DatasetOptions{}.clip_cache_bytes;
    // In memory (write_dataset) with 2 threads: the same bytes as streamed with one, and the same report.
    o.threads = 2;
    const auto ds = dataset::build_dataset(files, o);
    dataset::write_dataset(ds, dir / "mem.emds");
    CHECK(bytes_but_build_seconds(dir / "mem.emds") == one);
    o.threads = 1;
    const auto f1 = dataset::build_dataset_files(files, o, dir / "again.emds");
    auto r_mem = dataset::dataset_report(ds), r_file = dataset::dataset_report(f1);
    r_mem["build"].erase("build_seconds");
    r_file["build"].erase("build_seconds");
    CHECK(r_mem.dump() == r_file.dump());
    REQUIRE(r_file.contains("contact_share"));
    CHECK(r_file["contact_share"][0].get<double>() > 0.1);
}

TEST_CASE("dataset: shards hold the dataset's takes whole and in order, each a valid file with the whole dataset's statistics") {
    const auto files = streaming_clips();
    if (files.empty()) return;
    const auto dir = test::temp_dir("ds_shards");
    auto o = streaming_options();
    o.threads = 2;
    const auto whole = dataset::build_dataset(files, o);
    const std::size_t shard_frames = 700;
    const auto f = dataset::build_dataset_files(files, o, dir / "data.emds", shard_frames);
    CHECK(!std::filesystem::exists(dir / "data.emds"));
    CHECK(no_part_files(dir));
    REQUIRE(f.files.size() >= 3);
    CHECK(f.manifest == dir / "data.shards.json");
    const auto manifest = nlohmann::json::parse(test::read_text(f.manifest));
    CHECK(manifest["format"] == "envmotion-dataset-shards");
    CHECK(manifest["frames"] == whole.frames());
    REQUIRE(manifest["shards"].size() == f.files.size());
    std::size_t row = 0, take = 0;
    for (std::size_t k = 0; k < f.files.size(); ++k) {
        CHECK(f.files[k] == dataset::shard_path(dir / "data.emds", k));
        CHECK(f.files[k].filename().string() == "data-0000" + std::to_string(k) + ".emds");
        CHECK(manifest["shards"][k]["file"] == f.files[k].filename().string());
        CHECK(manifest["shards"][k]["first_frame"] == row);
        const auto s = dataset::read_dataset(f.files[k]);  // the reader's checks: sizes, takes within the rows, finite values
        CHECK(manifest["shards"][k]["frames"] == s.frames());
        CHECK(s.input_mean == whole.input_mean);
        CHECK(s.input_std == whole.input_std);
        CHECK(s.target_mean == whole.target_mean);
        CHECK(s.target_std == whole.target_std);
        CHECK(s.build_info["shard"]["index"] == k);
        CHECK(s.build_info["shard"]["count"] == f.files.size());
        CHECK(s.build_info["shard"]["first_frame"] == row);
        REQUIRE(!s.takes.empty());
        // A shard closes at the first take that brings it to shard_frames or more.
        if (k + 1 < f.files.size()) {
            CHECK(s.frames() >= shard_frames);
            CHECK(s.frames() - s.takes.back().frames < shard_frames);
        }
        std::size_t first = 0;
        for (const auto& t : s.takes) {
            REQUIRE(take < whole.takes.size());
            const auto& w = whole.takes[take++];
            CHECK(t.name == w.name);
            CHECK(t.first == first);
            CHECK(w.first == row + first);
            REQUIRE(t.frames == w.frames);
            CHECK(std::memcmp(s.inputs.data() + t.first * s.input_dim, whole.inputs.data() + w.first * s.input_dim,
                              t.frames * s.input_dim * sizeof(float)) == 0);
            CHECK(std::memcmp(s.targets.data() + t.first * s.target_dim, whole.targets.data() + w.first * s.target_dim,
                              t.frames * s.target_dim * sizeof(float)) == 0);
            first += t.frames;
        }
        CHECK(first == s.frames());
        row += s.frames();
    }
    CHECK(take == whole.takes.size());
    CHECK(row == whole.frames());
    // Read back as one dataset, from the manifest or the files: the whole dataset.
    for (const auto& back : {dataset::read_datasets({f.manifest}), dataset::read_datasets(f.files)}) {
        CHECK(back.inputs == whole.inputs);
        CHECK(back.targets == whole.targets);
        REQUIRE(back.takes.size() == whole.takes.size());
        CHECK(back.takes.back().first == whole.takes.back().first);
        CHECK(!back.build_info.contains("shard"));
    }
    // Shards of two different builds do not mix.
    auto other = o;
    other.with_sensor = false;
    const auto g = dataset::build_dataset_files(files, other, dir / "other.emds");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::read_datasets({f.files[0], g.files[0]}),
                                       "other.emds: header field 'input_dim': expected the same as in");
    // One shard per take when every take reaches the limit.
    const auto tiny = dataset::build_dataset_files(files, o, dir / "tiny.emds", 1);
    CHECK(tiny.files.size() == whole.takes.size());
}

TEST_CASE("dataset: bad thread counts and shard sizes are named; a bad file is reported the same with any thread count") {
    const auto files = streaming_clips();
    if (files.empty()) return;
    auto o = streaming_options();
    o.threads = 0;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(dataset::build_dataset(files, o), "build_dataset: threads: expected at least 1, found 0");
    const auto dir = test::temp_dir("ds_bad");
    test::write_text(dir / "broken.bvh", "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n");
    std::vector<std::filesystem::path> with_bad = {files[0], dir / "broken.bvh", files[1]};
    std::string first_message;
    for (std::size_t threads : {1, 3}) {
        o.threads = threads;
        std::string message;
#if ENVMOTION_HAS_EXCEPTIONS
        try {
            dataset::build_dataset_files(with_bad, o, dir / "x.emds");
        } catch (const std::exception& e) {
            message = e.what();
        }
#endif
        CHECK(message.find("broken.bvh") != std::string::npos);
        if (threads == 1) first_message = message;
        else CHECK(message == first_message);
    }
    CHECK(no_part_files(dir));
    const auto clip = dir / "one";
    std::filesystem::create_directories(clip);
    std::filesystem::copy_file(files[0], clip / "07_01.bvh");
    for (const char* bad : {"--threads 0", "--shard-frames 0", "--threads 1.5", "--shard-frames -3", "--threads two"}) {
        const auto r = test::run_cli("dataset build --bvh '" + clip.string() + "' --out '" + (dir / "c.emds").string() + "' " + bad);
        CHECK_MESSAGE(r.exit_code == 2, bad);
        const std::string flag = std::string(bad).substr(0, std::string(bad).find(' '));
        const std::string found = std::string(bad).substr(std::string(bad).find(' ') + 1);
        CHECK_MESSAGE(r.err.find(flag + ": expected a") != std::string::npos, r.err);
        CHECK_MESSAGE(r.err.find("'" + found + "'") != std::string::npos, r.err);
    }
}

TEST_CASE("cli: dataset build --threads 2 --shard-frames; train reads the manifest as the dataset") {
    const auto files = streaming_clips();
    if (files.empty()) return;
    const auto dir = test::temp_dir("cli_shards");
    const auto clips = dir / "clips";
    std::filesystem::create_directories(clips);
    for (std::size_t i = 0; i < 2; ++i) std::filesystem::copy_file(files[i], clips / files[i].filename());
    const std::string common = "dataset build --bvh '" + clips.string() + "' --crouch-fraction 1 --dev-fraction 0.5 --threads 2";
    const auto a = test::run_cli(common + " --out '" + (dir / "all.emds").string() + "'");
    REQUIRE_MESSAGE(a.exit_code == 0, a.err);
    CHECK(a.err.find("on 2 threads") != std::string::npos);
    const auto s = test::run_cli(common + " --shard-frames 500 --out '" + (dir / "part.emds").string() + "'");
    REQUIRE_MESSAGE(s.exit_code == 0, s.err);
    CHECK(s.err.find("part.shards.json and ") != std::string::npos);
    REQUIRE(std::filesystem::exists(dir / "part-00001.emds"));
    // dataset info: the manifest reports the whole dataset, a shard itself.
    const auto ia = test::run_cli("dataset info '" + (dir / "all.emds").string() + "'");
    const auto im = test::run_cli("dataset info '" + (dir / "part.shards.json").string() + "'");
    const auto i1 = test::run_cli("dataset info '" + (dir / "part-00001.emds").string() + "'");
    REQUIRE_MESSAGE(im.exit_code == 0, im.err);
    const auto ja = nlohmann::json::parse(ia.out), jm = nlohmann::json::parse(im.out), j1s = nlohmann::json::parse(i1.out);
    CHECK(jm["frames"] == ja["frames"]);
    CHECK(jm["train_frames"] == ja["train_frames"]);
    CHECK(jm["crouch_share"] == ja["crouch_share"]);
    CHECK(j1s["frames"].get<std::size_t>() < ja["frames"].get<std::size_t>());
    // The same training run on the whole file and on its shards: the same losses.
    const std::string train = " --hidden 8 --epochs 1 --max-steps 3 --batch 4 --threads 1 --progress none";
    const auto t1 = test::run_cli("train --data '" + (dir / "all.emds").string() + "' --out '" + (dir / "a.emw").string() + "'" + train);
    REQUIRE_MESSAGE(t1.exit_code == 0, t1.err);
    const auto t2 = test::run_cli("train --data '" + (dir / "part.shards.json").string() + "' --out '" + (dir / "b.emw").string() + "'" + train);
    REQUIRE_MESSAGE(t2.exit_code == 0, t2.err);
    const auto j1 = nlohmann::json::parse(t1.out), j2 = nlohmann::json::parse(t2.out);
    CHECK(j1["steps"].get<int>() >= 2);
    CHECK(j1["steps"] == j2["steps"]);
    CHECK(j1["final_train_loss"].get<double>() > 0.0);
    CHECK(j1["final_train_loss"] == j2["final_train_loss"]);
    CHECK(j1["best_dev_loss"] == j2["best_dev_loss"]);
}
