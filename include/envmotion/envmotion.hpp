// envmotion umbrella header: includes the whole header-only library (not the optional OpenNI2 adapter).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_ENVMOTION_HPP
#define ENVMOTION_ENVMOTION_HPP

#include <envmotion/config.hpp>
#include <envmotion/error.hpp>
#include <envmotion/version.hpp>

#include <envmotion/math/aabb.hpp>
#include <envmotion/math/encoding.hpp>
#include <envmotion/math/euler.hpp>
#include <envmotion/math/expmap.hpp>
#include <envmotion/math/obb.hpp>
#include <envmotion/math/quat.hpp>
#include <envmotion/math/transform.hpp>
#include <envmotion/math/vec3.hpp>

#include <envmotion/skeleton/clip_ops.hpp>
#include <envmotion/skeleton/forward_kinematics.hpp>
#include <envmotion/skeleton/joint_map.hpp>
#include <envmotion/skeleton/kinect_upper.hpp>
#include <envmotion/skeleton/pose.hpp>
#include <envmotion/skeleton/skeleton.hpp>
#include <envmotion/skeleton/skeleton_builder.hpp>
#include <envmotion/skeleton/two_bone_ik.hpp>

#include <envmotion/io/bvh.hpp>
#include <envmotion/io/csv.hpp>
#include <envmotion/io/gltf.hpp>
#include <envmotion/io/kinect_csv.hpp>
#include <envmotion/io/npz.hpp>
#include <envmotion/io/ntu_skeleton.hpp>
#include <envmotion/io/safetensors.hpp>
#include <envmotion/io/scene_json.hpp>
#include <envmotion/io/svg.hpp>
#include <envmotion/io/weights.hpp>

#include <envmotion/sensor/broad_phase.hpp>
#include <envmotion/sensor/cube_grid.hpp>
#include <envmotion/sensor/scene.hpp>
#include <envmotion/sensor/scene_view.hpp>

#include <envmotion/nn/activations.hpp>
#include <envmotion/nn/backend.hpp>
#include <envmotion/nn/dense.hpp>
#include <envmotion/nn/dynamic_lstm_dense.hpp>
#include <envmotion/nn/lstm.hpp>
#include <envmotion/nn/lstm_dense.hpp>
#include <envmotion/nn/parallel_lstm_dense.hpp>
#include <envmotion/nn/params.hpp>
#include <envmotion/nn/sequential.hpp>
#include <envmotion/nn/weight_storage.hpp>

#include <envmotion/input/camera_to_avatar.hpp>
#include <envmotion/input/kinect_adapter.hpp>

#include <envmotion/dataset/clip_prep.hpp>
#include <envmotion/dataset/crouch.hpp>
#include <envmotion/dataset/dataset.hpp>
#include <envmotion/dataset/delay.hpp>
#include <envmotion/dataset/operator_sim.hpp>
#include <envmotion/dataset/scene_gen.hpp>

#include <envmotion/train/adam.hpp>
#include <envmotion/train/loss.hpp>
#include <envmotion/train/loss_curve.hpp>
#include <envmotion/train/lstm_dense_net.hpp>
#include <envmotion/train/progress.hpp>
#include <envmotion/train/reports.hpp>
#include <envmotion/train/tbptt.hpp>
#include <envmotion/train/trainer.hpp>
#include <envmotion/runtime/network.hpp>
#include <envmotion/runtime/smoothing.hpp>
#include <envmotion/runtime/foot_lock.hpp>
#include <envmotion/runtime/clearance.hpp>
#include <envmotion/runtime/avatar_driver.hpp>
#include <envmotion/runtime/crowd.hpp>
#include <envmotion/runtime/root_motion.hpp>
#include <envmotion/runtime/root_path.hpp>
#include <envmotion/runtime/pose_source.hpp>
#include <envmotion/runtime/drive.hpp>
#include <envmotion/runtime/metrics.hpp>
#include <envmotion/runtime/filmstrip.hpp>
#include <envmotion/runtime/evaluation.hpp>

#endif
