// Trainer on a tiny learnable dataset: loss falls, known-answer loss, determinism, resume, early stopping, model file, progress, SVG.
// SPDX-License-Identifier: MIT
// The train headers come first: they include Eigen with the GCC 12 AVX-512 warning guard.
#include <envmotion/train/loss_curve.hpp>
#include <envmotion/train/progress.hpp>
#include <envmotion/train/trainer.hpp>
#include <envmotion/io/weights.hpp>
#include <envmotion/nn/lstm_dense.hpp>

#include "test_support.hpp"

#include <cmath>
#include <cstdio>
#include <vector>

using namespace envmotion;

namespace {

/// 6 takes of 160 frames (5 train, 1 dev). Inputs: 4 smooth signals; targets: joint "J0" (3
/// values) needing the current and the previous inputs (so the LSTM state matters), "J1" a
/// product, and a root height. Normalisation statistics over the train takes.
dataset::Dataset tiny_dataset(std::uint64_t seed = 7) {
    dataset::Dataset ds;
    ds.fps = 30;
    ds.encoding = math::RotationEncoding::expmap;
    ds.input_dim = 4;
    ds.target_dim = 2 * 3 + 1;
    ds.with_sensor = false;
    ds.input_names = {"A_r0", "A_r1", "A_r2", "B_r0"};
    ds.target_joints = {"J0", "J1"};
    ds.target_parents = {-1, 0};
    ds.target_offsets = {{0, 0, 0}, {0, 0.1, 0}};
    ds.target_names = {"J0_r0", "J0_r1", "J0_r2", "J1_r0", "J1_r1", "J1_r2", "root_height"};
    nn::detail::SplitMix64 rng{seed};
    const std::size_t takes = 6, frames = 160;
    for (std::size_t t = 0; t < takes; ++t) {
        dataset::TakeInfo ti;
        ti.name = "take" + std::to_string(t);
        ti.source = ti.name + ".bvh";
        ti.variant = "upright";
        ti.split = t == takes - 1 ? "dev" : "train";
        ti.first = t * frames;
        ti.frames = frames;
        ds.takes.push_back(ti);
        double f[4], ph[4];
        for (int k = 0; k < 4; ++k) {
            f[k] = rng.uniform(0.05, 0.3);
            ph[k] = rng.uniform(0, 6.28);
        }
        std::vector<double> prev(4, 0.0);
        for (std::size_t i = 0; i < frames; ++i) {
            double x[4];
            for (int k = 0; k < 4; ++k) x[k] = std::sin(f[k] * static_cast<double>(i) + ph[k]) + 0.1 * rng.uniform(-1, 1);
            for (double v : x) ds.inputs.push_back(static_cast<float>(v));
            const double y[7] = {std::tanh(x[0] + 0.8 * prev[1]), 0.5 * x[2] - 0.4 * prev[0], 0.3 * x[3],
                                 0.5 * x[0] * x[1], 0.2 * x[2], -0.4 * prev[3], 0.9 + 0.05 * x[3]};
            for (double v : y) ds.targets.push_back(static_cast<float>(v));
            for (int k = 0; k < 4; ++k) prev[static_cast<std::size_t>(k)] = x[k];
        }
    }
    auto stats = [&](const std::vector<float>& rows, std::size_t dim, std::vector<float>& mean, std::vector<float>& sd) {
        mean.assign(dim, 0);
        sd.assign(dim, 0);
        std::vector<double> s(dim, 0), s2(dim, 0);
        double n = 0;
        for (const auto& t : ds.takes) {
            if (t.split != "train") continue;
            for (std::size_t r = t.first; r < t.first + t.frames; ++r, ++n)
                for (std::size_t k = 0; k < dim; ++k) {
                    s[k] += rows[r * dim + k];
                    s2[k] += rows[r * dim + k] * static_cast<double>(rows[r * dim + k]);
                }
        }
        for (std::size_t k = 0; k < dim; ++k) {
            mean[k] = static_cast<float>(s[k] / n);
            sd[k] = static_cast<float>(std::sqrt(std::max(1e-12, s2[k] / n - (s[k] / n) * (s[k] / n))));
        }
    };
    stats(ds.inputs, ds.input_dim, ds.input_mean, ds.input_std);
    stats(ds.targets, ds.target_dim, ds.target_mean, ds.target_std);
    return ds;
}

train::TrainOptions tiny_options() {
    train::TrainOptions o;
    o.hidden = 16;
    o.epochs = 12;
    o.window = 10;
    o.batch = 4;
    o.threads = 2;
    o.seed = 3;
    o.lr.lr = 1e-2;
    o.clip_norm = 1.0;
    return o;
}

std::string read_all(std::FILE* f) {
    std::rewind(f);
    std::string s;
    char buf[512];
    std::size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) s.append(buf, n);
    return s;
}

}  // namespace

TEST_CASE("trainer: loss falls on a tiny learnable problem, train and dev") {
    const auto ds = tiny_dataset();
    train::Trainer tr(ds, tiny_options());
    const double dev0 = tr.dev_loss();
    const double train0 = tr.train_set_loss();
    tr.train();
    REQUIRE(tr.history().size() == 12);
    const double dev1 = tr.dev_loss(), train1 = tr.train_set_loss();
    MESSAGE("train loss " << train0 << " -> " << train1 << ", dev " << dev0 << " -> " << dev1);
    CHECK(train1 < 0.15 * train0);
    CHECK(dev1 < 0.3 * dev0);
    CHECK(tr.history().back().train_loss < 0.25 * tr.history().front().train_loss);
    // Epoch losses are positive and finite; frames per epoch = all train frames.
    for (const auto& e : tr.history()) {
        CHECK(e.frames == 5 * 160);
        CHECK(std::isfinite(e.dev_loss));
    }
}

TEST_CASE("trainer: the loss is the weighted squared error in the encoding's units (known answer)") {
    const auto ds = tiny_dataset();
    auto o = tiny_options();
    o.loss.root_height_weight = 4.0;
    o.loss.joint_weights = {{"J1", 0.5}};
    train::Trainer tr(ds, o);
    // All-zero parameters: the network outputs 0 = the normalised mean, so the loss is the
    // weighted squared deviation of the dev targets from the train means.
    auto p = tr.params();
    for (auto* t : {&p.lstm.weight_ih, &p.lstm.weight_hh, &p.lstm.bias_ih, &p.lstm.bias_hh, &p.dense.weight, &p.dense.bias})
        std::fill(t->begin(), t->end(), 0.0f);
    tr.set_params(p);
    double sum = 0;
    std::size_t n = 0;
    for (const auto& t : ds.takes) {
        if (t.split != "dev") continue;
        for (std::size_t r = t.first; r < t.first + t.frames; ++r, ++n)
            for (std::size_t k = 0; k < 7; ++k) {
                const double w = k == 6 ? 4.0 : (k >= 3 ? 0.5 : 1.0);
                const double d = ds.targets[r * 7 + k] - ds.target_mean[k];
                sum += w * d * d;
            }
    }
    CHECK(tr.dev_loss() == doctest::Approx(sum / static_cast<double>(n)).epsilon(1e-5));
    const auto mse = tr.channel_mse(true);
    REQUIRE(mse.size() == 7);
    double d6 = 0;
    for (std::size_t r = 5 * 160; r < 6 * 160; ++r) d6 += std::pow(ds.targets[r * 7 + 6] - ds.target_mean[6], 2.0);
    CHECK(mse[6] == doctest::Approx(d6 / 160).epsilon(1e-4));
    // Unknown joint weights are an error naming the joint.
    o.loss.joint_weights = {{"Elbow", 2.0}};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(train::Trainer(ds, o), "joint weight for 'Elbow': no such target joint (known: J0, J1)");
}

TEST_CASE("trainer: deterministic for a seed; resume from a checkpoint equals an uninterrupted run") {
    const auto ds = tiny_dataset();
    auto o = tiny_options();
    o.epochs = 3;
    train::Trainer a(ds, o), b(ds, o);
    a.train();
    b.train();
    CHECK(a.params().lstm.weight_hh == b.params().lstm.weight_hh);
    CHECK(a.params().dense.weight == b.params().dense.weight);
    auto o2 = o;
    o2.seed = 4;
    train::Trainer c(ds, o2);
    c.train();
    CHECK(a.params().lstm.weight_hh != c.params().lstm.weight_hh);

    // An interrupted run: the checkpoint written after epoch 2 of a 3-epoch run (the learning
    // rate schedule depends on the total epochs), resumed in a new trainer.
    const auto dir = test::temp_dir("train_resume");
    train::Trainer first(ds, o);
    first.after_epoch = [&](const train::Trainer& t) {
        if (t.epochs_done() == 2) t.save_checkpoint(dir / "ckpt");
    };
    first.train();
    CHECK(first.params().lstm.weight_hh == a.params().lstm.weight_hh);
    train::Trainer resumed(ds, o);
    resumed.load_checkpoint(dir / "ckpt");
    CHECK(resumed.epochs_done() == 2);
    resumed.train();
    CHECK(resumed.epochs_done() == 3);
    CHECK(resumed.steps_done() == a.steps_done());
    CHECK(resumed.params().lstm.weight_ih == a.params().lstm.weight_ih);
    CHECK(resumed.params().lstm.weight_hh == a.params().lstm.weight_hh);
    CHECK(resumed.params().dense.bias == a.params().dense.bias);
    CHECK(resumed.best_params().dense.weight == a.best_params().dense.weight);
    REQUIRE(resumed.history().size() == 3);
    for (std::size_t e = 0; e < 3; ++e) {
        CHECK(resumed.history()[e].train_loss == a.history()[e].train_loss);
        CHECK(resumed.history()[e].dev_loss == a.history()[e].dev_loss);
    }
    // A checkpoint of another shape is refused, naming both shapes.
    auto o_big = o;
    o_big.hidden = 20;
    train::Trainer other(ds, o_big);
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(other.load_checkpoint(dir / "ckpt"), "is of shape [in=4, hidden=16, out=7], this run is [in=4, hidden=20, out=7]");
    test::write_text(dir / "junk", "not a checkpoint");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(other.load_checkpoint(dir / "junk"), "not a training checkpoint");
}

TEST_CASE("trainer: the regularisers' draws: pose noise of the given deviation on the pose rows only, dropout at its rate") {
    const Eigen::Index P = 51, In = 60, N = 400;
    Eigen::MatrixXf X = Eigen::MatrixXf::Zero(In, N);
    Eigen::VectorXf mask = Eigen::VectorXf::Ones(N);
    mask[7] = 0.0f;  // a padded frame
    train::detail::add_pose_noise(X, mask, static_cast<std::size_t>(P), 0.3, 5, 11);
    double s = 0.0, s2 = 0.0;
    for (Eigen::Index j = 0; j < N; ++j)
        for (Eigen::Index k = 0; k < P; ++k) {
            s += X(k, j);
            s2 += double(X(k, j)) * X(k, j);
        }
    const double n = double(P) * double(N - 1), mean = s / n, sd = std::sqrt(s2 / n - mean * mean);
    MESSAGE("pose noise over " << n << " draws: mean " << mean << ", sd " << sd);
    CHECK(std::abs(mean) < 0.005);                              // 3.5 standard errors of the mean (0.3 / sqrt(20349))
    CHECK(sd == doctest::Approx(0.3).epsilon(0.02));            // the standard error of the sd is 0.5 %
    CHECK(X.bottomRows(In - P).cwiseAbs().maxCoeff() == 0.0f);  // sensor and locomotion rows untouched
    CHECK(X.col(7).cwiseAbs().maxCoeff() == 0.0f);              // padding untouched
    // A function of (seed, update) only: the same again, another update or seed differs.
    Eigen::MatrixXf Y = Eigen::MatrixXf::Zero(In, N), Z = Y, W = Y;
    train::detail::add_pose_noise(Y, mask, static_cast<std::size_t>(P), 0.3, 5, 11);
    train::detail::add_pose_noise(Z, mask, static_cast<std::size_t>(P), 0.3, 5, 12);
    train::detail::add_pose_noise(W, mask, static_cast<std::size_t>(P), 0.3, 6, 11);
    CHECK(Y == X);
    CHECK((Z - X).cwiseAbs().maxCoeff() > 0.1f);
    CHECK((W - X).cwiseAbs().maxCoeff() > 0.1f);

    Eigen::MatrixXf D(256, 480);
    train::detail::fill_dropout_mask(D, 0.2, 5, 11);
    const double dropped = double((D.array() == 0.0f).count()) / double(D.size());
    MESSAGE("dropout: " << dropped << " of " << D.size() << " entries dropped");
    CHECK(dropped == doctest::Approx(0.2).epsilon(0.02));  // standard error 0.0011 = 0.6 %
    CHECK(((D.array() == 0.0f) || (D.array() == 1.25f)).all());
    Eigen::MatrixXf D2(256, 480);
    train::detail::fill_dropout_mask(D2, 0.2, 5, 12);
    CHECK((D2.array() != D.array()).count() > 10000);  // about 2 p (1 - p) = 32 % of the entries
}

TEST_CASE("trainer: dropout is deterministic, changes the updates and not the dev loss; bad settings are refused") {
    const auto ds = tiny_dataset();
    auto o = tiny_options();
    o.epochs = 3;
    train::Trainer plain(ds, o);
    plain.train();
    auto od = o;
    od.dropout = 0.25;
    train::Trainer a(ds, od), b(ds, od);
    a.train();
    b.train();
    CHECK(a.params().lstm.weight_hh == b.params().lstm.weight_hh);
    CHECK(a.history().back().dev_loss == b.history().back().dev_loss);
    CHECK(a.params().lstm.weight_hh != plain.params().lstm.weight_hh);
    CHECK(a.history().back().train_loss < a.history().front().train_loss);
    // The dev loss is the network's without a mask: a plain trainer given a's parameters agrees.
    train::Trainer check(ds, o);
    check.set_params(a.params());
    CHECK(check.dev_loss() == doctest::Approx(a.dev_loss()).epsilon(1e-6));
    CHECK(a.model_file().metadata.extra["training"]["dropout"] == 0.25);
    CHECK_FALSE(plain.model_file().metadata.extra["training"].contains("dropout"));

    auto bad = o;
    bad.dropout = 1.0;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(train::Trainer(ds, bad), "dropout must be in [0, 1), found 1.000000");
    bad = o;
    bad.pose_noise = -0.1;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(train::Trainer(ds, bad), "pose_noise must be a finite number >= 0, found -0.100000");
    bad.pose_noise = 0.2;  // the tiny dataset has 4 inputs, not the 51 pose values
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(train::Trainer(ds, bad), "pose_noise needs the 51 upper-body pose inputs, the dataset has 4 inputs");
}

TEST_CASE("trainer: weight decay shrinks the weights, is recorded, and a negative one is refused") {
    const auto ds = tiny_dataset();
    auto o = tiny_options();
    o.epochs = 3;
    train::Trainer plain(ds, o);
    plain.train();
    auto ow = o;
    ow.adam.weight_decay = 5.0;  // 5 % per update at lr 0.01: visible after a few updates
    train::Trainer a(ds, ow);
    a.train();
    auto sq = [](const std::vector<float>& w) {
        double s = 0.0;
        for (const float x : w) s += static_cast<double>(x) * static_cast<double>(x);
        return s;
    };
    CHECK(sq(a.params().lstm.weight_hh) < sq(plain.params().lstm.weight_hh));
    CHECK(sq(a.params().dense.weight) < sq(plain.params().dense.weight));
    CHECK(a.model_file().metadata.extra["training"]["weight_decay"] == 5.0);
    CHECK_FALSE(plain.model_file().metadata.extra["training"].contains("weight_decay"));
    auto bad = o;
    bad.adam.weight_decay = -0.01;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(train::Trainer(ds, bad), "weight_decay must be a finite number >= 0, found -0.010000");
}

TEST_CASE("trainer: the position term enters the updates and the dev loss, is recorded, and bad settings are refused") {
    const auto ds = tiny_dataset();
    auto o = tiny_options();
    o.epochs = 3;
    train::Trainer plain(ds, o);
    plain.train();
    auto op = o;
    op.loss.position_weight = 50.0;
    op.loss.position_joints = {"J1"};  // the tiny skeleton's child joint, 0.1 m above the root
    train::Trainer a(ds, op);
    a.train();
    CHECK(a.params().lstm.weight_hh != plain.params().lstm.weight_hh);
    CHECK(a.history().back().train_loss < a.history().front().train_loss);
    // The dev loss adds the term: with the plain trainer's parameters it is larger by a positive amount.
    train::Trainer check(ds, op);
    check.set_params(plain.params());
    CHECK(check.dev_loss() > plain.dev_loss());
    const auto mf = a.model_file();
    const auto& t = mf.metadata.extra["training"];
    CHECK(t["position_weight"] == 50.0);
    CHECK(t["position_joints"] == nlohmann::json::array({"J1"}));
    CHECK_FALSE(plain.model_file().metadata.extra["training"].contains("position_weight"));
    CHECK_FALSE(t.contains("position_velocity_weight"));

    // The cross-frame part alone: its own updates, its own record, and the dev loss sees it too.
    auto ov = o;
    ov.loss.position_velocity_weight = 200.0;
    ov.loss.position_joints = {"J1"};
    train::Trainer v(ds, ov);
    v.train();
    CHECK(v.params().lstm.weight_hh != plain.params().lstm.weight_hh);
    CHECK(v.params().lstm.weight_hh != a.params().lstm.weight_hh);
    train::Trainer vcheck(ds, ov);
    vcheck.set_params(plain.params());
    CHECK(vcheck.dev_loss() > plain.dev_loss());
    const auto mv = v.model_file();
    const auto& tv = mv.metadata.extra["training"];
    CHECK(tv["position_velocity_weight"] == 200.0);
    CHECK_FALSE(tv.contains("position_weight"));
    CHECK(tv["position_joints"] == nlohmann::json::array({"J1"}));

    auto bad = op;
    bad.loss.position_velocity_weight = -1.0;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(train::Trainer(ds, bad), "position_velocity_weight must be a finite number >= 0, found -1.000000");
    bad = op;
    bad.loss.position_weight = -2.0;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(train::Trainer(ds, bad), "position_weight must be a finite number >= 0, found -2.000000");
    bad = op;
    bad.loss.position_joints.clear();  // the default joints are the CMU legs', which this skeleton lacks
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(train::Trainer(ds, bad), "the target skeleton has no joint 'LeftUpLeg'");
    auto euler = ds;
    euler.encoding = math::RotationEncoding::euler;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(train::Trainer(euler, op), "position_weight needs expmap outputs, the dataset's encoding is euler");
}

TEST_CASE("trainer: the even packing fills every stream to the same length; least-loaded is the earlier plan") {
    // 5 train takes x 160 frames = 800 frames on 4 streams: 200 each, 20 windows of 10 per epoch.
    const auto ds = tiny_dataset();
    auto o = tiny_options();
    o.epochs = 2;
    REQUIRE(o.packing == train::Packing::even);
    train::Trainer even(ds, o);
    even.train();
    REQUIRE(even.history().size() == 2);
    for (const auto& e : even.history()) {
        CHECK(e.frames == 800);
        CHECK(e.steps == 20);
    }
    CHECK(even.model_file().metadata.extra["training"]["packing"] == "even");
    // Each sequence whole to the least-loaded stream: the same 800 frames, the streams end unevenly
    // (sequences of up to 100 frames: 800 / (2 x 4)), so more windows carry padding.
    o.packing = train::Packing::least_loaded;
    train::Trainer loose(ds, o);
    loose.train();
    for (const auto& e : loose.history()) {
        CHECK(e.frames == 800);
        CHECK(e.steps > 20);
        CHECK(e.steps <= 30);  // the longest stream holds at most the mean + one sequence: 300 frames
    }
    CHECK(loose.model_file().metadata.extra["training"]["packing"] == "least-loaded");
    CHECK(train::parse_packing("least-loaded") == train::Packing::least_loaded);
    CHECK_FALSE(train::parse_packing("tight").has_value());
}

TEST_CASE("trainer: early stopping after `patience` epochs without enough dev improvement; best epoch kept (keep_best off: the last) and named") {
    const auto ds = tiny_dataset();
    auto o = tiny_options();
    o.epochs = 10;
    o.patience = 2;
    o.min_delta = 0.9;  // only a 90% drop counts as an improvement: epoch 1 is the only best
    train::Trainer tr(ds, o);
    std::vector<float> best_after_first;
    tr.after_epoch = [&](const train::Trainer& t) {
        if (t.epochs_done() == 1) best_after_first = t.params().dense.weight;
    };
    tr.train();
    CHECK(tr.stopped_early());
    CHECK(tr.epochs_done() == 3);
    CHECK(tr.history()[0].best);
    CHECK_FALSE(tr.history()[1].best);
    CHECK(tr.best_params().dense.weight == best_after_first);
    CHECK(tr.params().dense.weight != best_after_first);
    // The model file holds the best epoch's parameters and says which epoch that is.
    const auto mf = tr.model_file();
    CHECK(mf.params.dense.weight == best_after_first);
    CHECK(mf.metadata.extra["training"]["exported"] == "best_dev_epoch");
    CHECK(mf.metadata.extra["training"]["exported_epoch"] == tr.history()[0].epoch);
    // keep_best off (`train --keep-last`): the same run exports its last epoch, and says so.
    o.keep_best = false;
    train::Trainer last(ds, o);
    last.train();
    CHECK(last.epochs_done() == 3);
    const auto ml = last.model_file();
    CHECK(ml.params.dense.weight == last.params().dense.weight);
    CHECK(last.best_params().dense.weight == last.params().dense.weight);  // best_params is the last epoch's too
    CHECK(ml.metadata.extra["training"]["exported"] == "last_epoch");
    CHECK(ml.metadata.extra["training"]["exported_epoch"] == last.history().back().epoch);
    CHECK(ml.metadata.extra["training"]["best_epoch"] == tr.history()[0].epoch);  // still reported
}

TEST_CASE("trainer: the model file carries dims, normalisation, names, and a passing self-test (f32 and bf16)") {
    auto ds = tiny_dataset();
    // The dataset's build record goes into training.dataset without its timing, notes and shard.
    ds.build_info = {{"seed", 7}, {"mirror", true}, {"time_warps", {0.85}}, {"build_seconds", 1.5}, {"notes", {"a note"}}, {"shard", {{"index", 0}}}};
    auto o = tiny_options();
    o.epochs = 2;
    train::Trainer tr(ds, o);
    tr.train();
    const auto dir = test::temp_dir("train_model");
    for (auto dtype : {io::WeightDtype::f32, io::WeightDtype::bf16}) {
        CAPTURE(io::to_string(dtype));
        const auto path = dir / (std::string("m_") + io::to_string(dtype) + ".emw");
        io::write_model_file(path, tr.model_file(dtype));
        const auto mf = io::read_model_file(path);
        CHECK(mf.dtype == dtype);
        CHECK(mf.params.input() == 4);
        CHECK(mf.params.hidden() == 16);
        CHECK(mf.params.output() == 7);
        CHECK(mf.metadata.input_mean == ds.input_mean);
        CHECK(mf.metadata.output_std == ds.target_std);
        CHECK(mf.metadata.output_joints == ds.target_joints);
        CHECK(mf.metadata.input_joints == std::vector<std::string>{"A", "B"});
        CHECK(mf.metadata.extra["training"]["seed"] == 3);
        CHECK(mf.metadata.extra["training"]["dataset"] == nlohmann::json({{"seed", 7}, {"mirror", true}, {"time_warps", {0.85}}}));
        CHECK(mf.metadata.extra["output_channels"].size() == 7);
        REQUIRE(mf.self_test.has_value());
        using Model = nn::LstmDense<float, 4, 16, 7, nn::backend::Reference>;
        const auto lm = io::load_model<Model>(mf, path.string());
        CHECK(lm.self_test_error >= 0.0f);
        CHECK(lm.self_test_error <= mf.self_test->tolerance);
        if (dtype == io::WeightDtype::f32) {
            CHECK(mf.params.lstm.weight_hh == tr.best_params().lstm.weight_hh);
        }
    }
    // bf16 file is about half the size of f32.
    CHECK(std::filesystem::file_size(dir / "m_bf16.emw") < std::filesystem::file_size(dir / "m_f32.emw"));
}

TEST_CASE("trainer: progress lines (plain without control characters, live rewrites one line) and the SVG loss curve") {
    const auto ds = tiny_dataset();
    auto o = tiny_options();
    o.epochs = 3;
    train::Trainer tr(ds, o);
    std::FILE* plain = std::tmpfile();
    std::FILE* live = std::tmpfile();
    REQUIRE(plain);
    REQUIRE(live);
    CHECK_FALSE(train::is_terminal(plain));
    train::ProgressDisplay dp(plain), dl(live, true, 0.0);
    CHECK_FALSE(dp.live());
    tr.on_step = [&](const train::StepReport& r) {
        dp.step(r);
        dl.step(r);
    };
    tr.on_epoch = [&](const train::EpochReport& e) {
        dp.epoch(e);
        dl.epoch(e);
    };
    tr.train();
    const std::string p = read_all(plain), l = read_all(live);
    std::fclose(plain);
    std::fclose(live);
    CHECK(p.find('\r') == std::string::npos);
    CHECK(p.find("epoch 1/3  train loss") != std::string::npos);
    CHECK(p.find("epoch 3/3  train loss") != std::string::npos);
    CHECK(l.find('\r') != std::string::npos);
    CHECK(l.find("frames/s  ETA") != std::string::npos);
    CHECK(l.find("step 1/") != std::string::npos);
    const std::string svg = train::loss_curve_svg(tr.history(), "tiny");
    CHECK(svg.find("<g id=\"train\">") != std::string::npos);
    CHECK(svg.find("<g id=\"dev\">") != std::string::npos);
    CHECK(svg.find("<polyline") != std::string::npos);
    CHECK(svg.find("<title>tiny</title>") != std::string::npos);
    CHECK(train::format_duration(3725) == "1:02:05");
    CHECK(train::format_duration(65) == "1:05");
    CHECK(train::loss_curve_svg({}).find("no epochs") != std::string::npos);
}
