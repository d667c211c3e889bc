// runtime::Crowd against separate AvatarDrivers (bit for bit, one and two threads, every
// post-network stage, held inputs), scenes replaced while other threads step, and the network
// step split over threads (nn::ParallelLstmDense) against one thread. These are the threading
// tests the ThreadSanitizer configuration of tools/ci_tests.sh runs.
// SPDX-License-Identifier: MIT
#include <envmotion/nn/parallel_lstm_dense.hpp>
#include <envmotion/runtime/crowd.hpp>

#include "test_support.hpp"

#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <thread>
#include <vector>

namespace em = envmotion;
namespace rt = envmotion::runtime;
using em::math::Quat;
using em::math::Vec3;

namespace {

std::filesystem::path model_file(const char* name) { return std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / name; }

std::shared_ptr<const rt::SceneIndex> corridor(float x0) {
    em::sensor::Scene<double> s;
    s.add("wall", em::math::Aabb<double>::from_min_max({x0 + 1.05, 0.0, -1.0}, {x0 + 1.25, 2.6, 40.0}));
    for (int i = 0; i < 6; ++i)
        s.add("ceiling", em::math::Aabb<double>::from_min_max({x0 - 1.05, 1.25, 2.0 * i + 1.0}, {x0 + 1.05, 2.6, 2.0 * i + 2.0}));
    return std::make_shared<const rt::SceneIndex>(s);
}

/// Avatar a's input at frame t: its own arm swing, walk speed and heading; some bad joints and roots.
void frame_of(std::size_t a, int t, rt::UpperBodyFrame& in, rt::RootMotion& root) {
    const float ph = 0.15f * static_cast<float>(t) + 0.7f * static_cast<float>(a);
    in = rt::UpperBodyFrame{};
    in.rotations[5] = Quat<float>(Eigen::AngleAxis<float>(0.5f * std::sin(ph), Vec3<float>::UnitX()));
    in.rotations[9] = Quat<float>(Eigen::AngleAxis<float>(0.4f * std::cos(ph), Vec3<float>::UnitX()));
    in.rotations[1] = Quat<float>(Eigen::AngleAxis<float>(0.05f * static_cast<float>(a), Vec3<float>::UnitZ()));
    if ((t + static_cast<int>(a)) % 17 == 0) in.rotations[3] = Quat<float>(std::numeric_limits<float>::quiet_NaN(), 0, 0, 0);
    if (a == 2 && t % 9 == 0) in.confidence[7] = 0.0f;
    root = rt::RootMotion{};
    root.position = Vec3<float>(3.0f * static_cast<float>(a), 0.0f, (0.02f + 0.005f * static_cast<float>(a)) * static_cast<float>(t));
    root.heading = 0.05f * std::sin(0.02f * static_cast<float>(t) + static_cast<float>(a));
    if (a == 1 && t == 13) root.position.x() = std::numeric_limits<float>::quiet_NaN();
}

/// Avatar a's options: the defaults, with one stage off for some avatars.
rt::DriverOptions options_of(std::size_t a) {
    rt::DriverOptions o;
    if (a % 4 == 1) o.foot_lock.enabled = false;
    if (a % 4 == 2) o.smoothing.enabled = false;
    if (a % 4 == 3) o.clearance.enabled = false;
    return o;
}

std::size_t pose_mismatches(const rt::FullBodyPose& a, const rt::FullBodyPose& b) {
    std::size_t bad = 0;
    for (std::size_t j = 0; j < a.local_rotations.size(); ++j) {
        bad += a.local_rotations[j].coeffs() != b.local_rotations[j].coeffs();
        bad += a.world[j].translation != b.world[j].translation;
        bad += a.world[j].rotation.coeffs() != b.world[j].rotation.coeffs();
    }
    bad += a.flags != b.flags;
    bad += a.held_inputs != b.held_inputs;
    bad += a.frame != b.frame;
    bad += a.head_height != b.head_height;
    bad += a.sensor != b.sensor;
    bad += a.locomotion != b.locomotion;
    bad += a.foot_lock_weight != b.foot_lock_weight;
    bad += a.clearance_drop != b.clearance_drop;
    return bad;
}

/// n avatars in a crowd on `threads` threads and n separate drivers, same inputs, scenes, options.
void check_crowd(const std::shared_ptr<const rt::DriverModel>& m, std::size_t n, std::size_t threads, int frames) {
    rt::CrowdOptions co;
    co.threads = threads;
    rt::Crowd crowd(m, n, co);
    CHECK(crowd.size() == n);
    CHECK(crowd.threads() == std::min(threads, n));
    std::vector<std::unique_ptr<rt::AvatarDriver>> solo;
    for (std::size_t a = 0; a < n; ++a) {
        solo.push_back(std::make_unique<rt::AvatarDriver>(m, options_of(a)));
        crowd.set_options(a, options_of(a));
        const auto scene = a % 3 == 2 ? nullptr : corridor(3.0f * static_cast<float>(a));  // null = the empty scene
        solo[a]->set_scene(scene);
        crowd.set_scene(a, scene);
    }
    std::vector<rt::UpperBodyFrame> in(n);
    std::vector<rt::RootMotion> root(n);
    std::size_t mismatches = 0, sensed = 0, locked = 0, cleared = 0;
    for (int t = 0; t < frames; ++t) {
        for (std::size_t a = 0; a < n; ++a) frame_of(a, t, in[a], root[a]);
        if (t == frames / 2) {  // a reset of one avatar in the middle
            crowd.reset(0);
            solo[0]->reset();
        }
        crowd.step(in, root);
        for (std::size_t a = 0; a < n; ++a) {
            const auto& p = solo[a]->step(in[a], root[a]);
            mismatches += pose_mismatches(p, crowd.pose(a));
            sensed += (p.flags & rt::sensor_on) != 0;
            locked += (p.flags & (rt::foot_locked_left | rt::foot_locked_right)) != 0;
            cleared += (p.flags & rt::clearance_active) != 0;
        }
    }
    MESSAGE(m->network->kernel() << ": " << n << " avatars, " << crowd.threads() << " threads, " << frames << " frames: " << mismatches
                                 << " mismatching values; frames with the sensor on " << sensed << ", foot locked " << locked
                                 << ", clearance active " << cleared);
    CHECK(mismatches == 0);
    CHECK(sensed > 0);  // the scenes were really seen
    CHECK(locked > 0);
    // the avatars are not all the same
    CHECK(crowd.pose(0).world[5].translation != crowd.pose(1).world[5].translation);
}

}  // namespace

TEST_CASE("crowd: 7 avatars of fast.emw equal 7 drivers bit for bit, on 1 and 2 threads") {
    const auto m = rt::DriverModel::load(model_file("fast.emw"));
    check_crowd(m, 7, 1, 60);
    check_crowd(m, 7, 2, 60);
}

TEST_CASE("crowd: the ensemble default.emw (its members' batches, summed) equals separate drivers bit for bit") {
    const auto m = rt::DriverModel::load(model_file("default.emw"));
    REQUIRE(m->network->kernel().rfind("ensemble 4 x ", 0) == 0);
    check_crowd(m, 5, 2, 12);
}

TEST_CASE("crowd: the paper-size model (LSTM 1000) and the dynamic network equal separate drivers") {
    check_crowd(rt::DriverModel::load(model_file("paper.emw")), 4, 2, 12);
    const auto dyn = rt::DriverModel::from_file(em::io::read_model_file(model_file("fast.emw")), "default", rt::NetworkKernel::reference);
    check_crowd(dyn, 3, 2, 10);
}

TEST_CASE("crowd: bad construction arguments are errors") {
    const auto m = rt::DriverModel::load(model_file("fast.emw"));
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::Crowd(m, 0), "at least 1 avatar");
    rt::CrowdOptions o;
    o.threads = 0;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::Crowd(m, 2, o), "threads must be at least 1");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::Crowd(nullptr, 2), "model is incomplete");
}

TEST_CASE("scenes replaced from another thread while a crowd steps on two threads: every step sees one whole scene") {
    const auto m = rt::DriverModel::load(model_file("fast.emw"));
    // A: nothing; B: a box over every sensor cell of every avatar. A step that mixed them would
    // show some cells on and some off.
    const auto a = std::make_shared<const rt::SceneIndex>();
    em::sensor::Scene<double> big;
    big.add("everything", em::math::Aabb<double>::from_min_max({-50, 0.5, -50}, {50, 3.0, 50}));
    const auto b = std::make_shared<const rt::SceneIndex>(big);
    rt::CrowdOptions co;
    co.threads = 2;
    constexpr std::size_t n = 6;
    rt::Crowd crowd(m, n, co);
    std::vector<rt::UpperBodyFrame> in(n);
    std::vector<rt::RootMotion> root(n);
    std::atomic<bool> stop{false};
    std::atomic<int> swaps{0};
    std::thread swapper([&] {
        for (int k = 0; !stop.load(); ++k) {
            const std::size_t i = static_cast<std::size_t>(k) % (n + 1);
            const auto& s = (k / 3) % 2 ? b : a;
            if (i == n) crowd.set_scene(s);  // all at once
            else crowd.set_scene(i, s);
            swaps.fetch_add(1);
            if (k % 8 == 0) std::this_thread::yield();
        }
    });
    std::size_t torn = 0, on = 0, off = 0;
    for (int t = 0; t < 300 || swaps.load() < 50; ++t) {
        for (std::size_t i = 0; i < n; ++i) frame_of(i, t, in[i], root[i]);
        crowd.step(in, root);
        for (std::size_t i = 0; i < n; ++i) {
            const auto& cells = crowd.pose(i).sensor;
            std::size_t lit = 0;
            for (float c : cells) lit += c > 0.0f;
            if (lit == cells.size()) ++on;
            else if (lit == 0) ++off;
            else ++torn;
        }
    }
    stop = true;
    swapper.join();
    MESSAGE(swaps.load() << " scene swaps; avatar steps in scene B " << on << ", in A " << off << ", mixed " << torn);
    CHECK(torn == 0);
    CHECK(on > 0);
    CHECK(off > 0);
    // The newest scene is what scene() reports, and what the next step uses.
    crowd.set_scene(b);
    CHECK(crowd.avatar(3).scene() == b);
    crowd.step(in, root);
    CHECK(crowd.pose(3).sensor[0] > 0.0f);
}

TEST_CASE("network on two threads: ParallelLstmDense equals the one-thread model bit for bit") {
    auto check = [](auto tag, std::size_t threads, int steps) {
        using Model = typename decltype(tag)::type;
        using Tr = em::nn::lstm_dense_traits<Model>;
        const auto p = em::nn::random_lstm_dense(Tr::input, Tr::hidden, Tr::output, 7, em::nn::RandomInit::trained_like);
        Model one = em::nn::make_model<Model>(p);
        em::nn::ParallelLstmDense<Model> par(one.weights(), threads);
        CHECK(par.threads() == threads);
        CHECK(par.units(0).first == 0);
        CHECK(par.units(threads - 1).second == decltype(par)::gate_stride);
        std::vector<float> x(Tr::input);
        std::size_t bad = 0;
        float spread = 0.0f;
        for (int t = 0; t < steps; ++t) {
            if (t == steps / 2) {
                one.reset();
                par.reset();
            }
            for (std::size_t k = 0; k < x.size(); ++k) x[k] = std::sin(0.3f * static_cast<float>(t) + 0.11f * static_cast<float>(k));
            const auto y1 = one.step(std::span<const float, Tr::input>(x.data(), Tr::input));
            const auto y2 = par.step(std::span<const float, Tr::input>(x.data(), Tr::input));
            for (std::size_t k = 0; k < Tr::output; ++k) bad += y1[k] != y2[k];
            const auto h1 = one.template layer<0>().output();
            for (std::size_t k = 0; k < Tr::hidden; ++k) bad += h1[k] != par.hidden()[k];
            spread = std::max(spread, std::fabs(y2[0] - y2[1]));
        }
        MESSAGE(Tr::input << "x" << Tr::hidden << "x" << Tr::output << " " << std::string(em::nn::weight_type_name<typename Tr::weight_type>()) << ", "
                          << threads << " threads, " << steps << " steps: " << bad << " mismatching values");
        CHECK(bad == 0);
        CHECK(spread > 1e-4f);  // the outputs are not trivially equal
    };
    check(std::type_identity<em::nn::PaperModel<em::nn::backend::Simd>>{}, 2, 6);
    check(std::type_identity<em::nn::LstmDense<float, 101, 256, 94, em::nn::backend::Simd>>{}, 2, 20);
    check(std::type_identity<em::nn::LstmDense<float, 33, 64, 17, em::nn::backend::Simd, em::nn::bf16>>{}, 3, 20);
    check(std::type_identity<em::nn::LstmDense<float, 33, 64, 17, em::nn::backend::Simd, std::int8_t>>{}, 2, 20);
}

TEST_CASE("driver on two network threads equals one thread (paper-size model), and set_network_threads") {
    const auto m = rt::DriverModel::load(model_file("paper.emw"));
    rt::DriverOptions o2;
    o2.network_threads = 2;
    rt::AvatarDriver one(m), two(m, o2);
    CHECK(one.network_threads() == 1);
    CHECK(two.network_threads() == 2);
    one.set_scene(corridor(0.0f));
    two.set_scene(corridor(0.0f));
    rt::UpperBodyFrame in;
    rt::RootMotion root;
    std::size_t bad = 0;
    for (int t = 0; t < 20; ++t) {
        frame_of(0, t, in, root);
        bad += pose_mismatches(one.step(in, root), two.step(in, root));
    }
    CHECK(bad == 0);
    two.set_network_threads(1);
    CHECK(two.network_threads() == 1);
    CHECK(two.pose().frame == 0);  // a new sequence
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(two.set_network_threads(0), "at least 1 thread");
    // set_options keeps the thread count
    two.set_network_threads(2);
    two.set_options(rt::DriverOptions{});
    CHECK(two.network_threads() == 2);
    CHECK(two.options().network_threads == 2);
}
