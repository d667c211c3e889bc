// train position term: lower-body joint-position error by forward kinematics of the predicted rotations, with its analytic gradient.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TRAIN_POSITION_LOSS_HPP
#define ENVMOTION_TRAIN_POSITION_LOSS_HPP

#include <envmotion/error.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace envmotion::train {

/// The joints whose positions the position term measures by default: the legs of the
/// hips-relative lower-body MPJPE that `envmotion eval` reports.
inline const std::vector<std::string>& default_position_joints() {
    static const std::vector<std::string> j{"LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase",
                                            "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"};
    return j;
}

/// The position term of the training loss (LossOptions::position_weight): per frame,
///   weight * sum over the measured joints m of |p_m(y) - p_m(t)|^2   (metres squared),
/// where p_m is the joint's position by forward kinematics of the target skeleton's rest offsets
/// from the root at the origin, with the root's predicted (or target) rotation, i.e. in the
/// avatar's heading frame, hips-relative. The rotation loss weighs every joint's rotation error
/// alike; this term weighs it by how far it moves the feet (a hip error by the whole leg). Only the
/// measured joints' ancestors enter. The gradient is analytic: a change dv of joint k's rotation
/// vector v turns its descendants about joint k by omega = W_parent J_l(v) dv (J_l the left
/// Jacobian of SO(3), W_parent the parent's world rotation), so
///   dL/dv_k = J_l(v_k)^T W_parent^T sum over measured descendants d of (p_d - p_k) x dL/dp_d.
/// Works on expmap outputs only (the trainer refuses it for other encodings).
///
/// Its cross-frame part (LossOptions::position_velocity_weight) is
///   velocity_weight * sum over m of |(p_m(y) - p_m(y')) - (p_m(t) - p_m(t'))|^2
/// for a frame and its predecessor ' in the stream: the measured joints' frame-to-frame motion
/// matched to the mocap's, so a stance foot moves back under the hips as fast as the root moves
/// forward (no skating) and the legs do not flicker where the mocap is smooth. The engine keeps
/// each frame's positions (add() writes them) and hands the gradient with respect to them back
/// through add_position_gradient().
class PositionTerm {
public:
    /// At most this many joints on the measured joints' chains to the root (stack scratch).
    static constexpr std::size_t max_chain = 32;

    PositionTerm() = default;

    /// `names` / `parents` / `offsets`: the target skeleton (Dataset::target_joints,
    /// target_parents, target_offsets, parent before child); outputs laid out joint after joint,
    /// 3 expmap values each, normalised by `mean` / `std` (Dataset::target_mean / target_std).
    /// invalid_argument naming the joint when a measured joint is unknown, the weight is not a
    /// finite number >= 0, or the chains are longer than max_chain.
    PositionTerm(const std::vector<std::string>& names, const std::vector<int>& parents,
                 const std::vector<std::array<double, 3>>& offsets, std::span<const float> mean, std::span<const float> std,
                 double weight, const std::vector<std::string>& measured = default_position_joints(), double velocity_weight = 0.0)
        : weight_(weight), velocity_weight_(velocity_weight) {
        auto bad = [](const std::string& m) { ENVMOTION_THROW(invalid_argument, "train::PositionTerm: " + m); };
        if (!(weight >= 0.0) || !std::isfinite(weight)) bad("position_weight must be a finite number >= 0, found " + std::to_string(weight));
        if (!(velocity_weight >= 0.0) || !std::isfinite(velocity_weight))
            bad("position_velocity_weight must be a finite number >= 0, found " + std::to_string(velocity_weight));
        const std::size_t J = names.size();
        if (parents.size() != J || offsets.size() != J)
            bad(std::to_string(J) + " joint names but " + std::to_string(parents.size()) + " parents and " +
                std::to_string(offsets.size()) + " offsets");
        if (mean.size() < 3 * J || std.size() < 3 * J)
            bad("expected at least " + std::to_string(3 * J) + " output statistics (3 expmap values per joint), found " +
                std::to_string(std::min(mean.size(), std.size())));
        if (measured.empty()) bad("no joints to measure");
        std::vector<char> on(J, 0), meas(J, 0);
        for (const auto& m : measured) {
            std::size_t j = 0;
            while (j < J && names[j] != m) ++j;
            if (j == J) bad("the target skeleton has no joint '" + m + "'");
            meas[j] = 1;
            for (int a = static_cast<int>(j); a >= 0; a = parents[static_cast<std::size_t>(a)]) {
                if (parents[static_cast<std::size_t>(a)] >= a) bad("joint '" + names[static_cast<std::size_t>(a)] + "' comes before its parent");
                on[static_cast<std::size_t>(a)] = 1;
            }
        }
        std::vector<int> slot(J, -1);
        for (std::size_t j = 0; j < J; ++j) {
            if (!on[j]) continue;
            if (joint_.size() == max_chain) bad("the measured joints' chains have more than " + std::to_string(max_chain) + " joints");
            slot[j] = static_cast<int>(joint_.size());
            joint_.push_back(j);
            parent_.push_back(parents[j] < 0 ? -1 : slot[static_cast<std::size_t>(parents[j])]);
            offset_.push_back(Eigen::Vector3d(offsets[j][0], offsets[j][1], offsets[j][2]));
            measured_.push_back(meas[j]);
            for (std::size_t k = 0; k < 3; ++k) {
                mean_.push_back(mean[3 * j + k]);
                std_.push_back(std[3 * j + k]);
            }
        }
    }

    double weight() const noexcept { return weight_; }
    double velocity_weight() const noexcept { return velocity_weight_; }
    /// Either part is on (a weight > 0).
    bool on() const noexcept { return (weight_ > 0.0 || velocity_weight_ > 0.0) && !joint_.empty(); }
    bool velocity_on() const noexcept { return velocity_weight_ > 0.0 && !joint_.empty(); }
    /// Skeleton indices of the joints that enter (the measured ones and their ancestors).
    const std::vector<std::size_t>& joints() const noexcept { return joint_; }
    /// How many joints are measured: add() writes 3 x this many values per position buffer.
    std::size_t measured_count() const noexcept { return static_cast<std::size_t>(std::count(measured_.begin(), measured_.end(), 1)); }

    /// Positions of the chain joints (in joints() order) for normalised outputs y.
    template <class T>
    void positions(const T* y, std::span<Eigen::Vector3d> p) const noexcept {
        std::array<Eigen::Matrix3d, max_chain> W;
        fk(y, W.data(), p.data());
    }

    /// Adds scale * dL/dy to dy (the normalised output channels of the chain joints) and returns
    /// L for one frame (the per-frame part; 0 when its weight is 0): y the network's normalised
    /// outputs, t the normalised targets. When py / pt are given, the measured joints' positions
    /// of y and of t (x, y, z after one another, in joints() order) are written there, for the
    /// cross-frame part. noexcept, no allocation.
    template <class T>
    double add(const T* y, const T* t, T scale, T* dy, double* py = nullptr, double* pt_out = nullptr) const noexcept {
        if (!on()) return 0.0;
        const std::size_t n = joint_.size();
        std::array<Eigen::Matrix3d, max_chain> W, Wt;
        std::array<Eigen::Vector3d, max_chain> p, pt, g;
        std::array<Eigen::Vector3d, max_chain> v;
        fk(y, W.data(), p.data(), v.data());
        fk(t, Wt.data(), pt.data());
        if (py && pt_out) {
            for (std::size_t i = 0, m = 0; i < n; ++i) {
                if (!measured_[i]) continue;
                for (std::size_t k = 0; k < 3; ++k) {
                    py[3 * m + k] = p[i][static_cast<Eigen::Index>(k)];
                    pt_out[3 * m + k] = pt[i][static_cast<Eigen::Index>(k)];
                }
                ++m;
            }
        }
        if (!(weight_ > 0.0)) return 0.0;
        double loss = 0.0;
        for (std::size_t i = 0; i < n; ++i) {
            g[i].setZero();
            if (!measured_[i]) continue;
            const Eigen::Vector3d e = p[i] - pt[i];
            loss += e.squaredNorm();
            g[i] = 2.0 * weight_ * e;
        }
        backprop(W.data(), p.data(), v.data(), g.data(), scale, dy);
        return weight_ * loss;
    }

    /// Adds scale * (dp/dy)^T g to dy for a gradient g with respect to the measured joints'
    /// positions (laid out as add() writes them) at normalised outputs y: how the engine hands
    /// the cross-frame part's gradient back to a frame's rotations. noexcept, no allocation.
    template <class T>
    void add_position_gradient(const T* y, const double* g_measured, T scale, T* dy) const noexcept {
        if (joint_.empty()) return;
        const std::size_t n = joint_.size();
        std::array<Eigen::Matrix3d, max_chain> W;
        std::array<Eigen::Vector3d, max_chain> p, g, v;
        fk(y, W.data(), p.data(), v.data());
        for (std::size_t i = 0, m = 0; i < n; ++i) {
            g[i].setZero();
            if (!measured_[i]) continue;
            g[i] = Eigen::Vector3d(g_measured[3 * m], g_measured[3 * m + 1], g_measured[3 * m + 2]);
            ++m;
        }
        backprop(W.data(), p.data(), v.data(), g.data(), scale, dy);
    }

    /// The left Jacobian of SO(3) at rotation vector v: exp(v + dv) = exp(J_l(v) dv) exp(v) to
    /// first order.
    static Eigen::Matrix3d left_jacobian(const Eigen::Vector3d& v) noexcept {
        const double th2 = v.squaredNorm(), th = std::sqrt(th2);
        Eigen::Matrix3d K;
        K << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
        double a, b;  // (1 - cos th) / th^2, (th - sin th) / th^3
        if (th < 1e-4) {
            a = 0.5 - th2 / 24.0;
            b = 1.0 / 6.0 - th2 / 120.0;
        } else {
            a = (1.0 - std::cos(th)) / th2;
            b = (th - std::sin(th)) / (th2 * th);
        }
        return Eigen::Matrix3d::Identity() + a * K + b * K * K;
    }

private:
    /// dy += scale * dL/dy from g = dL/dp of the chain joints (nonzero on the measured ones).
    template <class T>
    void backprop(const Eigen::Matrix3d* W, const Eigen::Vector3d* p, const Eigen::Vector3d* v, const Eigen::Vector3d* g, T scale,
                  T* dy) const noexcept {
        const std::size_t n = joint_.size();
        std::array<Eigen::Vector3d, max_chain> torque;
        for (std::size_t i = 0; i < n; ++i) torque[i].setZero();
        for (std::size_t d = 0; d < n; ++d) {
            if (!measured_[d]) continue;
            for (int a = parent_[d]; a >= 0; a = parent_[static_cast<std::size_t>(a)]) {
                const auto ai = static_cast<std::size_t>(a);
                torque[ai] += (p[d] - p[ai]).cross(g[d]);
            }
        }
        for (std::size_t i = 0; i < n; ++i) {
            const Eigen::Matrix3d Wp = parent_[i] < 0 ? Eigen::Matrix3d::Identity() : W[static_cast<std::size_t>(parent_[i])];
            const Eigen::Vector3d dv = left_jacobian(v[i]).transpose() * (Wp.transpose() * torque[i]);
            const std::size_t c = 3 * joint_[i];
            for (std::size_t k = 0; k < 3; ++k) dy[c + k] += scale * static_cast<T>(dv[static_cast<Eigen::Index>(k)] * std_[3 * i + k]);
        }
    }

    template <class T>
    void fk(const T* y, Eigen::Matrix3d* W, Eigen::Vector3d* p, Eigen::Vector3d* v_out = nullptr) const noexcept {
        for (std::size_t i = 0; i < joint_.size(); ++i) {
            const std::size_t c = 3 * joint_[i];
            Eigen::Vector3d v;
            for (std::size_t k = 0; k < 3; ++k)
                v[static_cast<Eigen::Index>(k)] = static_cast<double>(y[c + k]) * std_[3 * i + k] + mean_[3 * i + k];
            if (v_out) v_out[i] = v;
            const double th = v.norm();
            const Eigen::Matrix3d R = th < 1e-12 ? Eigen::Matrix3d::Identity() : Eigen::AngleAxisd(th, v / th).toRotationMatrix();
            if (parent_[i] < 0) {
                W[i] = R;
                p[i].setZero();
            } else {
                const auto q = static_cast<std::size_t>(parent_[i]);
                W[i] = W[q] * R;
                p[i] = p[q] + W[q] * offset_[i];
            }
        }
    }

    double weight_ = 0.0, velocity_weight_ = 0.0;
    std::vector<std::size_t> joint_;
    std::vector<int> parent_;
    std::vector<Eigen::Vector3d> offset_;
    std::vector<char> measured_;
    std::vector<double> mean_, std_;
};

}  // namespace envmotion::train

#endif
