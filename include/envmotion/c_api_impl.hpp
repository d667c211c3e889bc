// The C ABI of c_api.h implemented over runtime::AvatarDriver. Include in exactly ONE C++
// translation unit (cmake/envmotion_c.cpp builds it into the shared library envmotion_c; a
// header-only user can compile it into a TU of their own instead, with ENVMOTION_C_STATIC).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_C_API_IMPL_HPP
#define ENVMOTION_C_API_IMPL_HPP

#include <envmotion/c_api.h>
#include <envmotion/error.hpp>
#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/runtime/crowd.hpp>
#if ENVMOTION_RUNTIME_DISPATCH
#include <envmotion/nn/dispatch.hpp>
#endif
#include <envmotion/version.hpp>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <exception>
#include <memory>
#include <new>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

// The C flag values are the C++ ones.
static_assert(EM_FLAG_INPUT_HELD == envmotion::runtime::input_held && EM_FLAG_ROOT_HELD == envmotion::runtime::root_held &&
              EM_FLAG_OUTPUT_HELD == envmotion::runtime::output_held && EM_FLAG_SENSOR_ON == envmotion::runtime::sensor_on &&
              EM_FLAG_GROUND_ADJUSTED == envmotion::runtime::ground_adjusted);
static_assert(EM_FLAG_SMOOTHED == envmotion::runtime::smoothed && EM_FLAG_FOOT_LOCKED_LEFT == envmotion::runtime::foot_locked_left &&
              EM_FLAG_FOOT_LOCKED_RIGHT == envmotion::runtime::foot_locked_right &&
              EM_FLAG_FOOT_LOCK_RELEASED == envmotion::runtime::foot_lock_released &&
              EM_FLAG_CLEARANCE_ACTIVE == envmotion::runtime::clearance_active &&
              EM_FLAG_CLEARANCE_LIMITED == envmotion::runtime::clearance_limited);
static_assert(EM_UPPER_JOINT_COUNT == envmotion::runtime::upper_joint_count);
static_assert(sizeof(em_frame_info) == 40, "em_frame_info layout is part of the ABI (C# mirrors it)");
static_assert(static_cast<int>(envmotion::skeleton::TrackingState::tracked) == EM_KINECT_TRACKED &&
              static_cast<int>(envmotion::skeleton::TrackingState::inferred) == EM_KINECT_INFERRED &&
              static_cast<int>(envmotion::skeleton::TrackingState::not_tracked) == EM_KINECT_NOT_TRACKED);

// Both handles start with a 4-byte tag (first member, no base classes or virtual functions, so at
// offset 0) that check_driver / check_model read before trusting the pointer's type.

/// The model handle: one reference to the shared, immutable DriverModel.
struct em_model {
    static constexpr std::uint32_t tag = 0x4d4d4f44u;  // "MMOD": catches a driver passed as a model
    std::uint32_t magic = tag;
    std::shared_ptr<const envmotion::runtime::DriverModel> model;
};

/// The driver handle: the C++ driver plus the Kinect input buffers step_kinect converts into.
struct em_driver {
    static constexpr std::uint32_t tag = 0x4d445256u;  // "MDRV"
    std::uint32_t magic = tag;
    envmotion::runtime::AvatarDriver driver;
    envmotion::runtime::UpperBodyFrame frame;
    std::array<envmotion::math::Vec3<float>, 25> kinect_positions{};
    std::array<envmotion::skeleton::TrackingState, 25> kinect_states{};
    explicit em_driver(std::shared_ptr<const envmotion::runtime::DriverModel> m) : driver(std::move(m)) {}
};

/// The crowd handle: the C++ crowd plus its per-avatar input buffers (filled by em_crowd_step).
struct em_crowd {
    static constexpr std::uint32_t tag = 0x4d435244u;  // "MCRD"
    std::uint32_t magic = tag;
    envmotion::runtime::Crowd crowd;
    std::vector<envmotion::runtime::UpperBodyFrame> frames;
    std::vector<envmotion::runtime::RootMotion> roots;
    em_crowd(std::shared_ptr<const envmotion::runtime::DriverModel> m, std::size_t n, std::size_t threads)
        : crowd(std::move(m), n, options(threads)), frames(n), roots(n) {}
    static envmotion::runtime::CrowdOptions options(std::size_t threads) {
        envmotion::runtime::CrowdOptions o;
        o.threads = threads;
        return o;
    }
};

namespace envmotion::capi::detail {

/// The thread's last error: a fixed buffer (no allocation, trivially destructible TLS).
struct LastError {
    em_status status = EM_OK;
    char message[2048] = {0};
};
inline LastError& last_error() noexcept {
    static thread_local LastError e;
    return e;
}
inline void clear_error() noexcept {
    LastError& e = last_error();
    e.status = EM_OK;
    e.message[0] = '\0';
}
inline void set_error(em_status status, const char* message) noexcept {
    LastError& e = last_error();
    e.status = status;
    std::size_t n = std::strlen(message);
    if (n >= sizeof(e.message)) n = sizeof(e.message) - 1;
    std::memcpy(e.message, message, n);
    e.message[n] = '\0';
}
/// "em_fn: what" for argument errors (no allocation: the parts are copied into the buffer).
inline void set_argument_error(const char* function, const char* what) noexcept {
    LastError& e = last_error();
    e.status = EM_ERROR_INVALID_ARGUMENT;
    const std::size_t cap = sizeof(e.message) - 1;
    std::size_t n = 0;
    for (const char* part : {function, ": ", what})
        for (const char* c = part; *c && n < cap; ++c) e.message[n++] = *c;
    e.message[n] = '\0';
}

#if ENVMOTION_HAS_EXCEPTIONS
/// Inside a catch block: records the current exception as the thread's last error.
inline void set_error_from_current_exception(const char* function) noexcept {
    auto record = [&](em_status s, const char* what) {
        char buf[sizeof(LastError::message)];
        std::size_t n = 0;
        for (const char* part : {function, ": ", what})
            for (const char* c = part; *c && n + 1 < sizeof(buf); ++c) buf[n++] = *c;
        buf[n] = '\0';
        set_error(s, buf);
    };
    try {
        throw;
    } catch (const envmotion::invalid_argument& e) {
        record(EM_ERROR_INVALID_ARGUMENT, e.what());
    } catch (const envmotion::io_error& e) {
        record(EM_ERROR_IO, e.what());
    } catch (const envmotion::parse_error& e) {
        record(EM_ERROR_PARSE, e.what());
    } catch (const envmotion::dimension_error& e) {
        record(EM_ERROR_DIMENSION, e.what());
    } catch (const std::bad_alloc&) {
        record(EM_ERROR_OUT_OF_MEMORY, "out of memory");
    } catch (const std::exception& e) {
        record(EM_ERROR_INTERNAL, e.what());
    } catch (...) {
        record(EM_ERROR_INTERNAL, "unknown exception");
    }
}
#endif

/// Runs f (which may throw) and turns an exception into the thread's last error and on_error
/// (for em_status results: the status of the exception's kind).
/// Under -fno-exceptions the library's errors abort with their message (error.hpp) instead.
template <class R, class F>
R guarded(const char* function, R on_error, F&& f) noexcept {
    clear_error();
#if ENVMOTION_HAS_EXCEPTIONS
    try {
        return std::forward<F>(f)();
    } catch (...) {
        set_error_from_current_exception(function);
        if constexpr (std::is_same_v<R, em_status>) return last_error().status;  // the exception's kind
        else return on_error;
    }
#else
    (void)function;
    (void)on_error;
    return std::forward<F>(f)();
#endif
}

/// The tag at the start of a handle, read as bytes: the pointer may be another handle type (of
/// another alignment), so it is not accessed as an em_driver / em_model before the tag matches.
inline std::uint32_t handle_tag(const void* h) noexcept {
    std::uint32_t t = 0;
    std::memcpy(&t, h, sizeof t);
    return t;
}

inline bool check_driver(const em_driver* d, const char* function) noexcept {
    if (!d) {
        set_argument_error(function, "driver is NULL");
        return false;
    }
    if (handle_tag(d) != em_driver::tag) {
        set_argument_error(function, "not a live em_driver handle (destroyed, or another handle type)");
        return false;
    }
    return true;
}
inline bool check_crowd(const em_crowd* c, const char* function) noexcept {
    if (!c) {
        set_argument_error(function, "crowd is NULL");
        return false;
    }
    if (handle_tag(c) != em_crowd::tag) {
        set_argument_error(function, "not a live em_crowd handle (destroyed, or another handle type)");
        return false;
    }
    return true;
}
/// avatar < size or EM_CROWD_ALL (when `all` is allowed).
inline bool check_avatar(const em_crowd* c, std::size_t avatar, const char* function) noexcept {
    if (avatar == EM_CROWD_ALL || avatar < c->crowd.size()) return true;
    set_argument_error(function, "avatar index out of range (expected < em_crowd_size, or EM_CROWD_ALL)");
    return false;
}
/// The scene index of count boxes (min_xyz, max_xyz: count x 3 floats); throws invalid_argument
/// naming the bad box (SceneIndex validates).
inline std::shared_ptr<const runtime::SceneIndex> scene_from_boxes(const float* min_xyz, const float* max_xyz, std::size_t count,
                                                                   float floor_height) {
    std::vector<math::Aabb<float>> boxes;
    boxes.reserve(count);
    for (std::size_t i = 0; i < count; ++i) {
        const math::Vec3<float> lo(min_xyz[3 * i], min_xyz[3 * i + 1], min_xyz[3 * i + 2]);
        const math::Vec3<float> hi(max_xyz[3 * i], max_xyz[3 * i + 1], max_xyz[3 * i + 2]);
        boxes.push_back(math::Aabb<float>::from_min_max(lo, hi));
    }
    return std::make_shared<const runtime::SceneIndex>(std::move(boxes), static_cast<double>(floor_height));
}
/// em_root_motion into the driver's RootMotion; false (and the thread's error) on unknown field bits.
inline bool root_from_c(const em_root_motion& root, runtime::RootMotion& r, const char* function) noexcept {
    using V = math::Vec3<float>;
    if (root.fields & ~(EM_ROOT_VELOCITY | EM_ROOT_TURN_RATE | EM_ROOT_AHEAD)) {
        set_argument_error(function, "root->fields: expected a combination of EM_ROOT_VELOCITY (1), EM_ROOT_TURN_RATE (2), EM_ROOT_AHEAD (4)");
        return false;
    }
    r = runtime::RootMotion{};
    r.position = V(root.x, 0.0f, root.z);
    r.heading = root.heading;
    if (root.fields & EM_ROOT_VELOCITY) r.velocity = V(root.velocity_x, 0.0f, root.velocity_z);
    if (root.fields & EM_ROOT_TURN_RATE) r.turn_rate = root.turn_rate;
    if (root.fields & EM_ROOT_AHEAD)
        r.ahead = std::array<V, 3>{V(root.ahead_xz[0], 0.0f, root.ahead_xz[1]), V(root.ahead_xz[2], 0.0f, root.ahead_xz[3]),
                                   V(root.ahead_xz[4], 0.0f, root.ahead_xz[5])};
    return true;
}
/// The feature switch of em_driver_set_feature / em_crowd_set_feature; false on an unknown feature.
inline bool set_feature(runtime::DriverOptions& o, int feature, int enable, const char* function) noexcept {
    switch (feature) {
        case EM_FEATURE_SMOOTHING: o.smoothing.enabled = enable != 0; return true;
        case EM_FEATURE_FOOT_LOCK: o.foot_lock.enabled = enable != 0; return true;
        case EM_FEATURE_CLEARANCE: o.clearance.enabled = enable != 0; return true;
        default:
            set_argument_error(function, "feature: expected EM_FEATURE_SMOOTHING (1), EM_FEATURE_FOOT_LOCK (2) or EM_FEATURE_CLEARANCE (3)");
            return false;
    }
}
inline bool check_model(const em_model* m, const char* function) noexcept {
    if (!m) {
        set_argument_error(function, "model is NULL");
        return false;
    }
    if (handle_tag(m) != em_model::tag || !m->model) {
        set_argument_error(function, "not a live em_model handle (destroyed, or another handle type)");
        return false;
    }
    return true;
}
/// Copies the driver's pose of this frame into the caller's arrays. No allocation.
inline void write_outputs(const runtime::FullBodyPose& p, float* out_local_quats, float* out_world_positions, em_frame_info* info) noexcept {
    const std::size_t J = p.local_rotations.size();
    if (out_local_quats)
        for (std::size_t j = 0; j < J; ++j) {
            const auto& q = p.local_rotations[j];
            out_local_quats[4 * j + 0] = q.w();
            out_local_quats[4 * j + 1] = q.x();
            out_local_quats[4 * j + 2] = q.y();
            out_local_quats[4 * j + 3] = q.z();
        }
    if (out_world_positions)
        for (std::size_t j = 0; j < J; ++j) {
            const auto& t = p.world[j].translation;
            out_world_positions[3 * j + 0] = t.x();
            out_world_positions[3 * j + 1] = t.y();
            out_world_positions[3 * j + 2] = t.z();
        }
    if (info) {
        info->frame = p.frame;
        info->flags = p.flags;
        info->held_inputs = p.held_inputs;
        info->head_height = p.head_height;
        info->network_root_height = p.network_root_height;
        info->ground_offset = p.ground_offset;
        info->crouched = p.crouched ? 1 : 0;
        std::int32_t on = 0;
        for (float c : p.sensor) on += c > 0.0f ? 1 : 0;
        info->sensor_on_count = on;
        info->reserved = 0;
    }
}

inline runtime::RootMotion root_motion(float x, float z, float heading) noexcept {
    runtime::RootMotion r;
    r.position = math::Vec3<float>(x, 0.0f, z);
    r.heading = heading;
    return r;
}

/// 17 x (w, x, y, z) quaternions and optional confidences (NULL = all 1) into the driver's frame.
inline void fill_upper_frame(runtime::UpperBodyFrame& f, const float* upper_quats, const float* upper_confidence) noexcept {
    for (std::size_t j = 0; j < EM_UPPER_JOINT_COUNT; ++j) {
        const float* q = upper_quats + 4 * j;
        f.rotations[j] = math::Quat<float>(q[0], q[1], q[2], q[3]);
        f.confidence[j] = upper_confidence ? upper_confidence[j] : 1.0f;
    }
}

}  // namespace envmotion::capi::detail

// ---- The exported functions (not inline: this header is compiled into one TU) -----------------

extern "C" {

EM_API const char* em_version(void) noexcept { return ENVMOTION_VERSION_STRING; }

EM_API const char* em_simd_level(void) noexcept {
    namespace d = envmotion::capi::detail;
    return d::guarded("em_simd_level", static_cast<const char*>(nullptr), []() -> const char* {
#if ENVMOTION_RUNTIME_DISPATCH
        return envmotion::nn::dispatch::active().isa;
#else
        return envmotion::nn::detail::simd::kernel_table().isa;
#endif
    });
}

EM_API const char* em_last_error(void) noexcept { return envmotion::capi::detail::last_error().message; }

EM_API em_status em_last_status(void) noexcept { return envmotion::capi::detail::last_error().status; }

EM_API const char* em_upper_joint_name(size_t i) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    const auto& set = envmotion::skeleton::joint_sets::kinect_v2_upper;
    if (i >= set.size()) {
        d::set_argument_error("em_upper_joint_name", "index out of range (expected 0..16)");
        return nullptr;
    }
    return set.names[i].data();  // string literals: NUL-terminated, static storage
}

EM_API em_model* em_model_load(const char* model_path) noexcept {
    namespace d = envmotion::capi::detail;
    return d::guarded("em_model_load", static_cast<em_model*>(nullptr), [&]() -> em_model* {
        if (!model_path) {
            d::set_argument_error("em_model_load", "model_path is NULL");
            return nullptr;
        }
        auto m = std::make_unique<em_model>();
        m->model = envmotion::runtime::DriverModel::load(model_path);
        return m.release();
    });
}

EM_API void em_model_destroy(em_model* model) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!model) return;
    if (!d::check_model(model, "em_model_destroy")) return;
    model->magic = 0;
    delete model;
}

EM_API size_t em_model_joint_count(const em_model* model) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_model(model, "em_model_joint_count")) return 0;
    return model->model->joints();
}

EM_API em_driver* em_driver_create_shared(const em_model* model) noexcept {
    namespace d = envmotion::capi::detail;
    return d::guarded("em_driver_create_shared", static_cast<em_driver*>(nullptr), [&]() -> em_driver* {
        if (!d::check_model(model, "em_driver_create_shared")) return nullptr;
        return std::make_unique<em_driver>(model->model).release();
    });
}

EM_API em_driver* em_driver_create(const char* model_path) noexcept {
    namespace d = envmotion::capi::detail;
    return d::guarded("em_driver_create", static_cast<em_driver*>(nullptr), [&]() -> em_driver* {
        if (!model_path) {
            d::set_argument_error("em_driver_create", "model_path is NULL");
            return nullptr;
        }
        return std::make_unique<em_driver>(envmotion::runtime::DriverModel::load(model_path)).release();
    });
}

EM_API void em_driver_destroy(em_driver* driver) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!driver) return;
    if (!d::check_driver(driver, "em_driver_destroy")) return;
    driver->magic = 0;
    delete driver;
}

EM_API size_t em_driver_joint_count(const em_driver* driver) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_joint_count")) return 0;
    return driver->driver.model().joints();
}

EM_API const char* em_driver_joint_name(const em_driver* driver, size_t i) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_joint_name")) return nullptr;
    const auto& m = driver->driver.model();
    if (i >= m.joints()) {
        d::set_argument_error("em_driver_joint_name", "joint index out of range (expected < em_driver_joint_count)");
        return nullptr;
    }
    return m.skeleton->name(i).c_str();  // owned by the model, which the driver keeps alive
}

EM_API int em_driver_joint_parent(const em_driver* driver, size_t i) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_joint_parent")) return -2;
    const auto& m = driver->driver.model();
    if (i >= m.joints()) {
        d::set_argument_error("em_driver_joint_parent", "joint index out of range (expected < em_driver_joint_count)");
        return -2;
    }
    return m.skeleton->parent(i);
}

EM_API em_status em_driver_joint_offset(const em_driver* driver, size_t i, float* out_xyz) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_joint_offset")) return EM_ERROR_INVALID_ARGUMENT;
    const auto& m = driver->driver.model();
    if (i >= m.joints()) {
        d::set_argument_error("em_driver_joint_offset", "joint index out of range (expected < em_driver_joint_count)");
        return EM_ERROR_INVALID_ARGUMENT;
    }
    if (!out_xyz) {
        d::set_argument_error("em_driver_joint_offset", "out_xyz is NULL");
        return EM_ERROR_INVALID_ARGUMENT;
    }
    const auto o = m.skeleton->offset(i);
    out_xyz[0] = o.x();
    out_xyz[1] = o.y();
    out_xyz[2] = o.z();
    return EM_OK;
}

EM_API size_t em_driver_input_size(const em_driver* driver) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_input_size")) return 0;
    return driver->driver.model().input_size();
}

EM_API em_status em_driver_set_scene_boxes(em_driver* driver, const float* min_xyz, const float* max_xyz, size_t count,
                                           float floor_height) noexcept {
    namespace d = envmotion::capi::detail;
    return d::guarded("em_driver_set_scene_boxes", EM_ERROR_INTERNAL, [&]() -> em_status {
        constexpr const char* fn = "em_driver_set_scene_boxes";
        if (!d::check_driver(driver, fn)) return EM_ERROR_INVALID_ARGUMENT;
        if (count > 0 && (!min_xyz || !max_xyz)) {
            d::set_argument_error(fn, "min_xyz / max_xyz is NULL with count > 0");
            return EM_ERROR_INVALID_ARGUMENT;
        }
        // SceneIndex validates (finite min < max per axis, finite floor) and names the bad box.
        driver->driver.set_scene(d::scene_from_boxes(min_xyz, max_xyz, count, floor_height));
        return EM_OK;
    });
}

EM_API em_status em_driver_step(em_driver* driver, const float* upper_quats, const float* upper_confidence, float root_x, float root_z,
                                float heading_rad, float* out_local_quats, float* out_world_positions, em_frame_info* info) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_step")) return EM_ERROR_INVALID_ARGUMENT;
    if (!upper_quats) {
        d::set_argument_error("em_driver_step", "upper_quats is NULL (expected 17 x (w, x, y, z))");
        return EM_ERROR_INVALID_ARGUMENT;
    }
    auto& f = driver->frame;
    d::fill_upper_frame(f, upper_quats, upper_confidence);
    const auto& p = driver->driver.step(f, d::root_motion(root_x, root_z, heading_rad));
    d::write_outputs(p, out_local_quats, out_world_positions, info);
    return EM_OK;
}

EM_API em_status em_driver_step_kinect(em_driver* driver, const float* positions, const uint8_t* states, float root_x, float root_z,
                                       float heading_rad, float* out_local_quats, float* out_world_positions,
                                       em_frame_info* info) noexcept {
    namespace d = envmotion::capi::detail;
    using envmotion::skeleton::TrackingState;
    d::clear_error();
    constexpr const char* fn = "em_driver_step_kinect";
    if (!d::check_driver(driver, fn)) return EM_ERROR_INVALID_ARGUMENT;
    if (!positions) {
        d::set_argument_error(fn, "positions is NULL (expected 25 x (x, y, z))");
        return EM_ERROR_INVALID_ARGUMENT;
    }
    for (std::size_t j = 0; j < EM_KINECT_JOINT_COUNT; ++j) {
        const std::uint8_t s = states ? states[j] : static_cast<std::uint8_t>(EM_KINECT_TRACKED);
        if (s > EM_KINECT_TRACKED) {
            d::set_argument_error(fn, "states: expected EM_KINECT_NOT_TRACKED (0), EM_KINECT_INFERRED (1) or EM_KINECT_TRACKED (2)");
            return EM_ERROR_INVALID_ARGUMENT;
        }
        driver->kinect_states[j] = static_cast<TrackingState>(s);
        driver->kinect_positions[j] = envmotion::math::Vec3<float>(positions[3 * j], positions[3 * j + 1], positions[3 * j + 2]);
    }
    const auto& p = driver->driver.step_kinect(std::span<const envmotion::math::Vec3<float>, 25>(driver->kinect_positions),
                                               std::span<const TrackingState, 25>(driver->kinect_states),
                                               d::root_motion(root_x, root_z, heading_rad));
    d::write_outputs(p, out_local_quats, out_world_positions, info);
    return EM_OK;
}

EM_API em_status em_driver_step_ex(em_driver* driver, const float* upper_quats, const float* upper_confidence, const em_root_motion* root,
                                   float* out_local_quats, float* out_world_positions, em_frame_info* info) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    constexpr const char* fn = "em_driver_step_ex";
    if (!d::check_driver(driver, fn)) return EM_ERROR_INVALID_ARGUMENT;
    if (!upper_quats) {
        d::set_argument_error(fn, "upper_quats is NULL (expected 17 x (w, x, y, z))");
        return EM_ERROR_INVALID_ARGUMENT;
    }
    if (!root) {
        d::set_argument_error(fn, "root is NULL (expected an em_root_motion)");
        return EM_ERROR_INVALID_ARGUMENT;
    }
    envmotion::runtime::RootMotion r;
    if (!d::root_from_c(*root, r, fn)) return EM_ERROR_INVALID_ARGUMENT;
    auto& f = driver->frame;
    d::fill_upper_frame(f, upper_quats, upper_confidence);
    const auto& p = driver->driver.step(f, r);
    d::write_outputs(p, out_local_quats, out_world_positions, info);
    return EM_OK;
}

EM_API size_t em_driver_locomotion_input_count(const em_driver* driver) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_locomotion_input_count")) return 0;
    return driver->driver.model().locomotion_features.size();
}

EM_API int em_driver_foot_contacts(const em_driver* driver, float* out_lr) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_foot_contacts")) return -2;
    if (!out_lr) {
        d::set_argument_error("em_driver_foot_contacts", "out_lr is NULL (expected 2 floats)");
        return -2;
    }
    out_lr[0] = driver->driver.pose().contact[0];
    out_lr[1] = driver->driver.pose().contact[1];
    return driver->driver.model().has_contacts ? 1 : 0;
}

EM_API em_status em_driver_world_rotations(const em_driver* driver, float* out_world_quats) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_world_rotations")) return EM_ERROR_INVALID_ARGUMENT;
    if (!out_world_quats) {
        d::set_argument_error("em_driver_world_rotations", "out_world_quats is NULL");
        return EM_ERROR_INVALID_ARGUMENT;
    }
    const auto& w = driver->driver.pose().world;
    for (std::size_t j = 0; j < w.size(); ++j) {
        const auto& q = w[j].rotation;
        out_world_quats[4 * j + 0] = q.w();
        out_world_quats[4 * j + 1] = q.x();
        out_world_quats[4 * j + 2] = q.y();
        out_world_quats[4 * j + 3] = q.z();
    }
    return EM_OK;
}

EM_API em_status em_driver_reset(em_driver* driver) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_reset")) return EM_ERROR_INVALID_ARGUMENT;
    driver->driver.reset();
    return EM_OK;
}

EM_API em_status em_driver_set_feature(em_driver* driver, int feature, int enable) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_set_feature")) return EM_ERROR_INVALID_ARGUMENT;
    envmotion::runtime::DriverOptions o = driver->driver.options();
    if (!d::set_feature(o, feature, enable, "em_driver_set_feature")) return EM_ERROR_INVALID_ARGUMENT;
    driver->driver.set_options(o);
    return EM_OK;
}

EM_API em_status em_driver_force_sensor(em_driver* driver, int enable, float value) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_force_sensor")) return EM_ERROR_INVALID_ARGUMENT;
    if (!enable) {
        driver->driver.force_sensor(std::nullopt);
        return EM_OK;
    }
    if (!std::isfinite(value)) {
        d::set_argument_error("em_driver_force_sensor", "value: expected a finite sensor value");
        return EM_ERROR_INVALID_ARGUMENT;
    }
    driver->driver.force_sensor(value);
    return EM_OK;
}

EM_API em_status em_driver_set_network_threads(em_driver* driver, size_t threads) noexcept {
    namespace d = envmotion::capi::detail;
    return d::guarded("em_driver_set_network_threads", EM_ERROR_INTERNAL, [&]() -> em_status {
        if (!d::check_driver(driver, "em_driver_set_network_threads")) return EM_ERROR_INVALID_ARGUMENT;
        if (threads == 0) {
            d::set_argument_error("em_driver_set_network_threads", "threads: expected at least 1, found 0");
            return EM_ERROR_INVALID_ARGUMENT;
        }
        driver->driver.set_network_threads(threads);
        return EM_OK;
    });
}

EM_API size_t em_driver_network_threads(const em_driver* driver) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_driver(driver, "em_driver_network_threads")) return 0;
    return driver->driver.network_threads();
}

EM_API em_crowd* em_crowd_create(const em_model* model, size_t avatars, size_t threads) noexcept {
    namespace d = envmotion::capi::detail;
    return d::guarded("em_crowd_create", static_cast<em_crowd*>(nullptr), [&]() -> em_crowd* {
        if (!d::check_model(model, "em_crowd_create")) return nullptr;
        if (avatars == 0 || threads == 0) {
            d::set_argument_error("em_crowd_create", avatars == 0 ? "avatars: expected at least 1, found 0" : "threads: expected at least 1, found 0");
            return nullptr;
        }
        return std::make_unique<em_crowd>(model->model, avatars, threads).release();
    });
}

EM_API void em_crowd_destroy(em_crowd* crowd) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!crowd) return;
    if (!d::check_crowd(crowd, "em_crowd_destroy")) return;
    crowd->magic = 0;
    delete crowd;
}

EM_API size_t em_crowd_size(const em_crowd* crowd) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_crowd(crowd, "em_crowd_size")) return 0;
    return crowd->crowd.size();
}

EM_API size_t em_crowd_joint_count(const em_crowd* crowd) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_crowd(crowd, "em_crowd_joint_count")) return 0;
    return crowd->crowd.model().joints();
}

EM_API em_status em_crowd_set_scene_boxes(em_crowd* crowd, size_t avatar, const float* min_xyz, const float* max_xyz, size_t count,
                                          float floor_height) noexcept {
    namespace d = envmotion::capi::detail;
    return d::guarded("em_crowd_set_scene_boxes", EM_ERROR_INTERNAL, [&]() -> em_status {
        constexpr const char* fn = "em_crowd_set_scene_boxes";
        if (!d::check_crowd(crowd, fn) || !d::check_avatar(crowd, avatar, fn)) return EM_ERROR_INVALID_ARGUMENT;
        if (count > 0 && (!min_xyz || !max_xyz)) {
            d::set_argument_error(fn, "min_xyz / max_xyz is NULL with count > 0");
            return EM_ERROR_INVALID_ARGUMENT;
        }
        auto scene = d::scene_from_boxes(min_xyz, max_xyz, count, floor_height);
        if (avatar == EM_CROWD_ALL) crowd->crowd.set_scene(scene);
        else crowd->crowd.set_scene(avatar, std::move(scene));
        return EM_OK;
    });
}

EM_API em_status em_crowd_step(em_crowd* crowd, const float* upper_quats, const float* upper_confidence, const em_root_motion* roots,
                               float* out_local_quats, float* out_world_positions, em_frame_info* infos) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    constexpr const char* fn = "em_crowd_step";
    if (!d::check_crowd(crowd, fn)) return EM_ERROR_INVALID_ARGUMENT;
    if (!upper_quats) {
        d::set_argument_error(fn, "upper_quats is NULL (expected N x 17 x (w, x, y, z))");
        return EM_ERROR_INVALID_ARGUMENT;
    }
    if (!roots) {
        d::set_argument_error(fn, "roots is NULL (expected N em_root_motion)");
        return EM_ERROR_INVALID_ARGUMENT;
    }
    const std::size_t n = crowd->crowd.size();
    for (std::size_t i = 0; i < n; ++i)
        if (!d::root_from_c(roots[i], crowd->roots[i], fn)) return EM_ERROR_INVALID_ARGUMENT;
    for (std::size_t i = 0; i < n; ++i)
        d::fill_upper_frame(crowd->frames[i], upper_quats + i * 4 * EM_UPPER_JOINT_COUNT,
                            upper_confidence ? upper_confidence + i * EM_UPPER_JOINT_COUNT : nullptr);
    crowd->crowd.step(crowd->frames, crowd->roots);
    const std::size_t J = crowd->crowd.model().joints();
    for (std::size_t i = 0; i < n; ++i)
        d::write_outputs(crowd->crowd.pose(i), out_local_quats ? out_local_quats + i * 4 * J : nullptr,
                         out_world_positions ? out_world_positions + i * 3 * J : nullptr, infos ? infos + i : nullptr);
    return EM_OK;
}

EM_API em_status em_crowd_reset(em_crowd* crowd, size_t avatar) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    if (!d::check_crowd(crowd, "em_crowd_reset") || !d::check_avatar(crowd, avatar, "em_crowd_reset")) return EM_ERROR_INVALID_ARGUMENT;
    if (avatar == EM_CROWD_ALL) crowd->crowd.reset();
    else crowd->crowd.reset(avatar);
    return EM_OK;
}

EM_API em_status em_crowd_set_feature(em_crowd* crowd, size_t avatar, int feature, int enable) noexcept {
    namespace d = envmotion::capi::detail;
    d::clear_error();
    constexpr const char* fn = "em_crowd_set_feature";
    if (!d::check_crowd(crowd, fn) || !d::check_avatar(crowd, avatar, fn)) return EM_ERROR_INVALID_ARGUMENT;
    const std::size_t first = avatar == EM_CROWD_ALL ? 0 : avatar, last = avatar == EM_CROWD_ALL ? crowd->crowd.size() : avatar + 1;
    for (std::size_t i = first; i < last; ++i) {
        envmotion::runtime::DriverOptions o = crowd->crowd.avatar(i).options();
        if (!d::set_feature(o, feature, enable, fn)) return EM_ERROR_INVALID_ARGUMENT;
        crowd->crowd.set_options(i, o);
    }
    return EM_OK;
}

}  // extern "C"

#endif
