// Delay between an imitating operator and the target motion: estimate by cross-correlation, correct by shift + trim.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_DATASET_DELAY_HPP
#define ENVMOTION_DATASET_DELAY_HPP

#include <envmotion/error.hpp>
#include <envmotion/math/vec3.hpp>
#include <envmotion/skeleton/joint_map.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

namespace envmotion::dataset {

/// Options of bone_angular_speed.
template <class T>
struct SpeedOptions {
    /// Bones shorter than this (metres) are skipped (hand tips and thumbs jitter most).
    T min_bone_m = T(0.08);
    /// Bone directions are averaged over 2 * radius + 1 frames before differencing: position
    /// jitter then adds far less spurious speed, while 1 Hz motion (walking arm swing) survives.
    std::size_t direction_radius = 2;
};

/// Upper-body angular speed per frame: the sum over bones of the angle (radians) the (smoothed)
/// bone direction turns between frame f-1 and f, each weighted by the bone's length in metres
/// (roughly the tangential speed of the bone ends). `positions` holds frames x joints world
/// positions (frame-major, any consistent frame: avatar or camera space), `parents` the bone
/// structure (-1 = root, no bone). `states` (optional, frames x joints, Kinect numbering
/// 0 = not tracked, 1 = inferred, 2 = tracked): a bone counts in a frame only when both ends are
/// tracked. Frame 0 gets the value of frame 1. The same physical motion gives the same signal
/// whatever the skeleton's rest convention, so operator input and target can be compared.
template <class T>
std::vector<T> bone_angular_speed(std::span<const math::Vec3<T>> positions, std::size_t joints,
                                  std::span<const int> parents, std::span<const std::uint8_t> states = {},
                                  const SpeedOptions<T>& options = {}) {
    if (joints == 0 || positions.size() % joints != 0 || parents.size() != joints ||
        (!states.empty() && states.size() != positions.size()))
        ENVMOTION_THROW(dimension_error, "bone_angular_speed: " + std::to_string(positions.size()) + " positions, " +
                                             std::to_string(states.size()) + " states, " + std::to_string(joints) +
                                             " joints per frame, " + std::to_string(parents.size()) +
                                             " parents: expected positions (and states, if given) = frames x joints and one parent per joint");
    const std::size_t frames = positions.size() / joints;
    auto tracked = [&](std::size_t f, std::size_t j) { return states.empty() || states[f * joints + j] >= 2; };
    // Smoothed unit direction and mean length of every bone in every frame (zero = unusable).
    std::vector<math::Vec3<T>> dir(frames * joints, math::Vec3<T>::Zero());
    std::vector<T> len(frames * joints, T(0));
    const std::size_t r = options.direction_radius;
    for (std::size_t j = 0; j < joints; ++j) {
        if (parents[j] < 0) continue;
        const auto p = static_cast<std::size_t>(parents[j]);
        for (std::size_t f = 0; f < frames; ++f) {
            if (!tracked(f, j) || !tracked(f, p)) continue;
            math::Vec3<T> sum = math::Vec3<T>::Zero();
            T lsum = T(0);
            std::size_t n = 0;
            for (std::size_t g = f >= r ? f - r : 0; g <= std::min(frames - 1, f + r); ++g) {
                if (!tracked(g, j) || !tracked(g, p)) continue;
                const math::Vec3<T> b = positions[g * joints + j] - positions[g * joints + p];
                const T nb = b.norm();
                if (nb < options.min_bone_m) continue;
                sum += b / nb;
                lsum += nb;
                ++n;
            }
            if (n == 0 || sum.norm() < T(1e-9)) continue;
            dir[f * joints + j] = sum.normalized();
            len[f * joints + j] = lsum / static_cast<T>(n);
        }
    }
    std::vector<T> speed(frames, T(0));
    for (std::size_t f = 1; f < frames; ++f) {
        T s = T(0);
        for (std::size_t j = 0; j < joints; ++j) {
            const T la = len[(f - 1) * joints + j], lb = len[f * joints + j];
            if (la == T(0) || lb == T(0)) continue;
            const math::Vec3<T>& a = dir[(f - 1) * joints + j];
            const math::Vec3<T>& b = dir[f * joints + j];
            s += std::atan2(a.cross(b).norm(), a.dot(b)) * T(0.5) * (la + lb);
        }
        speed[f] = s;
    }
    if (frames > 1) speed[0] = speed[1];
    return speed;
}

/// bone_angular_speed over the 17 Kinect v2 upper-body joints of frames x 25 Kinect joint
/// positions (JointType order) and, optionally, their tracking states.
template <class T>
std::vector<T> kinect_upper_body_speed(std::span<const math::Vec3<T>> kinect25, std::span<const std::uint8_t> states25 = {},
                                       const SpeedOptions<T>& options = {}) {
    if (kinect25.size() % 25 != 0 || (!states25.empty() && states25.size() != kinect25.size()))
        ENVMOTION_THROW(dimension_error, "kinect_upper_body_speed: expected frames x 25 positions (and states), found " +
                                             std::to_string(kinect25.size()) + " positions and " + std::to_string(states25.size()) + " states");
    const std::size_t frames = kinect25.size() / 25;
    std::vector<math::Vec3<T>> up(frames * 17);
    std::vector<std::uint8_t> st(states25.empty() ? 0 : frames * 17);
    for (std::size_t f = 0; f < frames; ++f)
        for (std::size_t u = 0; u < 17; ++u) {
            const std::size_t k = skeleton::joint_sets::kinect_v2_upper_indices[u];
            up[f * 17 + u] = kinect25[f * 25 + k];
            if (!st.empty()) st[f * 17 + u] = states25[f * 25 + k];
        }
    return bone_angular_speed<T>(up, 17, skeleton::joint_sets::kinect_v2_upper.parents, st, options);
}

/// Centred moving average over 2 * radius + 1 frames (shorter at the ends).
template <class T>
std::vector<T> smooth(std::span<const T> x, std::size_t radius) {
    std::vector<T> out(x.size(), T(0));
    for (std::size_t i = 0; i < x.size(); ++i) {
        const std::size_t a = i >= radius ? i - radius : 0, b = std::min(x.size() - 1, i + radius);
        T s = T(0);
        for (std::size_t k = a; k <= b; ++k) s += x[k];
        out[i] = s / static_cast<T>(b - a + 1);
    }
    return out;
}

struct DelayOptions {
    /// Lags searched: [-max_lag_seconds, +max_lag_seconds].
    double max_lag_seconds = 1.5;
    /// Smoothing radius (frames) applied to both signals before correlating.
    std::size_t smooth_radius = 1;
    /// A lag is only scored when the two signals overlap by at least this share of the shorter one.
    double min_overlap = 0.5;
};

template <class T>
struct DelayEstimate {
    /// Operator lag in frames (sub-frame by parabolic peak interpolation): operator[f + lag] ~ target[f].
    /// Positive = the operator reacts late.
    T lag_frames = T(0);
    T lag_seconds = T(0);
    /// Score at the best integer lag: the normalised cross-correlation over the overlap times the
    /// overlap's share of the shorter signal, in [-1, 1].
    T correlation = T(0);
    /// Best integer lag.
    long lag = 0;
};

/// Normalised cross-correlation of two signals at integer lag k: the overlap pairs target[f] with
/// operator[f + k]; means and norms are taken over the overlap. Returns NaN when the overlap is
/// shorter than 3 samples or a side is constant.
template <class T>
T normalised_cross_correlation(std::span<const T> target, std::span<const T> op, long k) noexcept {
    const long n_t = static_cast<long>(target.size()), n_o = static_cast<long>(op.size());
    const long f0 = std::max(0L, -k), f1 = std::min(n_t, n_o - k);
    if (f1 - f0 < 3) return std::numeric_limits<T>::quiet_NaN();
    T ma = T(0), mb = T(0);
    for (long f = f0; f < f1; ++f) {
        ma += target[static_cast<std::size_t>(f)];
        mb += op[static_cast<std::size_t>(f + k)];
    }
    ma /= static_cast<T>(f1 - f0);
    mb /= static_cast<T>(f1 - f0);
    T sab = T(0), saa = T(0), sbb = T(0);
    for (long f = f0; f < f1; ++f) {
        const T a = target[static_cast<std::size_t>(f)] - ma, b = op[static_cast<std::size_t>(f + k)] - mb;
        sab += a * b;
        saa += a * a;
        sbb += b * b;
    }
    if (saa <= T(0) || sbb <= T(0)) return std::numeric_limits<T>::quiet_NaN();
    return sab / std::sqrt(saa * sbb);
}

namespace detail {
/// The lag in [-max_lag, max_lag] frames maximising score(k) x the overlap's share of the shorter
/// signal, with the parabolic sub-frame refinement; shared by the one- and multi-channel forms.
template <class T, class Score>
DelayEstimate<T> best_lag(std::size_t n_a, std::size_t n_b, T fps, const DelayOptions& options, Score&& score_at) {
    const long max_lag = static_cast<long>(std::lround(options.max_lag_seconds * static_cast<double>(fps)));
    const auto min_len = static_cast<double>(std::min(n_a, n_b));
    std::vector<T> score(static_cast<std::size_t>(2 * max_lag + 1), std::numeric_limits<T>::quiet_NaN());
    long best = 0;
    T best_v = -std::numeric_limits<T>::infinity();
    for (long k = -max_lag; k <= max_lag; ++k) {
        const long overlap = std::min(static_cast<long>(n_a), static_cast<long>(n_b) - k) - std::max(0L, -k);
        if (static_cast<double>(overlap) < options.min_overlap * min_len) continue;
        // Weighted by the overlap's share: a periodic motion (walking) correlates again one cycle
        // away, and a short overlap there must not beat the true lag's long one.
        const T v = score_at(k) * static_cast<T>(static_cast<double>(overlap) / min_len);
        score[static_cast<std::size_t>(k + max_lag)] = v;
        if (std::isfinite(v) && v > best_v) {
            best_v = v;
            best = k;
        }
    }
    if (!std::isfinite(best_v))
        ENVMOTION_THROW(invalid_argument, "estimate_delay: no lag in +-" + std::to_string(options.max_lag_seconds) +
                                              " s had a defined correlation (constant or too short signals)");
    DelayEstimate<T> e;
    e.lag = best;
    e.correlation = best_v;
    T refine = T(0);
    const auto i = static_cast<std::size_t>(best + max_lag);
    if (i > 0 && i + 1 < score.size() && std::isfinite(score[i - 1]) && std::isfinite(score[i + 1])) {
        const T l = score[i - 1], c = score[i], r = score[i + 1];
        const T den = l - T(2) * c + r;
        if (den < T(0)) refine = std::clamp(T(0.5) * (l - r) / den, T(-0.5), T(0.5));
    }
    e.lag_frames = static_cast<T>(best) + refine;
    e.lag_seconds = e.lag_frames / fps;
    return e;
}
}  // namespace detail

/// Estimates how many frames the operator lags the target, from their angular-speed signals
/// (bone_angular_speed) sampled at `fps`: the lag maximising the normalised cross-correlation
/// within +-max_lag_seconds (weighted by the overlap's share of the shorter signal, so one gait
/// cycle away cannot win on a short overlap), refined to sub-frame precision by a parabola
/// through the peak. A speed is the same for a left and a right arm swing, so on walking it also
/// peaks half a gait cycle from the true lag; the multi-channel form below does not.
template <class T>
DelayEstimate<T> estimate_delay(std::span<const T> target_speed, std::span<const T> operator_speed, T fps,
                                const DelayOptions& options = {}) {
    if (!(fps > T(0))) ENVMOTION_THROW(invalid_argument, "estimate_delay: fps must be > 0");
    if (target_speed.size() < 8 || operator_speed.size() < 8)
        ENVMOTION_THROW(invalid_argument, "estimate_delay: expected signals of at least 8 frames, found " +
                                              std::to_string(target_speed.size()) + " and " +
                                              std::to_string(operator_speed.size()));
    const auto a = smooth(target_speed, options.smooth_radius);
    const auto b = smooth(operator_speed, options.smooth_radius);
    return detail::best_lag<T>(a.size(), b.size(), fps, options,
                               [&](long k) { return normalised_cross_correlation<T>(std::span<const T>(a), std::span<const T>(b), k); });
}

/// A multi-channel signal: `frames` x `channels` values, frame-major (values[f * channels + c]).
template <class T>
struct Channels {
    std::size_t frames = 0;
    std::size_t channels = 0;
    std::vector<T> values;
    T at(std::size_t f, std::size_t c) const noexcept { return values[f * channels + c]; }
};

/// Pose channels of frames x 25 Kinect joint positions (JointType order, metres, avatar or camera
/// space): the 16 upper-body joints other than SpineBase (joint_sets::kinect_v2_upper) relative to
/// SpineBase, x y z each = 48 channels. Unlike a speed, these are signed and per side: the left and
/// right arms swing in opposite phase, so a pose half a gait cycle away correlates negatively
/// instead of as well as the true lag (the aliasing a speed signal has: 500 ms came back as 41 ms).
/// `states25` (optional): a joint not tracked (state < 2) keeps its last tracked value (its first
/// tracked one before that), so dropouts add no steps.
template <class T>
Channels<T> kinect_upper_body_channels(std::span<const math::Vec3<T>> kinect25, std::span<const std::uint8_t> states25 = {}) {
    if (kinect25.size() % 25 != 0 || (!states25.empty() && states25.size() != kinect25.size()))
        ENVMOTION_THROW(dimension_error, "kinect_upper_body_channels: expected frames x 25 positions (and states), found " +
                                             std::to_string(kinect25.size()) + " positions and " + std::to_string(states25.size()) + " states");
    Channels<T> out;
    out.frames = kinect25.size() / 25;
    out.channels = 16 * 3;
    out.values.assign(out.frames * out.channels, T(0));
    const std::size_t base = skeleton::joint_sets::kinect_v2_upper_indices[0];  // SpineBase
    auto tracked = [&](std::size_t f, std::size_t k) { return states25.empty() || states25[f * 25 + k] >= 2; };
    for (std::size_t u = 1; u < 17; ++u) {
        const std::size_t k = skeleton::joint_sets::kinect_v2_upper_indices[u];
        std::size_t first = 0;  // first frame with both ends tracked
        while (first < out.frames && !(tracked(first, k) && tracked(first, base))) ++first;
        math::Vec3<T> held = first < out.frames ? math::Vec3<T>(kinect25[first * 25 + k] - kinect25[first * 25 + base])
                                                : math::Vec3<T>::Zero();
        for (std::size_t f = 0; f < out.frames; ++f) {
            if (tracked(f, k) && tracked(f, base)) held = kinect25[f * 25 + k] - kinect25[f * 25 + base];
            for (std::size_t c = 0; c < 3; ++c) out.values[f * out.channels + (u - 1) * 3 + c] = held[static_cast<int>(c)];
        }
    }
    return out;
}

/// Pooled normalised cross-correlation of two multi-channel signals (same channel count) at
/// integer lag k (target[f] with operator[f + k]): every channel's mean is removed over the
/// overlap, then sum_c sum_f a b / sqrt(sum_c sum_f a^2 * sum_c sum_f b^2), so channels weigh by
/// their variance (the swinging arms most, jitter-only channels little). NaN when the overlap is
/// shorter than 3 frames or a side is constant.
template <class T>
T normalised_cross_correlation(const Channels<T>& target, const Channels<T>& op, long k) noexcept {
    const long n_t = static_cast<long>(target.frames), n_o = static_cast<long>(op.frames);
    const long f0 = std::max(0L, -k), f1 = std::min(n_t, n_o - k);
    if (f1 - f0 < 3 || target.channels != op.channels) return std::numeric_limits<T>::quiet_NaN();
    const std::size_t C = target.channels;
    T sab = T(0), saa = T(0), sbb = T(0);
    for (std::size_t c = 0; c < C; ++c) {
        T ma = T(0), mb = T(0);
        for (long f = f0; f < f1; ++f) {
            ma += target.at(static_cast<std::size_t>(f), c);
            mb += op.at(static_cast<std::size_t>(f + k), c);
        }
        ma /= static_cast<T>(f1 - f0);
        mb /= static_cast<T>(f1 - f0);
        for (long f = f0; f < f1; ++f) {
            const T a = target.at(static_cast<std::size_t>(f), c) - ma, b = op.at(static_cast<std::size_t>(f + k), c) - mb;
            sab += a * b;
            saa += a * a;
            sbb += b * b;
        }
    }
    if (saa <= T(0) || sbb <= T(0)) return std::numeric_limits<T>::quiet_NaN();
    return sab / std::sqrt(saa * sbb);
}

namespace detail {
template <class T>
Channels<T> smooth_channels(const Channels<T>& x, std::size_t radius) {
    Channels<T> out = x;
    std::vector<T> col(x.frames);
    for (std::size_t c = 0; c < x.channels; ++c) {
        for (std::size_t f = 0; f < x.frames; ++f) col[f] = x.at(f, c);
        const auto sm = smooth<T>(col, radius);
        for (std::size_t f = 0; f < x.frames; ++f) out.values[f * x.channels + c] = sm[f];
    }
    return out;
}
}  // namespace detail

/// estimate_delay on multi-channel signals (e.g. kinect_upper_body_channels of the undelayed,
/// noise-free operator and of the recorded one): the lag maximising the pooled normalised
/// cross-correlation within +-max_lag_seconds, weighted by the overlap's share of the shorter
/// signal (a full gait cycle away cannot win on a shorter overlap; half a cycle away the per-side
/// channels anti-correlate), refined by a parabola through the peak. Throws invalid_argument /
/// dimension_error for short signals or different channel counts.
template <class T>
DelayEstimate<T> estimate_delay(const Channels<T>& target, const Channels<T>& op, T fps, const DelayOptions& options = {}) {
    if (!(fps > T(0))) ENVMOTION_THROW(invalid_argument, "estimate_delay: fps must be > 0");
    if (target.channels == 0 || target.channels != op.channels || target.values.size() != target.frames * target.channels ||
        op.values.size() != op.frames * op.channels)
        ENVMOTION_THROW(dimension_error, "estimate_delay: expected two signals of the same channel count (frames x channels values), found " +
                                             std::to_string(target.channels) + " and " + std::to_string(op.channels) + " channels");
    if (target.frames < 8 || op.frames < 8)
        ENVMOTION_THROW(invalid_argument, "estimate_delay: expected signals of at least 8 frames, found " + std::to_string(target.frames) +
                                              " and " + std::to_string(op.frames));
    const auto a = detail::smooth_channels(target, options.smooth_radius);
    const auto b = detail::smooth_channels(op, options.smooth_radius);
    return detail::best_lag<T>(a.frames, b.frames, fps, options, [&](long k) { return normalised_cross_correlation<T>(a, b, k); });
}

/// Frame ranges that pair target[target_begin + i] with operator[operator_begin + i] for
/// i < count once the operator's lag (integer frames, positive = late) is removed.
struct AlignedRange {
    std::size_t target_begin = 0;
    std::size_t operator_begin = 0;
    std::size_t count = 0;
};

inline AlignedRange align_by_lag(std::size_t target_frames, std::size_t operator_frames, long lag) noexcept {
    const long t0 = std::max(0L, -lag);
    const long t1 = std::min(static_cast<long>(target_frames), static_cast<long>(operator_frames) - lag);
    AlignedRange r;
    if (t1 <= t0) return r;
    r.target_begin = static_cast<std::size_t>(t0);
    r.operator_begin = static_cast<std::size_t>(t0 + lag);
    r.count = static_cast<std::size_t>(t1 - t0);
    return r;
}

}  // namespace envmotion::dataset

#endif
