// `envmotion nn random|verify|run` end to end, outputs checked against the library.
// SPDX-License-Identifier: MIT
#include <envmotion/io/weights.hpp>
#include <envmotion/nn/dynamic_lstm_dense.hpp>

#include "nn_test_util.hpp"
#include "test_support.hpp"

#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

namespace {
int cli(const std::string& args) {
    const std::string cmd = std::string(ENVMOTION_TEST_CLI) + " " + args + " > /dev/null 2>&1";
    return std::system(cmd.c_str());
}
std::vector<float> read_numbers(const std::filesystem::path& p) {
    std::vector<float> v;
    std::string text = envmotion::test::read_text(p);
    for (char& c : text)
        if (c == ',' || c == '\n') c = ' ';
    std::istringstream ss(text);
    float f;
    while (ss >> f) v.push_back(f);
    return v;
}
}  // namespace

TEST_CASE("cli: nn random -> verify -> run (simd and reference) reproduces the library's outputs") {
    const auto dir = envmotion::test::temp_dir("nn_cli");
    const auto model = (dir / "m.emw").string();
    REQUIRE(cli("nn random --in 12 --hidden 24 --out 9 --seed 5 --model " + model) == 0);
    CHECK(cli("nn verify --model " + model) == 0);
    const auto mf = envmotion::io::read_model_file(model);
    const auto x = nn_test::input_sequence(30, 12, 8);
    std::ostringstream csv;
    csv.precision(9);
    for (std::size_t t = 0; t < 30; ++t)
        for (std::size_t k = 0; k < 12; ++k) csv << x[t * 12 + k] << (k == 11 ? "\n" : ",");
    envmotion::test::write_text(dir / "x.csv", csv.str());
    envmotion::nn::DynamicLstmDense ref(mf.params);
    const auto expected = ref.run(x);
    for (const char* backend : {"simd", "reference"}) {
        const auto out = dir / (std::string("y_") + backend + ".csv");
        REQUIRE(cli("nn run --model " + model + " --input " + (dir / "x.csv").string() + " --out " + out.string() +
                    " --backend " + backend) == 0);
        const auto y = read_numbers(out);
        CHECK(y.size() == 30 * 9);
        CHECK(nn_test::max_abs_diff(y, expected) <= 1e-6f);
    }
    // a corrupted file fails verify and run with a non-zero status
    auto bytes = envmotion::io::detail::read_file_bytes(model);
    bytes[100] ^= 1;
    envmotion::io::detail::write_file_bytes(dir / "bad.emw", bytes);
    CHECK(cli("nn verify --model " + (dir / "bad.emw").string()) != 0);
    CHECK(cli("nn run --model " + (dir / "bad.emw").string() + " --input " + (dir / "x.csv").string() + " --out " +
              (dir / "z.csv").string()) != 0);
    // bad usage
    CHECK(cli("nn run --model " + model) != 0);
    CHECK(cli("nn random --in 0 --model " + model) != 0);
}

TEST_CASE("cli: nn run runs a shape no binary compiles (hidden 64, as a PyTorch export) on the SIMD kernels by default") {
    const auto dir = envmotion::test::temp_dir("nn_cli_any_shape");
    const auto model = (dir / "m64.emw").string();
    REQUIRE(cli("nn random --in 33 --hidden 64 --out 20 --seed 9 --init trained-like --model " + model) == 0);
    const auto mf = envmotion::io::read_model_file(model);
    const auto x = nn_test::input_sequence(25, 33, 4);
    std::ostringstream csv;
    csv.precision(9);
    for (std::size_t t = 0; t < 25; ++t)
        for (std::size_t k = 0; k < 33; ++k) csv << x[t * 33 + k] << (k == 32 ? "\n" : ",");
    envmotion::test::write_text(dir / "x.csv", csv.str());
    const auto expected = envmotion::nn::DynamicLstmDense(mf.params).run(x);
    for (const char* storage : {"f32", "bf16", "int8"}) {
        const auto out = dir / (std::string("y_") + storage + ".csv");
        REQUIRE(cli("nn run --model " + model + " --input " + (dir / "x.csv").string() + " --out " + out.string() +
                    " --storage " + storage) == 0);
        const auto y = read_numbers(out);
        REQUIRE(y.size() == 25 * 20);
        // f32: reordering only; bf16 / int8: the storage's rounding of the weights.
        CHECK(nn_test::max_abs_diff(y, expected) <= (std::string(storage) == "f32" ? 1e-5f : 0.1f));
        if (std::string(storage) != "f32") CHECK(nn_test::max_abs_diff(y, expected) > 1e-6f);
    }
}
