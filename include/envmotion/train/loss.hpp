// train loss: per-channel weights of the squared rotation error (per-joint weights, root-height channel, units).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TRAIN_LOSS_HPP
#define ENVMOTION_TRAIN_LOSS_HPP

#include <envmotion/error.hpp>

#include <cmath>
#include <cstddef>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace envmotion::train {

/// The training loss is, per frame, sum over joints j of weight_j * |r_j - r*_j|^2 where r_j
/// are the joint's encoded rotation values (expmap: the rotation vector in radians; euler:
/// radians; rot6d: matrix columns), plus root_height_weight * (height - height*)^2 in metres;
/// averaged over frames. The network predicts normalised targets (t - mean) / std; unless
/// normalised_units is set, each channel's squared error is multiplied by std^2 so the loss is in
/// the encoding's own units (the paper's squared rotation error), not in standard deviations.
struct LossOptions {
    double root_height_weight = 1.0;  ///< 0 drops the root-height channel from the loss
    /// Weight of each foot-contact channel (after the root height, targets in {0, 1}): squared
    /// error on the linear output, i.e. the Brier score, a proper scoring rule, so the output
    /// estimates P(contact) and the runtime needs no output activation (it clamps to [0, 1]).
    /// Binary cross-entropy would need a sigmoid in the exported network. At 1, a fully wrong
    /// contact costs 1, about one dev epoch's whole rotation loss, so contacts are not ignored.
    double contact_weight = 1.0;
    /// Weight of the velocity term: per frame (after the first of its window and of its
    /// sequence), velocity_weight * sum_k w_k ((y_k - y'_k) - (t_k - t'_k))^2 over the rotation
    /// and root-height channels, where ' is the stream's previous frame and w_k the channel's
    /// weight above. It matches the prediction's frame-to-frame change to the target's, so a
    /// network trained with it does not flicker where the mocap is smooth, without the lag an
    /// output filter adds (docs/training.md). 0 (the default, the paper's loss) = off.
    double velocity_weight = 0.0;
    /// Weight of the position term (train::PositionTerm): per frame, position_weight * sum over
    /// position_joints of the squared distance (metres) between the joint's position by forward
    /// kinematics of the predicted rotations and of the target's, hips-relative in the heading
    /// frame. It weighs a rotation's error by how far it moves the feet, which the rotation loss
    /// does not. 0 (the default, the paper's loss) = off; expmap outputs only.
    double position_weight = 0.0;
    /// Weight of the position term's cross-frame part: per frame (after the first of its window
    /// and of its sequence), position_velocity_weight * sum over position_joints of the squared
    /// difference (metres) between the joint's frame-to-frame displacement in the prediction and
    /// in the target, placed as above. It matches the legs' motion, not only their poses: a
    /// stance foot moving back under the hips as fast as the root moves forward does not skate.
    /// 0 (the default) = off; expmap outputs only.
    double position_velocity_weight = 0.0;
    /// The joints the position term measures; empty = default_position_joints() (the legs of
    /// the lower-body MPJPE).
    std::vector<std::string> position_joints;
    /// Joint name -> weight (joints not named weigh 1).
    std::vector<std::pair<std::string, double>> joint_weights;
    bool normalised_units = false;
};

/// Weights w_k of the target_dim output channels laid out as the dataset's targets: joint after
/// joint (values_per_joint each, in target_joints order), then one root-height value, then
/// `contact_channels` foot-contact values (0 or 2) weighted by contact_weight.
/// invalid_argument naming the joint when a weighted joint is unknown or a weight is negative;
/// dimension_error when the sizes disagree.
inline std::vector<double> channel_weights(const std::vector<std::string>& target_joints, std::size_t values_per_joint,
                                           std::size_t target_dim, std::span<const float> target_std, const LossOptions& o,
                                           std::size_t contact_channels = 0) {
    const std::size_t J = target_joints.size();
    if (J * values_per_joint + 1 + contact_channels != target_dim)
        ENVMOTION_THROW(dimension_error, "train::channel_weights: " + std::to_string(J) + " joints x " + std::to_string(values_per_joint) +
                                             " values + root height" + (contact_channels ? " + " + std::to_string(contact_channels) + " contacts" : std::string()) +
                                             " should be " + std::to_string(J * values_per_joint + 1 + contact_channels) +
                                             " target channels, found " + std::to_string(target_dim));
    if (!(o.contact_weight >= 0.0) || !std::isfinite(o.contact_weight))
        ENVMOTION_THROW(invalid_argument, "train::channel_weights: contact_weight must be a finite number >= 0, found " +
                                              std::to_string(o.contact_weight));
    if (target_std.size() != target_dim)
        ENVMOTION_THROW(dimension_error, "train::channel_weights: expected " + std::to_string(target_dim) +
                                             " target standard deviations, found " + std::to_string(target_std.size()));
    if (!(o.root_height_weight >= 0.0) || !std::isfinite(o.root_height_weight))
        ENVMOTION_THROW(invalid_argument, "train::channel_weights: root_height_weight must be a finite number >= 0, found " +
                                              std::to_string(o.root_height_weight));
    if (!(o.velocity_weight >= 0.0) || !std::isfinite(o.velocity_weight))
        ENVMOTION_THROW(invalid_argument, "train::channel_weights: velocity_weight must be a finite number >= 0, found " +
                                              std::to_string(o.velocity_weight));
    std::vector<double> joint_w(J, 1.0);
    for (const auto& [name, w] : o.joint_weights) {
        std::size_t j = 0;
        while (j < J && target_joints[j] != name) ++j;
        if (j == J) {
            std::string known;
            for (const auto& n : target_joints) known += (known.empty() ? "" : ", ") + n;
            ENVMOTION_THROW(invalid_argument, "train::channel_weights: joint weight for '" + name +
                                                  "': no such target joint (known: " + known + ")");
        }
        if (!(w >= 0.0) || !std::isfinite(w))
            ENVMOTION_THROW(invalid_argument, "train::channel_weights: joint weight for '" + name +
                                                  "' must be a finite number >= 0, found " + std::to_string(w));
        joint_w[j] = w;
    }
    std::vector<double> w(target_dim);
    for (std::size_t k = 0; k < target_dim; ++k) {
        const double base = k >= J * values_per_joint + 1 ? o.contact_weight
                            : k == J * values_per_joint ? o.root_height_weight
                                                        : joint_w[k / values_per_joint];
        const double s = static_cast<double>(target_std[k]);
        w[k] = o.normalised_units ? base : base * s * s;
    }
    return w;
}

/// Weights of the velocity term (LossOptions::velocity_weight) from the channel weights w of
/// channel_weights(): velocity_weight * w_k on the rotation and root-height channels, 0 on the
/// `contact_channels` contact channels at the end (a contact label is a step; its frame-to-frame
/// change is not to be matched).
inline std::vector<double> velocity_channel_weights(std::span<const double> w, const LossOptions& o, std::size_t contact_channels = 0) {
    std::vector<double> u(w.size(), 0.0);
    const std::size_t n = w.size() >= contact_channels ? w.size() - contact_channels : 0;
    for (std::size_t k = 0; k < n; ++k) u[k] = o.velocity_weight * w[k];
    return u;
}

}  // namespace envmotion::train

#endif
