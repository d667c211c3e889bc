// Reference for the C and C# tests: the C++ runtime::AvatarDriver on the shared input pattern,
// written to a text file (every float with 9 significant digits, so it round-trips exactly).
// Second mode: steps through the C API (libenvmotion_c) with every heap allocation of the
// process counted (operator new replaced here, interposed for the library too) and checks that
// nothing is allocated per frame after warm-up. Third mode: drivers sharing one model stepped on
// four threads at once give the same results as one after another, and the last error is per thread.
// SPDX-License-Identifier: MIT
#include <envmotion/c_api.h>
#include <envmotion/runtime/avatar_driver.hpp>

#include "alloc_counter.hpp"
#include "c_api_pattern.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <thread>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace rt = envmotion::runtime;

namespace {

int write_reference(const char* model_path, const char* out_path) {
    auto model = rt::DriverModel::load(model_path);
    rt::AvatarDriver d(model);
    std::vector<envmotion::math::Aabb<float>> boxes;
    for (int b = 0; b < EMT_BOXES; ++b)
        boxes.push_back(envmotion::math::Aabb<float>::from_min_max({emt_box_min[3 * b], emt_box_min[3 * b + 1], emt_box_min[3 * b + 2]},
                                                                   {emt_box_max[3 * b], emt_box_max[3 * b + 1], emt_box_max[3 * b + 2]}));
    d.set_scene(std::make_shared<const rt::SceneIndex>(std::move(boxes), 0.0));
    std::FILE* f = std::fopen(out_path, "w");
    if (!f) {
        std::fprintf(stderr, "c_api_reference: cannot write %s\n", out_path);
        return 1;
    }
    const std::size_t J = model->joints();
    std::fprintf(f, "envmotion-c-api-reference 1 joints %zu frames %d\n", J, EMT_FRAMES);
    float q[17 * 4], rx, rz, h;
    rt::UpperBodyFrame in;
    for (int t = 0; t < EMT_FRAMES; ++t) {
        emt_frame(t, q, &rx, &rz, &h);
        for (std::size_t j = 0; j < 17; ++j) in.rotations[j] = envmotion::math::Quat<float>(q[4 * j], q[4 * j + 1], q[4 * j + 2], q[4 * j + 3]);
        rt::RootMotion root;
        root.position = envmotion::math::Vec3<float>(rx, 0.0f, rz);
        root.heading = h;
        const auto& p = d.step(in, root);
        int on = 0;
        for (float c : p.sensor) on += c > 0.0f ? 1 : 0;
        // frame flags held_inputs crouched sensor_on_count head_height network_root_height ground_offset, quats, positions
        std::fprintf(f, "%llu %u %u %d %d %.9g %.9g %.9g", static_cast<unsigned long long>(p.frame), p.flags, p.held_inputs,
                     p.crouched ? 1 : 0, on, static_cast<double>(p.head_height), static_cast<double>(p.network_root_height),
                     static_cast<double>(p.ground_offset));
        for (std::size_t j = 0; j < J; ++j) {
            const auto& r = p.local_rotations[j];
            std::fprintf(f, " %.9g %.9g %.9g %.9g", static_cast<double>(r.w()), static_cast<double>(r.x()), static_cast<double>(r.y()),
                         static_cast<double>(r.z()));
        }
        for (std::size_t j = 0; j < J; ++j) {
            const auto& x = p.world[j].translation;
            std::fprintf(f, " %.9g %.9g %.9g", static_cast<double>(x.x()), static_cast<double>(x.y()), static_cast<double>(x.z()));
        }
        std::fprintf(f, "\n");
    }
    std::fclose(f);
    std::printf("c_api_reference: %d frames x %zu joints from %s -> %s\n", EMT_FRAMES, J, model_path, out_path);
    return 0;
}

int check_allocations(const char* model_path) {
    em_driver* d = em_driver_create(model_path);
    if (!d) {
        std::fprintf(stderr, "c_api_reference: %s\n", em_last_error());
        return 1;
    }
    if (em_driver_set_scene_boxes(d, emt_box_min, emt_box_max, EMT_BOXES, 0.0f) != EM_OK) return 1;
    const std::size_t J = em_driver_joint_count(d);
    std::vector<float> lq(J * 4), wp(J * 3), wq(J * 4);
    float q[17 * 4], conf[17], kin[25 * 3], rx, rz, h;
    std::uint8_t st[25];
    for (int k = 0; k < 25; ++k) {
        kin[3 * k] = 0.01f * static_cast<float>(k);
        kin[3 * k + 1] = 0.8f + 0.03f * static_cast<float>(k);
        kin[3 * k + 2] = 0.0f;
        st[k] = EM_KINECT_TRACKED;
    }
    for (float& c : conf) c = 1.0f;
    em_frame_info info;
    auto frame = [&](int t) {
        emt_frame(t % EMT_FRAMES, q, &rx, &rz, &h);
        if (t % 97 == 0) q[4 * 7] = std::numeric_limits<float>::quiet_NaN();  // held input
        conf[12] = t % 89 == 0 ? 0.0f : 1.0f;                                   // missing joint
        if (t % 3 == 0) {
            st[7] = t % 2 ? EM_KINECT_TRACKED : EM_KINECT_NOT_TRACKED;
            return em_driver_step_kinect(d, kin, st, rx, rz, h, lq.data(), wp.data(), &info);
        }
        const em_status s = em_driver_step(d, q, conf, rx, rz, h, lq.data(), wp.data(), &info);
        em_driver_world_rotations(d, wq.data());
        return s;
    };
    for (int t = 0; t < 50; ++t) frame(t);  // warm-up (first use of the thread's error buffer, lazy init)
    const std::size_t before = g_allocations.load();
    int bad = 0;
    double total_us = 0, worst_us = 0;
    for (int t = 50; t < 5050; ++t) {
        const auto t0 = std::chrono::steady_clock::now();
        bad += frame(t) != EM_OK;
        const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
        total_us += us;
        worst_us = std::max(worst_us, us);
    }
    const std::size_t allocated = g_allocations.load() - before;
    em_driver_destroy(d);
    // Timing is reported, not checked (shared machine).
    std::printf("c_api_reference: 5000 frames through the C API: %zu heap allocations, %d failed steps; %.1f us mean, %.1f us worst per frame\n",
                allocated, bad, total_us / 5000.0, worst_us);
    return allocated == 0 && bad == 0 ? 0 : 1;
}

/// Driver k runs the pattern shifted by 7k frames; returns every world position of every frame.
std::vector<float> run_driver(em_driver* d, int k) {
    const std::size_t J = em_driver_joint_count(d);
    std::vector<float> all(J * 3 * EMT_FRAMES);
    float q[17 * 4], rx, rz, h;
    for (int t = 0; t < EMT_FRAMES; ++t) {
        emt_frame((t + 7 * k) % EMT_FRAMES, q, &rx, &rz, &h);
        if (em_driver_step(d, q, nullptr, rx, rz, h, nullptr, all.data() + static_cast<std::size_t>(t) * J * 3, nullptr) != EM_OK) all[0] = -1e30f;
    }
    return all;
}

int check_threads(const char* model_path) {
    constexpr int n = 4;
    em_model* m = em_model_load(model_path);
    if (!m) {
        std::fprintf(stderr, "c_api_reference: %s\n", em_last_error());
        return 1;
    }
    em_driver* d[n];
    for (auto& x : d) {
        x = em_driver_create_shared(m);
        em_driver_set_scene_boxes(x, emt_box_min, emt_box_max, EMT_BOXES, 0.0f);
    }
    em_model_destroy(m);
    std::vector<float> sequential[n], parallel[n];
    for (int k = 0; k < n; ++k) sequential[k] = run_driver(d[k], k);
    for (auto* x : d) em_driver_reset(x);
    {
        std::vector<std::thread> threads;
        for (int k = 0; k < n; ++k) threads.emplace_back([&, k] { parallel[k] = run_driver(d[k], k); });
        for (auto& t : threads) t.join();
    }
    int failures = 0;
    for (int k = 0; k < n; ++k)
        if (parallel[k] != sequential[k]) {
            std::fprintf(stderr, "c_api_reference: driver %d differs when run on its own thread\n", k);
            ++failures;
        }
    // The last error is per thread: A fails, then B (a fresh thread) succeeds; A's error stays.
    std::atomic<int> stage{0};
    bool a_ok = false, b_ok = false;
    std::thread a([&] {
        em_driver_reset(nullptr);
        stage = 1;
        while (stage.load() != 2) std::this_thread::yield();
        a_ok = em_last_status() == EM_ERROR_INVALID_ARGUMENT && std::strcmp(em_last_error(), "em_driver_reset: driver is NULL") == 0;
    });
    std::thread b([&] {
        while (stage.load() != 1) std::this_thread::yield();
        const bool fresh = em_last_status() == EM_OK && em_last_error()[0] == '\0';
        b_ok = fresh && em_driver_reset(d[0]) == EM_OK && em_last_status() == EM_OK;
        stage = 2;
    });
    a.join();
    b.join();
    if (!a_ok || !b_ok) {
        std::fprintf(stderr, "c_api_reference: last error is not per thread (a %d, b %d)\n", a_ok, b_ok);
        ++failures;
    }
    for (auto* x : d) em_driver_destroy(x);
    std::printf("c_api_reference: %d drivers on one model, %d frames each on %d threads: %s; per-thread last error: %s\n", n, EMT_FRAMES, n,
                failures ? "FAILED" : "equal to sequential runs", a_ok && b_ok ? "ok" : "FAILED");
    return failures ? 1 : 0;
}

/// em_crowd: 5 avatars on 2 threads equal 5 em_drivers (one of them with its network on 2
/// threads) bit for bit; no allocation per crowd step; scenes replaced from another thread while
/// the crowd steps (every step succeeds; ThreadSanitizer checks the rest), after which a reset
/// crowd reproduces the first run.
int check_crowd(const char* model_path) {
    constexpr std::size_t n = 5;
    em_model* m = em_model_load(model_path);
    if (!m) {
        std::fprintf(stderr, "c_api_reference: %s\n", em_last_error());
        return 1;
    }
    int failures = 0;
    auto fail = [&](const char* what) {
        std::fprintf(stderr, "c_api_reference: crowd: %s (last error: %s)\n", what, em_last_error());
        ++failures;
    };
    em_crowd* c = em_crowd_create(m, n, 2);
    if (!c) return fail("em_crowd_create failed"), 1;
    if (em_crowd_create(m, 0, 1) || em_last_status() != EM_ERROR_INVALID_ARGUMENT) fail("0 avatars was accepted");
    if (em_crowd_size(c) != n) fail("em_crowd_size");
    if (em_crowd_size(reinterpret_cast<em_crowd*>(m)) != 0 || std::strstr(em_last_error(), "not a live em_crowd") == nullptr)
        fail("a model handle was taken for a crowd");
    if (em_crowd_set_scene_boxes(c, EM_CROWD_ALL, emt_box_min, emt_box_max, EMT_BOXES, 0.0f) != EM_OK) fail("set_scene_boxes(all)");
    if (em_crowd_set_feature(c, n, EM_FEATURE_CLEARANCE, 0) != EM_ERROR_INVALID_ARGUMENT) fail("avatar index out of range was accepted");
    if (em_crowd_set_feature(c, 3, EM_FEATURE_FOOT_LOCK, 0) != EM_OK) fail("set_feature");
    em_driver* d[n];
    for (std::size_t k = 0; k < n; ++k) {
        d[k] = em_driver_create_shared(m);
        em_driver_set_scene_boxes(d[k], emt_box_min, emt_box_max, EMT_BOXES, 0.0f);
    }
    em_driver_set_feature(d[3], EM_FEATURE_FOOT_LOCK, 0);
    // Two network threads are a compiled-shape feature (nn::ParallelLstmDense); the run-time
    // dispatched SimdNetwork (the compiled parts when the build's flags are not the CPU's best
    // level) steps on one thread and reports 1 (issue 14: not on that path yet).
    const bool threaded_kernel = rt::DriverModel::load(model_path)->network->kernel().rfind("compiled", 0) == 0;
    if (em_driver_set_network_threads(d[1], 2) != EM_OK || em_driver_network_threads(d[1]) != (threaded_kernel ? 2u : 1u))
        fail("em_driver_set_network_threads(2)");
    if (em_driver_set_network_threads(d[1], 0) != EM_ERROR_INVALID_ARGUMENT) fail("0 network threads was accepted");
    em_model_destroy(m);
    const std::size_t J = em_crowd_joint_count(c);
    std::vector<float> q(n * 17 * 4), lq(n * J * 4), wp(n * J * 3), solo_lq(J * 4), solo_wp(J * 3);
    std::vector<em_root_motion> roots(n);
    std::vector<em_frame_info> infos(n);
    auto inputs = [&](int t) {
        for (std::size_t k = 0; k < n; ++k) {
            float rx, rz, h;
            emt_frame((t + 7 * static_cast<int>(k)) % EMT_FRAMES, q.data() + k * 17 * 4, &rx, &rz, &h);
            roots[k] = em_root_motion{};
            roots[k].x = rx;
            roots[k].z = rz;
            roots[k].heading = h;
        }
    };
    auto run = [&](std::vector<float>& all, bool with_drivers, std::size_t& mismatches) {
        all.clear();
        for (int t = 0; t < EMT_FRAMES; ++t) {
            inputs(t);
            if (em_crowd_step(c, q.data(), nullptr, roots.data(), lq.data(), wp.data(), infos.data()) != EM_OK) fail("em_crowd_step");
            all.insert(all.end(), wp.begin(), wp.end());
            all.insert(all.end(), lq.begin(), lq.end());
            if (!with_drivers) continue;
            for (std::size_t k = 0; k < n; ++k) {
                em_frame_info info;
                em_driver_step_ex(d[k], q.data() + k * 17 * 4, nullptr, &roots[k], solo_lq.data(), solo_wp.data(), &info);
                mismatches += std::memcmp(solo_wp.data(), wp.data() + k * J * 3, J * 3 * sizeof(float)) != 0;
                mismatches += std::memcmp(solo_lq.data(), lq.data() + k * J * 4, J * 4 * sizeof(float)) != 0;
                mismatches += info.flags != infos[k].flags || info.frame != infos[k].frame;
            }
        }
    };
    std::vector<float> first, again;
    std::size_t mismatches = 0;
    run(first, true, mismatches);
    if (mismatches) fail("the crowd differs from separate drivers");
    // Allocation-free steps.
    const std::size_t before = g_allocations.load();
    for (int t = 0; t < 300; ++t) {
        inputs(t);
        em_crowd_step(c, q.data(), nullptr, roots.data(), lq.data(), wp.data(), infos.data());
    }
    const std::size_t allocated = g_allocations.load() - before;
    if (allocated) fail("em_crowd_step allocated");
    // Scenes replaced from another thread meanwhile (one avatar, then all; some bad boxes).
    std::atomic<bool> stop{false};
    std::atomic<int> swaps{0}, swap_errors{0};
    std::thread swapper([&] {
        const float bad_min[3] = {1, 1, 1}, bad_max[3] = {0, 2, 2};
        for (int k = 0; !stop.load() || k < 20; ++k) {
            const std::size_t who = k % 3 == 0 ? EM_CROWD_ALL : static_cast<std::size_t>(k) % n;
            const em_status s = k % 7 == 6 ? em_crowd_set_scene_boxes(c, who, bad_min, bad_max, 1, 0.0f)
                                : k % 2 ? em_crowd_set_scene_boxes(c, who, nullptr, nullptr, 0, 0.0f)
                                        : em_crowd_set_scene_boxes(c, who, emt_box_min, emt_box_max, EMT_BOXES, 0.0f);
            if ((k % 7 == 6) != (s != EM_OK)) swap_errors.fetch_add(1);
            swaps.fetch_add(1);
        }
    });
    int step_errors = 0;
    for (int t = 0; t < EMT_FRAMES; ++t) {
        inputs(t);
        step_errors += em_crowd_step(c, q.data(), nullptr, roots.data(), lq.data(), wp.data(), infos.data()) != EM_OK;
        if (em_last_status() != EM_OK) ++step_errors;  // the swapper's errors stay on its own thread
    }
    stop = true;
    swapper.join();
    if (step_errors || swap_errors.load()) fail("steps or scene swaps failed during the swaps");
    // Back to the first run's scene and state: the same results bit for bit.
    em_crowd_set_scene_boxes(c, EM_CROWD_ALL, emt_box_min, emt_box_max, EMT_BOXES, 0.0f);
    em_crowd_reset(c, EM_CROWD_ALL);
    std::size_t unused = 0;
    run(again, false, unused);
    if (again != first) fail("after the swaps and a reset the crowd does not repeat its first run");
    for (auto* x : d) em_driver_destroy(x);
    em_crowd_destroy(c);
    if (!ENVMOTION_TEST_ALLOCATIONS_COUNTED) std::printf("c_api_reference: allocations not counted in this build (ThreadSanitizer)\n");
    std::printf("c_api_reference: em_crowd of %zu avatars on 2 threads, %d frames: %zu mismatches against em_drivers, %zu allocations in 300 steps, "
                "%d scene swaps from another thread meanwhile: %s\n",
                n, EMT_FRAMES, mismatches, allocated, swaps.load(), failures ? "FAILED" : "ok");
    return failures ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc == 4 && std::strcmp(argv[1], "--write") == 0) return write_reference(argv[2], argv[3]);
    if (argc == 3 && std::strcmp(argv[1], "--check-allocations") == 0) return check_allocations(argv[2]);
    if (argc == 3 && std::strcmp(argv[1], "--threads") == 0) return check_threads(argv[2]);
    if (argc == 3 && std::strcmp(argv[1], "--crowd") == 0) return check_crowd(argv[2]);
    std::fprintf(stderr, "usage: c_api_reference --write MODEL OUT.txt | --check-allocations MODEL | --threads MODEL | --crowd MODEL\n");
    return 2;
}
