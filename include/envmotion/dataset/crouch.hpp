// Procedural crouch targets from real walks (pelvis lowered, legs re-solved, spine flexed) and low-posture labels.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_DATASET_CROUCH_HPP
#define ENVMOTION_DATASET_CROUCH_HPP

#include <envmotion/error.hpp>
#include <envmotion/math/quat.hpp>
#include <envmotion/math/transform.hpp>
#include <envmotion/math/vec3.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>
#include <envmotion/skeleton/pose.hpp>
#include <envmotion/skeleton/skeleton.hpp>
#include <envmotion/skeleton/two_bone_ik.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace envmotion::dataset {

/// Frames [first, end) of a clip that are crouched at full depth.
struct CrouchSegment {
    std::size_t first = 0;
    std::size_t end = 0;
};

/// The joints of one leg, by name: upper (hip joint, e.g. LeftUpLeg), lower (knee, LeftLeg), foot
/// (ankle, LeftFoot; its world position and orientation are kept) and toe (LeftToeBase; its world
/// orientation is kept; empty = no toe). lower's parent must be upper and foot's parent lower.
struct LegJoints {
    std::string upper;
    std::string lower;
    std::string foot;
    std::string toe;
};

/// One joint of the spine/neck chain and its share of the total flexion angle.
template <class T>
struct FlexionShare {
    std::string joint;
    T share;
};

/// Options of crouch_clip. Units: metres, seconds, radians; world +Y up, the avatar faces +Z at
/// heading 0.
template <class T>
struct CrouchOptions {
    /// How far the pelvis (root joint) is lowered at full weight, metres (>= 0).
    T depth = T(0.25);
    /// Ramps (smoothstep) before and after each segment, seconds (>= 0; 0 = a step). The ramps lie
    /// outside the segment: a segment's frames are all at full depth.
    T blend_in_seconds = T(0.5);
    T blend_out_seconds = T(0.5);
    /// Full depth is held this far (metres of horizontal root path, arc length) before each
    /// segment's first frame and after its last one; the ramps lie outside that. A ceiling placed
    /// over a segment's frames is then met fully crouched even though the head is ahead of (or,
    /// walking backwards, behind) the root and the box reaches a little past the segment's root
    /// positions: the default 0.5 m covers the head's horizontal offset from the root in crouched
    /// CMU walks (<= 0.3 m, tests/dataset/test_crouch_timing.cpp) plus the slab's reach. 0 = the
    /// segments alone are at full depth. Needs the root path: crouch_clip passes it.
    T lead_distance = T(0.5);
    T lag_distance = T(0.5);
    /// Frame ranges at full depth. Empty (and no `weights`): the whole clip is at full depth, no ramps.
    std::vector<CrouchSegment> segments;
    /// Per-frame weight in [0, 1] (pelvis drop = weight * depth, flexion = weight * the flexion
    /// solved at full depth). When non-empty it must have one entry per frame and replaces
    /// `segments` and the blends.
    std::vector<T> weights;
    /// World height (metres, +Y) of a ceiling the head must clear in every full-weight frame:
    /// the spine/neck flex forward until the head point is at or below ceiling - ceiling_margin.
    /// nullopt: no flexion, only the pelvis is lowered.
    std::optional<T> ceiling;
    T ceiling_margin = T(0.05);
    /// The head joint itself (not its End Site) must also end at or below ceiling -
    /// head_joint_margin: the issue's penetration test is "head joint + 0.10 m above the
    /// underside", and with the spine strongly flexed the head top sits forward of the head joint
    /// rather than 0.1 m above it, so the head-top margin alone let the joint come within 0.1 m.
    T head_joint_margin = T(0.10);
    /// Upper bound of the total flexion angle, radians; frames that need more are reported.
    T max_spine_flexion = math::deg_to_rad(T(80));
    /// How the total flexion is split (shares >= 0, normalised to sum 1). Every joint must lie on
    /// the path from the root to head_joint. Each joint turns by (its share x total) about the
    /// avatar's lateral axis (world up x heading forward), forward-down; children follow.
    /// The default puts most of it low (LowerBack sits at the hips in CMU skeletons), where a
    /// degree lowers the head most, and leaves the head itself unturned relative to the neck.
    std::vector<FlexionShare<T>> flexion{{"LowerBack", T(0.35)}, {"Spine", T(0.25)}, {"Spine1", T(0.2)},
                                         {"Neck", T(0.1)},       {"Neck1", T(0.1)},  {"Head", T(0)}};
    /// The head point whose height must clear the ceiling: head_joint's End Site (top of the head)
    /// when head_use_end_site and the joint has one, else the joint itself.
    std::string head_joint = "Head";
    bool head_use_end_site = true;
    LegJoints left{"LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"};
    LegJoints right{"RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"};
    skeleton::TwoBoneIkOptions<T> ik{};
};

/// What crouch_clip measured on its output (by forward kinematics of the output clip against the
/// input, not from the solver's own claims). Metres and radians.
template <class T>
struct CrouchReport {
    std::size_t frames = 0;
    std::size_t modified_frames = 0;  ///< weight > 0
    std::size_t full_frames = 0;      ///< weight == 1
    T depth = T(0);
    T max_foot_position_error = T(0);     ///< max over frames and both feet of |ankle' - ankle|
    T max_foot_orientation_error = T(0);  ///< max geodesic angle between foot world rotations
    T max_toe_orientation_error = T(0);   ///< same for the toes
    T max_pelvis_drop_error = T(0);       ///< max |(root height - root height') - weight * depth|
    /// Leg-frames (modified frames x 2 legs) whose signed knee flexion about the knee's hinge axis
    /// is negative (bent backwards) or above ik.max_flexion.
    std::size_t knee_flips = 0;
    T min_knee_flexion = std::numeric_limits<T>::infinity();   ///< over modified frames, radians
    T max_knee_flexion = -std::numeric_limits<T>::infinity();  ///< over modified frames, radians
    std::size_t clamped_legs = 0;    ///< leg-frames where the IK reach was limited (soft band or clamp)
    std::size_t clamped_frames = 0;  ///< frames with at least one such leg
    bool ceiling_requested = false;
    T ceiling = T(0);
    /// min over full-weight frames of (ceiling - head point height), metres; +inf without a ceiling.
    T min_head_clearance = std::numeric_limits<T>::infinity();
    /// min over full-weight frames of (ceiling - head joint height), metres; +inf without a ceiling.
    T min_head_joint_clearance = std::numeric_limits<T>::infinity();
    /// full-weight frames with clearance < ceiling_margin or head-joint clearance < head_joint_margin
    std::size_t ceiling_unmet_frames = 0;
    T max_spine_flexion = T(0);            ///< radians, the largest total flexion applied
};

/// The crouched clip, the per-frame weights and total spine flexion (radians), which legs had
/// their IK reach limited per frame (bit 0 left, bit 1 right), and the report.
template <class T>
struct CrouchResult {
    skeleton::Clip<T> clip;
    std::vector<T> weights;
    std::vector<T> spine_flexion;
    std::vector<unsigned char> clamped;
    CrouchReport<T> report;
};

/// Per-frame crouch weights in [0, 1] for a clip of `frames` frames of `frame_time` seconds, as
/// crouch_clip uses them (see CrouchOptions::segments, weights, lead/lag distances and the
/// blends). `root_path`: the root's world positions per frame (metres; only x and z are used),
/// needed when lead_distance or lag_distance is > 0 and there are segments. Throws
/// invalid_argument / dimension_error naming the option on bad input.
template <class T>
std::vector<T> crouch_weights(std::size_t frames, T frame_time, const CrouchOptions<T>& options,
                              std::span<const math::Vec3<T>> root_path = {}) {
    if (!options.weights.empty()) {
        if (options.weights.size() != frames)
            ENVMOTION_THROW(dimension_error, "crouch: option weights has " + std::to_string(options.weights.size()) +
                                                 " entries, expected one per frame (" + std::to_string(frames) + ")");
        for (std::size_t f = 0; f < frames; ++f)
            if (!(options.weights[f] >= T(0) && options.weights[f] <= T(1)))
                ENVMOTION_THROW(invalid_argument, "crouch: option weights[" + std::to_string(f) +
                                                      "]: expected a value in [0, 1], found " +
                                                      std::to_string(options.weights[f]));
        return options.weights;
    }
    if (options.segments.empty()) return std::vector<T>(frames, T(1));
    for (T b : {options.blend_in_seconds, options.blend_out_seconds})
        if (!(b >= T(0)) || !std::isfinite(b))
            ENVMOTION_THROW(invalid_argument, "crouch: blend seconds must be finite and >= 0, found " + std::to_string(b));
    for (T d : {options.lead_distance, options.lag_distance})
        if (!(d >= T(0)) || !std::isfinite(d))
            ENVMOTION_THROW(invalid_argument, "crouch: options lead_distance / lag_distance must be finite metres >= 0, found " +
                                                  std::to_string(d));
    const bool extend = options.lead_distance > T(0) || options.lag_distance > T(0);
    if (extend && root_path.size() != frames)
        ENVMOTION_THROW(dimension_error, "crouch: options lead_distance / lag_distance > 0 need the root path, one position per frame (" +
                                             std::to_string(frames) + "), found " + std::to_string(root_path.size()) +
                                             " (pass it to crouch_weights, or set both to 0)");
    auto step = [&](std::size_t f) {  // horizontal root travel between frames f and f + 1
        const math::Vec3<T> d = root_path[f + 1] - root_path[f];
        return std::hypot(d.x(), d.z());
    };
    std::vector<T> w(frames, T(0));
    auto smooth = [](T s) { return s <= T(0) ? T(0) : (s >= T(1) ? T(1) : s * s * (T(3) - T(2) * s)); };
    for (std::size_t k = 0; k < options.segments.size(); ++k) {
        CrouchSegment seg = options.segments[k];
        if (seg.first >= seg.end || seg.end > frames)
            ENVMOTION_THROW(invalid_argument, "crouch: segment " + std::to_string(k) + " = frames [" +
                                                  std::to_string(seg.first) + ", " + std::to_string(seg.end) +
                                                  "): expected first < end <= " + std::to_string(frames) + " (the clip's frames)");
        if (extend) {
            // Full depth from the earliest frame whose root is within lead_distance (path arc
            // length) of the segment's first frame, to the latest within lag_distance of its last.
            T travelled = T(0);
            while (seg.first > 0 && travelled + step(seg.first - 1) <= options.lead_distance) travelled += step(--seg.first);
            travelled = T(0);
            while (seg.end < frames && travelled + step(seg.end - 1) <= options.lag_distance) travelled += step(seg.end++ - 1);
        }
        for (std::size_t f = 0; f < frames; ++f) {
            T v;
            if (f >= seg.first && f < seg.end) {
                v = T(1);
            } else if (f < seg.first) {
                const T t = static_cast<T>(seg.first - f) * frame_time;
                v = options.blend_in_seconds > T(0) ? smooth(T(1) - t / options.blend_in_seconds) : T(0);
            } else {
                const T t = static_cast<T>(f - seg.end + 1) * frame_time;
                v = options.blend_out_seconds > T(0) ? smooth(T(1) - t / options.blend_out_seconds) : T(0);
            }
            w[f] = std::max(w[f], v);
        }
    }
    return w;
}

namespace detail {

template <class T>
std::size_t crouch_joint(const skeleton::Skeleton<T>& s, const std::string& name, const std::string& option) {
    if (auto j = s.find(name)) return *j;
    std::string names;
    for (std::size_t i = 0; i < s.size(); ++i) {
        if (i) names += ", ";
        names += s.name(i);
    }
    ENVMOTION_THROW(invalid_argument, "crouch: option " + option + ": joint '" + name +
                                          "' not found in the skeleton (joints: " + names + ")");
}

struct CrouchLeg {
    std::size_t upper, lower, foot;
    std::optional<std::size_t> toe;
};

template <class T>
CrouchLeg resolve_leg(const skeleton::Skeleton<T>& s, const LegJoints& l, const std::string& side) {
    CrouchLeg leg{crouch_joint(s, l.upper, side + ".upper"), crouch_joint(s, l.lower, side + ".lower"),
                  crouch_joint(s, l.foot, side + ".foot"), std::nullopt};
    if (!l.toe.empty()) leg.toe = crouch_joint(s, l.toe, side + ".toe");
    auto chain = [&](std::size_t child, std::size_t parent, const char* what) {
        if (s.parent(child) != static_cast<int>(parent))
            ENVMOTION_THROW(invalid_argument, "crouch: option " + side + ": expected " + what + " '" + s.name(child) +
                                                  "' to be a child of '" + s.name(parent) + "', its parent is " +
                                                  (s.parent(child) < 0 ? std::string("none")
                                                                       : "'" + s.name(static_cast<std::size_t>(s.parent(child))) + "'"));
    };
    chain(leg.lower, leg.upper, "lower");
    chain(leg.foot, leg.lower, "foot");
    if (leg.toe) chain(*leg.toe, leg.foot, "toe");
    if (leg.upper == 0) ENVMOTION_THROW(invalid_argument, "crouch: option " + side + ".upper must not be the root joint");
    return leg;
}

/// Mean axis x angle of the lower joint's local rotation over the clip, normalised: the knee's
/// hinge axis in its parent's (and its own) frame. Zero when the knee never bends.
template <class T>
math::Vec3<T> estimate_hinge(const skeleton::Clip<T>& clip, std::size_t lower) {
    math::Vec3<T> sum = math::Vec3<T>::Zero();
    for (std::size_t f = 0; f < clip.frames(); ++f) {
        const math::Quat<T> q = math::canonical(clip.rotations(f)[lower]);
        const T s = q.vec().norm();
        if (s < T(1e-12)) continue;
        const T angle = T(2) * std::atan2(s, q.w());
        sum += q.vec() / s * angle;
    }
    return sum.norm() > T(1e-9) * static_cast<T>(clip.frames() + 1) ? math::Vec3<T>(sum.normalized())
                                                                    : math::Vec3<T>::Zero();
}

/// Lateral (flexion) axis of a frame: world up x the root's heading forward (its +Z on the floor).
template <class T>
math::Vec3<T> lateral_axis(const math::Quat<T>& root_world) {
    math::Vec3<T> fwd = root_world * math::Vec3<T>::UnitZ();
    fwd.y() = T(0);
    if (fwd.norm() < T(1e-6)) {
        fwd = root_world * math::Vec3<T>::UnitY();
        fwd.y() = T(0);
    }
    if (fwd.norm() < T(1e-6)) fwd = math::Vec3<T>::UnitZ();
    return math::Vec3<T>::UnitY().cross(fwd.normalized()).normalized();
}

/// Signed flexion of a knee about its hinge: atan2((thigh x shin) . hinge, thigh . shin).
template <class T>
T signed_knee_flexion(const math::Vec3<T>& hip, const math::Vec3<T>& knee, const math::Vec3<T>& ankle,
                      const math::Vec3<T>& hinge_world) {
    const math::Vec3<T> b = (knee - hip).normalized(), s = (ankle - knee).normalized();
    return std::atan2(b.cross(s).dot(hinge_world), b.dot(s));
}

}  // namespace detail

/// A crouched version of `clip`, which must be in metres (skeleton::scaled; CMU: 0.056444) with
/// converter frames dropped (skeleton::drop_first_frame / drop_zero_frames). Per frame f with
/// weight w (crouch_weights):
///  1. the root's world position is lowered by w * depth along -Y (root rotation unchanged);
///  2. with a ceiling, the total flexion angle phi needed at full depth so the head point is at
///     or below ceiling - margin is found by bisection on forward kinematics (0 when the lowered
///     head already clears), and w * phi is split over the flexion joints, each turning about the
///     avatar's lateral axis (world up x heading forward) so the torso pitches forward;
///  3. each leg is re-solved with solve_two_bone_ik so the foot (ankle) reaches its original world
///     position, knee in the half-plane of its original forward direction (thigh x the knee's
///     hinge axis, estimated from the clip's knee rotations), then the foot's local rotation is
///     set so its world orientation is the original one (toe locals unchanged, so toes keep theirs).
/// Frames with w == 0 are copied unchanged. The output has the input's skeleton and timing and
/// writes as ordinary BVH. Throws invalid_argument naming the option for bad options or joint
/// names, and when the clip does not look like metres (leg length outside 0.2-3 m).
template <class T>
CrouchResult<T> crouch_clip(const skeleton::Clip<T>& clip, const CrouchOptions<T>& options) {
    const auto& s = clip.skeleton();
    const std::size_t J = clip.joints(), F = clip.frames();
    if (!(options.depth >= T(0)) || !std::isfinite(options.depth))
        ENVMOTION_THROW(invalid_argument, "crouch: option depth: expected a finite number >= 0 (metres), found " +
                                              std::to_string(options.depth));
    if (options.ceiling && !std::isfinite(*options.ceiling))
        ENVMOTION_THROW(invalid_argument, "crouch: option ceiling: expected a finite height in metres");
    if (!(options.ceiling_margin >= T(0)) || !std::isfinite(options.ceiling_margin))
        ENVMOTION_THROW(invalid_argument, "crouch: option ceiling_margin: expected a finite number >= 0, found " +
                                              std::to_string(options.ceiling_margin));
    if (!(options.head_joint_margin >= T(0)) || !std::isfinite(options.head_joint_margin))
        ENVMOTION_THROW(invalid_argument, "crouch: option head_joint_margin: expected a finite number >= 0, found " +
                                              std::to_string(options.head_joint_margin));
    if (!(options.max_spine_flexion >= T(0)) || !(options.max_spine_flexion <= math::pi<T>))
        ENVMOTION_THROW(invalid_argument, "crouch: option max_spine_flexion: expected radians in [0, pi], found " +
                                              std::to_string(options.max_spine_flexion));
    const detail::CrouchLeg legs[2] = {detail::resolve_leg(s, options.left, "left"),
                                       detail::resolve_leg(s, options.right, "right")};
    const std::size_t head = detail::crouch_joint(s, options.head_joint, "head_joint");
    const math::Vec3<T> head_local =
        options.head_use_end_site && s.has_end_site(head) ? s.end_site(head) : math::Vec3<T>::Zero();

    // Path root -> head and each path joint's cumulative flexion share.
    std::vector<std::size_t> path;
    for (int j = static_cast<int>(head); j >= 0; j = s.parent(static_cast<std::size_t>(j)))
        path.push_back(static_cast<std::size_t>(j));
    std::reverse(path.begin(), path.end());
    std::vector<T> own_share(J, T(0));
    T share_sum = T(0);
    for (const auto& fs : options.flexion) {
        const std::size_t j = detail::crouch_joint(s, fs.joint, "flexion");
        if (!(fs.share >= T(0)) || !std::isfinite(fs.share))
            ENVMOTION_THROW(invalid_argument, "crouch: option flexion: share of '" + fs.joint +
                                                  "': expected a finite number >= 0, found " + std::to_string(fs.share));
        if (std::find(path.begin(), path.end(), j) == path.end())
            ENVMOTION_THROW(invalid_argument, "crouch: option flexion: joint '" + fs.joint +
                                                  "' is not on the path from the root to head joint '" + s.name(head) + "'");
        own_share[j] += fs.share;
        share_sum += fs.share;
    }
    if (options.ceiling && !(share_sum > T(0)))
        ENVMOTION_THROW(invalid_argument, "crouch: option flexion: the shares must sum to more than 0 when a ceiling is set");
    std::vector<T> cum(path.size(), T(0));
    for (std::size_t k = 0; k < path.size(); ++k)
        cum[k] = (k ? cum[k - 1] : T(0)) + (share_sum > T(0) ? own_share[path[k]] / share_sum : T(0));

    std::vector<math::Vec3<T>> root_path(F);
    for (std::size_t f = 0; f < F; ++f) root_path[f] = clip.root_position(f);
    CrouchResult<T> out{clip, crouch_weights(F, clip.frame_time(), options, std::span<const math::Vec3<T>>(root_path)),
                        std::vector<T>(F, T(0)),
                        std::vector<unsigned char>(F, 0), {}};
    CrouchReport<T>& rep = out.report;
    rep.frames = F;
    rep.depth = options.depth;
    rep.ceiling_requested = options.ceiling.has_value();
    rep.ceiling = options.ceiling.value_or(T(0));

    // Hinge axes (knee frame) and a sanity check of the units.
    math::Vec3<T> hinge[2];
    for (int side = 0; side < 2; ++side) {
        hinge[side] = detail::estimate_hinge(clip, legs[side].lower);
        const T leg_len = s.offset(legs[side].lower).norm() + s.offset(legs[side].foot).norm();
        if (!(leg_len > T(0.2) && leg_len < T(3)))
            ENVMOTION_THROW(invalid_argument, "crouch: leg '" + s.name(legs[side].upper) + "' is " + std::to_string(leg_len) +
                                                  " long (thigh + shin); expected 0.2-3 metres: scale the clip to metres first "
                                                  "(skeleton::scaled, 0.056444 for CMU units)");
    }

    std::vector<math::Transform<T>> w0(J), w1(J);
    const T target_height = options.ceiling.value_or(T(0)) - options.ceiling_margin;
    for (std::size_t f = 0; f < F; ++f) {
        const T w = out.weights[f];
        if (w <= T(0)) continue;
        ++rep.modified_frames;
        if (w >= T(1)) ++rep.full_frames;
        auto rot = out.clip.rotations(f);
        auto tr = out.clip.translations(f);
        skeleton::forward_kinematics(s, clip.rotations(f), clip.translations(f), std::span<math::Transform<T>>(w0));

        // 1. Pelvis.
        tr[0].y() -= w * options.depth;

        // 2. Spine / neck flexion.
        if (options.ceiling) {
            const math::Vec3<T> axis = detail::lateral_axis(w0[0].rotation);
            const math::Vec3<T> drop_full(T(0), -options.depth, T(0));
            // How far (metres) the head point is above ceiling - margin, or the head joint above
            // ceiling - head_joint_margin, whichever is more, at total flexion phi and full depth.
            auto head_height = [&](T phi) {
                math::Vec3<T> pos = w0[path[0]].translation + drop_full;
                math::Quat<T> r = math::Quat<T>(Eigen::AngleAxis<T>(phi * cum[0], axis)) * w0[path[0]].rotation;
                for (std::size_t k = 1; k < path.size(); ++k) {
                    pos += r * clip.translations(f)[path[k]];
                    r = math::Quat<T>(Eigen::AngleAxis<T>(phi * cum[k], axis)) * w0[path[k]].rotation;
                }
                return std::max((pos + r * head_local).y(), pos.y() + options.head_joint_margin - options.ceiling_margin);
            };
            T phi = T(0);
            if (head_height(T(0)) > target_height) {
                T lo = T(0), hi = options.max_spine_flexion;
                if (head_height(hi) > target_height) {
                    phi = hi;
                } else {
                    for (int it = 0; it < 60; ++it) {
                        const T m = T(0.5) * (lo + hi);
                        (head_height(m) > target_height ? lo : hi) = m;
                    }
                    phi = hi;
                }
            }
            const T applied = w * phi;
            out.spine_flexion[f] = applied;
            rep.max_spine_flexion = std::max(rep.max_spine_flexion, applied);
            if (applied > T(0)) {
                math::Quat<T> parent_new = math::Quat<T>::Identity();
                for (std::size_t k = 0; k < path.size(); ++k) {
                    const std::size_t j = path[k];
                    const math::Quat<T> world_new =
                        math::Quat<T>(Eigen::AngleAxis<T>(applied * cum[k], axis)) * w0[j].rotation;
                    rot[j] = (k == 0 ? world_new : math::Quat<T>(parent_new.conjugate() * world_new)).normalized();
                    parent_new = world_new;
                }
            }
        }

        // 3. Legs.
        skeleton::forward_kinematics(s, std::span<const math::Quat<T>>(rot), std::span<const math::Vec3<T>>(tr),
                                     std::span<math::Transform<T>>(w1));
        bool frame_clamped = false;
        for (int side = 0; side < 2; ++side) {
            const auto& leg = legs[side];
            const std::size_t pj = static_cast<std::size_t>(s.parent(leg.upper));
            math::Vec3<T> pole = math::Vec3<T>::Zero();
            if (hinge[side].squaredNorm() > T(0))
                pole = (w0[leg.lower].translation - w0[leg.upper].translation).cross(w0[leg.upper].rotation * hinge[side]);
            if (pole.norm() < T(1e-9)) {
                pole = w0[0].rotation * math::Vec3<T>::UnitZ();
            }
            const auto r = skeleton::solve_two_bone_ik(w1[leg.upper].translation, w1[leg.lower].translation,
                                                       w1[leg.foot].translation, w0[leg.foot].translation, pole,
                                                       options.ik);
            if (r.clamped()) {
                ++rep.clamped_legs;
                frame_clamped = true;
                out.clamped[f] = static_cast<unsigned char>(out.clamped[f] | (1u << side));
            }
            skeleton::two_bone_ik_locals(r, w1[pj].rotation, w1[leg.upper].rotation, w1[leg.lower].rotation,
                                         rot[leg.upper], rot[leg.lower]);
            const math::Quat<T> lower_world = r.lower_delta * w1[leg.lower].rotation;
            rot[leg.foot] = (lower_world.conjugate() * w0[leg.foot].rotation).normalized();
        }
        if (frame_clamped) ++rep.clamped_frames;
    }

    // Measure the output against the input by FK.
    const skeleton::Clip<T>& result = out.clip;
    for (std::size_t f = 0; f < F; ++f) {
        const T w = out.weights[f];
        skeleton::forward_kinematics(s, clip.rotations(f), clip.translations(f), std::span<math::Transform<T>>(w0));
        skeleton::forward_kinematics(s, result.rotations(f), result.translations(f), std::span<math::Transform<T>>(w1));
        rep.max_pelvis_drop_error = std::max(
            rep.max_pelvis_drop_error, std::abs((w0[0].translation.y() - w1[0].translation.y()) - w * options.depth));
        for (int side = 0; side < 2; ++side) {
            const auto& leg = legs[side];
            rep.max_foot_position_error =
                std::max(rep.max_foot_position_error, (w1[leg.foot].translation - w0[leg.foot].translation).norm());
            rep.max_foot_orientation_error = std::max(
                rep.max_foot_orientation_error, math::geodesic_angle(w0[leg.foot].rotation, w1[leg.foot].rotation));
            if (leg.toe)
                rep.max_toe_orientation_error = std::max(
                    rep.max_toe_orientation_error, math::geodesic_angle(w0[*leg.toe].rotation, w1[*leg.toe].rotation));
            if (w > T(0) && hinge[side].squaredNorm() > T(0)) {
                const T flex = detail::signed_knee_flexion(w1[leg.upper].translation, w1[leg.lower].translation,
                                                           w1[leg.foot].translation, w1[leg.upper].rotation * hinge[side]);
                rep.min_knee_flexion = std::min(rep.min_knee_flexion, flex);
                rep.max_knee_flexion = std::max(rep.max_knee_flexion, flex);
                if (flex < T(-1e-6) || flex > options.ik.max_flexion + T(1e-6)) ++rep.knee_flips;
            }
        }
        if (options.ceiling && w >= T(1)) {
            const T clearance = *options.ceiling - w1[head].apply(head_local).y();
            const T joint_clearance = *options.ceiling - w1[head].translation.y();
            rep.min_head_clearance = std::min(rep.min_head_clearance, clearance);
            rep.min_head_joint_clearance = std::min(rep.min_head_joint_clearance, joint_clearance);
            if (clearance < options.ceiling_margin - T(1e-9) || joint_clearance < options.head_joint_margin - T(1e-9))
                ++rep.ceiling_unmet_frames;
        }
    }
    if (rep.modified_frames == 0) rep.min_knee_flexion = rep.max_knee_flexion = T(0);
    return out;
}

/// A run of low-posture frames [first, end) and the lowest head height in it (metres).
template <class T>
struct LowPostureSegment {
    std::size_t first = 0;
    std::size_t end = 0;
    T min_head_height = T(0);
};

/// Per-frame labels of real low postures: low[f] = 1 when the head joint's world height (metres,
/// +Y, the clip's own floor) is below the threshold; head_height[f] that height; segments the
/// maximal runs of low frames.
template <class T>
struct LowPostureLabels {
    std::vector<unsigned char> low;
    std::vector<T> head_height;
    std::vector<LowPostureSegment<T>> segments;
    std::size_t low_frames = 0;
};

/// Labels the frames of `clip` (metres, converter frames dropped) whose `head_joint` world height
/// is below `head_height_threshold` metres (e.g. CMU 01_05 / 01_13 "go under"). Throws
/// invalid_argument for a non-finite threshold or an unknown joint.
template <class T>
LowPostureLabels<T> label_low_postures(const skeleton::Clip<T>& clip, T head_height_threshold,
                                       const std::string& head_joint = "Head") {
    if (!std::isfinite(head_height_threshold))
        ENVMOTION_THROW(invalid_argument, "label_low_postures: head_height_threshold must be a finite height in metres");
    const std::size_t head = detail::crouch_joint(clip.skeleton(), head_joint, "head_joint");
    LowPostureLabels<T> out;
    out.low.assign(clip.frames(), 0);
    out.head_height.assign(clip.frames(), T(0));
    std::vector<math::Vec3<T>> pos(clip.joints());
    std::vector<math::Quat<T>> scratch(clip.joints());
    for (std::size_t f = 0; f < clip.frames(); ++f) {
        skeleton::world_positions(clip.skeleton(), clip.rotations(f), clip.translations(f),
                                  std::span<math::Vec3<T>>(pos), std::span<math::Quat<T>>(scratch));
        const T h = pos[head].y();
        out.head_height[f] = h;
        if (h < head_height_threshold) {
            out.low[f] = 1;
            ++out.low_frames;
            if (out.segments.empty() || out.segments.back().end != f) out.segments.push_back({f, f, h});
            auto& seg = out.segments.back();
            seg.end = f + 1;
            seg.min_head_height = std::min(seg.min_head_height, h);
        }
    }
    return out;
}

}  // namespace envmotion::dataset

#endif
