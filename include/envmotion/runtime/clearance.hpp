// runtime::Clearance: the ceiling safety net — lowers the pelvis and flexes the spine just enough, eased in with a path look-ahead.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_RUNTIME_CLEARANCE_HPP
#define ENVMOTION_RUNTIME_CLEARANCE_HPP

#include <envmotion/math/aabb.hpp>
#include <envmotion/math/quat.hpp>
#include <envmotion/math/transform.hpp>
#include <envmotion/math/vec3.hpp>
#include <envmotion/runtime/foot_lock.hpp>
#include <envmotion/sensor/broad_phase.hpp>
#include <envmotion/skeleton/skeleton.hpp>
#include <envmotion/skeleton/two_bone_ik.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>

namespace envmotion::runtime {

/// Options of the clearance safety net (DriverOptions::clearance). Metres, seconds, radians;
/// world +Y up.
struct ClearanceOptions {
    bool enabled = true;
    /// Spheres that must stay out of overhead boxes: the head joint with head_radius (the issue's
    /// penetration test is head joint + 0.10 m), and the neck, upper spine and shoulder joints
    /// (Neck, Neck1, Spine1, LeftArm, RightArm, those present) with body_radius.
    float head_radius = 0.10f;
    float body_radius = 0.07f;
    /// Extra clearance kept below the underside, metres.
    float margin = 0.01f;
    /// Ease in: the drop a sphere will need when it reaches a box `t` seconds ahead along the
    /// root's current velocity (estimated from the RootMotion stream), t <= lookahead_seconds,
    /// is approached at max_rate, so the body is already low when the head reaches the edge.
    /// lookahead_seconds * max_rate is the largest drop eased in fully (0.6 m); 0 = no look-ahead
    /// (then the drop is applied at once when needed). The need ahead is judged on this frame's
    /// pose, before the network has crouched for the ceiling: the slower the ease-in, the earlier
    /// it starts and the more of a crouch the network would make anyway it takes over (0.4 m/s
    /// until stop 42 started 06_04's crouch two frames before the network's).
    float lookahead_seconds = 1.0f;
    float max_rate = 0.6f;       ///< m/s: how fast the drop grows while easing in
    float release_rate = 0.15f;  ///< m/s: how fast it shrinks after the obstacle (ease out)
    /// How the drop is made: the pelvis takes pelvis_share of it (at most max_pelvis_drop: by
    /// default the pelvis first, like the crouch solver's depth), spine flexion the rest (at most
    /// max_spine_flexion); whatever flexion cannot give goes back to the pelvis, up to
    /// hard_max_pelvis_drop, and so does any penetration left after the solve (flexion moves the
    /// head forward: the look-ahead widens the head's footprint by last frame's shift).
    float pelvis_share = 1.0f;
    float max_pelvis_drop = 0.30f;
    float hard_max_pelvis_drop = 0.50f;
    float max_spine_flexion = math::deg_to_rad(60.0f);
    /// Boxes whose underside is above the pelvis count as overhead (a wall or a table does not).
    float max_root_speed = 3.0f;  ///< m/s: clamp of the velocity estimate
    skeleton::TwoBoneIkOptions<float> ik{};
};

/// What the safety net did in one frame.
struct ClearanceFrame {
    float need = 0.0f;         ///< penetration of the incoming pose (the network's, after foot lock), metres, >= 0
    float drop = 0.0f;         ///< how far the safety net lowered the head joint, metres (0 = untouched)
    float pelvis_drop = 0.0f;  ///< of which by lowering the pelvis, metres
    float flexion = 0.0f;      ///< total spine flexion added, radians
    bool active = false;       ///< the pose was changed
    bool limited = false;      ///< a sphere still penetrates by more than 1 mm (limits reached)
};

/// The safety net. Built from a skeleton once (resolves the spheres, the flexion chain and the
/// legs); apply() is noexcept and allocation-free. The runtime-safe form of the crouch solver in
/// dataset/crouch.hpp (that one is offline and throws): the same pelvis drop, the same flexion
/// about the avatar's lateral axis (world up x heading forward) split over LowerBack 0.35,
/// Spine 0.25, Spine1 0.2, Neck 0.1, Neck1 0.1 (Head 0: it turns with the neck), the same leg
/// re-solve with the feet kept where they were (position and orientation, knee on its side) —
/// the math duplicated here, minimal, rather than shared, so the dataset code can change freely.
class Clearance {
public:
    static constexpr std::size_t max_spheres = 8;
    static constexpr std::size_t max_path = 16;
    static constexpr std::size_t max_joints = 64;  ///< larger skeletons: the safety net is off (valid() false)

    Clearance() = default;
    explicit Clearance(const skeleton::Skeleton<float>& s) noexcept
        : legs_{LegChain::find(s, "LeftFoot", "LeftToeBase"), LegChain::find(s, "RightFoot", "RightToeBase")} {
        const auto head = s.find("Head");
        if (!head || s.size() > max_joints) return;
        std::array<float, max_joints> share{};
        const std::size_t J = s.size();
        auto set_share = [&](const char* n, float v) {
            if (auto j = s.find(n)) share[*j] = v;
        };
        set_share("LowerBack", 0.35f);
        set_share("Spine", 0.25f);
        set_share("Spine1", 0.2f);
        set_share("Neck", 0.1f);
        set_share("Neck1", 0.1f);
        auto add = [&](std::size_t j, bool is_head) {
            if (count_ >= max_spheres) return;
            Sphere& sp = spheres_[count_];
            std::array<std::size_t, max_path> rev{};
            std::size_t n = 0;
            for (int k = static_cast<int>(j); k >= 0 && n < max_path; k = s.parent(static_cast<std::size_t>(k))) rev[n++] = static_cast<std::size_t>(k);
            if (n == max_path && s.parent(rev[n - 1]) >= 0) return;  // deeper than max_path: skip
            sp.path_len = n;
            for (std::size_t k = 0; k < n; ++k) sp.path[k] = rev[n - 1 - k];
            sp.is_head = is_head;
            sp.joint = j;
            ++count_;
        };
        add(*head, true);
        for (const char* n : {"Neck1", "Neck", "Spine1", "LeftArm", "RightArm"})
            if (auto j = s.find(n)) add(*j, false);
        // Cumulative flexion shares along the head path (normalised to sum 1); joints off it get their parent's.
        const Sphere& hs = spheres_[0];
        float sum = 0.0f;
        for (std::size_t k = 0; k < hs.path_len; ++k) sum += share[hs.path[k]];
        if (!(sum > 0.0f)) return;
        std::array<float, max_joints> cum{};
        cum_.fill(0.0f);
        for (std::size_t j = 0; j < J; ++j) {
            const int p = s.parent(j);
            cum[j] = (p >= 0 ? cum[static_cast<std::size_t>(p)] : 0.0f) + share[j] / sum;
        }
        for (std::size_t j = 0; j < J; ++j) cum_[j] = cum[j];
        joints_ = J;
        chain_ok_ = true;
    }

    bool valid() const noexcept { return chain_ok_ && count_ > 0 && legs_[0].valid() && legs_[1].valid(); }
    std::size_t sphere_count() const noexcept { return count_; }
    std::size_t sphere_joint(std::size_t i) const noexcept { return spheres_[i].joint; }
    float applied_drop() const noexcept { return drop_; }
    void reset() noexcept {
        drop_ = 0.0f;
        shift_ = 0.0f;
        have_prev_ = false;
        velocity_.setZero();
    }

    /// Vertical drop (metres, >= 0) that sphere (center, radius) needs to clear the underside of
    /// `box` when moved straight down: center.y + sqrt(r^2 - d^2) - box.min.y, with d the
    /// horizontal distance from the center to the box's footprint (0 when d >= r, or when the
    /// center is above the box's top).
    static float sphere_need(const math::Vec3<float>& c, float r, const math::Aabb<float>& box) noexcept {
        const float dx = std::max({box.min.x() - c.x(), 0.0f, c.x() - box.max.x()});
        const float dz = std::max({box.min.z() - c.z(), 0.0f, c.z() - box.max.z()});
        const float d2 = dx * dx + dz * dz;
        if (d2 >= r * r || c.y() > box.max.y()) return 0.0f;
        return std::max(0.0f, c.y() + std::sqrt(r * r - d2) - box.min.y());
    }

    /// One frame on a pose whose `world` is current (after ground contact and foot lock). `root`:
    /// this frame's root position on the path (for the velocity estimate; pass the same value to
    /// hold it), `fps` the frame rate. Lowers translations[0].y, changes the flexion chain's and
    /// the legs' local rotations, and recomputes `world`. noexcept, no allocation.
    ClearanceFrame apply(const skeleton::Skeleton<float>& s, std::span<math::Quat<float>> rotations,
                         std::span<math::Vec3<float>> translations, std::span<math::Transform<float>> world,
                         const sensor::BoxBvh<float>& boxes, const math::Vec3<float>& root, float fps,
                         const ClearanceOptions& o) noexcept {
        ClearanceFrame out;
        if (!valid() || s.size() != joints_) return out;
        const float te = 1.0f / fps;
        // Root velocity (horizontal), for the look-ahead.
        if (have_prev_) {
            math::Vec3<float> v = (root - prev_root_) * fps;
            v.y() = 0.0f;
            const float n = v.norm();
            if (n > o.max_root_speed) v *= o.max_root_speed / n;
            velocity_ = v;
        }
        prev_root_ = root;
        have_prev_ = true;
        // 1. Need now, and ahead: for each sphere and overhead box near the spheres' look-ahead
        // path, the time t_enter (<= lookahead_seconds) at which the sphere moving with the root
        // velocity reaches the box's footprint (expanded by its radius); the drop it will then
        // need (its full depth, conservative) can be approached at max_rate, so the drop wanted
        // now is need - max_rate * t_enter.
        const float horizon = std::max(0.0f, o.lookahead_seconds);
        math::Aabb<float> region = math::Aabb<float>::empty();
        for (std::size_t i = 0; i < count_; ++i) {
            const math::Vec3<float>& c = world[spheres_[i].joint].translation;
            const float r = radius(i, o);
            for (const math::Vec3<float>& p : {c, math::Vec3<float>(c + velocity_ * horizon)}) {
                region.min = region.min.cwiseMin(p - math::Vec3<float>::Constant(r));
                region.max = region.max.cwiseMax(p + math::Vec3<float>::Constant(r));
            }
        }
        {
            // The head column: the head sphere also above the pelvis (root x, z), where the upright
            // head would be and where the sensor and the evaluation place the avatar.
            const math::Vec3<float> col(world[0].translation.x(), world[spheres_[0].joint].translation.y(), world[0].translation.z());
            region.min = region.min.cwiseMin(col - math::Vec3<float>::Constant(o.head_radius));
            region.max = region.max.cwiseMax(col + velocity_ * horizon + math::Vec3<float>::Constant(o.head_radius));
            region.min = region.min.cwiseMin(col + velocity_ * horizon - math::Vec3<float>::Constant(o.head_radius));
        }
        const float pelvis_y = world[0].translation.y();
        float need_now = 0.0f, desired = 0.0f;
        boxes.query(region, [&](const math::Aabb<float>& b, std::size_t) {
            if (!(b.min.y() > pelvis_y)) return;
            for (std::size_t i = 0; i <= count_; ++i) {  // i == count_: the head column
                const math::Vec3<float> c = i < count_ ? world[spheres_[i].joint].translation
                                                       : math::Vec3<float>(world[0].translation.x(), world[spheres_[0].joint].translation.y(),
                                                                           world[0].translation.z());
                const float r = radius(i < count_ ? i : 0, o);
                const float n = sphere_need(c, r, b);
                need_now = std::max(need_now, n);
                const float depth = c.y() + r - b.min.y();
                if (!(depth > 0.0f) || c.y() > b.max.y()) continue;
                const float t = entry_time(c, velocity_, r + (i == 0 || i == count_ ? shift_ : 0.0f), b, horizon);
                if (t <= horizon) desired = std::max(desired, depth + o.margin - o.max_rate * t);
            }
        });
        out.need = need_now;
        if (need_now > 0.0f) desired = std::max(desired, need_now + o.margin);
        // The drop is made on the head sphere whichever sphere asked for it (a fixed reference
        // keeps the pelvis / flexion split continuous in time); the others are checked below.
        constexpr std::size_t limiting = 0;
        const float need_at0 = need_now;
        // 2. Rate-limited drop: grows at max_rate (at once when the pose would penetrate now),
        // shrinks at release_rate.
        if (desired > drop_) {
            drop_ = std::min(desired, drop_ + o.max_rate * te);
            if (need_at0 > 0.0f) drop_ = std::max(drop_, need_at0 + o.margin);
        } else {
            drop_ = std::max(desired, drop_ - o.release_rate * te);
        }
        if (!(drop_ > 0.0f)) {
            drop_ = 0.0f;
            shift_ = 0.0f;
            return out;
        }
        // 3. Pelvis drop and flexion: the head sphere goes down by drop_.
        const math::Vec3<float> axis = lateral_axis(world[0].rotation);
        const Sphere& ls = spheres_[limiting];
        float pelvis = std::min(o.max_pelvis_drop, o.pelvis_share * drop_);
        const float h0 = world[ls.joint].translation.y();
        const float h_target = h0 - drop_;
        float phi = 0.0f;
        if (sphere_height(ls, world, translations, axis, pelvis, 0.0f) > h_target) {
            // Regula falsi (Illinois) on the sphere height, monotone in phi over [0, max].
            float lo = 0.0f, hi = o.max_spine_flexion;
            float f_lo = sphere_height(ls, world, translations, axis, pelvis, lo) - h_target;
            float f_hi = sphere_height(ls, world, translations, axis, pelvis, hi) - h_target;
            if (f_hi > 0.0f) {
                phi = hi;
            } else {
                int side = 0;
                for (int it = 0; it < 12; ++it) {
                    phi = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
                    const float f = sphere_height(ls, world, translations, axis, pelvis, phi) - h_target;
                    if (std::abs(f) < 2e-4f) break;
                    if (f > 0.0f) {
                        lo = phi;
                        f_lo = f;
                        if (side == 1) f_hi *= 0.5f;
                        side = 1;
                    } else {
                        hi = phi;
                        f_hi = f;
                        if (side == -1) f_lo *= 0.5f;
                        side = -1;
                    }
                }
            }
            // What flexion cannot give goes to the pelvis.
            pelvis += std::max(0.0f, sphere_height(ls, world, translations, axis, pelvis, phi) - h_target);
        }
        // Every other sphere must clear too (the shoulders drop less under flexion than the head).
        for (std::size_t i = 0; i < count_; ++i) {
            if (i == limiting) continue;
            const float hi0 = world[spheres_[i].joint].translation.y();
            const float n_i = need_for(i, world, boxes, o);
            const float need_i = n_i > 0.0f ? n_i + o.margin : 0.0f;
            const float lowered = hi0 - sphere_height(spheres_[i], world, translations, axis, pelvis, phi);
            if (need_i > lowered) pelvis += need_i - lowered;
        }
        pelvis = std::min(pelvis, o.hard_max_pelvis_drop);
        // 4. Apply: keep the feet (after foot lock) where they are.
        std::array<LegPose, 2> keep;
        for (std::size_t side = 0; side < 2; ++side) {
            const LegChain& c = legs_[side];
            keep[side] = {world[c.upper].translation, world[c.lower].translation, world[c.foot].translation,
                          c.toe != LegChain::npos ? world[c.toe].translation : world[c.foot].translation, world[c.foot].rotation,
                          c.toe != LegChain::npos ? world[c.toe].rotation : world[c.foot].rotation};
        }
        const math::Vec3<float> head_before = world[spheres_[0].joint].translation;
        translations[0].y() -= pelvis;
        if (phi > 0.0f) {
            // World rotations of the head path after flexion -> locals (children off the path follow).
            const Sphere& hs = spheres_[0];
            math::Quat<float> parent_new = math::Quat<float>::Identity();
            for (std::size_t k = 0; k < hs.path_len; ++k) {
                const std::size_t j = hs.path[k];
                const math::Quat<float> world_new = flex(axis, phi * cum_[j]) * world[j].rotation;
                if (k > 0) rotations[j] = (parent_new.conjugate() * world_new).normalized();
                else rotations[j] = world_new.normalized();
                parent_new = world_new;
            }
        }
        auto finish = [&] {
            detail::forward_kinematics_range(s, rotations, translations, world, 0, s.size());
            for (std::size_t side = 0; side < 2; ++side) {
                const LegChain& c = legs_[side];
                const LegPose& k = keep[side];
                const math::Vec3<float> pole = detail::knee_pole(k.hip, k.knee, k.ankle, k.toe, s.offset(c.lower).norm());
                detail::solve_leg(s, c, rotations, translations, world, k.ankle, k.foot_rot, k.toe_rot, pole, o.ik);
            }
        };
        finish();
        // Residual penetration of the result (flexion moves the head forward, possibly under a
        // box it was not under): the pelvis takes it, once.
        auto residual_now = [&] {
            float r = 0.0f;
            for (std::size_t i = 0; i < count_; ++i) r = std::max(r, need_for(i, world, boxes, o));
            return r;
        };
        float residual = residual_now();
        if (residual > 5e-4f && pelvis < o.hard_max_pelvis_drop) {
            const float extra = std::min(residual + o.margin, o.hard_max_pelvis_drop - pelvis);
            pelvis += extra;
            translations[0].y() -= extra;
            finish();
            residual = residual_now();
        }
        // The head's horizontal shift by the flexion, for the next frame's look-ahead.
        const math::Vec3<float> shift = world[spheres_[0].joint].translation - head_before;
        shift_ = std::hypot(shift.x(), shift.z());
        out.active = true;
        out.pelvis_drop = pelvis;
        out.flexion = phi;
        out.drop = h0 - world[ls.joint].translation.y();
        out.limited = residual > 1e-3f;
        return out;
    }

private:
    struct Sphere {
        std::size_t joint = 0;
        bool is_head = false;
        std::array<std::size_t, max_path> path{};
        std::size_t path_len = 0;
    };
    struct LegPose {
        math::Vec3<float> hip, knee, ankle, toe;
        math::Quat<float> foot_rot, toe_rot;
    };

    float radius(std::size_t i, const ClearanceOptions& o) const noexcept { return spheres_[i].is_head ? o.head_radius : o.body_radius; }

    static math::Quat<float> flex(const math::Vec3<float>& axis, float angle) noexcept {
        const float h = 0.5f * angle;
        const float sn = std::sin(h);
        return math::Quat<float>(std::cos(h), axis.x() * sn, axis.y() * sn, axis.z() * sn);
    }

    /// First time in [0, horizon] at which point c + v t enters box b's footprint (x, z) expanded
    /// by r; +inf when it does not (slab test on the floor plane).
    static float entry_time(const math::Vec3<float>& c, const math::Vec3<float>& v, float r, const math::Aabb<float>& b, float horizon) noexcept {
        float t0 = 0.0f, t1 = horizon;
        for (int axis : {0, 2}) {
            const float lo = b.min[axis] - r, hi = b.max[axis] + r;
            if (std::abs(v[axis]) < 1e-9f) {
                if (c[axis] < lo || c[axis] > hi) return std::numeric_limits<float>::infinity();
                continue;
            }
            float a = (lo - c[axis]) / v[axis], e = (hi - c[axis]) / v[axis];
            if (a > e) std::swap(a, e);
            t0 = std::max(t0, a);
            t1 = std::min(t1, e);
        }
        return t0 <= t1 ? t0 : std::numeric_limits<float>::infinity();
    }

    /// Lateral axis: world up x the root's forward (+Z) on the floor.
    static math::Vec3<float> lateral_axis(const math::Quat<float>& root_world) noexcept {
        math::Vec3<float> fwd = root_world * math::Vec3<float>::UnitZ();
        fwd.y() = 0.0f;
        if (fwd.norm() < 1e-6f) fwd = math::Vec3<float>::UnitZ();
        return math::Vec3<float>::UnitY().cross(fwd.normalized()).normalized();
    }

    /// Height of sphere `sp`'s joint after lowering the pelvis by `pelvis` and flexing by `phi`
    /// (each path joint's world rotation pre-multiplied by a turn of phi * cum about `axis`).
    float sphere_height(const Sphere& sp, std::span<const math::Transform<float>> world, std::span<const math::Vec3<float>> translations,
                        const math::Vec3<float>& axis, float pelvis, float phi) const noexcept {
        math::Vec3<float> pos = world[sp.path[0]].translation;
        pos.y() -= pelvis;
        math::Quat<float> r = flex(axis, phi * cum_[sp.path[0]]) * world[sp.path[0]].rotation;
        for (std::size_t k = 1; k < sp.path_len; ++k) {
            const std::size_t j = sp.path[k];
            pos += r * translations[j];
            r = flex(axis, phi * cum_[j]) * world[j].rotation;
        }
        return pos.y();
    }

    /// Penetration of sphere i at its current world position against the overhead boxes.
    float need_for(std::size_t i, std::span<const math::Transform<float>> world, const sensor::BoxBvh<float>& boxes,
                   const ClearanceOptions& o) const noexcept {
        const math::Vec3<float>& c = world[spheres_[i].joint].translation;
        const float r = radius(i, o);
        const float pelvis_y = world[0].translation.y();
        float n = 0.0f;
        boxes.query(math::Aabb<float>::from_center_half(c, math::Vec3<float>::Constant(r)), [&](const math::Aabb<float>& b, std::size_t) {
            if (b.min.y() > pelvis_y) n = std::max(n, sphere_need(c, r, b));
        });
        return n;
    }

    std::array<LegChain, 2> legs_{};
    std::array<Sphere, max_spheres> spheres_{};
    std::size_t count_ = 0;
    std::array<float, max_joints> cum_{};
    std::size_t joints_ = 0;
    bool chain_ok_ = false;
    float drop_ = 0.0f;
    float shift_ = 0.0f;  ///< last frame's horizontal head shift by the flexion, metres
    bool have_prev_ = false;
    math::Vec3<float> prev_root_ = math::Vec3<float>::Zero(), velocity_ = math::Vec3<float>::Zero();
};

}  // namespace envmotion::runtime

#endif
