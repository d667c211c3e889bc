// Evaluation metrics of a predicted full-body motion against ground truth (MPJRE, MPJPE, jitter, foot skating, posture, head penetration).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_METRICS_HPP
#define ENVMOTION_RUNTIME_METRICS_HPP

#include <envmotion/error.hpp>
#include <envmotion/math/quat.hpp>
#include <envmotion/math/vec3.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>
#include <envmotion/skeleton/pose.hpp>
#include <envmotion/skeleton/skeleton.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <initializer_list>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace envmotion::runtime {

// ---------------------------------------------------------------------------------------------
// Joint groups

/// Joint indices of a skeleton split into the groups the metrics report. `all` is every joint;
/// `root`, `lower` and `upper` partition it (each joint is in exactly one of them).
struct JointGroups {
    std::vector<std::size_t> all;
    std::vector<std::size_t> upper;
    std::vector<std::size_t> lower;
    std::vector<std::size_t> root;
};

/// CMU-31 lower body: the hips-down leg chains (hip link, thigh, shank, foot, toe), left then right.
inline constexpr std::array<std::string_view, 10> cmu31_lower_body_names{
    "LHipJoint", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase",
    "RHipJoint", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"};
/// CMU-31 root group: the pelvis joint only.
inline constexpr std::array<std::string_view, 1> cmu31_root_names{"Hips"};
/// CMU-31 joints whose height and sliding define foot contact and skating (ankles and toes).
inline constexpr std::array<std::string_view, 4> cmu31_foot_names{"LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"};

namespace detail {
template <class T>
std::size_t metrics_joint(const skeleton::Skeleton<T>& s, std::string_view name, const char* what) {
    if (auto j = s.find(name)) return *j;
    ENVMOTION_THROW(invalid_argument, std::string(what) + ": the skeleton has no joint '" + std::string(name) + "' (it has " +
                                          std::to_string(s.size()) + " joints, first '" + (s.size() ? s.name(0) : std::string()) +
                                          "')");
}
}  // namespace detail

/// Groups by name: `lower` and `root` list joint names (each must exist, invalid_argument
/// otherwise; a name in both is an error), `upper` is every other joint. Indices are ascending.
template <class T>
JointGroups joint_groups(const skeleton::Skeleton<T>& s, std::span<const std::string_view> lower_names,
                         std::span<const std::string_view> root_names) {
    std::vector<char> kind(s.size(), 'u');
    for (auto n : root_names) kind[detail::metrics_joint(s, n, "joint_groups: root")] = 'r';
    for (auto n : lower_names) {
        const std::size_t j = detail::metrics_joint(s, n, "joint_groups: lower body");
        if (kind[j] == 'r')
            ENVMOTION_THROW(invalid_argument, "joint_groups: joint '" + std::string(n) + "' is listed as both root and lower body");
        kind[j] = 'l';
    }
    JointGroups g;
    for (std::size_t j = 0; j < s.size(); ++j) {
        g.all.push_back(j);
        (kind[j] == 'r' ? g.root : kind[j] == 'l' ? g.lower : g.upper).push_back(j);
    }
    return g;
}

/// The CMU-31 grouping (skeleton/joint_map.hpp joint_sets::cmu31, shared/data/mocap/SKELETON.md):
/// root = Hips; lower body = cmu31_lower_body_names (LHipJoint, LeftUpLeg, LeftLeg, LeftFoot,
/// LeftToeBase and the right equivalents); upper body = the other 20 joints (LowerBack up the
/// spine, neck, head, shoulders, arms, hands). Throws invalid_argument when a name is missing.
template <class T>
JointGroups cmu31_joint_groups(const skeleton::Skeleton<T>& s) {
    return joint_groups(s, cmu31_lower_body_names, cmu31_root_names);
}

/// Indices of the named foot joints present in the skeleton (missing names are skipped);
/// invalid_argument when none is present.
template <class T>
std::vector<std::size_t> foot_joints(const skeleton::Skeleton<T>& s,
                                     std::span<const std::string_view> names = cmu31_foot_names) {
    std::vector<std::size_t> out;
    for (auto n : names)
        if (auto j = s.find(n)) out.push_back(*j);
    if (out.empty()) ENVMOTION_THROW(invalid_argument, "foot_joints: the skeleton has none of the foot joints (e.g. 'LeftFoot')");
    return out;
}

// ---------------------------------------------------------------------------------------------
// Motions

/// A motion to evaluate, borrowed: `frames` x `joints` local rotations (unit quaternions, active,
/// each joint's frame relative to its parent's; the root's is its world rotation) and world joint
/// positions (metres, +Y up, right-handed, floor at y = 0 unless an option says otherwise), both
/// frame-major (frame f, joint j at f * joints + j).
template <class T>
struct MotionView {
    std::span<const math::Quat<T>> rotations;
    std::span<const math::Vec3<T>> positions;
    std::size_t frames = 0;
    std::size_t joints = 0;

    const math::Quat<T>& rotation(std::size_t f, std::size_t j) const noexcept { return rotations[f * joints + j]; }
    const math::Vec3<T>& position(std::size_t f, std::size_t j) const noexcept { return positions[f * joints + j]; }
};

/// An owned motion (same layout as MotionView).
template <class T>
struct Motion {
    std::vector<math::Quat<T>> rotations;
    std::vector<math::Vec3<T>> positions;
    std::size_t frames = 0;
    std::size_t joints = 0;

    MotionView<T> view() const noexcept { return {rotations, positions, frames, joints}; }
};

/// Local rotations and FK world positions of every frame of `clip`. The clip must already be in
/// metres (skeleton::scaled; CMU: 0.056444), positions come out in the clip's units.
template <class T>
Motion<T> motion_from_clip(const skeleton::Clip<T>& clip) {
    Motion<T> m;
    m.frames = clip.frames();
    m.joints = clip.joints();
    m.rotations.assign(clip.all_rotations().begin(), clip.all_rotations().end());
    m.positions.resize(m.frames * m.joints);
    std::vector<math::Quat<T>> scratch(m.joints);
    for (std::size_t f = 0; f < m.frames; ++f)
        skeleton::world_positions(clip.skeleton(), clip.rotations(f), clip.translations(f),
                                  std::span<math::Vec3<T>>(m.positions.data() + f * m.joints, m.joints),
                                  std::span<math::Quat<T>>(scratch));
    return m;
}

namespace detail {
template <class T>
void check_motion(const skeleton::Skeleton<T>& s, const MotionView<T>& m, const char* what) {
    if (m.joints != s.size())
        ENVMOTION_THROW(dimension_error, std::string(what) + ": expected " + std::to_string(s.size()) +
                                             " joints (the skeleton's), found " + std::to_string(m.joints));
    if (m.rotations.size() != m.frames * m.joints || m.positions.size() != m.frames * m.joints)
        ENVMOTION_THROW(dimension_error, std::string(what) + ": expected " + std::to_string(m.frames * m.joints) +
                                             " rotations and positions (frames x joints), found " +
                                             std::to_string(m.rotations.size()) + " rotations and " +
                                             std::to_string(m.positions.size()) + " positions");
}

template <class T>
void check_pair(const skeleton::Skeleton<T>& s, const MotionView<T>& pred, const MotionView<T>& gt, const char* what) {
    check_motion(s, pred, (std::string(what) + " (prediction)").c_str());
    check_motion(s, gt, (std::string(what) + " (ground truth)").c_str());
    if (pred.frames != gt.frames)
        ENVMOTION_THROW(dimension_error, std::string(what) + ": prediction has " + std::to_string(pred.frames) +
                                             " frames, ground truth " + std::to_string(gt.frames) + " (expected equal)");
}

inline double ratio(double num, double den) noexcept {
    return den > 0 ? num / den : std::numeric_limits<double>::quiet_NaN();
}
}  // namespace detail

// ---------------------------------------------------------------------------------------------
// Per-joint errors

/// A mean error over all joints and per group (the unit is the metric's).
struct GroupErrors {
    double all = 0, upper = 0, lower = 0, root = 0;
};

/// MPJRE, degrees: for a group G, (1 / (F |G|)) sum_f sum_{j in G} angle(q_pred[f][j], q_gt[f][j]),
/// with angle the geodesic angle in [0, 180] degrees between the two local rotations (q and -q
/// equal). A group without joints reports NaN. Throws dimension_error on mismatched sizes.
template <class T>
GroupErrors mpjre_deg(const skeleton::Skeleton<T>& s, const JointGroups& g, const MotionView<T>& pred, const MotionView<T>& gt) {
    detail::check_pair(s, pred, gt, "mpjre_deg");
    const auto mean = [&](const std::vector<std::size_t>& joints) {
        double sum = 0;
        for (std::size_t f = 0; f < pred.frames; ++f)
            for (std::size_t j : joints)
                sum += double(math::rad_to_deg(math::geodesic_angle(pred.rotation(f, j), gt.rotation(f, j))));
        return detail::ratio(sum, double(pred.frames) * double(joints.size()));
    };
    return {mean(g.all), mean(g.upper), mean(g.lower), mean(g.root)};
}

/// MPJPE, centimetres: for a group G, (100 / (F |G|)) sum_f sum_{j in G} |p_pred[f][j] - p_gt[f][j]|
/// over world positions in metres (no root alignment: root drift counts). NaN for an empty group.
template <class T>
GroupErrors mpjpe_cm(const skeleton::Skeleton<T>& s, const JointGroups& g, const MotionView<T>& pred, const MotionView<T>& gt) {
    detail::check_pair(s, pred, gt, "mpjpe_cm");
    const auto mean = [&](const std::vector<std::size_t>& joints) {
        double sum = 0;
        for (std::size_t f = 0; f < pred.frames; ++f)
            for (std::size_t j : joints) sum += double((pred.position(f, j) - gt.position(f, j)).norm());
        return 100.0 * detail::ratio(sum, double(pred.frames) * double(joints.size()));
    };
    return {mean(g.all), mean(g.upper), mean(g.lower), mean(g.root)};
}

// ---------------------------------------------------------------------------------------------
// Jitter

/// Mean jerk magnitude and how many (frame) samples it averages.
struct JitterResult {
    double mean = std::numeric_limits<double>::quiet_NaN();  ///< m/s^3
    std::size_t samples = 0;                                 ///< frames - 3 (0 below 4 frames)
};

/// Jitter, m/s^3: the mean over frames f = 3..F-1 and all joints of
/// |p[f] - 3 p[f-1] + 3 p[f-2] - p[f-3]| * fps^3 (third backward difference of world positions in
/// metres: the jerk; exact for a cubic trajectory, 0 for constant velocity or acceleration).
/// NaN with 0 samples for fewer than 4 frames; invalid_argument for fps <= 0.
template <class T>
JitterResult jitter(const MotionView<T>& m, double fps) {
    if (!(fps > 0) || !std::isfinite(fps))
        ENVMOTION_THROW(invalid_argument, "jitter: expected fps > 0, found " + std::to_string(fps));
    JitterResult r;
    if (m.frames < 4 || m.joints == 0) return r;
    double sum = 0;
    for (std::size_t f = 3; f < m.frames; ++f)
        for (std::size_t j = 0; j < m.joints; ++j) {
            const math::Vec3<T> d3 = m.position(f, j) - T(3) * m.position(f - 1, j) + T(3) * m.position(f - 2, j) - m.position(f - 3, j);
            sum += double(d3.norm());
        }
    r.samples = m.frames - 3;
    r.mean = sum / (double(r.samples) * double(m.joints)) * fps * fps * fps;
    return r;
}

// ---------------------------------------------------------------------------------------------
// Foot skating

/// Thresholds of foot_skating (metres; per frame, so they assume the evaluation frame rate).
struct SkatingOptions {
    double height_threshold = 0.05;    ///< a foot joint is in contact range below this height above the floor
    double distance_threshold = 0.025; ///< horizontal (x, z) motion per frame that counts as sliding
    double floor_height = 0.0;         ///< world y of the floor
};

struct SkatingResult {
    std::size_t skating_frames = 0;
    std::size_t frames = 0;  ///< frame pairs examined: F - 1 (0 for F < 2)
    double share() const noexcept { return detail::ratio(double(skating_frames), double(frames)); }
};

/// Foot skating: frame f (1..F-1) skates when some foot joint (`feet`, e.g. foot_joints(s)) is
/// below `height_threshold` above the floor in both frames f-1 and f and moves more than
/// `distance_threshold` horizontally (sqrt(dx^2 + dz^2)) between them. Share = skating frames /
/// (F - 1). Requiring both frames keeps a foot that lands or lifts off from counting.
template <class T>
SkatingResult foot_skating(const MotionView<T>& m, std::span<const std::size_t> feet, const SkatingOptions& o = {}) {
    for (std::size_t j : feet)
        if (j >= m.joints)
            ENVMOTION_THROW(invalid_argument, "foot_skating: foot joint index " + std::to_string(j) + " out of range (" +
                                                  std::to_string(m.joints) + " joints)");
    SkatingResult r;
    if (m.frames < 2) return r;
    r.frames = m.frames - 1;
    for (std::size_t f = 1; f < m.frames; ++f) {
        for (std::size_t j : feet) {
            const auto& a = m.position(f - 1, j);
            const auto& b = m.position(f, j);
            const bool low = double(a.y()) - o.floor_height < o.height_threshold && double(b.y()) - o.floor_height < o.height_threshold;
            const double dx = double(b.x() - a.x()), dz = double(b.z() - a.z());
            if (low && std::sqrt(dx * dx + dz * dz) > o.distance_threshold) {
                ++r.skating_frames;
                break;
            }
        }
    }
    return r;
}

// ---------------------------------------------------------------------------------------------
// Head height, posture, penetration

/// Which point is the top of the head.
struct HeadOptions {
    std::string joint = "Head";
    /// Use the joint's End Site (CMU: the top of the skull) when it has one.
    bool use_end_site = true;
    /// Without an End Site (or use_end_site false): head top = joint height + radius (metres).
    double radius = 0.10;
};

/// World height (metres, +Y) of the head top in every frame: the head joint's End Site
/// p[head] + R_world[head] * end_site (R_world the product of the local rotations from the root),
/// or p[head].y + radius. invalid_argument when the joint is missing.
template <class T>
std::vector<double> head_top_heights(const skeleton::Skeleton<T>& s, const MotionView<T>& m, const HeadOptions& o = {}) {
    detail::check_motion(s, m, "head_top_heights");
    const std::size_t head = detail::metrics_joint(s, o.joint, "head_top_heights");
    const bool site = o.use_end_site && s.has_end_site(head);
    std::vector<std::size_t> chain;  // root .. head
    for (int j = static_cast<int>(head); j >= 0; j = s.parent(static_cast<std::size_t>(j))) chain.push_back(static_cast<std::size_t>(j));
    std::reverse(chain.begin(), chain.end());
    std::vector<double> out(m.frames);
    for (std::size_t f = 0; f < m.frames; ++f) {
        if (site) {
            math::Quat<T> r = math::Quat<T>::Identity();
            for (std::size_t j : chain) r = r * m.rotation(f, j);
            out[f] = double((m.position(f, head) + r * s.end_site(head)).y());
        } else {
            out[f] = double(m.position(f, head).y()) + o.radius;
        }
    }
    return out;
}

/// Median of the values (NaN for none); used for the standing head top.
inline double median(std::vector<double> v) {
    if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
    const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    if (v.size() % 2) return *mid;
    return (*mid + *std::max_element(v.begin(), mid)) / 2;
}

/// Confusion counts of the crouch/upright labelling: `X_as_Y` = frames expected X, labelled Y.
struct PostureResult {
    std::size_t crouch_as_crouch = 0, crouch_as_upright = 0, upright_as_crouch = 0, upright_as_upright = 0;
    std::size_t frames() const noexcept { return crouch_as_crouch + crouch_as_upright + upright_as_crouch + upright_as_upright; }
    /// (crouch_as_crouch + upright_as_upright) / frames; NaN without frames.
    double accuracy() const noexcept { return detail::ratio(double(crouch_as_crouch + upright_as_upright), double(frames())); }
    /// Share of expected-crouch frames labelled crouch; NaN without any.
    double crouch_recall() const noexcept { return detail::ratio(double(crouch_as_crouch), double(crouch_as_crouch + crouch_as_upright)); }
};

/// Posture accuracy: frame f is labelled crouch when head_top[f] < standing_head_top - threshold
/// (metres), else upright, and compared with expected_crouch[f] (non-zero = the sensor/ceiling
/// state says crouch). Empty `expected_crouch`: nothing to compare, all counts 0.
/// dimension_error when the spans' lengths differ (and expected is not empty).
inline PostureResult posture_accuracy(std::span<const double> head_top, std::span<const unsigned char> expected_crouch,
                                      double standing_head_top, double threshold) {
    PostureResult r;
    if (expected_crouch.empty()) return r;
    if (expected_crouch.size() != head_top.size())
        ENVMOTION_THROW(dimension_error, "posture_accuracy: expected " + std::to_string(head_top.size()) +
                                             " expected-posture labels (one per frame), found " + std::to_string(expected_crouch.size()));
    for (std::size_t f = 0; f < head_top.size(); ++f) {
        const bool crouch = head_top[f] < standing_head_top - threshold;
        if (expected_crouch[f]) {
            ++(crouch ? r.crouch_as_crouch : r.crouch_as_upright);
        } else {
            ++(crouch ? r.upright_as_crouch : r.upright_as_upright);
        }
    }
    return r;
}

struct PenetrationResult {
    std::size_t ceiling_frames = 0;      ///< frames with a ceiling over the avatar
    std::size_t penetrating_frames = 0;  ///< of those, frames with the head top above the underside
    double mean_depth = std::numeric_limits<double>::quiet_NaN();  ///< metres, over penetrating frames
    double max_depth = 0;                                          ///< metres (0 without penetration)
    double share() const noexcept { return detail::ratio(double(penetrating_frames), double(ceiling_frames)); }
};

/// Head penetration: over frames with a ceiling (ceiling[f] finite: the world height in metres of
/// the underside of the box above the avatar; NaN = no ceiling), the frames where
/// head_top[f] > ceiling[f] + tolerance; depth = head_top - ceiling. Empty `ceiling` = no ceilings.
inline PenetrationResult head_penetration(std::span<const double> head_top, std::span<const double> ceiling, double tolerance = 0) {
    PenetrationResult r;
    if (ceiling.empty()) return r;
    if (ceiling.size() != head_top.size())
        ENVMOTION_THROW(dimension_error, "head_penetration: expected " + std::to_string(head_top.size()) +
                                             " ceiling heights (one per frame, NaN = none), found " + std::to_string(ceiling.size()));
    double sum = 0;
    for (std::size_t f = 0; f < head_top.size(); ++f) {
        if (!std::isfinite(ceiling[f])) continue;
        ++r.ceiling_frames;
        const double d = head_top[f] - ceiling[f];
        if (d > tolerance) {
            ++r.penetrating_frames;
            sum += d;
            r.max_depth = std::max(r.max_depth, d);
        }
    }
    if (r.penetrating_frames) r.mean_depth = sum / double(r.penetrating_frames);
    return r;
}

// ---------------------------------------------------------------------------------------------
// Counterfactual: the same input with the sensor on vs forced off

struct CounterfactualResult {
    std::size_t frames = 0;
    std::size_t ceiling_frames = 0;
    /// Mean over all frames of head_top(on) - head_top(off), metres (negative: lower with the sensor).
    double head_change = std::numeric_limits<double>::quiet_NaN();
    /// The same over frames under a ceiling (NaN without any).
    double head_change_ceiling = std::numeric_limits<double>::quiet_NaN();
    /// Upper-body MPJPE (cm) against ground truth with the sensor on and off, and on - off.
    double upper_mpjpe_on = std::numeric_limits<double>::quiet_NaN();
    double upper_mpjpe_off = std::numeric_limits<double>::quiet_NaN();
    double upper_mpjpe_change() const noexcept { return upper_mpjpe_on - upper_mpjpe_off; }
};

/// Compares a run with the sensor on against the same input with the sensor forced off (all
/// cells empty): head-top height change (metres) overall and under ceilings (ceiling[f] finite,
/// as in head_penetration; empty = none), and the change of upper-body MPJPE against ground truth.
template <class T>
CounterfactualResult counterfactual(const skeleton::Skeleton<T>& s, const JointGroups& g, const MotionView<T>& on,
                                    const MotionView<T>& off, const MotionView<T>& gt, std::span<const double> ceiling,
                                    const HeadOptions& head = {}) {
    detail::check_pair(s, on, gt, "counterfactual (sensor on)");
    detail::check_pair(s, off, gt, "counterfactual (sensor off)");
    if (!ceiling.empty() && ceiling.size() != gt.frames)
        ENVMOTION_THROW(dimension_error, "counterfactual: expected " + std::to_string(gt.frames) +
                                             " ceiling heights (one per frame), found " + std::to_string(ceiling.size()));
    CounterfactualResult r;
    r.frames = gt.frames;
    const auto h_on = head_top_heights(s, on, head), h_off = head_top_heights(s, off, head);
    double all = 0, under = 0;
    for (std::size_t f = 0; f < gt.frames; ++f) {
        const double d = h_on[f] - h_off[f];
        all += d;
        if (!ceiling.empty() && std::isfinite(ceiling[f])) {
            under += d;
            ++r.ceiling_frames;
        }
    }
    r.head_change = detail::ratio(all, double(r.frames));
    r.head_change_ceiling = detail::ratio(under, double(r.ceiling_frames));
    r.upper_mpjpe_on = mpjpe_cm(s, g, on, gt).upper;
    r.upper_mpjpe_off = mpjpe_cm(s, g, off, gt).upper;
    return r;
}

// ---------------------------------------------------------------------------------------------
// Everything together

/// Per-frame context of one evaluated clip.
struct EvalContext {
    double fps = 30;
    /// One label per frame, non-zero = crouch expected (sensor sees a ceiling low enough); empty: no posture metric.
    std::span<const unsigned char> expected_crouch;
    /// One height per frame: world y (metres) of the ceiling underside over the avatar, NaN = none; empty: no ceilings.
    std::span<const double> ceiling;
};

struct EvalOptions {
    SkatingOptions skating;
    HeadOptions head;
    /// Foot joints by name (present ones are used).
    std::vector<std::string> feet{cmu31_foot_names.begin(), cmu31_foot_names.end()};
    /// Crouch label: head top below standing_head_top - posture_threshold (metres). The dataset's
    /// crouch copies lower the head at least 0.13 m (ceiling >= 0.08 m below the standing head top,
    /// 0.05 m clearance) while walking bobs it by a few centimetres.
    double posture_threshold = 0.10;
    /// Standing head top (metres). nullopt: the median ground-truth head top over the frames
    /// expected upright (all frames when there are no labels or no upright frame).
    std::optional<double> standing_head_top;
    /// Head above the ceiling underside by more than this (metres) counts as penetration.
    double penetration_tolerance = 0;
};

/// All metrics of one clip (or of several combined). `_gt` members are the same measure on the
/// ground truth, reported alongside. Units: degrees, centimetres, m/s^3, metres, shares in [0, 1].
struct EvalMetrics {
    std::size_t frames = 0;
    GroupErrors mpjre_deg;  ///< rotation error, degrees
    GroupErrors mpjpe_cm;   ///< position error, centimetres
    JitterResult jitter, jitter_gt;
    SkatingResult skating, skating_gt;
    double standing_head_top = std::numeric_limits<double>::quiet_NaN();  ///< metres, the posture reference
    PostureResult posture, posture_gt;
    PenetrationResult penetration, penetration_gt;
    std::optional<CounterfactualResult> counterfactual;
};

/// Evaluates `pred` against `gt` (same skeleton, same frame count). Throws dimension_error on
/// mismatched sizes, invalid_argument on missing joints or fps <= 0.
template <class T>
EvalMetrics evaluate(const skeleton::Skeleton<T>& s, const JointGroups& g, const MotionView<T>& pred, const MotionView<T>& gt,
                     const EvalContext& ctx, const EvalOptions& o = {}) {
    detail::check_pair(s, pred, gt, "evaluate");
    EvalMetrics m;
    m.frames = gt.frames;
    m.mpjre_deg = mpjre_deg(s, g, pred, gt);
    m.mpjpe_cm = mpjpe_cm(s, g, pred, gt);
    m.jitter = jitter(pred, ctx.fps);
    m.jitter_gt = jitter(gt, ctx.fps);
    const std::vector<std::string_view> foot_names(o.feet.begin(), o.feet.end());
    const auto feet = foot_joints(s, foot_names);
    m.skating = foot_skating(pred, std::span<const std::size_t>(feet), o.skating);
    m.skating_gt = foot_skating(gt, std::span<const std::size_t>(feet), o.skating);
    const auto h_pred = head_top_heights(s, pred, o.head), h_gt = head_top_heights(s, gt, o.head);
    if (o.standing_head_top) {
        m.standing_head_top = *o.standing_head_top;
    } else {
        std::vector<double> upright;
        for (std::size_t f = 0; f < gt.frames; ++f)
            if (ctx.expected_crouch.size() != gt.frames || !ctx.expected_crouch[f]) upright.push_back(h_gt[f]);
        m.standing_head_top = median(upright.empty() ? h_gt : upright);
    }
    m.posture = posture_accuracy(h_pred, ctx.expected_crouch, m.standing_head_top, o.posture_threshold);
    m.posture_gt = posture_accuracy(h_gt, ctx.expected_crouch, m.standing_head_top, o.posture_threshold);
    m.penetration = head_penetration(h_pred, ctx.ceiling, o.penetration_tolerance);
    m.penetration_gt = head_penetration(h_gt, ctx.ceiling, o.penetration_tolerance);
    return m;
}

namespace detail {
/// Weighted mean of finite values (NaN when no weight).
struct WeightedMean {
    double sum = 0, weight = 0;
    void add(double v, double w) {
        if (w > 0 && std::isfinite(v)) {
            sum += v * w;
            weight += w;
        }
    }
    double get() const noexcept { return ratio(sum, weight); }
};

inline PenetrationResult combine_penetration(std::span<const EvalMetrics> parts, bool gt) {
    PenetrationResult r;
    WeightedMean depth;
    for (const auto& p : parts) {
        const auto& x = gt ? p.penetration_gt : p.penetration;
        r.ceiling_frames += x.ceiling_frames;
        r.penetrating_frames += x.penetrating_frames;
        r.max_depth = std::max(r.max_depth, x.max_depth);
        depth.add(x.mean_depth, double(x.penetrating_frames));
    }
    if (r.penetrating_frames) r.mean_depth = depth.get();
    return r;
}
}  // namespace detail

/// Combines per-clip metrics into one, frame-weighted: each mean is weighted by the number of
/// samples behind it (frames for MPJRE/MPJPE and the standing head top, jitter samples, frame pairs
/// for skating, penetrating frames for the depth), counts are summed, shares and accuracies are
/// recomputed from the sums, the maximum depth is the maximum. Equal to evaluating all frames at
/// once, except that no difference spans a clip boundary. The counterfactual is combined over the
/// clips that have one (absent if none has).
inline EvalMetrics combine(std::span<const EvalMetrics> parts) {
    EvalMetrics out;
    std::array<detail::WeightedMean, 8> err;
    detail::WeightedMean jit, jit_gt, head_top;
    detail::WeightedMean cf_all, cf_ceil, cf_on, cf_off;
    CounterfactualResult cf;
    bool any_cf = false;
    for (const auto& p : parts) {
        out.frames += p.frames;
        const double w = double(p.frames);
        const std::array<double, 8> v{p.mpjre_deg.all, p.mpjre_deg.upper, p.mpjre_deg.lower, p.mpjre_deg.root,
                                      p.mpjpe_cm.all,  p.mpjpe_cm.upper,  p.mpjpe_cm.lower,  p.mpjpe_cm.root};
        for (std::size_t k = 0; k < 8; ++k) err[k].add(v[k], w);
        jit.add(p.jitter.mean, double(p.jitter.samples));
        jit_gt.add(p.jitter_gt.mean, double(p.jitter_gt.samples));
        out.jitter.samples += p.jitter.samples;
        out.jitter_gt.samples += p.jitter_gt.samples;
        out.skating.frames += p.skating.frames;
        out.skating.skating_frames += p.skating.skating_frames;
        out.skating_gt.frames += p.skating_gt.frames;
        out.skating_gt.skating_frames += p.skating_gt.skating_frames;
        head_top.add(p.standing_head_top, w);
        for (int gt = 0; gt < 2; ++gt) {
            const auto& x = gt ? p.posture_gt : p.posture;
            auto& y = gt ? out.posture_gt : out.posture;
            y.crouch_as_crouch += x.crouch_as_crouch;
            y.crouch_as_upright += x.crouch_as_upright;
            y.upright_as_crouch += x.upright_as_crouch;
            y.upright_as_upright += x.upright_as_upright;
        }
        if (p.counterfactual) {
            any_cf = true;
            const auto& c = *p.counterfactual;
            cf.frames += c.frames;
            cf.ceiling_frames += c.ceiling_frames;
            cf_all.add(c.head_change, double(c.frames));
            cf_ceil.add(c.head_change_ceiling, double(c.ceiling_frames));
            cf_on.add(c.upper_mpjpe_on, double(c.frames));
            cf_off.add(c.upper_mpjpe_off, double(c.frames));
        }
    }
    out.mpjre_deg = {err[0].get(), err[1].get(), err[2].get(), err[3].get()};
    out.mpjpe_cm = {err[4].get(), err[5].get(), err[6].get(), err[7].get()};
    out.jitter.mean = jit.get();
    out.jitter_gt.mean = jit_gt.get();
    out.standing_head_top = head_top.get();
    out.penetration = detail::combine_penetration(parts, false);
    out.penetration_gt = detail::combine_penetration(parts, true);
    if (any_cf) {
        cf.head_change = cf_all.get();
        cf.head_change_ceiling = cf_ceil.get();
        cf.upper_mpjpe_on = cf_on.get();
        cf.upper_mpjpe_off = cf_off.get();
        out.counterfactual = cf;
    }
    return out;
}

// ---------------------------------------------------------------------------------------------
// Reports

namespace detail {
inline nlohmann::ordered_json num_or_null(double v) {
    return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}
inline nlohmann::ordered_json groups_json(const GroupErrors& e) {
    nlohmann::ordered_json j;
    j["all"] = num_or_null(e.all);
    j["upper"] = num_or_null(e.upper);
    j["lower"] = num_or_null(e.lower);
    j["root"] = num_or_null(e.root);
    return j;
}
inline nlohmann::ordered_json skating_json(const SkatingResult& s) {
    nlohmann::ordered_json j;
    j["share"] = num_or_null(s.share());
    j["skating_frames"] = s.skating_frames;
    j["frames"] = s.frames;
    return j;
}
inline nlohmann::ordered_json posture_json(const PostureResult& p) {
    nlohmann::ordered_json j;
    j["accuracy"] = num_or_null(p.accuracy());
    j["crouch_recall"] = num_or_null(p.crouch_recall());
    j["frames"] = p.frames();
    j["crouch_as_crouch"] = p.crouch_as_crouch;
    j["crouch_as_upright"] = p.crouch_as_upright;
    j["upright_as_crouch"] = p.upright_as_crouch;
    j["upright_as_upright"] = p.upright_as_upright;
    return j;
}
inline nlohmann::ordered_json penetration_json(const PenetrationResult& p) {
    nlohmann::ordered_json j;
    j["share"] = num_or_null(p.share());
    j["penetrating_frames"] = p.penetrating_frames;
    j["ceiling_frames"] = p.ceiling_frames;
    j["mean_depth_m"] = num_or_null(p.mean_depth);
    j["max_depth_m"] = p.max_depth;
    return j;
}

inline double num_from(const nlohmann::ordered_json& j, const char* key, const std::string& where) {
    if (!j.contains(key))
        ENVMOTION_THROW(parse_error, "metrics JSON: " + where + ": expected field '" + key + "', found none");
    const auto& v = j.at(key);
    if (v.is_null()) return std::numeric_limits<double>::quiet_NaN();
    if (!v.is_number())
        ENVMOTION_THROW(parse_error, "metrics JSON: " + where + "." + key + ": expected a number or null, found " + v.dump());
    return v.get<double>();
}
inline std::size_t count_from(const nlohmann::ordered_json& j, const char* key, const std::string& where) {
    if (!j.contains(key) || !j.at(key).is_number_unsigned())
        ENVMOTION_THROW(parse_error, "metrics JSON: " + where + "." + key + ": expected a count (integer >= 0), found " +
                                         (j.contains(key) ? j.at(key).dump() : std::string("nothing")));
    return j.at(key).get<std::size_t>();
}
inline const nlohmann::ordered_json& obj_from(const nlohmann::ordered_json& j, const char* key, const std::string& where) {
    if (!j.is_object() || !j.contains(key) || !j.at(key).is_object())
        ENVMOTION_THROW(parse_error, "metrics JSON: " + where + ": expected an object '" + key + "', found " +
                                         (j.is_object() && j.contains(key) ? j.at(key).dump() : std::string("nothing")));
    return j.at(key);
}
inline GroupErrors groups_from(const nlohmann::ordered_json& j, const std::string& w) {
    return {num_from(j, "all", w), num_from(j, "upper", w), num_from(j, "lower", w), num_from(j, "root", w)};
}
inline SkatingResult skating_from(const nlohmann::ordered_json& j, const std::string& w) {
    return {count_from(j, "skating_frames", w), count_from(j, "frames", w)};
}
inline PostureResult posture_from(const nlohmann::ordered_json& j, const std::string& w) {
    return {count_from(j, "crouch_as_crouch", w), count_from(j, "crouch_as_upright", w), count_from(j, "upright_as_crouch", w),
            count_from(j, "upright_as_upright", w)};
}
inline PenetrationResult penetration_from(const nlohmann::ordered_json& j, const std::string& w) {
    PenetrationResult p;
    p.ceiling_frames = count_from(j, "ceiling_frames", w);
    p.penetrating_frames = count_from(j, "penetrating_frames", w);
    p.mean_depth = num_from(j, "mean_depth_m", w);
    p.max_depth = num_from(j, "max_depth_m", w);
    return p;
}
}  // namespace detail

/// JSON of one metrics set. Keys carry the units; undefined values (no samples) are null.
/// {"frames", "mpjre_deg": {all, upper, lower, root}, "mpjpe_cm": {...},
///  "jitter_m_per_s3": {predicted, ground_truth, samples},
///  "foot_skating": {predicted: {share, skating_frames, frames}, ground_truth: {...}},
///  "posture": {standing_head_top_m, predicted: {accuracy, crouch_recall, frames, crouch_as_crouch,
///              crouch_as_upright, upright_as_crouch, upright_as_upright}, ground_truth: {...}},
///  "head_penetration": {predicted: {share, penetrating_frames, ceiling_frames, mean_depth_m,
///                       max_depth_m}, ground_truth: {...}},
///  "counterfactual" (when present): {frames, ceiling_frames, head_change_m,
///                       head_change_ceiling_m, upper_mpjpe_on_cm, upper_mpjpe_off_cm, upper_mpjpe_change_cm}}
inline nlohmann::ordered_json to_json(const EvalMetrics& m) {
    using detail::num_or_null;
    nlohmann::ordered_json j;
    j["frames"] = m.frames;
    j["mpjre_deg"] = detail::groups_json(m.mpjre_deg);
    j["mpjpe_cm"] = detail::groups_json(m.mpjpe_cm);
    j["jitter_m_per_s3"] = {{"predicted", num_or_null(m.jitter.mean)},
                            {"ground_truth", num_or_null(m.jitter_gt.mean)},
                            {"samples", m.jitter.samples},
                            {"samples_ground_truth", m.jitter_gt.samples}};
    j["foot_skating"] = {{"predicted", detail::skating_json(m.skating)}, {"ground_truth", detail::skating_json(m.skating_gt)}};
    j["posture"] = {{"standing_head_top_m", num_or_null(m.standing_head_top)},
                    {"predicted", detail::posture_json(m.posture)},
                    {"ground_truth", detail::posture_json(m.posture_gt)}};
    j["head_penetration"] = {{"predicted", detail::penetration_json(m.penetration)},
                             {"ground_truth", detail::penetration_json(m.penetration_gt)}};
    if (m.counterfactual) {
        const auto& c = *m.counterfactual;
        j["counterfactual"] = {{"frames", c.frames},
                               {"ceiling_frames", c.ceiling_frames},
                               {"head_change_m", num_or_null(c.head_change)},
                               {"head_change_ceiling_m", num_or_null(c.head_change_ceiling)},
                               {"upper_mpjpe_on_cm", num_or_null(c.upper_mpjpe_on)},
                               {"upper_mpjpe_off_cm", num_or_null(c.upper_mpjpe_off)},
                               {"upper_mpjpe_change_cm", num_or_null(c.upper_mpjpe_change())}};
    }
    return j;
}

/// Reads what to_json wrote (null -> NaN). parse_error naming the field when one is missing or
/// has the wrong type.
inline EvalMetrics eval_metrics_from_json(const nlohmann::ordered_json& j) {
    using namespace detail;
    if (!j.is_object()) ENVMOTION_THROW(parse_error, "metrics JSON: expected an object, found " + j.dump());
    EvalMetrics m;
    m.frames = count_from(j, "frames", "top level");
    m.mpjre_deg = groups_from(obj_from(j, "mpjre_deg", "top level"), "mpjre_deg");
    m.mpjpe_cm = groups_from(obj_from(j, "mpjpe_cm", "top level"), "mpjpe_cm");
    const auto& jit = obj_from(j, "jitter_m_per_s3", "top level");
    m.jitter = {num_from(jit, "predicted", "jitter_m_per_s3"), count_from(jit, "samples", "jitter_m_per_s3")};
    m.jitter_gt = {num_from(jit, "ground_truth", "jitter_m_per_s3"), count_from(jit, "samples_ground_truth", "jitter_m_per_s3")};
    const auto& sk = obj_from(j, "foot_skating", "top level");
    m.skating = skating_from(obj_from(sk, "predicted", "foot_skating"), "foot_skating.predicted");
    m.skating_gt = skating_from(obj_from(sk, "ground_truth", "foot_skating"), "foot_skating.ground_truth");
    const auto& po = obj_from(j, "posture", "top level");
    m.standing_head_top = num_from(po, "standing_head_top_m", "posture");
    m.posture = posture_from(obj_from(po, "predicted", "posture"), "posture.predicted");
    m.posture_gt = posture_from(obj_from(po, "ground_truth", "posture"), "posture.ground_truth");
    const auto& pe = obj_from(j, "head_penetration", "top level");
    m.penetration = penetration_from(obj_from(pe, "predicted", "head_penetration"), "head_penetration.predicted");
    m.penetration_gt = penetration_from(obj_from(pe, "ground_truth", "head_penetration"), "head_penetration.ground_truth");
    if (j.contains("counterfactual")) {
        const auto& c = obj_from(j, "counterfactual", "top level");
        CounterfactualResult r;
        r.frames = count_from(c, "frames", "counterfactual");
        r.ceiling_frames = count_from(c, "ceiling_frames", "counterfactual");
        r.head_change = num_from(c, "head_change_m", "counterfactual");
        r.head_change_ceiling = num_from(c, "head_change_ceiling_m", "counterfactual");
        r.upper_mpjpe_on = num_from(c, "upper_mpjpe_on_cm", "counterfactual");
        r.upper_mpjpe_off = num_from(c, "upper_mpjpe_off_cm", "counterfactual");
        m.counterfactual = r;
    }
    return m;
}

/// One method's metrics under a name, for reports.
struct NamedMetrics {
    std::string name;
    EvalMetrics metrics;
};

/// {"methods": [{"name": ..., "metrics": to_json(...)}, ...]} in the given order.
inline nlohmann::ordered_json to_json(std::span<const NamedMetrics> methods) {
    nlohmann::ordered_json arr = nlohmann::ordered_json::array();
    for (const auto& m : methods) arr.push_back({{"name", m.name}, {"metrics", to_json(m.metrics)}});
    return {{"methods", arr}};
}

namespace detail {
inline std::string cell(double v, double factor = 1.0, int decimals = 2) {
    if (!std::isfinite(v)) return "n/a";
    char b[64];
    std::snprintf(b, sizeof b, "%.*f", decimals, v * factor);
    std::string s(b);
    if (s.find_first_not_of("-0.") == std::string::npos && s[0] == '-') s.erase(0, 1);  // "-0.00" -> "0.00"
    return s;
}
inline std::string md_escape(const std::string& s) {
    std::string o;
    for (char c : s) {
        if (c == '|') o += '\\';
        o += c == '\n' ? ' ' : c;
    }
    return o;
}
}  // namespace detail

/// Markdown table: one row per metric (with its unit), one column per method, plus a last
/// "ground truth" column (from the first method; the ground truth is the same for every method
/// evaluated on the same clips) for the measures that apply to a motion alone. Numbers have two
/// decimals, undefined ones read "n/a"; shares are in percent.
inline std::string markdown_table(std::span<const NamedMetrics> methods) {
    struct Row {
        std::string label;
        double (*value)(const EvalMetrics&);
        double (*gt)(const EvalMetrics&);  // nullptr: no ground-truth value
    };
    constexpr double nan = std::numeric_limits<double>::quiet_NaN();
    const std::vector<Row> rows{
        {"MPJRE all (deg)", [](const EvalMetrics& m) { return m.mpjre_deg.all; }, nullptr},
        {"MPJRE upper body (deg)", [](const EvalMetrics& m) { return m.mpjre_deg.upper; }, nullptr},
        {"MPJRE lower body (deg)", [](const EvalMetrics& m) { return m.mpjre_deg.lower; }, nullptr},
        {"MPJRE root (deg)", [](const EvalMetrics& m) { return m.mpjre_deg.root; }, nullptr},
        {"MPJPE all (cm)", [](const EvalMetrics& m) { return m.mpjpe_cm.all; }, nullptr},
        {"MPJPE upper body (cm)", [](const EvalMetrics& m) { return m.mpjpe_cm.upper; }, nullptr},
        {"MPJPE lower body (cm)", [](const EvalMetrics& m) { return m.mpjpe_cm.lower; }, nullptr},
        {"MPJPE root (cm)", [](const EvalMetrics& m) { return m.mpjpe_cm.root; }, nullptr},
        {"jitter (m/s^3)", [](const EvalMetrics& m) { return m.jitter.mean; }, [](const EvalMetrics& m) { return m.jitter_gt.mean; }},
        {"foot skating (% frames)", [](const EvalMetrics& m) { return 100 * m.skating.share(); },
         [](const EvalMetrics& m) { return 100 * m.skating_gt.share(); }},
        {"posture accuracy (%)", [](const EvalMetrics& m) { return 100 * m.posture.accuracy(); },
         [](const EvalMetrics& m) { return 100 * m.posture_gt.accuracy(); }},
        {"crouch frames labelled crouch (%)", [](const EvalMetrics& m) { return 100 * m.posture.crouch_recall(); },
         [](const EvalMetrics& m) { return 100 * m.posture_gt.crouch_recall(); }},
        {"head penetration (% ceiling frames)", [](const EvalMetrics& m) { return 100 * m.penetration.share(); },
         [](const EvalMetrics& m) { return 100 * m.penetration_gt.share(); }},
        {"sensor on-off: head height under ceilings (cm)",
         [](const EvalMetrics& m) { return m.counterfactual ? 100 * m.counterfactual->head_change_ceiling : nan; }, nullptr},
        {"sensor on-off: head height, all frames (cm)",
         [](const EvalMetrics& m) { return m.counterfactual ? 100 * m.counterfactual->head_change : nan; }, nullptr},
        {"sensor on-off: upper-body MPJPE (cm)",
         [](const EvalMetrics& m) { return m.counterfactual ? m.counterfactual->upper_mpjpe_change() : nan; }, nullptr},
    };
    // Appends piece by piece (GCC 12 reports a false -Wrestrict on chains of temporary strings).
    std::string out = "| metric |";
    const auto add = [&out](std::initializer_list<std::string_view> parts) {
        for (auto p : parts) out.append(p);
    };
    for (const auto& m : methods) add({" ", detail::md_escape(m.name), " |"});
    out += " ground truth |\n|---|";
    for (std::size_t k = 0; k < methods.size(); ++k) out += "---:|";
    out += "---:|\n";
    for (const auto& r : rows) {
        add({"| ", r.label, " |"});
        for (const auto& m : methods) add({" ", detail::cell(r.value(m.metrics)), " |"});
        add({" ", r.gt && !methods.empty() ? detail::cell(r.gt(methods.front().metrics)) : std::string(), " |\n"});
    }
    out += "| frames |";
    for (const auto& m : methods) add({" ", std::to_string(m.metrics.frames), " |"});
    add({" ", methods.empty() ? std::string() : std::to_string(methods.front().metrics.frames), " |\n"});
    return out;
}

}  // namespace envmotion::runtime

#endif
