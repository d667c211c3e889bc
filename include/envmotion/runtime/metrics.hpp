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
    /// Adds another labelling's counts (combining takes).
    void add(const PostureResult& o) noexcept {
        crouch_as_crouch += o.crouch_as_crouch;
        crouch_as_upright += o.crouch_as_upright;
        upright_as_crouch += o.upright_as_crouch;
        upright_as_upright += o.upright_as_upright;
    }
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
// Believable motion: the definitions of issue 13 (reported next to the measures above)
//
// - hips-relative lower-body MPJPE: hips_relative_lower_mpjpe_cm
// - foot skating: lowest_toe_track + lowest_toe_skating (the lower of the two toe joints)
// - jitter: the `jitter` above is that definition already (third difference x fps^3, fps = 30)
// - ceiling penetration: head_joint_penetration (head joint + 0.10 m above the underside)
// plus the lowest toe's median horizontal speed, its median from 1 s after the path stops,
// crouch onset / exit relative to the ceiling's edges, and the cross-correlation lag of the legs.

/// CMU-31 leg joints of the hips-relative lower-body MPJPE, left then right.
inline constexpr std::array<std::string_view, 8> cmu31_leg_names{"LeftUpLeg",  "LeftLeg",  "LeftFoot",  "LeftToeBase",
                                                                 "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"};
/// CMU-31 toe joints whose lower one defines the skating and toe-speed measures.
inline constexpr std::array<std::string_view, 2> cmu31_toe_names{"LeftToeBase", "RightToeBase"};

/// Joint indices the hips-relative measures use (CMU-31 names).
struct LegJoints {
    std::size_t hips = 0, left_up_leg = 0, right_up_leg = 0;
    std::array<std::size_t, 8> legs{};  ///< cmu31_leg_names order
};

/// invalid_argument naming the joint when one of Hips, the eight leg joints is missing.
template <class T>
LegJoints leg_joints(const skeleton::Skeleton<T>& s) {
    LegJoints l;
    l.hips = detail::metrics_joint(s, "Hips", "leg_joints");
    for (std::size_t k = 0; k < cmu31_leg_names.size(); ++k) l.legs[k] = detail::metrics_joint(s, cmu31_leg_names[k], "leg_joints");
    l.left_up_leg = l.legs[0];
    l.right_up_leg = l.legs[4];
    return l;
}

/// The hips-relative frame of frame f: world position p (metres) -> R_y(theta) (p - p_hips), with
/// theta the yaw about +Y that puts the horizontal part of RightUpLeg -> LeftUpLeg on +X (so a
/// body facing +Z keeps facing +Z; the opposite choice, LeftUpLeg -> RightUpLeg on +X, turns
/// prediction and ground truth alike by 180 degrees and gives the same distances). A vertical
/// hip line (no horizontal part) leaves the yaw at 0.
template <class T>
struct HipsFrame {
    math::Vec3<double> origin = math::Vec3<double>::Zero();
    double c = 1.0, s = 0.0;  ///< cos, sin of theta
    static HipsFrame of(const MotionView<T>& m, std::size_t f, const LegJoints& l) noexcept {
        HipsFrame h;
        h.origin = m.position(f, l.hips).template cast<double>();
        const math::Vec3<double> d = (m.position(f, l.left_up_leg) - m.position(f, l.right_up_leg)).template cast<double>();
        const double r = std::sqrt(d.x() * d.x() + d.z() * d.z());
        if (r > 0) {
            h.c = d.x() / r;  // R_y(theta) = [c 0 s; 0 1 0; -s 0 c] maps (dx, dz) to (r, 0)
            h.s = d.z() / r;
        }
        return h;
    }
    math::Vec3<double> apply(const math::Vec3<T>& p) const noexcept {
        const math::Vec3<double> q = p.template cast<double>() - origin;
        return {c * q.x() + s * q.z(), q.y(), -s * q.x() + c * q.z()};
    }
};

/// Hips-relative lower-body MPJPE, centimetres: per frame, every position minus the Hips position,
/// turned about +Y by HipsFrame (prediction and ground truth each by their own), then the mean
/// over frames and over LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase and the right ones of the
/// distance between prediction and ground truth, x 100. NaN without frames.
template <class T>
double hips_relative_lower_mpjpe_cm(const skeleton::Skeleton<T>& s, const MotionView<T>& pred, const MotionView<T>& gt) {
    detail::check_pair(s, pred, gt, "hips_relative_lower_mpjpe_cm");
    const auto l = leg_joints(s);
    double sum = 0;
    for (std::size_t f = 0; f < gt.frames; ++f) {
        const auto a = HipsFrame<T>::of(pred, f, l), b = HipsFrame<T>::of(gt, f, l);
        for (std::size_t j : l.legs) sum += (a.apply(pred.position(f, j)) - b.apply(gt.position(f, j))).norm();
    }
    return 100.0 * detail::ratio(sum, double(gt.frames) * double(l.legs.size()));
}

/// The lower of the two toe joints, per frame pair. Entry i is frame f = i + 1 and the pair
/// (f - 1, f): the toe that is lower at frame f (the first toe on a tie), its horizontal speed
/// |(x, z)[f] - (x, z)[f - 1]| * fps (m/s, the same toe in both frames) and its height at frame f
/// above `floor` (metres). `floor` = the clip's lowest toe height (both toes, all frames).
struct ToeTrack {
    std::vector<double> speed;
    std::vector<double> height;
    double floor = std::numeric_limits<double>::quiet_NaN();
    double fps = 30;
};

/// ToeTrack of `toes` (two joint indices, e.g. LeftToeBase and RightToeBase) at `fps` frames per
/// second. Empty for fewer than 2 frames; invalid_argument for a bad index or fps.
template <class T>
ToeTrack lowest_toe_track(const MotionView<T>& m, std::array<std::size_t, 2> toes, double fps) {
    if (!(fps > 0) || !std::isfinite(fps)) ENVMOTION_THROW(invalid_argument, "lowest_toe_track: expected fps > 0, found " + std::to_string(fps));
    for (std::size_t j : toes)
        if (j >= m.joints)
            ENVMOTION_THROW(invalid_argument, "lowest_toe_track: toe joint index " + std::to_string(j) + " out of range (" +
                                                  std::to_string(m.joints) + " joints)");
    ToeTrack t;
    t.fps = fps;
    if (m.frames == 0) return t;
    t.floor = std::numeric_limits<double>::infinity();
    for (std::size_t f = 0; f < m.frames; ++f)
        for (std::size_t j : toes) t.floor = std::min(t.floor, double(m.position(f, j).y()));
    for (std::size_t f = 1; f < m.frames; ++f) {
        const std::size_t j = m.position(f, toes[1]).y() < m.position(f, toes[0]).y() ? toes[1] : toes[0];
        const auto& a = m.position(f - 1, j);
        const auto& b = m.position(f, j);
        const double dx = double(b.x() - a.x()), dz = double(b.z() - a.z());
        t.speed.push_back(std::sqrt(dx * dx + dz * dz) * fps);
        t.height.push_back(double(b.y()) - t.floor);
    }
    return t;
}

/// The CMU-31 toes (LeftToeBase, RightToeBase) of `s`; invalid_argument when one is missing.
template <class T>
std::array<std::size_t, 2> toe_joints(const skeleton::Skeleton<T>& s) {
    return {detail::metrics_joint(s, cmu31_toe_names[0], "toe_joints"), detail::metrics_joint(s, cmu31_toe_names[1], "toe_joints")};
}

/// Thresholds of lowest_toe_skating (issue 13: 5 cm, 0.3 m/s).
struct ToeSkatingOptions {
    double within = 0.05;  ///< metres above the clip's floor (<=)
    double speed = 0.3;    ///< m/s horizontally (>)
};

/// Foot skating (issue 13): the share of frame pairs of `t` whose lower toe is within
/// `within` of the floor (height <= within) and moves faster than `speed` (m/s, > speed).
/// frames = F - 1 pairs.
inline SkatingResult lowest_toe_skating(const ToeTrack& t, const ToeSkatingOptions& o = {}) {
    SkatingResult r;
    r.frames = t.speed.size();
    for (std::size_t i = 0; i < t.speed.size(); ++i)
        if (t.height[i] <= o.within && t.speed[i] > o.speed) ++r.skating_frames;
    return r;
}

/// A median of speed samples (m/s). `samples` lives in memory only (combine pools them, so a
/// combined median is the median of all samples); JSON keeps the median and the count.
struct SpeedStat {
    std::vector<double> samples;
    std::size_t count = 0;
    double median = std::numeric_limits<double>::quiet_NaN();
    static SpeedStat of(std::vector<double> v) {
        SpeedStat s;
        s.count = v.size();
        s.median = runtime::median(v);
        s.samples = std::move(v);
        return s;
    }
};

/// Horizontal speeds (m/s) of `root` positions (one per frame, metres; x and z used) at `fps`:
/// entry i is |(x, z)[i + 1] - (x, z)[i]| * fps.
template <class T>
std::vector<double> horizontal_speeds(std::span<const math::Vec3<T>> root, double fps) {
    std::vector<double> v;
    for (std::size_t f = 1; f < root.size(); ++f) {
        const double dx = double(root[f].x() - root[f - 1].x()), dz = double(root[f].z() - root[f - 1].z());
        v.push_back(std::sqrt(dx * dx + dz * dz) * fps);
    }
    return v;
}

/// The frame at which a path stops: the last frame f whose pair (f - 1, f) moves faster than
/// `speed` m/s (horizontal_speeds), i.e. the frame it arrives where it stays; 0 when no pair
/// does; nullopt when the last pair does (still moving at the end). A path at 1 m/s over 3 m at
/// 30 fps stops at frame 90.
template <class T>
std::optional<std::size_t> path_stop_frame(std::span<const math::Vec3<T>> root, double fps, double speed = 0.05) {
    const auto v = horizontal_speeds(root, fps);
    std::size_t stop = 0;
    for (std::size_t i = 0; i < v.size(); ++i)
        if (v[i] > speed) stop = i + 1;  // pair i = frames (i, i + 1)
    if (!v.empty() && stop == v.size()) return std::nullopt;
    return stop;
}

/// "Stop" behaviour: the lowest-toe speeds of `t` of the frame pairs ending at frames
/// f >= stop_frame + round(after_seconds * fps) (from 1 s after the path stops, by default).
inline SpeedStat speed_after_stop(const ToeTrack& t, std::size_t stop_frame, double after_seconds = 1.0) {
    const auto first = stop_frame + static_cast<std::size_t>(std::lround(after_seconds * t.fps));
    std::vector<double> v;
    for (std::size_t i = 0; i < t.speed.size(); ++i)
        if (i + 1 >= first) v.push_back(t.speed[i]);
    return SpeedStat::of(std::move(v));
}

/// Ceiling penetration (issue 13): over frames under a ceiling (ceiling[f] finite, world y of its
/// underside in metres; NaN = none), the frames where the head joint's height + `clearance`
/// (0.10 m) is above the underside (strictly). Depths are head + clearance - underside.
template <class T>
PenetrationResult head_joint_penetration(const skeleton::Skeleton<T>& s, const MotionView<T>& m, std::span<const double> ceiling,
                                         double clearance = 0.10, const std::string& head_joint = "Head") {
    HeadOptions h;
    h.joint = head_joint;
    h.use_end_site = false;
    h.radius = clearance;
    return head_penetration(head_top_heights(s, m, h), ceiling, 0.0);
}

/// A mean over takes of a per-take value (e.g. a lag in frames).
struct TakeMean {
    double sum = 0;
    std::size_t takes = 0;
    /// Of `takes`, those whose value is a lower bound (CrouchTiming::exit_censored: still down at
    /// the clip's end), so a reader can tell a mean that includes them.
    std::size_t censored = 0;
    double mean() const noexcept { return detail::ratio(sum, double(takes)); }
    void add(std::optional<double> v, bool lower_bound = false) noexcept {
        if (v && std::isfinite(*v)) {
            sum += *v;
            ++takes;
            if (lower_bound) ++censored;
        }
    }
};

/// When the posture goes down and up again around the first ceiling of a take, in frames.
struct CrouchTiming {
    bool has_ceiling = false;
    /// onset frame - edge frame: edge = the first frame under the ceiling, onset = the first frame
    /// from `lead` frames before the edge until the ceiling ends that starts `hold` consecutive
    /// crouched frames (fewer at the clip's end). Negative = down before the edge (in time).
    /// nullopt: never down under this ceiling.
    std::optional<double> onset;
    /// up frame - leave frame: leave = the first frame after the ceiling's run, up = the first
    /// frame after the onset that starts `hold` consecutive upright frames (fewer at the clip's
    /// end). Positive = still down after leaving (in time); negative = up under the ceiling. Still
    /// down at the clip's last frame: F - leave, the least the lag can be (`exit_censored`), so a
    /// take that never stands up counts at least as late as its end instead of leaving the mean.
    /// nullopt: no onset, or down to the end of a ceiling that lasts to the clip's end.
    std::optional<double> exit;
    bool exit_censored = false;  ///< exit is a lower bound: still down at the end of the clip
};

/// CrouchTiming from a per-frame crouch label (non-zero = crouched) and ceiling heights (finite =
/// under a ceiling; the first contiguous run counts). dimension_error when the lengths differ.
inline CrouchTiming crouch_timing(std::span<const unsigned char> crouched, std::span<const double> ceiling, std::size_t hold = 5,
                                  std::size_t lead = 60) {
    if (crouched.size() != ceiling.size())
        ENVMOTION_THROW(dimension_error, "crouch_timing: expected " + std::to_string(crouched.size()) + " ceiling heights (one per frame), found " +
                                             std::to_string(ceiling.size()));
    CrouchTiming t;
    const std::size_t F = ceiling.size();
    std::size_t edge = 0;
    while (edge < F && !std::isfinite(ceiling[edge])) ++edge;
    if (edge == F) return t;
    t.has_ceiling = true;
    std::size_t leave = edge;
    while (leave < F && std::isfinite(ceiling[leave])) ++leave;
    hold = std::max<std::size_t>(hold, 1);
    const auto run = [&](std::size_t f, bool down) {
        for (std::size_t k = f; k < std::min(F, f + hold); ++k)
            if ((crouched[k] != 0) != down) return false;
        return true;
    };
    std::size_t onset = edge > lead ? edge - lead : 0;
    while (onset < leave && !run(onset, true)) ++onset;
    if (onset == leave) return t;
    t.onset = double(onset) - double(edge);
    std::size_t up = onset + 1;
    while (up < F && !run(up, false)) ++up;
    if (up == F && leave == F) return t;
    t.exit = double(up) - double(leave);
    t.exit_censored = up == F;
    return t;
}

/// Cross-correlation lag of the lower body, frames: the shift k in [-max_lag, max_lag] that
/// maximises the normalised cross-correlation
///   sum_f <x_pred(f + k), x_gt(f)> / sqrt(sum_f |x_pred(f + k)|^2 sum_f |x_gt(f)|^2)
/// over the frames both cover, where x is the 24-vector of hips-relative (HipsFrame) leg joint
/// positions with each channel's mean over the clip removed. Positive k: the prediction is k
/// frames late. nullopt when the clip is shorter than 2 max_lag + 2 frames or a signal is constant
/// (RMS below 1 micrometre).
template <class T>
std::optional<int> lower_body_lag(const skeleton::Skeleton<T>& s, const MotionView<T>& pred, const MotionView<T>& gt, int max_lag = 10) {
    detail::check_pair(s, pred, gt, "lower_body_lag");
    const auto l = leg_joints(s);
    const std::size_t F = gt.frames, C = 3 * l.legs.size();
    if (max_lag < 0 || F < 2 * static_cast<std::size_t>(max_lag) + 2) return std::nullopt;
    const auto signal = [&](const MotionView<T>& m) {
        std::vector<double> x(F * C);
        std::vector<double> mean(C, 0.0);
        for (std::size_t f = 0; f < F; ++f) {
            const auto h = HipsFrame<T>::of(m, f, l);
            for (std::size_t k = 0; k < l.legs.size(); ++k) {
                const auto p = h.apply(m.position(f, l.legs[k]));
                for (std::size_t c = 0; c < 3; ++c) {
                    x[f * C + 3 * k + c] = p[static_cast<Eigen::Index>(c)];
                    mean[3 * k + c] += p[static_cast<Eigen::Index>(c)] / double(F);
                }
            }
        }
        for (std::size_t f = 0; f < F; ++f)
            for (std::size_t c = 0; c < C; ++c) x[f * C + c] -= mean[c];
        return x;
    };
    const auto a = signal(pred), b = signal(gt);
    std::optional<int> best;
    double best_r = -std::numeric_limits<double>::infinity();
    for (int k = -max_lag; k <= max_lag; ++k) {
        double ab = 0, aa = 0, bb = 0;
        for (std::size_t f = 0; f < F; ++f) {
            const long g = static_cast<long>(f) + k;  // pred frame
            if (g < 0 || g >= static_cast<long>(F)) continue;
            for (std::size_t c = 0; c < C; ++c) {
                const double u = a[static_cast<std::size_t>(g) * C + c], v = b[f * C + c];
                ab += u * v;
                aa += u * u;
                bb += v * v;
            }
        }
        // A (nearly) constant signal, RMS below 1 micrometre over the overlap: nothing to correlate.
        const double n = double(C) * double(F - static_cast<std::size_t>(std::abs(k)));
        if (!(aa > 1e-12 * n && bb > 1e-12 * n)) return std::nullopt;
        const double r = ab / std::sqrt(aa * bb);
        if (r > best_r) {
            best_r = r;
            best = k;
        }
    }
    return best;
}

/// The issue-13 measures of one take (or several combined). `_gt` = the same on the ground truth.
struct QualityMetrics {
    double lower_mpjpe_hips_cm = std::numeric_limits<double>::quiet_NaN();  ///< hips-relative, 8 leg joints
    std::size_t mpjpe_frames = 0;                                           ///< frames behind it
    SkatingResult skating, skating_gt;     ///< lowest toe within 5 cm of the floor, > 0.3 m/s
    SpeedStat toe_speed, toe_speed_gt;     ///< lowest toe, horizontal, m/s
    SpeedStat path_speed;                  ///< the root path, horizontal, m/s
    SpeedStat stop_toe_speed, stop_toe_speed_gt;  ///< lowest toe from 1 s after the path stops (takes that stop)
    std::size_t stop_takes = 0;            ///< takes whose path stops (with frames from 1 s after)
    PenetrationResult penetration, penetration_gt;  ///< head joint + 0.10 m above a ceiling's underside
    TakeMean onset_lag, onset_lag_gt, exit_lag, exit_lag_gt;  ///< CrouchTiming, frames
    TakeMean lower_lag;                     ///< lower_body_lag, frames (prediction late > 0)
    /// The prediction's crouched/upright class (head top below standing - posture_threshold)
    /// against the ground truth's class in the same frame, over the frames of takes with a ceiling
    /// (the ground truth scores 1 by construction). `posture` instead compares with the scene's
    /// label, which counts the whole blend-in and blend-out of the target as crouch: the mocap's
    /// own head is above the threshold in their outer frames, so it scores below 1 there.
    PostureResult posture_vs_gt;
    /// Takes with expected-crouch frames, and of those the ones whose posture label is crouch in
    /// most (> half) of them; takes with expected-upright frames, and the ones upright in most.
    std::size_t ceiling_takes = 0, crouched_takes = 0, open_takes = 0, upright_takes = 0;
    std::size_t crouched_takes_gt = 0, upright_takes_gt = 0;
};

// ---------------------------------------------------------------------------------------------
// Everything together

/// Per-frame context of one evaluated clip.
struct EvalContext {
    double fps = 30;
    /// One label per frame, non-zero = crouch expected (sensor sees a ceiling low enough); empty: no posture metric.
    std::span<const unsigned char> expected_crouch;
    /// One height per frame: world y (metres) of the ceiling underside over the avatar, NaN = none; empty: no ceilings.
    std::span<const double> ceiling;
    /// The root path, one position per frame (metres; x and z used), for the path speed; empty:
    /// the ground truth's Hips (evaluate) or the prediction's (evaluate_motion).
    std::span<const math::Vec3<double>> root;
    /// The frame at which the path stops (path_stop_frame), for the stop measure; nullopt: it does not.
    std::optional<std::size_t> stop_frame;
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
    /// Issue-13 measures (QualityMetrics): skating thresholds, the head joint's clearance for
    /// ceiling penetration, the speed measure's start after a stop, the crouch timing's hold and
    /// lead (frames), the cross-correlation's largest lag (frames).
    ToeSkatingOptions toe_skating;
    double head_clearance = 0.10;
    double stop_after_seconds = 1.0;
    std::size_t crouch_hold = 5, crouch_lead = 60;
    int max_lag = 10;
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
    QualityMetrics quality;  ///< the issue-13 definitions
};

namespace detail {
/// The measures of QualityMetrics that need one motion alone (prediction or ground truth).
struct MotionAlone {
    SkatingResult skating;
    SpeedStat toe, stop;
    PenetrationResult penetration;
    CrouchTiming timing;
    /// Per frame 1 = crouched (head top below standing - posture_threshold); filled when the
    /// context has ceilings (the crouch timing's input, and the ground truth's for posture_vs_gt).
    std::vector<unsigned char> down;
};

template <class T>
MotionAlone motion_alone(const skeleton::Skeleton<T>& s, const MotionView<T>& m, const EvalContext& ctx, const EvalOptions& o,
                         std::span<const double> head_top, double standing_head_top) {
    MotionAlone r;
    const auto track = lowest_toe_track(m, toe_joints(s), ctx.fps);
    r.skating = lowest_toe_skating(track, o.toe_skating);
    r.toe = SpeedStat::of(track.speed);
    if (ctx.stop_frame) r.stop = speed_after_stop(track, *ctx.stop_frame, o.stop_after_seconds);
    r.penetration = head_joint_penetration(s, m, ctx.ceiling, o.head_clearance, o.head.joint);
    if (!ctx.ceiling.empty()) {
        r.down.resize(head_top.size());
        for (std::size_t f = 0; f < r.down.size(); ++f) r.down[f] = head_top[f] < standing_head_top - o.posture_threshold ? 1 : 0;
        r.timing = crouch_timing(r.down, ctx.ceiling, o.crouch_hold, o.crouch_lead);
    }
    return r;
}

/// The path speed of ctx.root, or of the Hips of `m`.
template <class T>
SpeedStat path_speed(const skeleton::Skeleton<T>& s, const MotionView<T>& m, const EvalContext& ctx) {
    if (!ctx.root.empty()) {
        if (ctx.root.size() != m.frames)
            ENVMOTION_THROW(dimension_error, "evaluate: expected " + std::to_string(m.frames) + " root path positions (one per frame), found " +
                                                 std::to_string(ctx.root.size()));
        return SpeedStat::of(horizontal_speeds(ctx.root, ctx.fps));
    }
    const std::size_t hips = metrics_joint(s, "Hips", "evaluate: path speed");
    std::vector<math::Vec3<double>> r(m.frames);
    for (std::size_t f = 0; f < m.frames; ++f) r[f] = m.position(f, hips).template cast<double>();
    return SpeedStat::of(horizontal_speeds(std::span<const math::Vec3<double>>(r), ctx.fps));
}

inline void take_counts(QualityMetrics& q, const PostureResult& p, const PostureResult* gt) {
    if (p.crouch_as_crouch + p.crouch_as_upright > 0) {
        ++q.ceiling_takes;
        if (p.crouch_as_crouch > p.crouch_as_upright) ++q.crouched_takes;
        if (gt && gt->crouch_as_crouch > gt->crouch_as_upright) ++q.crouched_takes_gt;
    }
    if (p.upright_as_upright + p.upright_as_crouch > 0) {
        ++q.open_takes;
        if (p.upright_as_upright > p.upright_as_crouch) ++q.upright_takes;
        if (gt && gt->upright_as_upright > gt->upright_as_crouch) ++q.upright_takes_gt;
    }
}
}  // namespace detail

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
    // The issue-13 definitions.
    auto& q = m.quality;
    q.lower_mpjpe_hips_cm = hips_relative_lower_mpjpe_cm(s, pred, gt);
    q.mpjpe_frames = gt.frames;
    const auto a = detail::motion_alone(s, pred, ctx, o, h_pred, m.standing_head_top);
    const auto b = detail::motion_alone(s, gt, ctx, o, h_gt, m.standing_head_top);
    q.skating = a.skating;
    q.skating_gt = b.skating;
    q.toe_speed = a.toe;
    q.toe_speed_gt = b.toe;
    q.path_speed = detail::path_speed(s, gt, ctx);
    if (ctx.stop_frame && a.stop.count > 0) {
        q.stop_takes = 1;
        q.stop_toe_speed = a.stop;
        q.stop_toe_speed_gt = b.stop;
    }
    q.penetration = a.penetration;
    q.penetration_gt = b.penetration;
    q.onset_lag.add(a.timing.onset);
    q.onset_lag_gt.add(b.timing.onset);
    q.exit_lag.add(a.timing.exit, a.timing.exit_censored);
    q.exit_lag_gt.add(b.timing.exit, b.timing.exit_censored);
    if (const auto lag = lower_body_lag(s, pred, gt, o.max_lag)) q.lower_lag.add(double(*lag));
    // b.down: the ground truth's own crouched/upright class, the label of posture_vs_gt (filled,
    // like its crouch timing, whenever the take has a ceiling).
    if (b.timing.has_ceiling) q.posture_vs_gt = posture_accuracy(h_pred, b.down, m.standing_head_top, o.posture_threshold);
    detail::take_counts(q, m.posture, &m.posture_gt);
    return m;
}

/// The measures of a motion without ground truth (recorded input): jitter, the posture against
/// the expected labels (standing head top: o.standing_head_top, else the motion's median head top
/// over the expected-upright frames), head penetration and the QualityMetrics that need no ground
/// truth (skating, toe and path speeds, stop, ceiling penetration, crouch timing, take counts).
/// Errors, ground-truth members and the lower-body lag stay NaN / empty.
template <class T>
EvalMetrics evaluate_motion(const skeleton::Skeleton<T>& s, const MotionView<T>& pred, const EvalContext& ctx, const EvalOptions& o = {}) {
    detail::check_motion(s, pred, "evaluate_motion");
    constexpr double nan = std::numeric_limits<double>::quiet_NaN();
    EvalMetrics m;
    m.frames = pred.frames;
    m.mpjre_deg = {nan, nan, nan, nan};
    m.mpjpe_cm = {nan, nan, nan, nan};
    m.jitter = jitter(pred, ctx.fps);
    const std::vector<std::string_view> foot_names(o.feet.begin(), o.feet.end());
    const auto feet = foot_joints(s, foot_names);
    m.skating = foot_skating(pred, std::span<const std::size_t>(feet), o.skating);
    const auto h = head_top_heights(s, pred, o.head);
    if (o.standing_head_top) {
        m.standing_head_top = *o.standing_head_top;
    } else {
        std::vector<double> upright;
        for (std::size_t f = 0; f < pred.frames; ++f)
            if (ctx.expected_crouch.size() != pred.frames || !ctx.expected_crouch[f]) upright.push_back(h[f]);
        m.standing_head_top = median(upright.empty() ? h : upright);
    }
    m.posture = posture_accuracy(h, ctx.expected_crouch, m.standing_head_top, o.posture_threshold);
    m.penetration = head_penetration(h, ctx.ceiling, o.penetration_tolerance);
    auto& q = m.quality;
    const auto a = detail::motion_alone(s, pred, ctx, o, h, m.standing_head_top);
    q.skating = a.skating;
    q.toe_speed = a.toe;
    q.path_speed = detail::path_speed(s, pred, ctx);
    if (ctx.stop_frame && a.stop.count > 0) {
        q.stop_takes = 1;
        q.stop_toe_speed = a.stop;
    }
    q.penetration = a.penetration;
    q.onset_lag.add(a.timing.onset);
    q.exit_lag.add(a.timing.exit, a.timing.exit_censored);
    detail::take_counts(q, m.posture, nullptr);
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

/// Pools speed samples (the median of all of them); NaN when a part has a count but no samples
/// (read back from JSON: medians do not combine).
inline SpeedStat pool_speeds(std::span<const EvalMetrics> parts, SpeedStat QualityMetrics::*member) {
    std::vector<double> v;
    std::size_t count = 0;
    bool complete = true;
    for (const auto& p : parts) {
        const auto& s = p.quality.*member;
        count += s.count;
        complete = complete && s.samples.size() == s.count;
        v.insert(v.end(), s.samples.begin(), s.samples.end());
    }
    if (!complete) {
        SpeedStat s;
        s.count = count;
        return s;
    }
    return SpeedStat::of(std::move(v));
}

inline void add_take_mean(TakeMean& to, const TakeMean& x) noexcept {
    to.sum += x.sum;
    to.takes += x.takes;
    to.censored += x.censored;
}

inline PenetrationResult combine_penetration(std::span<const EvalMetrics> parts, bool gt, bool quality = false) {
    PenetrationResult r;
    WeightedMean depth;
    for (const auto& p : parts) {
        const auto& x = quality ? (gt ? p.quality.penetration_gt : p.quality.penetration) : gt ? p.penetration_gt : p.penetration;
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
/// clips that have one (absent if none has). The issue-13 measures (quality): hips-relative MPJPE
/// frame-weighted, speed samples pooled (the median of all of them; NaN for parts read back from
/// JSON, which keeps only medians), lags averaged over the takes that have one, counts summed.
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
        out.posture.add(p.posture);
        out.posture_gt.add(p.posture_gt);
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
    // The issue-13 definitions: frame-weighted MPJPE, summed counts, pooled speed samples.
    auto& q = out.quality;
    detail::WeightedMean hips;
    for (const auto& p : parts) {
        const auto& x = p.quality;
        hips.add(x.lower_mpjpe_hips_cm, double(x.mpjpe_frames));
        q.mpjpe_frames += std::isfinite(x.lower_mpjpe_hips_cm) ? x.mpjpe_frames : 0;
        for (int gt = 0; gt < 2; ++gt) {
            const auto& a = gt ? x.skating_gt : x.skating;
            auto& b = gt ? q.skating_gt : q.skating;
            b.frames += a.frames;
            b.skating_frames += a.skating_frames;
        }
        q.stop_takes += x.stop_takes;
        detail::add_take_mean(q.onset_lag, x.onset_lag);
        detail::add_take_mean(q.onset_lag_gt, x.onset_lag_gt);
        detail::add_take_mean(q.exit_lag, x.exit_lag);
        detail::add_take_mean(q.exit_lag_gt, x.exit_lag_gt);
        detail::add_take_mean(q.lower_lag, x.lower_lag);
        q.posture_vs_gt.add(x.posture_vs_gt);
        q.ceiling_takes += x.ceiling_takes;
        q.crouched_takes += x.crouched_takes;
        q.crouched_takes_gt += x.crouched_takes_gt;
        q.open_takes += x.open_takes;
        q.upright_takes += x.upright_takes;
        q.upright_takes_gt += x.upright_takes_gt;
    }
    q.lower_mpjpe_hips_cm = hips.get();
    q.toe_speed = detail::pool_speeds(parts, &QualityMetrics::toe_speed);
    q.toe_speed_gt = detail::pool_speeds(parts, &QualityMetrics::toe_speed_gt);
    q.path_speed = detail::pool_speeds(parts, &QualityMetrics::path_speed);
    q.stop_toe_speed = detail::pool_speeds(parts, &QualityMetrics::stop_toe_speed);
    q.stop_toe_speed_gt = detail::pool_speeds(parts, &QualityMetrics::stop_toe_speed_gt);
    q.penetration = detail::combine_penetration(parts, false, true);
    q.penetration_gt = detail::combine_penetration(parts, true, true);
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

inline nlohmann::ordered_json speed_json(const SpeedStat& s) {
    return {{"median", num_or_null(s.median)}, {"samples", s.count}};
}
inline nlohmann::ordered_json take_mean_json(const TakeMean& t) {
    return {{"mean", num_or_null(t.mean())}, {"sum", t.sum}, {"takes", t.takes}, {"censored", t.censored}};
}
inline nlohmann::ordered_json quality_json(const QualityMetrics& q) {
    nlohmann::ordered_json j;
    j["lower_mpjpe_hips_cm"] = num_or_null(q.lower_mpjpe_hips_cm);
    j["mpjpe_frames"] = q.mpjpe_frames;
    j["foot_skating"] = {{"predicted", skating_json(q.skating)}, {"ground_truth", skating_json(q.skating_gt)}};
    j["lowest_toe_speed_m_per_s"] = {{"predicted", speed_json(q.toe_speed)}, {"ground_truth", speed_json(q.toe_speed_gt)}};
    j["path_speed_m_per_s"] = speed_json(q.path_speed);
    j["stop_toe_speed_m_per_s"] = {
        {"takes", q.stop_takes}, {"predicted", speed_json(q.stop_toe_speed)}, {"ground_truth", speed_json(q.stop_toe_speed_gt)}};
    j["ceiling_penetration"] = {{"predicted", penetration_json(q.penetration)}, {"ground_truth", penetration_json(q.penetration_gt)}};
    j["crouch_onset_lag_frames"] = {{"predicted", take_mean_json(q.onset_lag)}, {"ground_truth", take_mean_json(q.onset_lag_gt)}};
    j["crouch_exit_lag_frames"] = {{"predicted", take_mean_json(q.exit_lag)}, {"ground_truth", take_mean_json(q.exit_lag_gt)}};
    j["lower_body_lag_frames"] = take_mean_json(q.lower_lag);
    j["posture_vs_ground_truth"] = posture_json(q.posture_vs_gt);
    j["takes"] = {{"ceiling", q.ceiling_takes}, {"crouched", q.crouched_takes}, {"crouched_ground_truth", q.crouched_takes_gt},
                  {"open", q.open_takes},       {"upright", q.upright_takes},   {"upright_ground_truth", q.upright_takes_gt}};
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
inline SpeedStat speed_from(const nlohmann::ordered_json& j, const std::string& w) {
    SpeedStat s;
    s.median = num_from(j, "median", w);
    s.count = count_from(j, "samples", w);
    return s;
}
inline TakeMean take_mean_from(const nlohmann::ordered_json& j, const std::string& w) {
    TakeMean t;
    t.sum = num_from(j, "sum", w);
    t.takes = count_from(j, "takes", w);
    // Absent in reports from before stop 39: none counted as lower bounds.
    t.censored = j.contains("censored") ? count_from(j, "censored", w) : 0;
    if (t.censored > t.takes)
        ENVMOTION_THROW(parse_error, "metrics JSON: " + w + ".censored: expected at most takes (" + std::to_string(t.takes) + "), found " +
                                         std::to_string(t.censored));
    return t;
}
inline PenetrationResult penetration_from(const nlohmann::ordered_json& j, const std::string& w);
inline QualityMetrics quality_from(const nlohmann::ordered_json& j) {
    const std::string w = "definitions";
    QualityMetrics q;
    q.lower_mpjpe_hips_cm = num_from(j, "lower_mpjpe_hips_cm", w);
    q.mpjpe_frames = count_from(j, "mpjpe_frames", w);
    const auto pair = [&](const char* key) -> std::pair<const nlohmann::ordered_json&, const nlohmann::ordered_json&> {
        const auto& o = obj_from(j, key, w);
        return {obj_from(o, "predicted", w + "." + key), obj_from(o, "ground_truth", w + "." + key)};
    };
    const auto sk = pair("foot_skating");
    q.skating = skating_from(sk.first, w + ".foot_skating.predicted");
    q.skating_gt = skating_from(sk.second, w + ".foot_skating.ground_truth");
    const auto ts = pair("lowest_toe_speed_m_per_s");
    q.toe_speed = speed_from(ts.first, w + ".lowest_toe_speed_m_per_s.predicted");
    q.toe_speed_gt = speed_from(ts.second, w + ".lowest_toe_speed_m_per_s.ground_truth");
    q.path_speed = speed_from(obj_from(j, "path_speed_m_per_s", w), w + ".path_speed_m_per_s");
    const auto st = pair("stop_toe_speed_m_per_s");
    q.stop_takes = count_from(obj_from(j, "stop_toe_speed_m_per_s", w), "takes", w + ".stop_toe_speed_m_per_s");
    q.stop_toe_speed = speed_from(st.first, w + ".stop_toe_speed_m_per_s.predicted");
    q.stop_toe_speed_gt = speed_from(st.second, w + ".stop_toe_speed_m_per_s.ground_truth");
    const auto pe = pair("ceiling_penetration");
    q.penetration = penetration_from(pe.first, w + ".ceiling_penetration.predicted");
    q.penetration_gt = penetration_from(pe.second, w + ".ceiling_penetration.ground_truth");
    const auto on = pair("crouch_onset_lag_frames");
    q.onset_lag = take_mean_from(on.first, w + ".crouch_onset_lag_frames.predicted");
    q.onset_lag_gt = take_mean_from(on.second, w + ".crouch_onset_lag_frames.ground_truth");
    const auto ex = pair("crouch_exit_lag_frames");
    q.exit_lag = take_mean_from(ex.first, w + ".crouch_exit_lag_frames.predicted");
    q.exit_lag_gt = take_mean_from(ex.second, w + ".crouch_exit_lag_frames.ground_truth");
    q.lower_lag = take_mean_from(obj_from(j, "lower_body_lag_frames", w), w + ".lower_body_lag_frames");
    if (j.contains("posture_vs_ground_truth"))  // absent in reports written before it
        q.posture_vs_gt = posture_from(obj_from(j, "posture_vs_ground_truth", w), w + ".posture_vs_ground_truth");
    const auto& tk = obj_from(j, "takes", w);
    q.ceiling_takes = count_from(tk, "ceiling", w + ".takes");
    q.crouched_takes = count_from(tk, "crouched", w + ".takes");
    q.crouched_takes_gt = count_from(tk, "crouched_ground_truth", w + ".takes");
    q.open_takes = count_from(tk, "open", w + ".takes");
    q.upright_takes = count_from(tk, "upright", w + ".takes");
    q.upright_takes_gt = count_from(tk, "upright_ground_truth", w + ".takes");
    return q;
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
///                       head_change_ceiling_m, upper_mpjpe_on_cm, upper_mpjpe_off_cm, upper_mpjpe_change_cm},
///  "definitions" (issue 13, QualityMetrics): {lower_mpjpe_hips_cm, mpjpe_frames,
///                       foot_skating: {predicted, ground_truth}, lowest_toe_speed_m_per_s: {predicted:
///                       {median, samples}, ground_truth}, path_speed_m_per_s: {median, samples},
///                       stop_toe_speed_m_per_s: {takes, predicted, ground_truth}, ceiling_penetration:
///                       {predicted, ground_truth}, crouch_onset_lag_frames / crouch_exit_lag_frames:
///                       {predicted: {mean, sum, takes, censored}, ground_truth} (censored: takes whose
///                       exit is a lower bound, still down at the clip's end), lower_body_lag_frames:
///                       {mean, sum, takes, censored}, takes: {ceiling, crouched, crouched_ground_truth, open, upright,
///                       upright_ground_truth}}}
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
    j["definitions"] = detail::quality_json(m.quality);
    return j;
}

/// Reads what to_json wrote (null -> NaN; speed samples are not kept, only their medians and
/// counts; a report without "definitions", written before they existed, leaves them empty).
/// parse_error naming the field when one is missing or has the wrong type.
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
    if (j.contains("definitions")) m.quality = quality_from(obj_from(j, "definitions", "top level"));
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

/// One row of the ablation table: a method's metrics on the dev takes (all, upright, crouch).
struct AblationRow {
    std::string name;
    EvalMetrics all, upright, crouch;
    /// The upright takes of clips whose manifest category is a walk (issue 13's MPJPE goal is on
    /// upright walks); empty (n/a in the table) without a manifest.
    EvalMetrics walks{};
};

namespace detail {
inline std::string count_of(std::size_t k, std::size_t n) { return n ? std::to_string(k) + "/" + std::to_string(n) : std::string("n/a"); }
inline std::string md_row(std::initializer_list<std::string> cells) {
    std::string out = "|";
    for (const auto& c : cells) {
        out += ' ';
        out += c;
        out += " |";
    }
    out += '\n';
    return out;
}
}  // namespace detail

/// The ablation table (issue 13, item 8): one row per method, then a "mocap (ground truth)" row
/// from the first row's ground-truth measures (the same takes for every method). Columns: the
/// hips-relative lower-body MPJPE on upright and on crouch takes (cm), foot skating (% frame
/// pairs), lowest-toe median horizontal speed (m/s), jitter (m/s^3), ceiling penetration (% of
/// frames under a ceiling, head joint + 0.10 m), posture accuracy on crouch takes (%) against the
/// scene's label and against the mocap's own crouched/upright class (QualityMetrics::posture_vs_gt), takes
/// crouched under the ceiling and upright in the open (k/n), crouch onset and exit lag (frames,
/// mean over takes) and the lower body's cross-correlation lag (frames). All but the MPJPE and
/// posture columns are over all takes.
inline std::string ablation_table(std::span<const AblationRow> rows) {
    using detail::cell;
    std::string out =
        "| method | lower MPJPE upright (cm) | lower MPJPE upright walks (cm) | lower MPJPE crouch (cm) | skating (%) | toe speed (m/s) | "
        "jitter (m/s³) | ceiling penetration (%) | posture crouch takes (%) | posture vs mocap crouch takes (%) | crouched under ceiling | "
        "upright in open | crouch onset lag (fr) | crouch exit lag (fr) | lower-body lag (fr) |\n"
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& r : rows) {
        const auto& q = r.all.quality;
        out += detail::md_row({detail::md_escape(r.name), cell(r.upright.quality.lower_mpjpe_hips_cm), cell(r.walks.quality.lower_mpjpe_hips_cm),
                               cell(r.crouch.quality.lower_mpjpe_hips_cm),
                               cell(100 * q.skating.share(), 1, 1), cell(q.toe_speed.median), cell(r.all.jitter.mean, 1, 0),
                               cell(100 * q.penetration.share(), 1, 1), cell(100 * r.crouch.posture.accuracy(), 1, 1),
                               cell(100 * r.crouch.quality.posture_vs_gt.accuracy(), 1, 1),
                               detail::count_of(q.crouched_takes, q.ceiling_takes), detail::count_of(q.upright_takes, q.open_takes),
                               cell(q.onset_lag.mean(), 1, 1), cell(q.exit_lag.mean(), 1, 1), cell(q.lower_lag.mean(), 1, 1)});
    }
    if (!rows.empty()) {
        const auto& a = rows.front();
        const auto& q = a.all.quality;
        out += detail::md_row({"mocap (ground truth)", "0.00", std::isfinite(a.walks.quality.lower_mpjpe_hips_cm) ? "0.00" : "n/a", "0.00",
                               cell(100 * q.skating_gt.share(), 1, 1), cell(q.toe_speed_gt.median),
                               cell(a.all.jitter_gt.mean, 1, 0), cell(100 * q.penetration_gt.share(), 1, 1),
                               cell(100 * a.crouch.posture_gt.accuracy(), 1, 1),
                               cell(a.crouch.quality.posture_vs_gt.frames() ? 100.0 : std::numeric_limits<double>::quiet_NaN(), 1, 1),
                               detail::count_of(q.crouched_takes_gt, q.ceiling_takes),
                               detail::count_of(q.upright_takes_gt, q.open_takes), cell(q.onset_lag_gt.mean(), 1, 1),
                               cell(q.exit_lag_gt.mean(), 1, 1), "0.0"});
    }
    return out;
}

/// Recorded-input takes (no ground truth): one row per method with the path's median speed, the
/// lowest toe's median speed, foot skating (%), the toe's median speed from 1 s after the path
/// stops (over the takes that stop; their count), jitter, ceiling penetration (%), takes crouched
/// under the ceiling and upright in the open, crouch onset and exit lag (frames).
inline std::string recorded_table(std::span<const NamedMetrics> methods) {
    using detail::cell;
    std::string out =
        "| method | path speed (m/s) | toe speed (m/s) | skating (%) | toe speed 1 s after stop (m/s) | stop takes | jitter (m/s³) | "
        "ceiling penetration (%) | crouched under ceiling | upright in open | crouch onset lag (fr) | crouch exit lag (fr) |\n"
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& m : methods) {
        const auto& q = m.metrics.quality;
        out += detail::md_row({detail::md_escape(m.name), cell(q.path_speed.median), cell(q.toe_speed.median), cell(100 * q.skating.share(), 1, 1),
                               cell(q.stop_toe_speed.median, 1, 3), std::to_string(q.stop_takes), cell(m.metrics.jitter.mean, 1, 0),
                               cell(100 * q.penetration.share(), 1, 1), detail::count_of(q.crouched_takes, q.ceiling_takes),
                               detail::count_of(q.upright_takes, q.open_takes), cell(q.onset_lag.mean(), 1, 1), cell(q.exit_lag.mean(), 1, 1)});
    }
    return out;
}

}  // namespace envmotion::runtime

#endif
