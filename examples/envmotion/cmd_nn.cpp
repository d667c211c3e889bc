// `envmotion nn run|verify|random|info`: run, check and create model files (.emw).
// SPDX-License-Identifier: MIT
#include "cli.hpp"

#include <envmotion/io/weights.hpp>
#include <envmotion/nn/dynamic_lstm_dense.hpp>
#include <envmotion/nn/dynamic_simd_lstm_dense.hpp>
#include <envmotion/nn/lstm_dense.hpp>
#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/runtime/network.hpp>
#if ENVMOTION_RUNTIME_DISPATCH
#include <envmotion/nn/dispatch.hpp>
#endif

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

using namespace envmotion_cli;
namespace nn = envmotion::nn;
namespace io = envmotion::io;

namespace {

/// Rows of numbers, no header, exactly `cols` per row; errors name file, line and column.
std::vector<float> read_csv(const std::string& path, std::size_t cols) {
    std::ifstream f(path);
    if (!f) ENVMOTION_THROW(io_error, "cannot open '" + path + "' for reading");
    std::vector<float> v;
    std::string line;
    std::size_t lineno = 0;
    while (std::getline(f, line)) {
        ++lineno;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.find_first_not_of(" \t") == std::string::npos) continue;
        std::size_t col = 0, pos = 0;
        while (true) {
            const std::size_t comma = line.find(',', pos);
            const std::string cell = line.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
            ++col;
            char* end = nullptr;
            errno = 0;
            const float x = std::strtof(cell.c_str(), &end);
            const bool blank_tail = end && std::string(end).find_first_not_of(" \t") == std::string::npos;
            if (cell.find_first_not_of(" \t") == std::string::npos || !blank_tail || errno == ERANGE || !std::isfinite(x))
                ENVMOTION_THROW(parse_error, path + ":" + std::to_string(lineno) + ": column " + std::to_string(col) +
                                                 ": expected a finite number, found '" + cell + "'");
            v.push_back(x);
            if (comma == std::string::npos) break;
            pos = comma + 1;
        }
        if (col != cols)
            ENVMOTION_THROW(dimension_error, path + ":" + std::to_string(lineno) + ": expected " + std::to_string(cols) +
                                                 " columns (the model's inputs), found " + std::to_string(col));
    }
    return v;
}

void write_csv(const std::string& path, const std::vector<float>& v, std::size_t cols) {
    std::ofstream f(path);
    if (!f) ENVMOTION_THROW(io_error, "cannot open '" + path + "' for writing");
    char buf[32];
    for (std::size_t i = 0; i < v.size(); ++i) {
        std::snprintf(buf, sizeof buf, "%.9g", static_cast<double>(v[i]));
        f << buf << ((i + 1) % cols == 0 ? "\n" : ",");
    }
    if (!f) ENVMOTION_THROW(io_error, "error writing '" + path + "'");
}

/// Runs a compile-time model type over the frames; false when the file's shape is not Model's.
template <class Model>
bool try_run(const io::ModelFile& mf, const std::string& name, const std::vector<float>& x, std::vector<float>& y) {
    using Tr = nn::lstm_dense_traits<Model>;
    if (mf.params.input() != Tr::input || mf.params.hidden() != Tr::hidden || mf.params.output() != Tr::output)
        return false;
    auto lm = io::load_model<Model>(mf, name);
    const std::size_t steps = x.size() / Tr::input;
    y.resize(steps * Tr::output);
    lm.model.reset();
    for (std::size_t t = 0; t < steps; ++t) {
        const auto o = lm.model.step(std::span<const float, Tr::input>(x.data() + t * Tr::input, Tr::input));
        std::copy(o.begin(), o.end(), y.begin() + static_cast<std::ptrdiff_t>(t * Tr::output));
    }
    return true;
}

template <class B, class W>
bool run_compiled(const io::ModelFile& mf, const std::string& name, const std::vector<float>& x, std::vector<float>& y) {
    return try_run<nn::LstmDense<float, 101, 1000, 153, B, W>>(mf, name, x, y) ||
           try_run<nn::LstmDense<float, 101, 256, 153, B, W>>(mf, name, x, y) ||
           try_run<nn::LstmDense<float, 7, 16, 5, B, W>>(mf, name, x, y) ||
           try_run<nn::LstmDense<float, 12, 24, 9, B, W>>(mf, name, x, y);
}

template <class B>
bool run_storage(const std::string& storage, const io::ModelFile& mf, const std::string& name,
                 const std::vector<float>& x, std::vector<float>& y) {
    if (storage == "f32") return run_compiled<B, float>(mf, name, x, y);
    if (storage == "bf16") return run_compiled<B, nn::bf16>(mf, name, x, y);
    return run_compiled<B, std::int8_t>(mf, name, x, y);
}

const char* compiled_shapes = "[in=101, hidden=1000, out=153], [in=101, hidden=256, out=153], "
                              "[in=7, hidden=16, out=5], [in=12, hidden=24, out=9]";

/// The Simd kernels this binary runs: chosen from CPUID at start-up (ENVMOTION_SIMD overrides).
const nn::detail::KernelTable& simd_kernels() {
#if ENVMOTION_RUNTIME_DISPATCH
    return nn::dispatch::active();
#else
    return nn::detail::simd::kernel_table();
#endif
}

/// "avx512 (available on this CPU: ...)" for nn info.
std::string simd_description() {
#if ENVMOTION_RUNTIME_DISPATCH
    return nn::dispatch::describe();
#else
    return std::string(nn::detail::simd::kernel_table().isa) + " (compile-time: this binary's flags)";
#endif
}

/// Any shape on the Simd kernels with storage W; the self-test runs in f32 on the same kernels.
template <nn::WeightType W>
std::vector<float> run_simd(const io::ModelFile& mf, const std::string& name, const std::vector<float>& x) {
    const auto& k = simd_kernels();
    if (mf.self_test) {
        nn::DynamicSimdLstmDense<float> check(mf.params, k);
        const auto ys = check.run(mf.self_test->inputs);
        float err = 0.0f;
        for (std::size_t i = 0; i < ys.size(); ++i) err = std::max(err, std::fabs(ys[i] - mf.self_test->outputs[i]));
        if (!(err <= mf.self_test->tolerance))
            ENVMOTION_THROW(parse_error, name + ": self-test failed: max |output - expected| = " + std::to_string(err));
    }
    nn::DynamicSimdLstmDense<W> m(mf.params, k);
    return m.run(x);
}

int cmd_run(Args& a) {
    const std::string model = a.required("model"), input = a.required("input"), out = a.required("out");
    const std::string backend = a.option("backend").value_or("simd");
    const std::string storage = a.option("storage").value_or("f32");
    a.finish();
    if (backend != "simd" && backend != "reference")
        throw usage_error("--backend: expected reference or simd, found '" + backend + "'");
    if (storage != "f32" && storage != "bf16" && storage != "int8")
        throw usage_error("--storage: expected f32, bf16 or int8, found '" + storage + "'");
    const auto mf = io::read_model_file(model);
    const auto x = read_csv(input, mf.params.input());
    std::vector<float> y;
    std::string kernels = "reference";
    bool done = false;
    if (backend == "simd") {  // any shape: run-time sized, padded at load, on the dispatched kernels
        kernels = std::string("simd ") + simd_kernels().isa;
        y = storage == "f32" ? run_simd<float>(mf, model, x)
                             : storage == "bf16" ? run_simd<nn::bf16>(mf, model, x) : run_simd<std::int8_t>(mf, model, x);
        done = true;
    } else {
        done = run_storage<nn::backend::Reference>(storage, mf, model, x, y);
    }
    if (!done) {
        if (storage != "f32")
            ENVMOTION_THROW(dimension_error, model + ": shape " + mf.params.shape_string() +
                                                 " is not compiled into this binary for --backend " + backend +
                                                 " --storage " + storage + " (compiled: " + compiled_shapes +
                                                 "); --backend simd runs any shape with any storage, --backend reference --storage f32 too");
        // Any shape: the run-time-sized reference computation (same loops as backend::Reference).
        if (mf.self_test) {
            nn::DynamicLstmDense check(mf.params);
            const auto ys = check.run(mf.self_test->inputs);
            float err = 0.0f;
            for (std::size_t i = 0; i < ys.size(); ++i) err = std::max(err, std::fabs(ys[i] - mf.self_test->outputs[i]));
            if (!(err <= mf.self_test->tolerance))
                ENVMOTION_THROW(parse_error, model + ": self-test failed: max |output - expected| = " + std::to_string(err));
        }
        nn::DynamicLstmDense m(mf.params);
        y = m.run(x);
    }
    write_csv(out, y, mf.params.output());
    std::cout << "wrote " << y.size() / mf.params.output() << " frames x " << mf.params.output() << " outputs to "
              << out << " (" << kernels << ", " << storage << ")\n";
    return 0;
}

template <class Model>
bool try_verify(const io::ModelFile& mf, const std::string& name, float& err) {
    using Tr = nn::lstm_dense_traits<Model>;
    if (mf.params.input() != Tr::input || mf.params.hidden() != Tr::hidden || mf.params.output() != Tr::output)
        return false;
    io::LoadOptions opt;
    opt.verify_self_test = false;
    auto lm = io::load_model<Model>(mf, name, opt);
    err = io::self_test_error(lm.model, *mf.self_test);
    return true;
}

template <class B>
bool verify_compiled(const io::ModelFile& mf, const std::string& name, float& err) {
    return try_verify<nn::LstmDense<float, 101, 1000, 153, B>>(mf, name, err) ||
           try_verify<nn::LstmDense<float, 101, 256, 153, B>>(mf, name, err) ||
           try_verify<nn::LstmDense<float, 7, 16, 5, B>>(mf, name, err) ||
           try_verify<nn::LstmDense<float, 12, 24, 9, B>>(mf, name, err);
}

int cmd_verify(Args& a) {
    const std::string model = a.required("model");
    a.finish();
    const auto mf = io::read_model_file(model);  // structure, checksum, NaN checks
    std::cout << model << ": " << mf.params.shape_string() << ", dtype " << io::to_string(mf.dtype) << ", rotation encoding "
              << envmotion::math::to_string(mf.metadata.rotation_encoding) << "\n";
    if (!mf.self_test) {
        std::cout << "no self-test block: structure and checksum OK, nothing to run\n";
        return 1;
    }
    const auto& st = *mf.self_test;
    bool ok = true;
    auto report = [&](const char* what, float err) {
        const bool pass = err <= st.tolerance;
        ok = ok && pass;
        std::printf("self-test %-10s %zu steps: max error %.3g (tolerance %.3g) %s\n", what, st.steps,
                    static_cast<double>(err), static_cast<double>(st.tolerance), pass ? "PASS" : "FAIL");
    };
    auto max_error = [&](const std::vector<float>& ys) {  // against the self-test's expected outputs
        float e = 0.0f;
        for (std::size_t i = 0; i < ys.size(); ++i) e = std::max(e, std::fabs(ys[i] - st.outputs[i]));
        return e;
    };
    float err = 0.0f;
    if (verify_compiled<nn::backend::Simd>(mf, model, err)) report("simd", err);
    if (verify_compiled<nn::backend::Reference>(mf, model, err)) report("reference", err);
    report("dynamic", max_error(nn::DynamicLstmDense(mf.params).run(st.inputs)));
    {  // the network the runtime (drive, the C ABI, Python) runs for this file
        const auto net = envmotion::runtime::make_network(mf);
        auto state = net->make_state();
        const std::size_t in = mf.params.input();
        std::vector<float> ys;
        for (std::size_t t = 0; t < st.steps; ++t) {
            const auto y = state->step(std::span<const float>(st.inputs.data() + t * in, in));
            ys.insert(ys.end(), y.begin(), y.end());
        }
        report("runtime", max_error(ys));
        std::cout << "runtime network: " << net->kernel() << "\n";
    }
    return ok ? 0 : 1;
}

int cmd_random(Args& a) {
    const auto in = static_cast<std::size_t>(a.number("in", 101));
    const auto hidden = static_cast<std::size_t>(a.number("hidden", 1000));
    const auto out = static_cast<std::size_t>(a.number("out", 153));
    const auto seed = static_cast<std::uint64_t>(a.number("seed", 1));
    const auto steps = static_cast<std::size_t>(a.number("self-test-steps", 16));
    const std::string init = a.option("init").value_or("pytorch");
    const std::string dtype = a.option("dtype").value_or("f32");
    const std::string path = a.required("model");
    a.finish();
    if (in == 0 || hidden == 0 || out == 0) throw usage_error("--in, --hidden and --out must be positive");
    if (init != "pytorch" && init != "trained-like")
        throw usage_error("--init: expected pytorch or trained-like, found '" + init + "'");
    if (dtype != "f32" && dtype != "bf16") throw usage_error("--dtype: expected f32 or bf16, found '" + dtype + "'");
    io::ModelFile mf;
    mf.dtype = dtype == "bf16" ? io::WeightDtype::bf16 : io::WeightDtype::f32;
    mf.params = nn::random_lstm_dense(in, hidden, out, seed,
                                      init == "pytorch" ? nn::RandomInit::pytorch_default : nn::RandomInit::trained_like);
    if (mf.dtype == io::WeightDtype::bf16) {  // the self-test must describe the stored (rounded) weights
        for (auto* v : {&mf.params.lstm.weight_ih, &mf.params.lstm.weight_hh, &mf.params.lstm.bias_ih,
                        &mf.params.lstm.bias_hh, &mf.params.dense.weight, &mf.params.dense.bias})
            for (auto& f : *v) f = nn::to_float(nn::to_bf16(f));
    }
    mf.metadata.extra["producer"] = "envmotion nn random --seed " + std::to_string(seed) + " --init " + init;
    if (steps > 0) mf.self_test = io::make_self_test(mf.params, steps, seed, 1e-4f);
    io::write_model_file(path, mf);
    std::cout << "wrote " << path << ": " << mf.params.shape_string() << ", " << dtype << ", " << init
              << " weights, self-test of " << steps << " steps\n";
    return 0;
}

int cmd_info(Args& a) {
    const auto model = a.option("model");
    a.finish();
    // The kernels first: `envmotion nn info` without a model says what this machine runs.
    const std::string simd = simd_description();  // (throws on a bad ENVMOTION_SIMD before printing)
    std::cout << "simd " << simd << "\n";
    if (!model) return 0;
    const auto mf = io::read_model_file(*model);
    nlohmann::json j = io::detail::metadata_to_json(mf.metadata);
    std::cout << "network " << envmotion::runtime::make_network(mf)->kernel() << "\n";
    std::cout << "shape " << mf.params.shape_string() << "\ndtype " << io::to_string(mf.dtype) << "\nself-test "
              << (mf.self_test ? std::to_string(mf.self_test->steps) + " steps" : std::string("none"))
              << "\nmetadata " << j.dump(2) << "\n";
    return 0;
}

/// "min_cutoff=10,lag_compensation=0" onto `f`; errors name the flag, the field and the value.
void apply_filter_fields(envmotion::runtime::OneEuroOptions& f, const std::string& text, const std::string& flag) {
    Args::for_each_field_pair(text, flag, envmotion::runtime::detail::one_euro_field_list(), [&](const std::string& key, const std::string& value) {
        nlohmann::json v;
        if (key == "two_tap") {
            if (value != "true" && value != "false" && value != "1" && value != "0")
                throw usage_error(flag + ": two_tap: expected true, false, 1 or 0, found '" + value + "'");
            v = value == "true" || value == "1";
        } else {
            v = Args::to_number(value, flag + ": " + key);
        }
        const std::string error = envmotion::runtime::detail::set_one_euro_field(f, key, v);
        if (!error.empty()) throw usage_error(flag + ": " + key + ": " + error);
    });
}

int cmd_smoothing(Args& a) {
    namespace rt = envmotion::runtime;
    const std::string model = a.required("model");
    const auto out = a.option("out");
    const auto rotations = a.option("rotations");
    const auto root_height = a.option("root-height");
    const bool clear = a.flag("clear");
    a.finish();
    if ((rotations || root_height || clear) && !out) throw usage_error("--rotations, --root-height and --clear write a model file: give --out");
    if (clear && (rotations || root_height)) throw usage_error("--clear takes the model's filter away: not with --rotations or --root-height");
    auto mf = io::read_model_file(model);
    auto& extra = mf.metadata.extra;
    // What the file declares now (errors name the field), over the library's defaults.
    std::optional<rt::SmoothingOptions> declared;
    if (extra.is_object() && extra.contains("smoothing")) declared = rt::detail::smoothing_from_json(extra["smoothing"], model);
    if (out) {
        rt::SmoothingOptions s = declared.value_or(rt::SmoothingOptions{});
        if (rotations) apply_filter_fields(s.rotations, *rotations, "--rotations");
        if (root_height) apply_filter_fields(s.root_height, *root_height, "--root-height");
        if (!extra.is_object()) extra = nlohmann::json::object();
        if (clear) extra.erase("smoothing");
        else extra["smoothing"] = rt::detail::smoothing_to_json(s);
        declared = clear ? std::nullopt : std::optional<rt::SmoothingOptions>(s);
        rt::DriverModel::from_file(mf, model);  // a model the driver loads (errors name the missing field) before anything is written
        io::write_model_file(*out, mf);
    }
    const rt::SmoothingOptions runs = declared.value_or(rt::SmoothingOptions{});
    nlohmann::ordered_json j;
    j["model"] = out ? *out : model;
    j["declared"] = declared.has_value();
    j["smoothing"] = rt::detail::smoothing_to_json(runs);
    std::cout << j.dump(2) << "\n";
    return 0;
}

int cmd_foot_lock(Args& a) {
    namespace rt = envmotion::runtime;
    const std::string model = a.required("model");
    const auto out = a.option("out");
    const auto set = a.option("set");
    const bool clear = a.flag("clear");
    a.finish();
    if ((set || clear) && !out) throw usage_error("--set and --clear write a model file: give --out");
    if (clear && set) throw usage_error("--clear takes the model's foot-lock settings away: not with --set");
    auto mf = io::read_model_file(model);
    auto& extra = mf.metadata.extra;
    // What the file declares now (errors name the field).
    std::optional<rt::DeclaredFootLock> declared;
    if (extra.is_object() && extra.contains("foot_lock")) declared = rt::detail::foot_lock_from_json(extra["foot_lock"], model);
    if (out) {
        rt::DeclaredFootLock d = declared.value_or(rt::DeclaredFootLock{});
        if (set)
            Args::for_each_field_pair(*set, "--set", rt::detail::foot_lock_field_list(), [&](const std::string& key, const std::string& value) {
                const std::string error = rt::detail::set_foot_lock_field(d, key, Args::to_field_value(value, "--set: " + key));
                if (!error.empty()) throw usage_error("--set: " + key + ": " + error);
            });
        if (!extra.is_object()) extra = nlohmann::json::object();
        if (clear || d.fields == 0) extra.erase("foot_lock");
        else extra["foot_lock"] = rt::detail::foot_lock_to_json(d);
        declared = clear || d.fields == 0 ? std::nullopt : std::optional<rt::DeclaredFootLock>(d);
        rt::DriverModel::from_file(mf, model);  // a model the driver loads before anything is written
        io::write_model_file(*out, mf);
    }
    const rt::FootLockOptions runs = declared ? declared->applied_to(rt::FootLockOptions{}) : rt::FootLockOptions{};
    nlohmann::ordered_json j;
    j["model"] = out ? *out : model;
    j["declared"] = declared ? nlohmann::ordered_json(rt::detail::foot_lock_to_json(*declared)) : nlohmann::ordered_json(nullptr);
    j["foot_lock"] = rt::detail::foot_lock_to_json(runs);
    std::cout << j.dump(2) << "\n";
    return 0;
}

Register r_run{{"nn run", "run a model file over the rows of a CSV (one frame per row)",
                "usage: envmotion nn run --model M.emw --input X.csv --out Y.csv [--backend reference|simd]\n"
                "                        [--storage f32|bf16|int8]\n"
                "  Runs the model statefully from zero state over the rows of X (no header, In columns per\n"
                "  row) and writes one row of Out values per frame to Y (full float precision, %.9g).\n"
                "  --backend   simd (default): any shape, sizes padded at load, on the SIMD kernels chosen\n"
                "              from the CPU at start-up (ENVMOTION_SIMD=sse2|avx2|avx512 overrides;\n"
                "              `envmotion nn info` shows the level); reference: the plain loops (checks)\n"
                "  --storage   weight storage: f32 (default), bf16, int8 (per-row scales)",
                {},
                cmd_run}};
Register r_verify{{"nn verify", "load a model file, run its self-test, print the max error",
                   "usage: envmotion nn verify --model M.emw\n"
                   "  Checks the structure and checksum, then runs the self-test block on every backend\n"
                   "  available for the file's shape. Exit 0 when all pass, 1 otherwise.",
                   {},
                   cmd_verify}};
Register r_random{{"nn random", "write a model file with random weights and a self-test",
                   "usage: envmotion nn random --in I --hidden H --out O --seed S --model M.emw\n"
                   "                           [--init pytorch|trained-like] [--dtype f32|bf16]\n"
                   "                           [--self-test-steps N]\n"
                   "  Defaults: 101 -> 1000 -> 153, seed 1, pytorch init (U(-1/sqrt(H), 1/sqrt(H))),\n"
                   "  f32, 16 self-test steps (expected outputs from the reference computation).",
                   {},
                   cmd_random}};
Register r_smoothing{{"nn smoothing", "print or set the output filter a model file declares for the driver (metadata extra.smoothing)",
                      "usage: envmotion nn smoothing --model M.emw [--out N.emw [--rotations F=V,...] [--root-height F=V,...] | --clear]\n"
                      "  Prints, as JSON, the One-Euro filters a driver runs for the model (`declared`: from its\n"
                      "  metadata, else the library's defaults; DriverOptions::smoothing.use_model_filter on).\n"
                      "  With --out writes a copy of the model (weights and self-test unchanged) whose metadata\n"
                      "  declares the filters: the given fields over what the file declares (or the defaults).\n"
                      "  Fields: min_cutoff (Hz), beta, d_cutoff (Hz), lag_compensation (0-1), two_tap (true/false).\n"
                      "  --clear writes it without a declared filter. Example: --rotations lag_compensation=0.25",
                      {"clear"},
                      cmd_smoothing}};
Register r_foot_lock{{"nn foot-lock", "print or set the foot-lock settings a model file declares for the driver (metadata extra.foot_lock)",
                      "usage: envmotion nn foot-lock --model M.emw [--out N.emw --set F=V,... | --clear]\n"
                      "  Prints, as JSON, the fields the file declares (`declared`, or null) and every foot-lock\n"
                      "  setting a driver runs for it (the declared fields over the library's defaults;\n"
                      "  DriverOptions::foot_lock.use_model_settings on). With --out writes a copy of the model\n"
                      "  (weights and self-test unchanged) that declares the given fields on top of what the file\n"
                      "  declares. Fields: the C++ names of FootLockOptions (runtime/foot_lock.hpp), e.g.\n"
                      "  blend_out_frames (0-60), step_frames, max_root_distance (m), heel_off (true/false).\n"
                      "  --clear writes it without declared settings. Example: --set blend_out_frames=3",
                      {"clear"},
                      cmd_foot_lock}};
Register r_nn_info{{"nn info", "print the SIMD level this machine runs and a model file's shape, dtype, metadata",
                 "usage: envmotion nn info [--model M.emw]\n"
                 "  First line: `simd <level> (...)`, the kernels chosen from the CPU at start-up\n"
                 "  (ENVMOTION_SIMD=sse2|avx2|avx512 overrides). With --model also the network the\n"
                 "  driver would run for it, its shape, dtype and metadata.",
                 {}, cmd_info}};

}  // namespace
