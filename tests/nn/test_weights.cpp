// Model file: round trips, typed loading with self-test, and malformed files failing clearly.
// SPDX-License-Identifier: MIT
#include <envmotion/io/npz.hpp>
#include <envmotion/io/safetensors.hpp>
#include <envmotion/io/weights.hpp>

#include "nn_test_util.hpp"
#include "test_support.hpp"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

using namespace envmotion;
using namespace envmotion::nn;
using envmotion::io::ModelFile;

namespace {

using Small = LstmDense<float, 7, 16, 5>;

ModelFile small_file(bool with_self_test = true) {
    ModelFile mf;
    mf.params = random_lstm_dense(7, 16, 5, 21);
    mf.metadata.rotation_encoding = math::RotationEncoding::rot6d;
    mf.metadata.input_joints = {"Head", "Neck"};
    mf.metadata.output_joints = {"Hips"};
    mf.metadata.input_mean.assign(7, 0.5f);
    mf.metadata.input_std.assign(7, 2.0f);
    mf.metadata.sensor = {{"grid", {5, 5, 2}}, {"cell", 0.4}};
    mf.metadata.extra["producer"] = "test";
    if (with_self_test) mf.self_test = io::make_self_test(mf.params, 12, 3, 1e-5f);
    return mf;
}

/// Rewrites the trailing CRC so a deliberately edited file passes the checksum.
void fix_crc(std::vector<unsigned char>& b) {
    const std::uint32_t c = io::detail::crc32(b.data(), b.size() - 4);
    for (int i = 0; i < 4; ++i) b[b.size() - 4 + static_cast<std::size_t>(i)] = static_cast<unsigned char>(c >> (8 * i));
}

void put_u32(std::vector<unsigned char>& b, std::size_t at, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) b[at + static_cast<std::size_t>(i)] = static_cast<unsigned char>(v >> (8 * i));
}

/// Offset of the first data byte of the named tensor in a serialized file.
std::size_t tensor_data_offset(const std::vector<unsigned char>& b, const std::string& name) {
    const std::string needle = name;
    auto it = std::search(b.begin(), b.end(), needle.begin(), needle.end());
    REQUIRE(it != b.end());
    std::size_t at = static_cast<std::size_t>(it - b.begin()) + name.size();
    std::uint32_t ndim = 0;
    std::memcpy(&ndim, &b[at], 4);
    return at + 4 + 4 * ndim;
}

io::ModelFile parse(const std::vector<unsigned char>& b) { return io::parse_model_file(b, "m.emw"); }

}  // namespace

TEST_CASE("weights file: write -> read round trip keeps every value, the metadata and the self-test") {
    const auto mf = small_file();
    const auto dir = envmotion::test::temp_dir("nn_weights_rt");
    io::write_model_file(dir / "m.emw", mf);
    const auto back = io::read_model_file(dir / "m.emw");
    CHECK(back.dtype == io::WeightDtype::f32);
    CHECK(back.params.lstm.weight_ih == mf.params.lstm.weight_ih);
    CHECK(back.params.lstm.weight_hh == mf.params.lstm.weight_hh);
    CHECK(back.params.lstm.bias_ih == mf.params.lstm.bias_ih);
    CHECK(back.params.lstm.bias_hh == mf.params.lstm.bias_hh);
    CHECK(back.params.dense.weight == mf.params.dense.weight);
    CHECK(back.params.dense.bias == mf.params.dense.bias);
    CHECK(back.metadata.rotation_encoding == math::RotationEncoding::rot6d);
    CHECK(back.metadata.input_joints == mf.metadata.input_joints);
    CHECK(back.metadata.output_joints == mf.metadata.output_joints);
    CHECK(back.metadata.input_mean == mf.metadata.input_mean);
    CHECK(back.metadata.input_std == mf.metadata.input_std);
    CHECK(back.metadata.output_mean.empty());
    CHECK(back.metadata.sensor == mf.metadata.sensor);
    CHECK(back.metadata.extra["producer"] == "test");
    REQUIRE(back.self_test);
    CHECK(back.self_test->steps == 12);
    CHECK(back.self_test->inputs == mf.self_test->inputs);
    CHECK(back.self_test->outputs == mf.self_test->outputs);
    // The same bytes again (deterministic writer).
    CHECK(io::serialize_model_file(back) == io::serialize_model_file(mf));
}

TEST_CASE("weights file: bf16 dtype stores rounded values at half the size") {
    auto mf = small_file(false);
    const auto f32_bytes = io::serialize_model_file(mf).size();
    mf.dtype = io::WeightDtype::bf16;
    const auto bytes = io::serialize_model_file(mf);
    CHECK(bytes.size() < f32_bytes * 6 / 10);
    const auto back = parse(bytes);
    CHECK(back.dtype == io::WeightDtype::bf16);
    for (std::size_t i = 0; i < mf.params.lstm.weight_hh.size(); ++i)
        REQUIRE(back.params.lstm.weight_hh[i] == to_float(to_bf16(mf.params.lstm.weight_hh[i])));
}

TEST_CASE("weights file: load_model runs the self-test and returns a working model") {
    const auto mf = small_file();
    const auto lm = io::load_model<Small>(mf, "m.emw");
    CHECK(lm.self_test_error >= 0.0f);
    CHECK(lm.self_test_error <= 1e-5f);
    auto model = lm.model;
    const auto y = nn_test::run(model, mf.self_test->inputs);
    CHECK(nn_test::max_abs_diff(y, mf.self_test->outputs) <= 1e-5f);
    // reduced-precision models load from the same file (self-test checked in fp32)
    const auto lb = io::load_model<LstmDense<float, 7, 16, 5, backend::Simd, bf16>>(mf, "m.emw");
    CHECK(lb.self_test_error <= 1e-5f);
    const auto lr = io::load_model<LstmDense<float, 7, 16, 5, backend::Reference, std::int8_t>>(mf, "m.emw");
    CHECK(lr.self_test_error <= 1e-5f);
}

TEST_CASE("weights file: a model type of another shape is refused naming both shapes") {
    const auto mf = small_file();
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR((io::load_model<LstmDense<float, 7, 32, 5>>(mf, "m.emw")),
                                       "m.emw: the file holds a model of shape [in=7, hidden=16, out=5] but the model "
                                       "type expects [in=7, hidden=32, out=5]");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR((io::load_model<PaperModel<>>(mf, "m.emw")),
                                       "expects [in=101, hidden=1000, out=153]");
}

TEST_CASE("weights file: malformed files fail with messages naming file, offset, expected and found") {
    const auto good = io::serialize_model_file(small_file());
    REQUIRE_NOTHROW(parse(good));

    SUBCASE("missing file") {
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::read_model_file("/nonexistent/dir/m.emw"),
                                           "[envmotion.io_error] cannot open '/nonexistent/dir/m.emw' for reading");
    }
    SUBCASE("empty / shorter than the header") {
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(std::vector<unsigned char>(good.begin(), good.begin() + 20)),
                                           "m.emw: truncated: 20 bytes, a model file header needs 40");
    }
    SUBCASE("truncated inside tensor data") {
        const std::size_t at = tensor_data_offset(good, "lstm.weight_hh_l0");
        std::vector<unsigned char> b(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(at + 100));
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "m.emw: truncated at offset " + std::to_string(at) +
                                                         " reading tensor 'lstm.weight_hh_l0' data: need 1024 x 4 bytes, 100 left");
    }
    SUBCASE("truncated checksum") {
        std::vector<unsigned char> b(good.begin(), good.end() - 2);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "reading checksum: need 4 bytes, 2 left");
    }
    SUBCASE("wrong magic") {
        auto b = good;
        std::memcpy(b.data(), "PK\x03\x04xxxx", 8);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "m.emw: not an envmotion model file: magic at offset 0 should be 'EMWMODEL', found 'PK??xxxx'");
    }
    SUBCASE("wrong version") {
        auto b = good;
        put_u32(b, 8, 7);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "m.emw: unsupported model file version 7 at offset 8 (this build reads version 1)");
    }
    SUBCASE("unknown dtype") {
        auto b = good;
        put_u32(b, 12, 5);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "m.emw: dtype at offset 12 should be 0 (f32) or 1 (bf16), found 5");
    }
    SUBCASE("NaN in a weight") {
        auto b = good;
        const std::size_t at = tensor_data_offset(b, "linear.weight");
        const float nan = NAN;
        std::memcpy(&b[at + 4 * 3], &nan, 4);
        fix_crc(b);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "m.emw: tensor 'linear.weight' element 3 (offset " +
                                                         std::to_string(at + 12) + ") is NaN");
    }
    SUBCASE("infinity in the self-test") {
        auto b = good;
        const float inf = INFINITY;
        std::memcpy(&b[b.size() - 8], &inf, 4);  // last expected output
        fix_crc(b);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "self-test outputs element 59");
    }
    SUBCASE("a flipped bit fails the checksum") {
        auto b = good;
        b[tensor_data_offset(b, "lstm.weight_ih_l0") + 5] ^= 0x10;
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "checksum mismatch at offset " + std::to_string(b.size() - 4));
    }
    SUBCASE("trailing bytes") {
        auto b = good;
        b.push_back(0);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "m.emw: 1 unexpected bytes after the checksum at offset " + std::to_string(good.size()));
    }
    SUBCASE("tensor shape disagrees with the header dims") {
        auto mf = small_file(false);
        mf.metadata.input_mean.clear();  // (else the 7 normalisation values fail first)
        mf.metadata.input_std.clear();
        auto b = io::serialize_model_file(mf);
        put_u32(b, 16, 8);  // header says in=8, tensor is [64, 7]
        fix_crc(b);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "m.emw: tensor 'lstm.weight_ih_l0' has shape [64, 7] but the header dims "
                                                     "[in=8, hidden=16, out=5] need [64, 8]");
    }
    SUBCASE("missing tensor") {
        auto mf = small_file(false);
        auto b = io::serialize_model_file(mf);
        put_u32(b, 28, 5);  // claim 5 tensors: the 6th record is then read as the checksum
        // cut the last tensor record (linear.bias: 4 + 11 + 4 + 4 + 5 * 4 bytes) before the CRC
        b.erase(b.end() - 4 - (4 + 11 + 4 + 4 + 20), b.end() - 4);
        fix_crc(b);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "m.emw: missing tensor 'linear.bias'");
    }
    SUBCASE("metadata is not valid JSON") {
        auto mf = small_file(false);
        auto b = io::serialize_model_file(mf);
        b[40] = '[';
        b[41] = '[';
        fix_crc(b);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "m.emw: metadata JSON at offset 40 is invalid");
    }
    SUBCASE("unknown rotation encoding") {
        auto mf = small_file(false);
        mf.metadata.extra.clear();
        auto b = io::serialize_model_file(mf);
        const std::string from = "\"rot6d\"", to = "\"quat6\"";
        auto it = std::search(b.begin(), b.end(), from.begin(), from.end());
        REQUIRE(it != b.end());
        std::copy(to.begin(), to.end(), it);
        fix_crc(b);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(b), "m.emw: metadata field 'rotation_encoding': expected \"expmap\", \"euler\" or \"rot6d\", found \"quat6\"");
    }
    SUBCASE("normalisation of the wrong length") {
        auto mf = small_file(false);
        mf.metadata.output_std.assign(4, 1.0f);
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR(parse(io::serialize_model_file(mf)),
                                           "m.emw: metadata field 'normalisation.output_std': expected 5 values, found 4");
    }
    SUBCASE("self-test that the weights do not reproduce") {
        auto mf = small_file();
        mf.self_test->outputs[17] += 0.25f;
        ENVMOTION_CHECK_THROWS_WITH_SUBSTR((io::load_model<Small>(parse(io::serialize_model_file(mf)), "m.emw")),
                                           "m.emw: self-test failed: max |output - expected| = 0.25");
    }
}

TEST_CASE("weights file: the writer refuses NaN weights and inconsistent self-tests") {
    auto mf = small_file();
    mf.params.lstm.bias_hh[2] = NAN;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::serialize_model_file(mf), "tensor 'lstm.bias_hh_l0' element 2 is not finite");
    auto mf2 = small_file();
    mf2.self_test->outputs.pop_back();
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::serialize_model_file(mf2), "self-test of 12 steps needs 84 inputs and 60 outputs, found 84 and 59");
}

// ---- fuzz findings in the outside-format readers (tests/fuzz/fuzz_model) -------------------------

namespace {
std::vector<unsigned char> bytes_of(const std::string& s) { return {s.begin(), s.end()}; }

std::string safetensors_bytes(const std::string& header, std::size_t data_bytes) {
    std::string out;
    const std::uint64_t n = header.size();
    for (int k = 0; k < 8; ++k) out += static_cast<char>((n >> (8 * k)) & 0xFFu);
    return out + header + std::string(data_bytes, '\0');
}

/// One stored ZIP member holding an .npy v1.0 with the given header text and data bytes.
std::string npz_bytes(const std::string& npy_header, std::size_t data_bytes) {
    std::string npy = "\x93NUMPY";
    npy += '\x01';
    npy += '\x00';
    npy += static_cast<char>(npy_header.size() & 0xFFu);
    npy += static_cast<char>(npy_header.size() >> 8);
    npy += npy_header + std::string(data_bytes, '\0');
    const std::uint32_t crc = io::detail::crc32(reinterpret_cast<const unsigned char*>(npy.data()), npy.size());
    std::string zip;
    auto le = [&](std::uint32_t v, int n) {
        for (int k = 0; k < n; ++k) zip += static_cast<char>((v >> (8 * k)) & 0xFFu);
    };
    le(0x04034b50u, 4);
    le(20, 2);
    le(0, 2);
    le(0, 2);
    le(0, 4);
    le(crc, 4);
    le(static_cast<std::uint32_t>(npy.size()), 4);
    le(static_cast<std::uint32_t>(npy.size()), 4);
    le(5, 2);
    le(0, 2);
    return zip + "a.npy" + npy;
}
}  // namespace

TEST_CASE("safetensors: a shape whose element count wraps around 2^64 is a parse error (fuzz finding)") {
    // [2^62 + 1] x F32 "needs" (2^62 + 1) * 4 = 4 bytes after wrapping: the offsets matched and the
    // tensor was sized from 2^62 + 1 elements (std::length_error escaped the reader).
    const auto b = bytes_of(safetensors_bytes(R"({"a":{"dtype":"F32","shape":[4611686018427387905],"data_offsets":[0,4]}})", 4));
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_safetensors(b, "w.safetensors"),
                                       "[envmotion.parse_error] w.safetensors: tensor 'a': shape [4611686018427387905] of F32 needs more "
                                       "than the 4 data bytes of the file");
    // A shape that fits is still read.
    const auto ok = bytes_of(safetensors_bytes(R"({"a":{"dtype":"F32","shape":[1,1],"data_offsets":[0,4]}})", 4));
    const auto t = io::parse_safetensors(ok, "w.safetensors");
    CHECK(t.at("a").shape == std::vector<std::size_t>{1, 1});
    CHECK(t.at("a").data == std::vector<float>{0.0f});
}

TEST_CASE("npz: a header key with no value, and shapes whose product wraps, are parse errors (fuzz findings)") {
    // "{'descr':     " (the value missing at the end of the header) indexed past the string.
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_npz(bytes_of(npz_bytes("{'descr':     ", 0)), "w.npz"),
                                       "w.npz: member 'a.npy': npy header: expected a value after 'descr'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(io::parse_npz(bytes_of(npz_bytes("{'descr': '<f4", 0)), "w.npz"),
                                       "w.npz: member 'a.npy': npy header: unterminated value of 'descr'");
    // (2^32, 2^32) wrapped the element count to 0: accepted as a tensor of that shape with no data.
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(
        io::parse_npz(bytes_of(npz_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (4294967296, 4294967296), }", 0)), "w.npz"),
        "w.npz: member 'a.npy': npy shape (4294967296, 4294967296): expected non-negative integers whose product fits the 0 data bytes");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(
        io::parse_npz(bytes_of(npz_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (x2,), }", 8)), "w.npz"),
        "npy shape (x2,): expected non-negative integers");
    const auto t = io::parse_npz(bytes_of(npz_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }", 8)), "w.npz");
    CHECK(t.at("a").shape == std::vector<std::size_t>{2});
    CHECK(t.at("a").data.size() == 2);
}
