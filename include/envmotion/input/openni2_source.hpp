// Optional OpenNI2 input: list devices, open a device or a recorded .oni file, report streams, read depth.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_INPUT_OPENNI2_SOURCE_HPP
#define ENVMOTION_INPUT_OPENNI2_SOURCE_HPP

// This header needs the OpenNI2 SDK and the envmotion::openni2 CMake target, which defines
// ENVMOTION_WITH_OPENNI2=1. The core library never depends on it.
#if !defined(ENVMOTION_WITH_OPENNI2) || !ENVMOTION_WITH_OPENNI2
#error "envmotion/input/openni2_source.hpp needs the OpenNI2 adapter: configure envmotion with -DENVMOTION_WITH_OPENNI2=ON (Debian: libopenni2-dev) and link the target envmotion::openni2"
#endif

#include <envmotion/error.hpp>
#include <envmotion/skeleton/kinect_upper.hpp>

// OpenNI.h shadows its own members (-Wshadow) and uses old-style casts: keep the user's warnings clean.
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wpedantic"
#endif
#include <OpenNI.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#if defined(ENVMOTION_OPENNI2_HAS_NITE) && ENVMOTION_OPENNI2_HAS_NITE
#include <NiTE.h>
#endif

#include <algorithm>
#include <cctype>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace envmotion::input {

/// One device OpenNI2 can open (OpenNI's DeviceInfo).
struct OpenNI2DeviceInfo {
    std::string uri;
    std::string name;
    std::string vendor;
    std::uint16_t usb_vendor_id = 0;
    std::uint16_t usb_product_id = 0;
};

/// One sensor stream of an opened device and its current video mode.
struct OpenNI2StreamInfo {
    std::string sensor;        ///< "depth", "color" or "ir"
    int width = 0;
    int height = 0;
    int fps = 0;
    std::string pixel_format;  ///< e.g. "depth_1_mm", "depth_100_um", "rgb888", "gray16"
    std::size_t supported_modes = 0;
};

/// One depth image, row-major, `width * height` values; units per `pixel_format`
/// (depth_1_mm: millimetres, depth_100_um: 0.1 mm; 0 = no reading). Timestamp in microseconds
/// (the device's clock), index = OpenNI's frame index.
struct OpenNI2DepthFrame {
    int width = 0;
    int height = 0;
    std::vector<std::uint16_t> depth;
    std::uint64_t timestamp_us = 0;
    int index = 0;
    std::string pixel_format;
};

namespace openni2_detail {

inline std::string pixel_format_name(openni::PixelFormat f) {
    switch (f) {
        case openni::PIXEL_FORMAT_DEPTH_1_MM: return "depth_1_mm";
        case openni::PIXEL_FORMAT_DEPTH_100_UM: return "depth_100_um";
        case openni::PIXEL_FORMAT_SHIFT_9_2: return "shift_9_2";
        case openni::PIXEL_FORMAT_SHIFT_9_3: return "shift_9_3";
        case openni::PIXEL_FORMAT_RGB888: return "rgb888";
        case openni::PIXEL_FORMAT_YUV422: return "yuv422";
        case openni::PIXEL_FORMAT_GRAY8: return "gray8";
        case openni::PIXEL_FORMAT_GRAY16: return "gray16";
        case openni::PIXEL_FORMAT_JPEG: return "jpeg";
        case openni::PIXEL_FORMAT_YUYV: return "yuyv";
    }
    return "unknown(" + std::to_string(static_cast<int>(f)) + ")";
}

inline std::string last_error() {
    std::string e = openni::OpenNI::getExtendedError();
    while (!e.empty() && std::isspace(static_cast<unsigned char>(e.front()))) e.erase(e.begin());
    while (!e.empty() && std::isspace(static_cast<unsigned char>(e.back()))) e.pop_back();
    return e.empty() ? std::string("no details from OpenNI2") : e;
}

inline bool looks_like_file(const std::string& uri) {
    std::string lower = uri;
    std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return (lower.size() > 4 && lower.compare(lower.size() - 4, 4, ".oni") == 0) || uri.find('/') != std::string::npos;
}

}  // namespace openni2_detail

namespace openni2 {

/// Initialises OpenNI2 once per process (later calls do nothing). OpenNI2 then stays
/// initialised until the process exits: the library never calls openni::OpenNI::shutdown(),
/// which crashes after the Dummy driver of Debian's OpenNI2 2.2 package has been used.
/// Errors: io_error with OpenNI's message.
inline void initialize() {
    static bool done = false;
    if (done) return;
    if (openni::OpenNI::initialize() != openni::STATUS_OK)
        ENVMOTION_THROW(io_error, "OpenNI2: initialize failed: " + openni2_detail::last_error());
    done = true;
}

/// Devices OpenNI2 sees now (connected sensors whose drivers are installed; recorded files and
/// the built-in "Dummy" test device are not listed). Initialises OpenNI2 if needed.
inline std::vector<OpenNI2DeviceInfo> list_devices() {
    initialize();
    openni::Array<openni::DeviceInfo> devs;
    openni::OpenNI::enumerateDevices(&devs);
    std::vector<OpenNI2DeviceInfo> out;
    for (int i = 0; i < devs.getSize(); ++i)
        out.push_back({devs[i].getUri(), devs[i].getName(), devs[i].getVendor(), devs[i].getUsbVendorId(),
                       devs[i].getUsbProductId()});
    return out;
}

}  // namespace openni2

/// An opened OpenNI2 device or recorded .oni file. Offline-style object (allocates, throws
/// envmotion errors); not copyable or movable (it owns OpenNI handles).
class OpenNI2Source {
public:
    /// `uri`: a device URI from openni2::list_devices(), "" for the first listed device, or a
    /// path to a recorded .oni file. Errors (io_error): no device connected, a file path that
    /// does not exist, or OpenNI2 refusing to open the URI (its message is included).
    explicit OpenNI2Source(const std::string& uri = "") {
        openni2::initialize();
        if (uri.empty()) {
            const auto devs = openni2::list_devices();
            if (devs.empty())
                ENVMOTION_THROW(io_error, "OpenNI2: no device found (enumerateDevices listed 0 devices: is a sensor connected "
                                          "and its OpenNI2 driver installed?); pass a device URI or a recorded .oni file instead");
        } else if (openni2_detail::looks_like_file(uri)) {
            std::error_code ec;
            if (!std::filesystem::is_regular_file(uri, ec))
                ENVMOTION_THROW(io_error, "OpenNI2: '" + uri + "': no such file (expected a recorded .oni file or a device URI "
                                          "from list_devices())");
        }
        if (device_.open(uri.empty() ? openni::ANY_DEVICE : uri.c_str()) != openni::STATUS_OK)
            ENVMOTION_THROW(io_error, "OpenNI2: cannot open '" + (uri.empty() ? std::string("any device") : uri) +
                                          "': " + openni2_detail::last_error());
        const openni::DeviceInfo& di = device_.getDeviceInfo();
        info_ = {di.getUri(), di.getName(), di.getVendor(), di.getUsbVendorId(), di.getUsbProductId()};
        const std::pair<openni::SensorType, const char*> sensors[] = {
            {openni::SENSOR_DEPTH, "depth"}, {openni::SENSOR_COLOR, "color"}, {openni::SENSOR_IR, "ir"}};
        for (const auto& [type, name] : sensors) {
            if (!device_.hasSensor(type)) continue;
            OpenNI2StreamInfo s;
            s.sensor = name;
            openni::VideoStream probe;
            if (probe.create(device_, type) == openni::STATUS_OK) {
                const openni::VideoMode m = probe.getVideoMode();
                s.width = m.getResolutionX();
                s.height = m.getResolutionY();
                s.fps = m.getFps();
                s.pixel_format = openni2_detail::pixel_format_name(m.getPixelFormat());
                s.supported_modes = static_cast<std::size_t>(probe.getSensorInfo().getSupportedVideoModes().getSize());
                probe.destroy();
            }
            streams_.push_back(s);
        }
    }

    OpenNI2Source(const OpenNI2Source&) = delete;
    OpenNI2Source& operator=(const OpenNI2Source&) = delete;

    ~OpenNI2Source() {
        // A playing file's reader thread keeps pushing frames until close() joins it; Debian's
        // OniFile driver gives that join a timeout and frees the player anyway, so a busy machine
        // crashed inside the thread (1 run in 7-20 under load). Manual speed first: the thread
        // then waits for requests instead of reading. And a file's stream is destroyed only after
        // close() has joined that thread: a frame it was still delivering when the stream was
        // destroyed first crashed it too (stop 41: 2-5 runs in 100 with both cores busy, none in
        // 200 in this order).
        const bool file = device_.isValid() && device_.isFile();
        if (file && device_.getPlaybackControl() != nullptr) device_.getPlaybackControl()->setSpeed(-1.0f);
        if (depth_started_) depth_.stop();
        if (file) {
            device_.close();
            if (depth_.isValid()) depth_.destroy();
            return;
        }
        if (depth_.isValid()) depth_.destroy();
        device_.close();
    }

    const OpenNI2DeviceInfo& device_info() const noexcept { return info_; }
    /// True for a recorded .oni file (playback).
    bool is_file() const { return device_.isFile(); }
    /// The device's sensors with their current video modes (depth, color, ir; those it has).
    const std::vector<OpenNI2StreamInfo>& streams() const noexcept { return streams_; }
    bool has_depth() const noexcept {
        return std::any_of(streams_.begin(), streams_.end(), [](const OpenNI2StreamInfo& s) { return s.sensor == "depth"; });
    }

    /// Number of recorded depth frames (files only; nullopt for live devices).
    std::optional<int> depth_frame_count() {
        if (!is_file()) return std::nullopt;
        ensure_depth();
        return device_.getPlaybackControl()->getNumberOfFrames(depth_);
    }

    /// Waits up to `timeout_ms` for the next depth frame and copies it into `out` (its buffer is
    /// reused; it allocates only when the size grows). Starts the depth stream on the first call.
    /// Returns false when no frame arrived in time (a stalled device, or the end of a recording).
    /// Errors: invalid_argument if the device has no depth sensor, io_error if OpenNI2 fails.
    bool read_depth(OpenNI2DepthFrame& out, int timeout_ms = 2000) {
        ensure_depth();
        if (!depth_started_) {
            if (depth_.start() != openni::STATUS_OK)
                ENVMOTION_THROW(io_error, "OpenNI2: '" + info_.uri + "': cannot start the depth stream: " + openni2_detail::last_error());
            depth_started_ = true;
        }
        openni::VideoStream* streams[1] = {&depth_};
        int ready = -1;
        const openni::Status w = openni::OpenNI::waitForAnyStream(streams, 1, &ready, timeout_ms);
        if (w == openni::STATUS_TIME_OUT) return false;
        if (w != openni::STATUS_OK)
            ENVMOTION_THROW(io_error, "OpenNI2: '" + info_.uri + "': waiting for a depth frame failed: " + openni2_detail::last_error());
        openni::VideoFrameRef f;
        if (depth_.readFrame(&f) != openni::STATUS_OK)
            ENVMOTION_THROW(io_error, "OpenNI2: '" + info_.uri + "': reading a depth frame failed: " + openni2_detail::last_error());
        out.width = f.getWidth();
        out.height = f.getHeight();
        out.timestamp_us = f.getTimestamp();
        out.index = f.getFrameIndex();
        out.pixel_format = openni2_detail::pixel_format_name(f.getVideoMode().getPixelFormat());
        const auto w_px = static_cast<std::size_t>(std::max(0, out.width));
        const auto h_px = static_cast<std::size_t>(std::max(0, out.height));
        out.depth.resize(w_px * h_px);
        const auto* base = static_cast<const unsigned char*>(f.getData());
        const auto stride = static_cast<std::size_t>(f.getStrideInBytes());
        if (stride < w_px * sizeof(std::uint16_t) || static_cast<std::size_t>(f.getDataSize()) < stride * (h_px ? h_px - 1 : 0) + w_px * 2)
            ENVMOTION_THROW(io_error, "OpenNI2: '" + info_.uri + "': depth frame of " + std::to_string(out.width) + "x" +
                                          std::to_string(out.height) + ": expected 16-bit pixels, found a stride of " +
                                          std::to_string(stride) + " bytes and " + std::to_string(f.getDataSize()) + " bytes of data");
        for (std::size_t y = 0; y < h_px; ++y) std::memcpy(out.depth.data() + y * w_px, base + y * stride, w_px * sizeof(std::uint16_t));
        return true;
    }

    /// The underlying OpenNI device (e.g. for NiTE, recorders, registration settings).
    openni::Device& native_device() noexcept { return device_; }

private:
    void ensure_depth() {
        if (depth_.isValid()) return;
        if (!device_.hasSensor(openni::SENSOR_DEPTH)) {
            std::string have;
            for (const auto& s : streams_) {
                if (!have.empty()) have.append(", ");
                have.append(s.sensor);
            }
            ENVMOTION_THROW(invalid_argument, "OpenNI2: '" + info_.uri + "': expected a depth sensor, found streams: " +
                                                  (have.empty() ? std::string("none") : have));
        }
        if (depth_.create(device_, openni::SENSOR_DEPTH) != openni::STATUS_OK)
            ENVMOTION_THROW(io_error, "OpenNI2: '" + info_.uri + "': cannot create the depth stream: " + openni2_detail::last_error());
        if (device_.isFile()) device_.getPlaybackControl()->setRepeatEnabled(false);
    }

    openni::Device device_;
    openni::VideoStream depth_;
    bool depth_started_ = false;
    OpenNI2DeviceInfo info_;
    std::vector<OpenNI2StreamInfo> streams_;
};

#if defined(ENVMOTION_OPENNI2_HAS_NITE) && ENVMOTION_OPENNI2_HAS_NITE
/// UNTESTED (NiTE2 is not in Debian; this path has never been compiled in the project's CI):
/// NiTE2 user tracking on an OpenNI2Source, the first tracked user's 15 NiTE joints mapped onto a
/// Kinect v2 body in camera space (metres; NiTE's millimetres / 1000, axes taken as Kinect's).
/// Joints NiTE lacks (SpineShoulder = Neck, SpineBase = hip midpoint, Wrist = Hand; HandTip,
/// Thumb, Foot are not tracked) are filled as noted; state from NiTE's position confidence
/// (>= 0.5 tracked, > 0 inferred).
class NiteBodySource {
public:
    explicit NiteBodySource(OpenNI2Source& source) {
        if (nite::NiTE::initialize() != nite::STATUS_OK) ENVMOTION_THROW(io_error, "NiTE2: initialize failed");
        if (tracker_.create(&source.native_device()) != nite::STATUS_OK)
            ENVMOTION_THROW(io_error, "NiTE2: cannot create a user tracker on '" + source.device_info().uri + "'");
    }
    /// Next frame; false when no user's skeleton is tracked in it.
    bool read_body(skeleton::KinectBody<float>& out) {
        nite::UserTrackerFrameRef frame;
        if (tracker_.readFrame(&frame) != nite::STATUS_OK) ENVMOTION_THROW(io_error, "NiTE2: readFrame failed");
        const nite::Array<nite::UserData>& users = frame.getUsers();
        for (int i = 0; i < users.getSize(); ++i) {
            const nite::UserData& u = users[i];
            if (u.isNew()) tracker_.startSkeletonTracking(u.getId());
            if (u.getSkeleton().getState() != nite::SKELETON_TRACKED) continue;
            out = skeleton::KinectBody<float>();
            const nite::Skeleton& s = u.getSkeleton();
            auto put = [&](std::size_t k, nite::JointType t) {
                const nite::SkeletonJoint& j = s.getJoint(t);
                const nite::Point3f& p = j.getPosition();
                out.positions[k] = math::Vec3<float>(p.x / 1000.0f, p.y / 1000.0f, p.z / 1000.0f);
                const float c = j.getPositionConfidence();
                out.states[k] = c >= 0.5f ? skeleton::TrackingState::tracked
                                : c > 0.0f ? skeleton::TrackingState::inferred : skeleton::TrackingState::not_tracked;
            };
            put(3, nite::JOINT_HEAD);
            put(2, nite::JOINT_NECK);
            put(20, nite::JOINT_NECK);
            put(1, nite::JOINT_TORSO);
            put(4, nite::JOINT_LEFT_SHOULDER);
            put(5, nite::JOINT_LEFT_ELBOW);
            put(6, nite::JOINT_LEFT_HAND);
            put(7, nite::JOINT_LEFT_HAND);
            put(8, nite::JOINT_RIGHT_SHOULDER);
            put(9, nite::JOINT_RIGHT_ELBOW);
            put(10, nite::JOINT_RIGHT_HAND);
            put(11, nite::JOINT_RIGHT_HAND);
            put(12, nite::JOINT_LEFT_HIP);
            put(13, nite::JOINT_LEFT_KNEE);
            put(14, nite::JOINT_LEFT_FOOT);
            put(16, nite::JOINT_RIGHT_HIP);
            put(17, nite::JOINT_RIGHT_KNEE);
            put(18, nite::JOINT_RIGHT_FOOT);
            out.positions[0] = 0.5f * (out.positions[12] + out.positions[16]);
            out.states[0] = std::min(out.states[12], out.states[16]);
            return true;
        }
        return false;
    }

private:
    nite::UserTracker tracker_;
};
#endif

}  // namespace envmotion::input

#endif
