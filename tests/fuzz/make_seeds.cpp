// Writes the seed corpora of the fuzz harnesses from the real data (never committed): short
// BVH/Kinect/NTU/pose-table excerpts, tiny model files (.emw, .safetensors, .npz) and tiny .emds.
// Usage: make_seeds <data dir> <out dir>   (out dir gets bvh/ pose_csv/ kinect_csv/ ntu/ model/ dataset/)
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/dataset.hpp>
#include <envmotion/io/bvh.hpp>
#include <envmotion/io/csv.hpp>
#include <envmotion/io/kinect_csv.hpp>
#include <envmotion/io/ntu_skeleton.hpp>
#include <envmotion/io/weights.hpp>

#include <cstdio>
#include <stdexcept>
#include <filesystem>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace envmotion;

namespace {

void put(const fs::path& p, std::string_view bytes) { io::detail::write_file(p, bytes); }

/// The hierarchy, the MOTION header and the first `frames` frame lines (fewer when the take is
/// shorter), with "Frames:" saying how many were kept.
std::string truncated_bvh(const std::string& text, std::size_t frames) {
    std::string header, body;
    std::size_t pos = 0, kept = 0, frames_at = std::string::npos;
    bool in_frames = false;
    while (pos < text.size() && kept < frames) {
        std::size_t end = text.find('\n', pos);
        if (end == std::string::npos) end = text.size();
        const std::string line = text.substr(pos, end - pos) + "\n";
        pos = end + 1;
        if (in_frames) {
            if (line.find_first_not_of(" \t\r\n") == std::string::npos) continue;
            body += line;
            ++kept;
        } else {
            if (line.rfind("Frames:", 0) == 0) frames_at = header.size();
            else header += line;
            in_frames = in_frames || line.rfind("Frame Time:", 0) == 0;
        }
    }
    if (frames_at == std::string::npos) throw std::runtime_error("truncated_bvh: no 'Frames:' line");
    header.insert(frames_at, "Frames: " + std::to_string(kept) + "\n");
    return header + body;
}

/// The first `lines` lines of a text file.
std::string head(const std::string& text, std::size_t lines) {
    std::size_t pos = 0;
    for (std::size_t i = 0; i < lines && pos != std::string::npos; ++i) {
        pos = text.find('\n', pos);
        if (pos != std::string::npos) ++pos;
    }
    return pos == std::string::npos ? text : text.substr(0, pos);
}

std::string tiny_model(io::WeightDtype dtype, std::size_t self_test_steps, std::uint64_t seed) {
    io::ModelFile mf;
    mf.dtype = dtype;
    mf.params = nn::random_lstm_dense(3, 2, 2, seed);
    if (dtype == io::WeightDtype::bf16)
        for (auto* v : {&mf.params.lstm.weight_ih, &mf.params.lstm.weight_hh, &mf.params.lstm.bias_ih,
                        &mf.params.lstm.bias_hh, &mf.params.dense.weight, &mf.params.dense.bias})
            for (auto& f : *v) f = nn::to_float(nn::to_bf16(f));
    mf.metadata.input_joints = {"Head"};
    mf.metadata.output_joints = {"Hips"};
    mf.metadata.input_mean = {0.0f, 0.5f, -0.5f};
    mf.metadata.input_std = {1.0f, 2.0f, 0.5f};
    mf.metadata.output_mean = {0.0f, 1.0f};
    mf.metadata.output_std = {1.0f, 1.0f};
    mf.metadata.sensor = {{"rows", 5}, {"cols", 5}, {"layers", 2}};
    mf.metadata.extra["producer"] = "tests/fuzz/make_seeds";
    if (self_test_steps) mf.self_test = io::make_self_test(mf.params, self_test_steps, seed);
    const auto bytes = io::serialize_model_file(mf);
    return std::string(bytes.begin(), bytes.end());
}

std::vector<std::pair<std::string, nn::LstmDenseParams>> tiny_tensors() {
    return {{"a", nn::random_lstm_dense(3, 2, 2, 7)}};
}

void le32(std::string& s, std::uint32_t v) {
    for (int k = 0; k < 4; ++k) s += static_cast<char>((v >> (8 * k)) & 0xFFu);
}
void le16(std::string& s, std::uint16_t v) {
    s += static_cast<char>(v & 0xFFu);
    s += static_cast<char>(v >> 8);
}

struct NamedTensor {
    std::string name;
    std::vector<std::size_t> shape;
    const std::vector<float>* data;
};
std::vector<NamedTensor> state_dict(const nn::LstmDenseParams& p) {
    const std::size_t in = p.input(), h = p.hidden(), out = p.output();
    return {{"lstm.weight_ih_l0", {4 * h, in}, &p.lstm.weight_ih}, {"lstm.weight_hh_l0", {4 * h, h}, &p.lstm.weight_hh},
            {"lstm.bias_ih_l0", {4 * h}, &p.lstm.bias_ih},         {"lstm.bias_hh_l0", {4 * h}, &p.lstm.bias_hh},
            {"linear.weight", {out, h}, &p.dense.weight},          {"linear.bias", {out}, &p.dense.bias}};
}
std::string float_bytes(const std::vector<float>& v) {
    std::string s;
    for (float f : v) {
        std::uint32_t u;
        std::memcpy(&u, &f, 4);
        le32(s, u);
    }
    return s;
}

/// A safetensors file (F32 tensors) written from the format's definition.
std::string tiny_safetensors(const nn::LstmDenseParams& p) {
    nlohmann::json h = nlohmann::json::object();
    std::string data;
    for (const auto& t : state_dict(p)) {
        const std::size_t b = data.size();
        data += float_bytes(*t.data);
        h[t.name] = {{"dtype", "F32"}, {"shape", t.shape}, {"data_offsets", {b, data.size()}}};
    }
    h["__metadata__"] = {{"format", "pt"}};
    const std::string text = h.dump();
    std::string out;
    const std::uint64_t n = text.size();
    le32(out, static_cast<std::uint32_t>(n));
    le32(out, static_cast<std::uint32_t>(n >> 32));
    return out + text + data;
}

/// An uncompressed .npz (ZIP of stored .npy v1.0 members, '<f4'), as numpy.savez writes it.
std::string tiny_npz(const nn::LstmDenseParams& p) {
    std::string zip;
    for (const auto& t : state_dict(p)) {
        std::string shape = "(";
        for (std::size_t i = 0; i < t.shape.size(); ++i) shape += std::to_string(t.shape[i]) + (t.shape.size() == 1 ? "," : i + 1 < t.shape.size() ? ", " : "");
        shape += ")";
        std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': " + shape + ", }";
        while ((10 + header.size() + 1) % 64) header += ' ';
        header += '\n';
        std::string npy = "\x93NUMPY";
        npy += '\x01';
        npy += '\x00';
        le16(npy, static_cast<std::uint16_t>(header.size()));
        npy += header + float_bytes(*t.data);
        const std::string name = t.name + ".npy";
        const auto crc = io::detail::crc32(reinterpret_cast<const unsigned char*>(npy.data()), npy.size());
        le32(zip, 0x04034b50u);
        le16(zip, 20);
        le16(zip, 0);
        le16(zip, 0);
        le32(zip, 0);
        le32(zip, crc);
        le32(zip, static_cast<std::uint32_t>(npy.size()));
        le32(zip, static_cast<std::uint32_t>(npy.size()));
        le16(zip, static_cast<std::uint16_t>(name.size()));
        le16(zip, 0);
        zip += name + npy;
    }
    le32(zip, 0x06054b50u);  // end of central directory signature: the reader stops here
    return zip + std::string(18, '\0');
}

std::string emds_bytes(const dataset::Dataset& ds, const fs::path& tmp) {
    dataset::write_dataset(ds, tmp);
    const std::string bytes = io::detail::read_file(tmp);
    fs::remove(tmp);
    return bytes;
}

/// The first `frames` rows of a built dataset, takes clipped to them.
dataset::Dataset first_frames(dataset::Dataset ds, std::size_t frames) {
    frames = std::min(frames, ds.frames());
    ds.inputs.resize(frames * ds.input_dim);
    ds.targets.resize(frames * ds.target_dim);
    std::vector<dataset::TakeInfo> kept;
    for (auto t : ds.takes) {
        if (t.first >= frames) continue;
        t.frames = std::min(t.frames, frames - t.first);
        t.crouch_frames = std::min(t.crouch_frames, t.frames);
        t.ceiling_frames = std::min(t.ceiling_frames, t.frames);
        kept.push_back(t);
    }
    ds.takes = kept;
    return ds;
}

dataset::Dataset hand_dataset() {
    dataset::Dataset ds;
    ds.input_dim = 2;
    ds.target_dim = 3;
    ds.with_sensor = false;
    ds.input_names = {"Head_r0", "Head_r1"};
    ds.target_names = {"Hips_r0", "Spine_r0", "root_height"};
    ds.target_joints = {"Hips", "Spine"};
    ds.target_parents = {-1, 0};
    ds.target_offsets = {{{0.0, 0.0, 0.0}}, {{0.0, 0.1, 0.0}}};
    ds.sensor = nullptr;
    ds.standing_head_top = 1.7;
    ds.inputs = {0.1f, 0.2f, 0.3f, 0.4f};
    ds.targets = {1.0f, 2.0f, 0.9f, 1.5f, 2.5f, 0.8f};
    ds.input_mean = {0.2f, 0.3f};
    ds.input_std = {0.1f, 0.1f};
    ds.target_mean = {1.25f, 2.25f, 0.85f};
    ds.target_std = {0.25f, 0.25f, 0.05f};
    ds.build_info = {{"seed", 1}};
    dataset::TakeInfo t;
    t.name = "x";
    t.source = "x.bvh";
    t.variant = "upright";
    t.split = "train";
    t.first = 0;
    t.frames = 2;
    ds.takes = {t};
    return ds;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: make_seeds <data dir> <out dir>\n");
        return 2;
    }
    const fs::path data = argv[1], out = argv[2];
    try {
        for (const char* d : {"bvh", "pose_csv", "kinect_csv", "ntu", "model", "dataset"}) {
            fs::remove_all(out / d);
            fs::create_directories(out / d);
        }
        // BVH: hierarchy + 4 frames of a few CMU takes, and the writer's rendering of one.
        const std::vector<std::string> takes = {"02_01", "09_03", "07_01", "01_05"};
        for (const auto& name : takes) {
            const fs::path p = data / "mocap" / "cmu" / (name + ".bvh");
            if (!fs::exists(p)) continue;
            // 4 frames: the hierarchy dominates the size; short inputs keep the fuzzer fast.
            const std::string bvh = truncated_bvh(io::detail::read_file(p), 4);
            put(out / "bvh" / (name + "_4f.bvh"), bvh);
        }
        {
            const std::string bvh = truncated_bvh(io::detail::read_file(data / "mocap" / "cmu" / "02_01.bvh"), 3);
            const auto clip = io::parse_bvh<double>(bvh, "02_01.bvh");
            put(out / "bvh" / "02_01_3f_rewritten.bvh", io::format_bvh(clip));
            // Pose tables of that skeleton (fuzz_pose_csv reads 02_01.bvh's skeleton).
            put(out / "pose_csv" / "02_01_3f.csv", io::format_csv_table(io::pose_table(clip)));
            auto two = io::pose_table(clip);
            two.rows.resize(2);
            put(out / "pose_csv" / "02_01_2f.csv", io::format_csv_table(two));
        }
        // Kinect CSV: the first 3 frames of each recording; NTU text of the same bodies.
        const fs::path kin = data / "kinect" / "microsoft_labanotationsuite";
        bool ntu_done = false;
        for (const auto& e : fs::directory_iterator(kin)) {
            if (e.path().extension() != ".csv") continue;
            const std::string text = head(io::detail::read_file(e.path()), 3);
            put(out / "kinect_csv" / (e.path().stem().string() + "_3f.csv"), text);
            if (!ntu_done) {
                auto rec = io::parse_kinect_csv<double>(head(text, 2), e.path().string());
                put(out / "ntu" / (e.path().stem().string() + "_2f.skeleton"), io::format_ntu_skeleton(rec));
                rec.bodies[0].states.fill(skeleton::TrackingState::not_tracked);  // an empty frame: body count 0
                put(out / "ntu" / (e.path().stem().string() + "_empty_first.skeleton"), io::format_ntu_skeleton(rec));
                ntu_done = true;
            }
        }
        // Models: tiny .emw files (f32 with a self-test, bf16 without), safetensors and npz.
        put(out / "model" / "tiny_f32_selftest.emw", tiny_model(io::WeightDtype::f32, 2, 1));
        put(out / "model" / "tiny_bf16.emw", tiny_model(io::WeightDtype::bf16, 0, 2));
        for (const auto& [name, p] : tiny_tensors()) {
            put(out / "model" / (name + ".safetensors"), tiny_safetensors(p));
            put(out / "model" / (name + ".npz"), tiny_npz(p));
        }
        // Datasets: a hand-made 2-frame one and the first 3 frames of one built from 3 s of 02_01.
        put(out / "dataset" / "hand_2f.emds", emds_bytes(hand_dataset(), out / "dataset" / "tmp.emds"));
        {
            const fs::path bvh = out / "dataset" / "02_01_3s.bvh";
            put(bvh, truncated_bvh(io::detail::read_file(data / "mocap" / "cmu" / "02_01.bvh"), 360));
            dataset::DatasetOptions o;
            o.crouch_fraction = 0.0;
            const auto ds = dataset::build_dataset({bvh}, o);
            fs::remove(bvh);
            put(out / "dataset" / "02_01_built_3f.emds", emds_bytes(first_frames(ds, 3), out / "dataset" / "tmp.emds"));
            dataset::DatasetOptions no_sensor = o;
            no_sensor.with_sensor = false;
            no_sensor.encoding = math::RotationEncoding::rot6d;
            put(bvh, truncated_bvh(io::detail::read_file(data / "mocap" / "cmu" / "02_01.bvh"), 360));
            const auto ds2 = dataset::build_dataset({bvh}, no_sensor);
            fs::remove(bvh);
            put(out / "dataset" / "02_01_built_rot6d_1f.emds", emds_bytes(first_frames(ds2, 1), out / "dataset" / "tmp.emds"));
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_seeds: %s\n", e.what());
        return 1;
    }
    return 0;
}
