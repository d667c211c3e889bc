// runtime::FootLock: per-foot contact (the model's or estimated), planted feet locked in the world, legs re-solved by two-bone IK.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_FOOT_LOCK_HPP
#define ENVMOTION_RUNTIME_FOOT_LOCK_HPP

#include <envmotion/math/quat.hpp>
#include <envmotion/math/transform.hpp>
#include <envmotion/math/vec3.hpp>
#include <envmotion/skeleton/skeleton.hpp>
#include <envmotion/skeleton/two_bone_ik.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <limits>
#include <span>

namespace envmotion::runtime {

/// One leg of a skeleton: hip joint (upper, e.g. LeftUpLeg), knee (lower, LeftLeg), ankle (foot,
/// LeftFoot) and toe (LeftToeBase; npos = none). lower's parent is upper, foot's is lower, toe's
/// is foot. Joints [upper, subtree_end) are upper's subtree (depth-first order).
struct LegChain {
    static constexpr std::size_t npos = static_cast<std::size_t>(-1);
    std::size_t upper = npos, lower = npos, foot = npos, toe = npos;
    std::size_t subtree_end = 0;
    float length = 0.0f;  ///< thigh + shin (rest offsets), metres
    bool valid() const noexcept { return foot != npos; }

    /// The leg ending at joint `foot_name` (its parent is the knee, the knee's parent the hip;
    /// `toe_name` is used when it is a child of the foot). Invalid (foot == npos) when the
    /// skeleton has no such chain below the root.
    static LegChain find(const skeleton::Skeleton<float>& s, const char* foot_name, const char* toe_name) noexcept {
        LegChain c;
        const auto f = s.find(foot_name);
        if (!f || s.parent(*f) <= 0) return c;
        const auto lower = static_cast<std::size_t>(s.parent(*f));
        if (s.parent(lower) <= 0) return c;
        c.foot = *f;
        c.lower = lower;
        c.upper = static_cast<std::size_t>(s.parent(lower));
        if (const auto t = s.find(toe_name); t && s.parent(*t) == static_cast<int>(*f)) c.toe = *t;
        c.subtree_end = c.upper + 1;
        while (c.subtree_end < s.size()) {
            int p = s.parent(c.subtree_end);
            while (p > static_cast<int>(c.upper)) p = s.parent(static_cast<std::size_t>(p));
            if (p != static_cast<int>(c.upper)) break;
            ++c.subtree_end;
        }
        c.length = s.offset(c.lower).norm() + s.offset(c.foot).norm();
        return c;
    }
};

namespace detail {

/// world[j] = world[parent(j)] * (rotations[j], translations[j]) for j in [first, end): forward
/// kinematics of a subtree whose ancestors' world transforms are current. noexcept.
inline void forward_kinematics_range(const skeleton::Skeleton<float>& s, std::span<const math::Quat<float>> rotations,
                                     std::span<const math::Vec3<float>> translations, std::span<math::Transform<float>> world,
                                     std::size_t first, std::size_t end) noexcept {
    for (std::size_t j = first; j < end; ++j) {
        const math::Transform<float> local{rotations[j], translations[j]};
        const int p = s.parent(j);
        world[j] = p < 0 ? local : world[static_cast<std::size_t>(p)] * local;
    }
}

/// Knee pole for re-solving a leg: the part of hip->knee perpendicular to hip->ankle (the side
/// the knee is bent to), plus a small push along the foot's horizontal forward direction so a
/// nearly straight leg bends forward rather than by rounding noise. World frame.
inline math::Vec3<float> knee_pole(const math::Vec3<float>& hip, const math::Vec3<float>& knee, const math::Vec3<float>& ankle,
                                   const math::Vec3<float>& toe, float thigh) noexcept {
    const math::Vec3<float> axis = ankle - hip;
    const float n = axis.norm();
    math::Vec3<float> v = knee - hip;
    if (n > 1e-6f) v -= axis * (v.dot(axis) / (n * n));
    math::Vec3<float> fwd = toe - ankle;
    fwd.y() = 0.0f;
    const float fn = fwd.norm();
    if (fn > 1e-6f) v += fwd * (0.05f * thigh / fn);
    return v;
}

/// Re-solves leg `c`'s local rotations so its ankle reaches `ankle_target` (world, metres) with
/// the knee on the side `pole` gives, and sets the ankle's (and toe's) local rotation so their
/// world rotations become `foot_world` / `toe_world`. Reads the leg's current world transforms;
/// leaves them as they were (solve_leg updates them). noexcept.
inline skeleton::IkClamp solve_leg_rotations(const skeleton::Skeleton<float>& s, const LegChain& c, std::span<math::Quat<float>> rotations,
                                             std::span<const math::Transform<float>> world, const math::Vec3<float>& ankle_target,
                                             const math::Quat<float>& foot_world, const math::Quat<float>& toe_world,
                                             const math::Vec3<float>& pole, const skeleton::TwoBoneIkOptions<float>& ik) noexcept {
    const auto r = skeleton::solve_two_bone_ik<float>(world[c.upper].translation, world[c.lower].translation, world[c.foot].translation,
                                                      ankle_target, pole, ik);
    const std::size_t parent = static_cast<std::size_t>(s.parent(c.upper));
    skeleton::two_bone_ik_locals<float>(r, world[parent].rotation, world[c.upper].rotation, world[c.lower].rotation, rotations[c.upper],
                                        rotations[c.lower]);
    const math::Quat<float> lower_world = world[parent].rotation * rotations[c.upper] * rotations[c.lower];
    rotations[c.foot] = (lower_world.conjugate() * foot_world).normalized();
    if (c.toe != LegChain::npos) rotations[c.toe] = (foot_world.conjugate() * toe_world).normalized();
    return r.clamp;
}

/// solve_leg_rotations, then the leg's subtree in `world` updated. noexcept.
inline skeleton::IkClamp solve_leg(const skeleton::Skeleton<float>& s, const LegChain& c, std::span<math::Quat<float>> rotations,
                                   std::span<const math::Vec3<float>> translations, std::span<math::Transform<float>> world,
                                   const math::Vec3<float>& ankle_target, const math::Quat<float>& foot_world,
                                   const math::Quat<float>& toe_world, const math::Vec3<float>& pole,
                                   const skeleton::TwoBoneIkOptions<float>& ik) noexcept {
    const auto clamp = solve_leg_rotations(s, c, rotations, world, ankle_target, foot_world, toe_world, pole, ik);
    forward_kinematics_range(s, rotations, translations, world, c.upper, c.subtree_end);
    return clamp;
}

/// A leg's foot as forward kinematics left it: ankle and toe positions, foot and toe world
/// rotations (the toe's are the ankle's when the leg has no toe joint), and its lowest point.
struct FootWorld {
    math::Vec3<float> ankle, toe;
    math::Quat<float> foot_rot, toe_rot;
    const math::Vec3<float>& low() const noexcept { return toe.y() < ankle.y() ? toe : ankle; }
};
inline FootWorld foot_world(const LegChain& c, std::span<const math::Transform<float>> world) noexcept {
    const bool has_toe = c.toe != LegChain::npos;
    const math::Vec3<float> ankle = world[c.foot].translation;
    const math::Quat<float> foot_rot = world[c.foot].rotation;
    return {ankle, has_toe ? world[c.toe].translation : ankle, foot_rot, has_toe ? world[c.toe].rotation : foot_rot};
}

/// The angle (radians, [0, pi]) between the horizontal directions of `a` and `b` (world +Y up);
/// 0 when either is vertical.
inline float heading_between(const math::Vec3<float>& a, const math::Vec3<float>& b) noexcept {
    const float cross = a.z() * b.x() - a.x() * b.z(), dot = a.x() * b.x() + a.z() * b.z();
    return cross == 0.0f && dot == 0.0f ? 0.0f : std::abs(std::atan2(cross, dot));
}

inline float smoothstep01(float x) noexcept {
    x = std::clamp(x, 0.0f, 1.0f);
    return x * x * (3.0f - 2.0f * x);
}

}  // namespace detail

/// Options of the foot lock (DriverOptions::foot_lock). Metres, seconds, m/s; world +Y up.
struct FootLockOptions {
    bool enabled = true;
    /// Contact from the model's contact outputs (values in [0, 1]): on above contact_on, off
    /// below contact_off (hysteresis).
    float contact_on = 0.6f;
    float contact_off = 0.4f;
    /// Kinematic estimate (models without contact outputs), on the predicted motion: a foot is
    /// planted when its lowest joint (ankle or toe) is less than height_on above the ground
    /// reference and moves horizontally slower than speed_on; it lifts when that joint rises
    /// above height_off or moves faster than speed_off. The ground reference is the lowest foot
    /// joint seen, rising at most ground_rise m/s (the network's feet float anywhere in the
    /// ground clamp's 0 - 10 cm band; this follows where its stance foot actually is).
    float height_on = 0.035f;
    float height_off = 0.06f;
    float ground_rise = 0.05f;
    float speed_on = 0.8f;
    float speed_off = 1.6f;
    /// Frames over which a lock blends in after contact starts and out after it ends (the lock
    /// weight follows a smoothstep over k / frames; 0 = switch at once).
    int blend_in_frames = 2;
    int blend_out_frames = 5;
    /// Release early when the hip is farther than max_stretch x (thigh + shin) from the locked
    /// ankle, or the root (horizontally) farther than max_root_distance from it: the foot then
    /// steps to the predicted position and plants again there if it is still in contact (the
    /// network's stride is shorter than the path's: the foot keeps up by stepping rather than
    /// sliding). The step takes step_frames frames (0.2 s at 30 fps; 0: blend_out_frames); with u its progress
    /// (0 -> 1), the ankle rises on the arc 4 u (1 - u) x step_height and travels towards the
    /// predicted position along a smoothstep over u in [step_lift_share, 1 - step_lift_share]
    /// (at most 0.45): it leaves the ground and lands vertically, as a foot does at toe-off and
    /// heel strike, instead of setting off along the ground. step_lift_share 0 = the earlier
    /// step: travel = 1 - w and lift 4 w (1 - w) x step_height, w the lock weight.
    /// step_land: while the foot is in contact, the step's last frames (u >= 1 - step_lift_share,
    /// where the travel is done) come down over the point the travel reached, fixed in the world,
    /// and the foot is locked there at once (weight 1, no blend-in). Without it the descent and
    /// the new lock's blend-in follow the network's foot, which glides along the ground at the
    /// path's speed when the network's stride is short: the landing foot slid there (recorded
    /// input, stop 29: skating 5.7 -> 3.0 % with step_land and step_lift_share 0.2, docs/runtime.md).
    float max_stretch = 1.0f;
    float max_root_distance = 0.6f;
    /// Release with the same step when the locked ankle is farther than max_drift (horizontally,
    /// metres) from where the network puts the ankle this frame: the planted foot then follows the
    /// network's stance in steps of at most this length (a standing body shifts its feet by
    /// stepping) instead of holding a landing spot the network has moved away from — the lock's
    /// deviation from the predicted leg stays bounded. Only while the other foot is fully locked
    /// (the body stands on it during the step). 0 = off.
    float max_drift = 0.0f;
    /// The same for the foot's heading: step when the locked foot (ankle -> toe, horizontal) is
    /// turned more than max_turn (radians) from the network's foot (a body that turns on the
    /// spot re-plants its feet). Legs without a toe joint skip it. 0 = off.
    float max_turn = 0.0f;
    /// In single support (the other foot not fully locked) a fully locked foot follows the
    /// network's ankle on a leash: when that is farther than follow_radius (horizontally,
    /// metres) from the lock, the lock moves towards it by at most follow_speed (m/s). Where the
    /// network puts its stance foot moves as the stance goes on (its stride is not the path's);
    /// the planted foot creeps after it at the speed of a rolling foot, well under a skating
    /// one's, instead of holding the landing spot until the leg is stretched. Inside the radius,
    /// and in double support (a standing body; max_drift steps there), it holds still. Applied
    /// before heel-off and the release tests. 0 = off.
    float follow_speed = 0.0f;
    float follow_radius = 0.0f;
    /// While a foot is locked, its held ankle comes down with the network's ankle: each frame
    /// its height becomes the predicted ankle's where that is lower (never higher; the
    /// horizontal position stays where it landed). The model's contact value crosses
    /// contact_on a frame or two before its heel is down, the ankle still some centimetres
    /// above where it stands in stance; held at that height through the stance, the leg is
    /// shorter than the network's by that much and its knee, near full extension, bends
    /// forward several centimetres more (a CMU walk, 07_04: 3 cm high, knee 13 cm off in
    /// mid-stance; docs/runtime.md "Foot lock"). false = the landing height is held.
    bool settle = true;
    /// How a lock blends in (after landing) and out (after contact ends, not a catch-up step):
    /// false = the ankle target moves between the network's ankle and the lock by the weight and
    /// the leg is solved towards it; true = the leg is solved towards the lock itself and its
    /// local rotations (hip, knee, ankle, toe) are slerped from the network's by the weight. The
    /// target blend slides the ankle along the straight line from the lock to the network's
    /// (swing) foot, over the ground, with a knee the two-bone solution sets from that distance
    /// alone (near full extension a small change of it swings the knee a long way); blending
    /// the angles swings the foot off the ground on the arc the leg's joints give, as a foot
    /// leaves the ground at toe-off. A catch-up step (after a forced release) keeps its arc.
    bool blend_rotations = false;
    int step_frames = 6;
    float step_lift_share = 0.2f;
    bool step_land = true;
    /// Heel-off: a locked foot whose leg would be stretched beyond heel_off_stretch x (thigh +
    /// shin) pivots about its locked toe joint (the heel rises, the ball of the foot stays where
    /// it landed, as at the end of a real stance), by the smallest angle up to heel_off_max_angle
    /// (radians) that brings the hip within reach; only when that is not enough does max_stretch
    /// release the lock. Legs without a toe joint skip it. false = off (the foot stays flat
    /// until a forced release).
    bool heel_off = true;
    float heel_off_stretch = 0.97f;
    /// With heel_off_follow > 0 the heel rises until the leg is as extended as the network's own
    /// (hip -> predicted ankle), up to heel_off_follow x (thigh + shin), where that is straighter
    /// than heel_off_stretch: in late stance the network (and the mocap) straighten the knee,
    /// which a fixed 0.97 held bent by 10 cm. 0 = off (heel_off_stretch only).
    float heel_off_follow = 0.0f;
    float heel_off_max_angle = 1.0f;
    float step_height = 0.06f;
    /// With the model's contact values: when neither foot is in contact by them, the lower foot
    /// counts as planted if it rests on the ground: the kinematic estimate above finds it so, or
    /// it is within height_on of the ground reference and slower than support_fallback_speed. A
    /// walking body is always supported; a model that misses a contact (both values low while a
    /// foot rests on the ground) would let that foot slide.
    bool support_fallback = true;
    /// The fallback also takes the lower foot when it is within height_on of the ground
    /// reference and slower than this (m/s), although the kinematic estimate's speed_on says it
    /// moves: a foot that glides along the ground with the root is not swinging (a swing foot
    /// passes the ground at 2-3x the walking speed, and the other foot then stands).
    float support_fallback_speed = 2.0f;
    /// A foot in a catch-up step (after a forced release) supports nothing, whatever the model's
    /// contact value says: the fallback then plants the other foot if it rests on the ground.
    /// (Recorded input: the network often keeps one foot "in contact" and lets the other glide
    /// with the root; without this the body stood on neither while the first one stepped.)
    bool support_during_step = true;
    /// A foot that is not planted is kept at least swing_clearance above the lowest point (ankle
    /// or toe) of a planted one, in proportion to the planted foot's lock weight: the ground is
    /// where the stance foot stands, and the network's swing foot, whose height it does not
    /// know exactly, would otherwise sweep below it. 0 = off (negative disables it too).
    float swing_clearance = 0.01f;
    /// Toe-off: a foot whose contact ends while its lock is farther than release_step_distance
    /// (horizontally, metres) from the network's ankle leaves on the catch-up step's arc (up
    /// first, then across; FootLockOptions::step_lift_share, step_height) over blend_out_frames,
    /// its ankle at least the arc's height over where it stood, instead of blending across the
    /// ground. The model's contact value falls at about the other foot's heel strike, when the
    /// network often still has this foot's toe on the ground centimetres from the lock: a plain
    /// blend slid the toe there while it was the lower one (a subject held out of training, stop
    /// 43: 71 of its 97 skating frames, the network's toe a median 6 cm from the lock). 0 = off.
    float release_step_distance = 0.0f;
    skeleton::TwoBoneIkOptions<float> ik{};
    /// Where the model declares foot-lock settings it was tuned with (metadata `extra.foot_lock`,
    /// DriverModel::foot_lock), a driver runs the declared fields in place of these while this
    /// is on; the fields the model does not declare are taken from here. Off: these as given.
    bool use_model_settings = true;
};

/// A FootLockOptions field by its C++ name, as a model file declares it (metadata
/// `extra.foot_lock`, `envmotion nn foot-lock`): its kind and the values it is defined for.
struct FootLockField {
    enum class Kind { real, integer, boolean };
    const char* name;
    Kind kind;
    double lo, hi;  ///< inclusive range (real and integer fields)
    float FootLockOptions::*real;
    int FootLockOptions::*integer;
    bool FootLockOptions::*boolean;

    double get(const FootLockOptions& o) const noexcept {
        return kind == Kind::real ? static_cast<double>(o.*real) : kind == Kind::integer ? static_cast<double>(o.*integer) : (o.*boolean ? 1.0 : 0.0);
    }
    /// Sets the field from `v` (already checked against the range; booleans: v != 0).
    void set(FootLockOptions& o, double v) const noexcept {
        if (kind == Kind::real) o.*real = static_cast<float>(v);
        else if (kind == Kind::integer) o.*integer = static_cast<int>(v);
        else o.*boolean = v != 0.0;
    }
};

namespace detail {
constexpr FootLockField fl_real(const char* n, double lo, double hi, float FootLockOptions::*m) noexcept {
    return {n, FootLockField::Kind::real, lo, hi, m, nullptr, nullptr};
}
constexpr FootLockField fl_int(const char* n, double lo, double hi, int FootLockOptions::*m) noexcept {
    return {n, FootLockField::Kind::integer, lo, hi, nullptr, m, nullptr};
}
constexpr FootLockField fl_bool(const char* n, bool FootLockOptions::*m) noexcept { return {n, FootLockField::Kind::boolean, 0, 1, nullptr, nullptr, m}; }
}  // namespace detail

/// Every FootLockOptions field a model may declare (all but `enabled`, `use_model_settings` and
/// `ik`), in declaration order; bit k of DeclaredFootLock::fields is entry k.
inline constexpr FootLockField foot_lock_fields[] = {
    detail::fl_real("contact_on", 0.0, 1.0, &FootLockOptions::contact_on),
    detail::fl_real("contact_off", 0.0, 1.0, &FootLockOptions::contact_off),
    detail::fl_real("height_on", 0.0, 0.5, &FootLockOptions::height_on),
    detail::fl_real("height_off", 0.0, 0.5, &FootLockOptions::height_off),
    detail::fl_real("ground_rise", 0.0, 10.0, &FootLockOptions::ground_rise),
    detail::fl_real("speed_on", 0.0, 100.0, &FootLockOptions::speed_on),
    detail::fl_real("speed_off", 0.0, 100.0, &FootLockOptions::speed_off),
    detail::fl_int("blend_in_frames", 0, 60, &FootLockOptions::blend_in_frames),
    detail::fl_int("blend_out_frames", 0, 60, &FootLockOptions::blend_out_frames),
    detail::fl_real("max_stretch", 0.5, 2.0, &FootLockOptions::max_stretch),
    detail::fl_real("max_root_distance", 0.05, 5.0, &FootLockOptions::max_root_distance),
    detail::fl_real("max_drift", 0.0, 5.0, &FootLockOptions::max_drift),
    detail::fl_real("max_turn", 0.0, 3.14159265358979, &FootLockOptions::max_turn),
    detail::fl_real("follow_speed", 0.0, 5.0, &FootLockOptions::follow_speed),
    detail::fl_real("follow_radius", 0.0, 5.0, &FootLockOptions::follow_radius),
    detail::fl_bool("settle", &FootLockOptions::settle),
    detail::fl_bool("blend_rotations", &FootLockOptions::blend_rotations),
    detail::fl_int("step_frames", 0, 60, &FootLockOptions::step_frames),
    detail::fl_real("step_lift_share", 0.0, 0.45, &FootLockOptions::step_lift_share),
    detail::fl_bool("step_land", &FootLockOptions::step_land),
    detail::fl_bool("heel_off", &FootLockOptions::heel_off),
    detail::fl_real("heel_off_stretch", 0.5, 2.0, &FootLockOptions::heel_off_stretch),
    detail::fl_real("heel_off_follow", 0.0, 1.0, &FootLockOptions::heel_off_follow),
    detail::fl_real("heel_off_max_angle", 0.0, 3.14159265358979, &FootLockOptions::heel_off_max_angle),
    detail::fl_real("step_height", 0.0, 0.5, &FootLockOptions::step_height),
    detail::fl_bool("support_fallback", &FootLockOptions::support_fallback),
    detail::fl_real("support_fallback_speed", 0.0, 100.0, &FootLockOptions::support_fallback_speed),
    detail::fl_bool("support_during_step", &FootLockOptions::support_during_step),
    detail::fl_real("swing_clearance", 0.0, 0.5, &FootLockOptions::swing_clearance),
    detail::fl_real("release_step_distance", 0.0, 5.0, &FootLockOptions::release_step_distance),
};
static_assert(std::size(foot_lock_fields) <= 32, "DeclaredFootLock::fields has 32 bits");

/// The foot-lock settings a model declares (DriverModel::foot_lock): `values` holds them over
/// FootLockOptions' defaults, bit k of `fields` says foot_lock_fields[k] is declared.
struct DeclaredFootLock {
    FootLockOptions values{};
    std::uint32_t fields = 0;

    bool declares(std::size_t k) const noexcept { return k < 32 && ((fields >> k) & 1u) != 0; }
    /// `o` with the declared fields replaced by the model's (the others, `enabled` and
    /// `use_model_settings` kept). noexcept, no allocation.
    FootLockOptions applied_to(FootLockOptions o) const noexcept {
        for (std::size_t k = 0; k < std::size(foot_lock_fields); ++k)
            if (declares(k)) foot_lock_fields[k].set(o, foot_lock_fields[k].get(values));
        return o;
    }
};

/// What the foot lock did in one frame, per foot (0 left, 1 right).
struct FootLockFrame {
    std::array<float, 2> contact{};  ///< the contact value used: the model's, or the estimate (0 / 1)
    std::array<float, 2> weight{};   ///< lock weight applied (0 = the network's foot, 1 = fully locked)
    std::uint32_t locked = 0;        ///< bit s: foot s was locked (weight > 0) this frame
    std::uint32_t released = 0;      ///< bit s: foot s's lock was released by over-stretch / distance this frame
    std::uint32_t lifted = 0;        ///< bit s: foot s was raised above the planted foot (swing_clearance)
    std::uint32_t heel_off = 0;      ///< bit s: foot s's locked heel was raised about its toe (FootLockOptions::heel_off)
};

/// Locks planted feet. Per foot: a contact state (hysteresis on the model's contact value, or
/// the kinematic estimate of FootLockOptions); when contact starts (or a forced release's step
/// has ended with the foot still in contact), the ankle's world position
/// and the foot's and toe's world rotations are recorded where the foot landed (the blended
/// output at that frame, so a lock that starts during another's blend-out does not jump; its
/// height then comes down with the network's ankle, FootLockOptions::settle); while locked, the leg is re-solved with skeleton::solve_two_bone_ik so the ankle reaches
/// lerp(predicted, locked, weight), the knee on the side the network bent it (pole from the
/// predicted knee: no flips), the foot and toe re-oriented by slerp(predicted, locked, weight).
/// Built from a skeleton once; apply() is noexcept and allocation-free.
class FootLock {
public:
    FootLock() = default;
    explicit FootLock(const skeleton::Skeleton<float>& s) noexcept
        : legs_{LegChain::find(s, "LeftFoot", "LeftToeBase"), LegChain::find(s, "RightFoot", "RightToeBase")} {}

    bool valid() const noexcept { return legs_[0].valid() && legs_[1].valid(); }
    const LegChain& leg(std::size_t side) const noexcept { return legs_[side]; }
    void reset() noexcept {
        state_ = {};
        have_ground_ = false;
    }

    /// One frame on a pose whose `world` is current (after ground contact). `model_contact`:
    /// the model's two contact values (left, right), or empty for the kinematic estimate.
    /// `root`: the root's world position. Changes the legs' local rotations and their subtrees'
    /// world transforms in place. noexcept, no allocation.
    FootLockFrame apply(const skeleton::Skeleton<float>& s, std::span<math::Quat<float>> rotations,
                        std::span<const math::Vec3<float>> translations, std::span<math::Transform<float>> world, float floor,
                        std::span<const float> model_contact, float fps, const FootLockOptions& o) noexcept {
        FootLockFrame out;
        if (!valid()) return out;
        // Ground reference for the kinematic estimate: the lowest foot joint, rising slowly.
        float lowest = std::numeric_limits<float>::infinity();
        for (const LegChain& c : legs_) {
            lowest = std::min(lowest, world[c.foot].translation.y() - floor);
            if (c.toe != LegChain::npos) lowest = std::min(lowest, world[c.toe].translation.y() - floor);
        }
        ground_ref_ = have_ground_ ? std::min(ground_ref_ + o.ground_rise / fps, lowest) : lowest;
        have_ground_ = true;
        // 1. Contact: the model's (hysteresis) or the kinematic estimate, per foot.
        for (std::size_t side = 0; side < 2; ++side) {
            const LegChain& c = legs_[side];
            Leg& st = state_[side];
            const math::Vec3<float> low = detail::foot_world(c, world).low();
            float speed = 0.0f;
            if (st.have_prev) speed = std::hypot(low.x() - st.prev_low.x(), low.z() - st.prev_low.z()) * fps;
            st.prev_low = low;
            st.have_prev = true;
            const float h = low.y() - floor - ground_ref_;
            st.kinematic = st.kinematic ? !(h > o.height_off || speed > o.speed_off) : (h < o.height_on && speed < o.speed_on);
            st.low_height = low.y();
            st.resting = st.kinematic || (h < o.height_on && speed < o.support_fallback_speed);
            bool contact;
            if (model_contact.size() >= 2) {
                const float v = model_contact[side];
                contact = st.contact_model ? !(v < o.contact_off) : v > o.contact_on;
                st.contact_model = contact;
                out.contact[side] = v;
            } else {
                contact = st.kinematic;
                out.contact[side] = contact ? 1.0f : 0.0f;
            }
            st.contact = contact;
        }
        // A foot in a catch-up step (support_during_step) stands on nothing, whatever its contact says.
        const auto in_step = [&](std::size_t side) { return o.support_during_step && state_[side].stepping && state_[side].phase > 0.0f; };
        const auto supports = [&](std::size_t side) { return state_[side].contact && !in_step(side); };
        if (model_contact.size() >= 2 && o.support_fallback && !supports(0) && !supports(1)) {
            // No support by the model's values: the lower foot (the other one while that steps), if it rests on the ground.
            std::size_t foot = state_[0].low_height <= state_[1].low_height ? 0 : 1;
            if (in_step(foot)) foot = 1 - foot;
            if (!in_step(foot) && state_[foot].resting) {
                state_[foot].contact = true;
                out.contact[foot] = 1.0f;
            }
        }
        for (std::size_t side = 0; side < 2; ++side) {
            const LegChain& c = legs_[side];
            Leg& st = state_[side];
            const auto [ankle, toe, foot_rot, toe_rot] = detail::foot_world(c, world);
            const bool contact = st.contact;
            if (st.stepping && st.phase <= 0.0f) st.stepping = st.release_step = false;  // the step after a release is done
            // 2. Lock state: start, hold, release.
            if (contact && !st.locked && !st.stepping) {
                // Where it landed: the output this frame would have had (the blend of an old lock, if
                // any); a step that came down over a fixed point (step_land) is held there at once.
                st.lock_pos = st.landing ? math::Vec3<float>(st.land.x(), ankle.y(), st.land.z()) : ankle + (st.eff_pos - ankle) * st.w;
                if (st.landing) st.phase = 1.0f;
                st.lock_foot = foot_rot.slerp(st.w, st.eff_foot);
                st.lock_toe = toe_rot.slerp(st.w, st.lock_toe);
                st.eff_pos = st.lock_pos;
                st.eff_foot = st.lock_foot;
                st.heel_angle = 0.0f;
                st.locked = true;
            } else if (!contact && st.locked) {
                st.locked = false;
                // Far from the network's foot: leave on the step's arc (up first) instead of along the ground.
                if (o.release_step_distance > 0.0f && std::hypot(ankle.x() - st.eff_pos.x(), ankle.z() - st.eff_pos.z()) > o.release_step_distance)
                    st.stepping = st.release_step = true;
            }
            if (!st.stepping || !contact) st.landing = false;
            if (st.locked) {
                // The other foot fully locked: double support (the stance drift and turn steps act
                // there); otherwise single support (the stance follow acts there).
                const Leg& other = state_[1 - side];
                const bool double_support = other.locked && other.w >= 1.0f;
                if (o.follow_speed > 0.0f && st.w >= 1.0f && !double_support) {
                    // The leash (follow_speed, follow_radius): creep towards the network's ankle.
                    const float dx = ankle.x() - st.lock_pos.x(), dz = ankle.z() - st.lock_pos.z(), d = std::hypot(dx, dz);
                    const float move = std::min(o.follow_speed / fps, d - o.follow_radius);
                    if (move > 0.0f && d > 0.0f) {
                        st.lock_pos.x() += dx * (move / d);
                        st.lock_pos.z() += dz * (move / d);
                    }
                }
                if (o.settle) st.lock_pos.y() = std::min(st.lock_pos.y(), ankle.y());  // down with the network's ankle, never up
                const math::Vec3<float>& hip = world[c.upper].translation;
                st.heel_angle = 0.0f;
                st.eff_pos = st.lock_pos;
                st.eff_foot = st.lock_foot;
                if (o.heel_off && c.toe != LegChain::npos) heel_off(c, st, hip, (hip - ankle).norm(), translations[c.toe], o);
                const float reach = (hip - st.eff_pos).norm();
                const float root_dist = std::hypot(world[0].translation.x() - st.eff_pos.x(), world[0].translation.z() - st.eff_pos.z());
                const bool drifted = double_support &&
                                     ((o.max_drift > 0.0f && std::hypot(ankle.x() - st.lock_pos.x(), ankle.z() - st.lock_pos.z()) > o.max_drift) ||
                                      (o.max_turn > 0.0f && c.toe != LegChain::npos &&
                                       detail::heading_between(toe - ankle, st.lock_foot * translations[c.toe]) > o.max_turn));
                if (reach > o.max_stretch * c.length || root_dist > o.max_root_distance || drifted) {
                    st.locked = false;
                    st.stepping = true;
                    st.release_step = false;
                    out.released |= 1u << side;
                }
            }
            // 3. Weight = smoothstep(phase); the phase rises by 1 / blend_in_frames per locked frame
            // and falls by 1 / blend_out_frames per released one (continuous when contact toggles).
            if (st.locked) st.phase = o.blend_in_frames > 0 ? std::min(1.0f, st.phase + 1.0f / static_cast<float>(o.blend_in_frames)) : 1.0f;
            else {
                const int k = st.stepping && o.step_frames > 0 && !st.release_step ? o.step_frames : o.blend_out_frames;
                st.phase = k > 0 ? st.phase - 1.0f / static_cast<float>(k) : 0.0f;
            }
            if (st.phase < 1e-4f) st.phase = 0.0f;  // k steps of 1 / k do not sum to exactly 1 in float
            st.w = detail::smoothstep01(st.phase);
            out.weight[side] = st.w;
            const float step_a = std::clamp(o.step_lift_share, 0.0f, 0.45f), step_u = 1.0f - st.phase;
            // A step in contact whose travel is done comes down over the point it reached (step_land).
            const bool descend = st.stepping && o.step_land && step_a > 0.0f && contact && step_u >= 1.0f - step_a - 1e-4f;
            if (st.w <= 0.0f && !descend) continue;
            // 4. Solve the leg towards the (blended) lock; a forced release steps on an arc.
            float travel = st.w, lift = 0.0f;  // share of the way to the lock; the step's arc
            if (st.stepping) {
                const float u = step_u, a = step_a;
                if (a > 0.0f) travel = 1.0f - detail::smoothstep01((u - a) / (1.0f - 2.0f * a));
                const float arc = a > 0.0f ? u : st.w;
                lift = 4.0f * arc * (1.0f - arc) * o.step_height;
            }
            math::Vec3<float> target = ankle + (st.eff_pos - ankle) * travel;
            if (descend) {
                // Not along the network's glide: vertically over where the travel ended.
                if (!st.landing) st.land = target;
                st.landing = true;
                target.x() = st.land.x();
                target.z() = st.land.z();
            }
            if (st.release_step) target.y() = std::max(target.y(), st.eff_pos.y() + lift);  // at least the arc over where it stood
            else target.y() += lift;
            const math::Quat<float> foot_w = foot_rot.slerp(st.w, st.eff_foot).normalized();
            const math::Quat<float> toe_w = toe_rot.slerp(st.w, st.lock_toe).normalized();
            const math::Vec3<float> pole = detail::knee_pole(world[c.upper].translation, world[c.lower].translation, ankle, toe,
                                                             s.offset(c.lower).norm());
            if (o.blend_rotations && !st.stepping && !descend && st.w < 1.0f) {
                // Solve towards the lock itself, slerp the leg's local rotations from the network's by the weight, then FK once.
                const std::array<std::size_t, 4> joints{c.upper, c.lower, c.foot, c.toe};
                std::array<math::Quat<float>, 4> net{};
                for (std::size_t k = 0; k < 4; ++k)
                    if (joints[k] != LegChain::npos) net[k] = rotations[joints[k]];
                detail::solve_leg_rotations(s, c, rotations, world, st.eff_pos, st.eff_foot, st.lock_toe, pole, o.ik);
                for (std::size_t k = 0; k < 4; ++k)
                    if (joints[k] != LegChain::npos) rotations[joints[k]] = net[k].slerp(st.w, rotations[joints[k]]).normalized();
                detail::forward_kinematics_range(s, rotations, translations, world, c.upper, c.subtree_end);
            } else {
                detail::solve_leg(s, c, rotations, translations, world, target, foot_w, toe_w, pole, o.ik);
            }
            if (st.w > 0.0f) out.locked |= 1u << side;  // a step's last descent frame has weight 0
            if (st.heel_angle > 0.0f) out.heel_off |= 1u << side;
        }
        // 5. Swing clearance: a foot less planted than the other stays above the planted one.
        if (o.swing_clearance > 0.0f) {
            for (std::size_t side = 0; side < 2; ++side) {
                const std::size_t other = 1 - side;
                const float w_other = state_[other].w, w_this = state_[side].w;
                if (w_other <= w_this || w_other <= 0.0f) continue;
                const LegChain& c = legs_[side];
                const auto [ankle, toe, foot_rot, toe_rot] = detail::foot_world(c, world);
                const float planted_low = detail::foot_world(legs_[other], world).low().y();
                const float lift = (planted_low + o.swing_clearance - std::min(ankle.y(), toe.y())) * (w_other - w_this);
                if (!(lift > 1e-5f)) continue;
                const math::Vec3<float> pole = detail::knee_pole(world[c.upper].translation, world[c.lower].translation, ankle, toe,
                                                                 s.offset(c.lower).norm());
                detail::solve_leg(s, c, rotations, translations, world, ankle + math::Vec3<float>(0.0f, lift, 0.0f), foot_rot, toe_rot,
                                  pole, o.ik);
                out.lifted |= 1u << side;
            }
        }
        return out;
    }

    /// Lock state of foot `side` (0 left, 1 right): whether a lock is held, and where (world, metres).
    bool locked(std::size_t side) const noexcept { return state_[side].locked; }
    /// Where the locked ankle is held this frame (the landing position, or raised about the toe
    /// by heel-off), world metres; heel_off_angle: the pivot angle, radians (0 = flat as landed).
    const math::Vec3<float>& lock_position(std::size_t side) const noexcept { return state_[side].eff_pos; }
    float heel_off_angle(std::size_t side) const noexcept { return state_[side].heel_angle; }

private:
    struct Leg;

    /// Heel-off of a locked leg: when the hip is farther than the limit from the landed ankle —
    /// heel_off_stretch x length, or the network's own hip-ankle distance `net_reach` up to
    /// heel_off_follow x length where that is longer — turn the landed foot about the lateral axis through its locked toe joint
    /// (the foot's horizontal forward x up), ankle upwards, by the smallest angle in
    /// [0, heel_off_max_angle] that brings the ankle within that reach (bisection; the largest
    /// angle when none does). The toe joint's world position is unchanged by construction; the
    /// toe's world rotation stays the landed one (the toes stay on the ground). noexcept.
    static void heel_off(const LegChain& c, Leg& st, const math::Vec3<float>& hip, float net_reach, const math::Vec3<float>& toe_local,
                         const FootLockOptions& o) noexcept {
        const float limit = std::max(o.heel_off_stretch, std::min(net_reach / c.length, o.heel_off_follow)) * c.length;
        if (!((hip - st.lock_pos).norm() > limit) || !(o.heel_off_max_angle > 0.0f)) return;
        const math::Vec3<float> toe = st.lock_pos + st.lock_foot * toe_local;
        math::Vec3<float> fwd = toe - st.lock_pos;
        fwd.y() = 0.0f;
        const float fn = fwd.norm();
        if (!(fn > 1e-4f)) return;  // a vertical foot has no pivot direction
        // Axis so that a positive angle lifts the ankle (behind the toe) upwards.
        const math::Vec3<float> axis = math::Vec3<float>(fwd.z(), 0.0f, -fwd.x()) / fn;
        const auto pivot = [&](float angle) { return math::Quat<float>(Eigen::AngleAxis<float>(angle, axis)); };
        const auto reach = [&](float angle) { return (hip - (toe + pivot(angle) * (st.lock_pos - toe))).norm(); };
        float lo = 0.0f, hi = o.heel_off_max_angle;
        if (reach(hi) > limit) {
            lo = hi;
        } else {
            for (int i = 0; i < 12; ++i) {
                const float mid = 0.5f * (lo + hi);
                (reach(mid) > limit ? lo : hi) = mid;
            }
            lo = hi;
        }
        const math::Quat<float> r = pivot(lo);
        st.heel_angle = lo;
        st.eff_pos = toe + r * (st.lock_pos - toe);
        st.eff_foot = (r * st.lock_foot).normalized();
    }

    struct Leg {
        bool contact = false, contact_model = false, kinematic = false, resting = false, locked = false, stepping = false, have_prev = false;
        bool landing = false;  ///< a catch-up step's descent, over `land` (FootLockOptions::step_land)
        math::Vec3<float> land = math::Vec3<float>::Zero();
        float low_height = 0.0f;  ///< world height of the lower of ankle and toe this frame (before the lock)
        float phase = 0.0f;  ///< blend phase in [0, 1]
        float w = 0.0f;      ///< lock weight = smoothstep(phase)
        float heel_angle = 0.0f;  ///< heel-off pivot of this frame, radians
        bool release_step = false;  ///< the step is a contact release's (release_step_distance), not a forced one
        /// Where the foot landed (lock_*) and where it is held this frame (eff_*: raised by
        /// heel-off; kept through a blend-out).
        math::Vec3<float> lock_pos = math::Vec3<float>::Zero(), prev_low = math::Vec3<float>::Zero(), eff_pos = math::Vec3<float>::Zero();
        math::Quat<float> lock_foot = math::Quat<float>::Identity(), lock_toe = math::Quat<float>::Identity(),
                          eff_foot = math::Quat<float>::Identity();
    };
    std::array<LegChain, 2> legs_{};
    std::array<Leg, 2> state_{};
    float ground_ref_ = 0.0f;
    bool have_ground_ = false;
};

}  // namespace envmotion::runtime

#endif
