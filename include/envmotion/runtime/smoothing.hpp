// runtime smoothing: One-Euro filters (scalar and quaternion-safe) with optional ramp-lag compensation, and the pose smoother.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_SMOOTHING_HPP
#define ENVMOTION_RUNTIME_SMOOTHING_HPP

#include <envmotion/math/expmap.hpp>
#include <envmotion/math/quat.hpp>
#include <envmotion/math/vec3.hpp>

#include <cmath>
#include <cstddef>
#include <span>
#include <vector>

namespace envmotion::runtime {

/// Parameters of a One-Euro filter (Casiez, Roussel & Vogel, CHI 2012): a first-order low-pass
/// whose cutoff rises with the signal's (low-passed) speed, so slow motion is smoothed hard and
/// fast motion passes with little lag.
///
///   cutoff = min_cutoff + beta * |speed|          (Hz; speed in units/s, rad/s for rotations)
///   alpha(fc) = 1 / (1 + fps / (2 pi fc))        (smoothing factor per frame)
///   y_n = y_{n-1} + alpha * (x_n - y_{n-1})       (for rotations: y_{n-1} * exp(alpha * log(y_{n-1}^-1 x_n)))
///
/// The speed is the output's finite difference (y_n - y_{n-1}) * fps, low-passed at d_cutoff; the
/// cutoff of frame n uses the speed of frame n-1. (The reference implementation differences the
/// input against y_{n-1}, which overestimates a ramp's speed by 1 / alpha; the raw input
/// difference is unbiased but carries the full input noise into the lag compensation below; the
/// output difference is unbiased on a ramp, y moving at the ramp's speed in steady state, and
/// already smoothed.)
///
/// Latency: the output of frame n is computed from inputs up to and including frame n (nothing
/// is buffered or looked ahead), so the filter adds 0 frames of pipeline latency; its phase lag
/// on a constant-speed input is (1 - alpha) / alpha = fps / (2 pi cutoff) frames. With
/// `lag_compensation` = 1 the filter adds the low-passed speed times that lag back,
/// y'_n = y_n + lag_compensation * (1 - alpha) / alpha * speed / fps, which makes the steady-state
/// lag on a constant-speed input exactly 0 (at the price of an overshoot after a step).
///
/// `two_tap`: the output is the mean of the last two filtered samples, (y_n + y_{n-1}) / 2
/// (for rotations the slerp half-way), before the lag compensation. Its response is
/// cos(pi f / fps): a zero at the frame rate's Nyquist frequency, where the frame-to-frame flicker
/// of a network's output lies, which a first-order filter only halves. Its half-frame delay is
/// compensated like the filter's own: y'_n = mean + lag_compensation * ((1 - alpha) / alpha + 1/2)
/// * speed / fps, so the steady-state ramp lag stays 0 and nothing is buffered beyond the previous
/// sample (still 0 frames of pipeline latency; the first sample passes unchanged).
struct OneEuroOptions {
    float min_cutoff = 1.0f;        ///< Hz, > 0: cutoff at rest
    float beta = 0.3f;              ///< Hz per (unit/s), >= 0: how fast the cutoff rises with speed
    float d_cutoff = 1.0f;          ///< Hz, > 0: cutoff of the speed estimate
    float lag_compensation = 1.0f;  ///< in [0, 1]: 0 = plain One-Euro, 1 = no steady-state ramp lag
    bool two_tap = true;            ///< average the last two filtered samples (see above)
};

namespace detail {

/// Rotation vector (axis * angle, radians) of a unit quaternion, shortest (w >= 0): math::to_expmap
/// with a series for the small frame-to-frame angles a filter sees (|vec| < 0.25, i.e. < 29 deg:
/// asin(n) / n to n^8, relative error < 3e-8) instead of atan2. noexcept.
inline math::Vec3<float> log_rotation(const math::Quat<float>& q) noexcept {
    const float sign = q.w() < 0.0f ? -1.0f : 1.0f;
    const math::Vec3<float> v = q.vec() * sign;
    const float n2 = v.squaredNorm();
    if (n2 < 0.0625f) {
        const float f = 2.0f * (1.0f + n2 * (1.0f / 6.0f + n2 * (3.0f / 40.0f + n2 * (5.0f / 112.0f + n2 * (35.0f / 1152.0f)))));
        return v * f;
    }
    return math::to_expmap<float>(q);
}

/// Unit quaternion of a rotation vector r (radians): math::from_expmap with series below
/// |r| = 0.5 rad (cos and sin(t/2)/t to t^8, errors < 1e-10). noexcept.
inline math::Quat<float> exp_rotation(const math::Vec3<float>& r) noexcept {
    const float t2 = r.squaredNorm();
    if (t2 < 0.25f) {
        const float h2 = 0.25f * t2;  // (t / 2)^2
        const float c = 1.0f - h2 * (0.5f - h2 * (1.0f / 24.0f - h2 * (1.0f / 720.0f - h2 * (1.0f / 40320.0f))));
        const float sdt = 0.5f * (1.0f - h2 * (1.0f / 6.0f - h2 * (1.0f / 120.0f - h2 * (1.0f / 5040.0f))));
        return math::Quat<float>(c, r.x() * sdt, r.y() * sdt, r.z() * sdt);
    }
    return math::from_expmap<float>(r);
}

}  // namespace detail

/// The One-Euro smoothing factor for cutoff `fc` (Hz) at `fps` frames per second.
inline float one_euro_alpha(float fc, float fps) noexcept {
    const float tau = 1.0f / (2.0f * math::pi<float> * fc);
    return 1.0f / (1.0f + tau * fps);
}

/// One-Euro filter of one scalar channel. noexcept, no allocation. The first sample (after
/// construction or reset()) passes unchanged.
class OneEuroScalar {
public:
    float filter(float x, float fps, const OneEuroOptions& o) noexcept {
        if (!init_) {
            init_ = true;
            y_ = x;
            dy_ = 0.0f;
            return x;
        }
        const float a = one_euro_alpha(o.min_cutoff + o.beta * std::abs(dy_), fps);
        const float step = a * (x - y_);
        const float previous = y_;
        y_ += step;
        dy_ += one_euro_alpha(o.d_cutoff, fps) * (step * fps - dy_);
        if (!o.two_tap) return y_ + o.lag_compensation * (1.0f - a) / a * dy_ / fps;
        return 0.5f * (y_ + previous) + o.lag_compensation * ((1.0f - a) / a + 0.5f) * dy_ / fps;
    }
    void reset() noexcept { init_ = false; }
    float speed() const noexcept { return dy_; }  ///< low-passed speed, units per second

private:
    float y_ = 0.0f, dy_ = 0.0f;
    bool init_ = false;
};

/// One-Euro filter of a rotation (unit quaternion, any convention: the filter works in the
/// rotation's own frame, y^-1 x). The step towards the input is a slerp by alpha; the speed is
/// the low-passed angular velocity (rad/s, a vector in the rotation's frame, so rotations about
/// one fixed axis are filtered exactly like their angle by OneEuroScalar). q and -q are the same
/// input. noexcept, no allocation; the first sample passes unchanged.
class OneEuroRotation {
public:
    math::Quat<float> filter(const math::Quat<float>& x, float fps, const OneEuroOptions& o) noexcept {
        if (!init_) {
            init_ = true;
            y_ = x.normalized();
            dy_.setZero();
            return y_;
        }
        // The shortest rotation towards the input (to_expmap takes the canonical hemisphere).
        const math::Vec3<float> delta = detail::log_rotation((y_.conjugate() * x).normalized());
        const float a = one_euro_alpha(o.min_cutoff + o.beta * dy_.norm(), fps);
        const math::Vec3<float> step = a * delta;
        y_ = (y_ * detail::exp_rotation(step)).normalized();
        dy_ += one_euro_alpha(o.d_cutoff, fps) * (delta * (a * fps) - dy_);
        // two_tap: the half-way rotation between y_{n-1} and y_n is y_n turned back by half the step.
        const math::Quat<float> base = o.two_tap ? (y_ * detail::exp_rotation(-0.5f * step)).normalized() : y_;
        const float lag = (1.0f - a) / a + (o.two_tap ? 0.5f : 0.0f);
        if (o.lag_compensation == 0.0f) return base;
        return (base * detail::exp_rotation(dy_ * (o.lag_compensation * lag / fps))).normalized();
    }
    void reset() noexcept { init_ = false; }
    const math::Vec3<float>& angular_velocity() const noexcept { return dy_; }  ///< rad/s, rotation frame

private:
    math::Quat<float> y_ = math::Quat<float>::Identity();
    math::Vec3<float> dy_ = math::Vec3<float>::Zero();
    bool init_ = false;
};

/// Options of the driver's output smoothing (DriverOptions::smoothing).
struct SmoothingOptions {
    bool enabled = true;
    /// Every joint's local rotation (root: in the heading frame). 10 Hz at rest, two-tap, half
    /// lag compensation from a 5 Hz speed estimate: the shipped default.emw is trained with the
    /// velocity term (docs/training.md), its remaining flicker lies near 15 Hz (the two-tap zero),
    /// and the gait's own 1-6 Hz must pass. Steady-state ramp lag 0.5 x ((1 - a) / a + 1/2) = 0.49
    /// frames at 30 fps (0.98 without compensation), less as the cutoff rises with speed. The
    /// compensation's speed estimate must follow a periodic leg swing: low-passed at 1 Hz it
    /// trails by most of a quarter cycle and adds wrongly phased corrections (4 Hz with full
    /// compensation at 1 Hz, an earlier default, cost 2.4 cm of lower-body MPJPE on a brisk walk);
    /// at 5 Hz, half of it brings default.emw's jitter to the mocap's on the dev takes
    /// (docs/runtime.md). A model that flickers more wants less: fast.emw 1.5-1.55x the mocap's jitter
    /// with these values (lag_compensation 0: 1.2x), paper.emw (network alone 7.5x) 1-2 Hz.
    OneEuroOptions rotations{10.0f, 0.3f, 5.0f, 0.5f, true};
    /// The network's root-height channel, metres: 3 Hz at rest, beta 2, speed estimate at 1 Hz,
    /// full lag compensation, two-tap. Standing up from a crouch (0.3 m in 0.33-1 s) passes its
    /// midpoint 0.4-0.9 frames late (1.0-1.6 frames at the earlier 1 Hz, which delayed the
    /// crouch exit at a ceiling's end; docs/runtime.md).
    OneEuroOptions root_height{3.0f, 2.0f, 1.0f, 1.0f};
    /// Where the model declares the filter it was tuned with (metadata `extra.smoothing`,
    /// DriverModel::smoothing), a driver runs that filter in place of `rotations` / `root_height`
    /// above (AvatarDriver::options() then shows it). Off: the two filters above as given.
    bool use_model_filter = true;
};

/// Smooths a pose's local rotations (one OneEuroRotation per joint) and the root height. Built
/// for a joint count (allocates once); filter() is noexcept and allocation-free.
class PoseSmoother {
public:
    PoseSmoother() = default;
    explicit PoseSmoother(std::size_t joints) : rot_(joints) {}

    /// Filters `rotations` in place (unit quaternions, local; the caller passes the root's in a
    /// frame that does not turn with the path, e.g. the heading frame) and returns the filtered
    /// root height (metres). 0 frames of latency (see OneEuroOptions).
    float filter(std::span<math::Quat<float>> rotations, float root_height, float fps, const SmoothingOptions& o) noexcept {
        const std::size_t n = rotations.size() < rot_.size() ? rotations.size() : rot_.size();
        for (std::size_t j = 0; j < n; ++j) rotations[j] = rot_[j].filter(rotations[j], fps, o.rotations);
        return height_.filter(root_height, fps, o.root_height);
    }
    void reset() noexcept {
        for (auto& r : rot_) r.reset();
        height_.reset();
    }
    std::size_t joints() const noexcept { return rot_.size(); }

private:
    std::vector<OneEuroRotation> rot_;
    OneEuroScalar height_;
};

}  // namespace envmotion::runtime

#endif
