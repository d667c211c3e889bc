// Real-time guarantee: 10,000 frames through runtime::AvatarDriver allocate nothing after warm-up
// (also with the network on two threads), nor do runtime::Crowd steps on two threads
// (every heap allocation of this binary is counted by the replaced global operator new).
// SPDX-License-Identifier: MIT
#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/runtime/crowd.hpp>

#include "alloc_counter.hpp"
#include "test_support.hpp"

#include <cmath>
#include <limits>

namespace em = envmotion;
namespace rt = envmotion::runtime;
using em::math::Quat;
using em::math::Vec3;

namespace {
std::filesystem::path model_path(const char* name) {
    return std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / name;
}

em::sensor::Scene<double> corridor() {
    em::sensor::Scene<double> s;
    s.add("wall_left", em::math::Aabb<double>::from_min_max({1.05, 0, -1}, {1.25, 2.6, 40}));
    s.add("wall_right", em::math::Aabb<double>::from_min_max({-1.25, 0, -1}, {-1.05, 2.6, 40}));
    for (int i = 0; i < 8; ++i)
        s.add("ceiling_" + std::to_string(i), em::math::Aabb<double>::from_min_max({-1.05, 1.25, 4.0 * i + 1.6}, {1.05, 2.6, 4.0 * i + 3.2}));
    return s;
}

void drive_10000(rt::AvatarDriver& d, bool kinect) {
    rt::UpperBodyFrame in;
    em::input::KinectAdapter<float> sim;
    em::skeleton::KinectBody<float> body;
    std::array<Quat<float>, 17> rots;
    rots.fill(Quat<float>::Identity());
    auto frame = [&](int t) -> const rt::FullBodyPose& {
        const float ph = 0.2f * static_cast<float>(t);
        rt::RootMotion root;
        root.position = Vec3<float>(0.0f, 0.0f, 0.04f * static_cast<float>(t % 800));
        root.heading = 0.1f * std::sin(0.01f * static_cast<float>(t));
        if (t % 997 == 0) root.position.x() = std::numeric_limits<float>::quiet_NaN();  // held root
        if (kinect) {
            rots[6] = Quat<float>(Eigen::AngleAxis<float>(0.5f * std::sin(ph), Vec3<float>::UnitX()));
            rots[10] = Quat<float>(Eigen::AngleAxis<float>(0.5f * std::cos(ph), Vec3<float>::UnitX()));
            em::input::kinect_body_from_pose<float>(sim, std::span<const Quat<float>, 17>(rots), Vec3<float>(0, 0.5f, 0), false, body);
            if (t % 101 == 0) body.states[7] = em::skeleton::TrackingState::not_tracked;
            return d.step_kinect(std::span<const Vec3<float>, 25>(body.positions), std::span<const em::skeleton::TrackingState, 25>(body.states), root);
        }
        in.rotations[5] = Quat<float>(Eigen::AngleAxis<float>(0.5f * std::sin(ph), Vec3<float>::UnitX()));
        in.rotations[9] = Quat<float>(Eigen::AngleAxis<float>(0.5f * std::cos(ph), Vec3<float>::UnitX()));
        in.rotations[2] = t % 333 == 0 ? Quat<float>(std::numeric_limits<float>::quiet_NaN(), 0, 0, 0) : Quat<float>::Identity();
        return d.step(in, root);
    };
    for (int t = 0; t < 10; ++t) frame(t);  // warm-up
    const std::size_t before = g_allocations.load();
    float sink = 0.0f;
    std::size_t crouched = 0, sensed = 0;
    for (int t = 10; t < 10010; ++t) {
        const auto& p = frame(t);
        sink += p.head_height;
        crouched += p.crouched ? 1 : 0;
        sensed += (p.flags & rt::sensor_on) ? 1 : 0;
        if (t == 5000) d.reset();
    }
    const std::size_t during = g_allocations.load() - before;
    CHECK(during == 0);
    CHECK(std::isfinite(sink));
    CHECK(sensed > 1000);  // the ceilings were seen: the sensor path really ran
    MESSAGE("10,000 frames: " << sensed << " with the sensor on, " << crouched << " crouched");
}
}  // namespace

TEST_CASE("the allocation counter sees allocations") {
    const std::size_t before = g_allocations.load();
    auto m = rt::DriverModel::load(model_path("fast.emw"));
    CHECK(g_allocations.load() - before > 10);
}

TEST_CASE("10,000 driver frames, zero heap allocations after warm-up (sensor model, SIMD and dynamic networks)") {
    const auto scene = std::make_shared<const rt::SceneIndex>(corridor());
    for (auto kernel : {rt::NetworkKernel::automatic, rt::NetworkKernel::reference}) {
        rt::AvatarDriver d(rt::DriverModel::from_file(em::io::read_model_file(model_path("fast.emw")), "default", kernel));
        d.set_scene(scene);
        drive_10000(d, false);
    }
}

TEST_CASE("10,000 Kinect frames through step_kinect, zero heap allocations after warm-up") {
    rt::AvatarDriver d(rt::DriverModel::load(model_path("fast.emw")));
    d.set_scene(std::make_shared<const rt::SceneIndex>(corridor()));
    drive_10000(d, true);
}

TEST_CASE("the no-sensor model too") {
    rt::AvatarDriver d(rt::DriverModel::load(model_path("nosensor.emw")));
    rt::UpperBodyFrame in;
    d.step(in, {});
    const std::size_t before = g_allocations.load();
    for (int t = 0; t < 1000; ++t) d.step(in, {});
    CHECK(g_allocations.load() - before == 0);
}

TEST_CASE("two network threads, and a crowd on two threads: zero heap allocations per step after warm-up") {
    const auto scene = std::make_shared<const rt::SceneIndex>(corridor());
    rt::DriverOptions o;
    o.network_threads = 2;
    rt::AvatarDriver d(rt::DriverModel::load(model_path("fast.emw")), o);
    REQUIRE(d.network_threads() == 2);
    d.set_scene(scene);
    drive_10000(d, false);
    rt::CrowdOptions co;
    co.threads = 2;
    constexpr std::size_t n = 5;
    rt::Crowd crowd(d.model_ptr(), n, co);
    crowd.set_scene(scene);
    std::vector<rt::UpperBodyFrame> in(n);
    std::vector<rt::RootMotion> root(n);
    auto step = [&](int t) {
        for (std::size_t a = 0; a < n; ++a) {
            in[a].rotations[5] = Quat<float>(Eigen::AngleAxis<float>(0.5f * std::sin(0.2f * static_cast<float>(t + static_cast<int>(a))), Vec3<float>::UnitX()));
            root[a].position = Vec3<float>(0.0f, 0.0f, 0.04f * static_cast<float>((t + 37 * static_cast<int>(a)) % 800));
        }
        crowd.step(in, root);
    };
    for (int t = 0; t < 10; ++t) step(t);
    const std::size_t before = g_allocations.load();
    std::size_t sensed = 0;
    for (int t = 10; t < 2010; ++t) {
        step(t);
        sensed += (crowd.pose(n - 1).flags & rt::sensor_on) != 0;
        if (t == 1000) crowd.set_scene(2, scene);  // a scene swap between steps
    }
    CHECK(g_allocations.load() - before == 0);
    CHECK(sensed > 100);
}
