// `envmotion train`: truncated-BPTT training of the LSTM + Dense model on an .emds dataset, writing an .emw model.
// SPDX-License-Identifier: MIT
#include "cli.hpp"

// The train headers come first: they include Eigen with the GCC 12 AVX-512 warning guard.
#include <envmotion/train/loss_curve.hpp>
#include <envmotion/train/progress.hpp>
#include <envmotion/train/trainer.hpp>
#include <envmotion/dataset/dataset.hpp>
#include <envmotion/io/weights.hpp>
#include <envmotion/nn/dynamic_lstm_dense.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

using namespace envmotion_cli;
namespace em = envmotion;
namespace fs = std::filesystem;

namespace {

std::size_t count_option(Args& a, const std::string& name, std::size_t fallback, std::size_t min_value) {
    const double v = a.number(name, static_cast<double>(fallback));
    if (!(v >= static_cast<double>(min_value)) || v != std::floor(v) || v > 1e9)
        throw usage_error("--" + name + ": expected a whole number >= " + std::to_string(min_value) + ", found " + std::to_string(v));
    return static_cast<std::size_t>(v);
}

double real_option(Args& a, const std::string& name, double fallback, double lo, bool lo_open) {
    const double v = a.number(name, fallback);
    if (!std::isfinite(v) || (lo_open ? !(v > lo) : !(v >= lo)))
        throw usage_error("--" + name + ": expected a number " + (lo_open ? "> " : ">= ") + std::to_string(lo) + ", found " + std::to_string(v));
    return v;
}

/// Max |output - expected| of the file's self-test, recomputed by nn::DynamicLstmDense.
float self_test_error(const em::io::ModelFile& mf) {
    em::nn::DynamicLstmDense net(mf.params);
    const auto ys = net.run(mf.self_test->inputs);
    float worst = 0.0f;
    for (std::size_t i = 0; i < ys.size(); ++i) worst = std::max(worst, std::abs(ys[i] - mf.self_test->outputs[i]));
    return worst;
}

int train(Args& a) {
    em::train::TrainOptions o;
    const auto data_files = a.options("data");
    if (data_files.empty()) throw usage_error("missing required option --data");
    const std::string data = data_files.size() == 1 ? data_files.front() : data_files.front() + " (+" + std::to_string(data_files.size() - 1) + " more)";
    const std::string out = a.required("out");
    o.hidden = count_option(a, "hidden", 256, 1);
    o.epochs = count_option(a, "epochs", 10, 1);
    o.window = count_option(a, "window", o.window, 1);
    o.batch = count_option(a, "batch", o.batch, 1);
    o.threads = count_option(a, "threads", o.threads, 1);
    o.seed = static_cast<std::uint64_t>(count_option(a, "seed", 1, 0));
    o.lr.lr = real_option(a, "lr", o.lr.lr, 0.0, true);
    if (auto s = a.option("lr-schedule")) {
        const auto sch = em::train::parse_lr_schedule(*s);
        if (!sch) throw usage_error("--lr-schedule: expected constant, cosine or exponential, found '" + *s + "'");
        o.lr.schedule = *sch;
    }
    o.lr.final_fraction = real_option(a, "lr-final", o.lr.final_fraction, 0.0, false);
    o.lr.gamma = real_option(a, "lr-gamma", o.lr.gamma, 0.0, true);
    o.lr.warmup_steps = count_option(a, "warmup", 0, 0);
    o.clip_norm = real_option(a, "clip", o.clip_norm, 0.0, false);
    o.patience = count_option(a, "patience", 0, 0);
    o.min_delta = real_option(a, "min-delta", 0.0, 0.0, false);
    o.sequence_windows = count_option(a, "sequence-windows", 0, 0);
    if (auto s = a.option("packing")) {
        const auto pk = em::train::parse_packing(*s);
        if (!pk) throw usage_error("--packing: expected even or least-loaded, found '" + *s + "'");
        o.packing = *pk;
    }
    o.max_steps = count_option(a, "max-steps", 0, 0);
    o.loss.root_height_weight = real_option(a, "root-weight", 1.0, 0.0, false);
    o.loss.contact_weight = real_option(a, "contact-weight", o.loss.contact_weight, 0.0, false);
    o.loss.velocity_weight = real_option(a, "velocity-weight", o.loss.velocity_weight, 0.0, false);
    o.loss.position_weight = real_option(a, "position-weight", o.loss.position_weight, 0.0, false);
    o.loss.position_velocity_weight = real_option(a, "position-velocity-weight", o.loss.position_velocity_weight, 0.0, false);
    for (const auto& j : a.options("position-joint")) o.loss.position_joints.push_back(j);
    if (!o.loss.position_joints.empty() && !(o.loss.position_weight > 0.0) && !(o.loss.position_velocity_weight > 0.0))
        throw usage_error("--position-joint: needs --position-weight W > 0 or --position-velocity-weight V > 0, found " +
                          std::to_string(o.loss.position_weight) + " and " + std::to_string(o.loss.position_velocity_weight));
    o.loss.normalised_units = a.flag("normalised-loss");
    o.pose_noise = real_option(a, "pose-noise", 0.0, 0.0, false);
    o.dropout = real_option(a, "dropout", 0.0, 0.0, false);
    if (!(o.dropout < 1.0)) throw usage_error("--dropout: expected a probability in [0, 1), found " + std::to_string(o.dropout));
    o.adam.weight_decay = real_option(a, "weight-decay", 0.0, 0.0, false);
    for (const auto& jw : a.options("joint-weight")) {
        const auto eq = jw.find('=');
        if (eq == std::string::npos || eq == 0) throw usage_error("--joint-weight: expected NAME=WEIGHT, found '" + jw + "'");
        o.loss.joint_weights.push_back({jw.substr(0, eq), Args::to_number(jw.substr(eq + 1), "--joint-weight " + jw.substr(0, eq))});
    }
    o.keep_best = !a.flag("keep-last");
    const bool bf16 = a.flag("bf16");
    const auto resume = a.option("resume");
    const std::string checkpoint = a.option("checkpoint").value_or(out + ".ckpt");
    const std::string curve = a.option("curve").value_or(fs::path(out).replace_extension(".loss.svg").string());
    const std::string progress = a.option("progress").value_or("auto");
    const auto step_log = a.option("step-log");
    if (progress != "auto" && progress != "live" && progress != "plain" && progress != "none")
        throw usage_error("--progress: expected auto, live, plain or none, found '" + progress + "'");
    a.finish();

    const auto ds = data_files.size() == 1 && fs::path(data_files.front()).extension() != ".json"
                        ? em::dataset::read_dataset(data_files.front())
                        : em::dataset::read_datasets(std::vector<fs::path>(data_files.begin(), data_files.end()));
    em::train::Trainer trainer(ds, o);
    if (resume) trainer.load_checkpoint(*resume);
    em::train::ProgressDisplay display(stderr, progress == "live" || (progress == "auto" && em::train::is_terminal(stderr)));
    if (progress != "none") {
        trainer.on_step = [&](const em::train::StepReport& r) { display.step(r); };
        trainer.on_epoch = [&](const em::train::EpochReport& e) { display.epoch(e); };
    }
    trainer.after_epoch = [&](const em::train::Trainer& t) { t.save_checkpoint(checkpoint); };
    // --step-log: one JSON line per update with full-precision loss, gradient norm and learning
    // rate (the Python trainer writes the same; tests/python compares the two).
    std::ofstream slog;
    if (step_log) {
        slog.open(*step_log);
        if (!slog) throw em::io_error(*step_log + ": cannot open for writing");
        auto shown = trainer.on_step;
        trainer.on_step = [&slog, shown](const em::train::StepReport& r) {
            nlohmann::ordered_json j;
            j["step"] = r.step;
            j["epoch"] = r.epoch;
            j["loss"] = r.loss;
            j["grad_norm"] = r.grad_norm;
            j["lr"] = r.lr;
            j["frames_per_second"] = r.frames_per_second;  // this epoch's so far
            slog << j.dump() << "\n";
            if (shown) shown(r);
        };
    }
    std::cerr << "training " << data << ": " << ds.frames() << " frames (" << trainer.train_frames() << " train), in " << ds.input_dim
              << " -> LSTM " << o.hidden << " -> " << ds.target_dim << ", window " << o.window << ", batch " << o.batch << ", "
              << trainer.threads() << " threads, seed " << o.seed;
    if (resume) std::cerr << ", resumed after epoch " << trainer.epochs_done();
    std::cerr << "\n";
    const auto t0 = std::chrono::steady_clock::now();
    trainer.train();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    const auto mf = trainer.model_file(bf16 ? em::io::WeightDtype::bf16 : em::io::WeightDtype::f32);
    em::io::write_model_file(out, mf);
    // Read the file back and check its self-test with an independent forward pass.
    const auto back = em::io::read_model_file(out);
    const float err = self_test_error(back);
    if (!(err <= back.self_test->tolerance))
        throw em::invalid_argument(out + ": the written model fails its own self-test (max error " + std::to_string(err) + ")");
    em::train::write_loss_curve(curve, trainer.history(), "envmotion train: " + fs::path(data).filename().string() + ", H=" +
                                                              std::to_string(o.hidden));
    std::size_t frames = 0;
    for (const auto& e : trainer.history()) frames += e.frames;
    nlohmann::ordered_json j;
    j["model"] = out;
    j["bytes"] = fs::file_size(out);
    j["dtype"] = bf16 ? "bf16" : "f32";
    j["epochs"] = trainer.epochs_done();
    j["steps"] = trainer.steps_done();
    j["stopped_early"] = trainer.stopped_early();
    j["final_train_loss"] = trainer.history().empty() ? 0.0 : trainer.history().back().train_loss;
    j["best_dev_loss"] = std::isfinite(trainer.best_dev_loss()) ? nlohmann::ordered_json(trainer.best_dev_loss()) : nlohmann::ordered_json(nullptr);
    j["seconds"] = seconds;
    j["train_frames_per_second"] = seconds > 0 ? static_cast<double>(frames) / seconds : 0.0;
    j["self_test_max_error"] = err;
    j["checkpoint"] = checkpoint;
    j["loss_curve"] = curve;
    std::cout << j.dump(2) << "\n";
    return 0;
}

const Register r_train{{"train", "train the LSTM model on an .emds dataset (truncated BPTT, Adam) and write an .emw model",
                        "usage: envmotion train --data data.emds --hidden H --epochs N --out model.emw\n"
                        "         [--seed 1] [--window 30] [--batch 32] [--lr 0.001] [--threads 2] [--resume CKPT]\n"
                        "         [--checkpoint OUT.ckpt] [--curve OUT.loss.svg] [--lr-schedule cosine|constant|exponential]\n"
                        "         [--lr-final 0.1] [--lr-gamma 0.9] [--warmup 0] [--clip 1.0] [--patience 0] [--min-delta 0]\n"
                        "         [--root-weight 1] [--contact-weight 1] [--velocity-weight 0] [--position-weight 0] [--position-velocity-weight 0]\n"
                        "         [--position-joint NAME ...] [--joint-weight NAME=W ...] [--normalised-loss] [--sequence-windows 0] [--packing even]\n"
                        "         [--pose-noise 0] [--dropout 0] [--weight-decay 0] [--max-steps 0] [--keep-last] [--bf16] [--progress auto|live|plain|none] [--step-log FILE.jsonl]\n\n"
                        "Trains In -> LSTM(H) -> Dense(Out) on the dataset's train takes with truncated BPTT (state carried between\n"
                        "windows of a take), --batch parallel streams (--packing even: the shuffled sequences fill every stream to\n"
                        "the same length; least-loaded: each whole to the least-loaded stream, the plan before stop 31, which the\n"
                        "shipped models used), Adam with gradient-norm clipping and the learning-rate schedule; loss = sum over\n"
                        "joints of the squared error of the encoded rotations (plus --root-weight times the root height's, plus\n"
                        "--contact-weight times the foot contacts' when the dataset has them, plus\n"
                        "--velocity-weight times the same weighted squared error of each frame's change from the previous frame,\n"
                        "plus --position-weight times the squared distances in metres, hips-relative in the heading frame, of the\n"
                        "--position-joint joints (default: both legs' UpLeg, Leg, Foot, ToeBase) placed by forward kinematics of the\n"
                        "predicted and of the target rotations, plus --position-velocity-weight times the squared difference of\n"
                        "those joints' frame-to-frame displacements, predicted against target; expmap datasets),\n"
                        "averaged over frames. Regularisers of the updates (0 = off): --pose-noise S adds Gaussian noise of S\n"
                        "standard deviations (of each channel's train statistics) to the upper-body pose inputs, --dropout P drops\n"
                        "each LSTM output before the dense layer with probability P; the dev loss and the model file see neither.\n"
                        "--weight-decay D shrinks every parameter by lr x D per update before its Adam step (AdamW's decoupled decay).\n"
                        "After each epoch: dev loss, checkpoint (--resume continues it up\n"
                        "to --epochs), early stopping after --patience epochs without improvement. Writes the model of the best dev\n"
                        "epoch (--keep-last: the last) with normalisation, joint names, sensor layout and a self-test block, the\n"
                        "loss curve as SVG, and a JSON summary on stdout. Progress goes to stderr (one live line on a terminal).\n"
                        "--data may be given several times (the shards of one dataset, in order) or name a shard manifest\n"
                        "(data.shards.json from `envmotion dataset build --shard-frames N`): the shards are read as one dataset.",
                        {"normalised-loss", "keep-last", "bf16"}, train}};

}  // namespace
