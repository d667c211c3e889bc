/* envmotion C ABI: drive avatars from C, C# (P/Invoke, Unity) or any FFI through opaque handles
 * and plain float arrays. Pure C99; the implementation is include/envmotion/c_api_impl.hpp
 * (built as the shared library envmotion_c). Reference, ownership, threading: docs/c_api.md.
 * SPDX-License-Identifier: MIT */
#ifndef ENVMOTION_C_API_H
#define ENVMOTION_C_API_H

#include <stddef.h>
#include <stdint.h>

/* EM_API marks the exported functions. Define ENVMOTION_C_STATIC when the implementation is
 * compiled into the caller's own program instead of the shared library. */
#if defined(ENVMOTION_C_STATIC)
#define EM_API
#elif defined(_WIN32)
#if defined(ENVMOTION_C_BUILDING)
#define EM_API __declspec(dllexport)
#else
#define EM_API __declspec(dllimport)
#endif
#elif defined(__GNUC__) || defined(__clang__)
#define EM_API __attribute__((visibility("default")))
#else
#define EM_API
#endif

/* No function of this API throws: C++ callers see them as noexcept. */
#if defined(__cplusplus)
#define EM_NOEXCEPT noexcept
#else
#define EM_NOEXCEPT
#endif

#if defined(__cplusplus)
extern "C" {
#endif

/* ---- Status, flags, frame info ------------------------------------------------------------ */

/** Every function that can fail returns an em_status (0 = success) or a value with a documented
 *  error value (NULL, 0, -2); em_last_error() / em_last_status() then say what went wrong. */
typedef int em_status;
#define EM_OK 0
#define EM_ERROR_INVALID_ARGUMENT 1 /* null handle or pointer, index out of range, bad box, bad value */
#define EM_ERROR_IO 2               /* a file could not be opened or read */
#define EM_ERROR_PARSE 3            /* a malformed model file */
#define EM_ERROR_DIMENSION 4        /* a model whose sizes do not fit the driver */
#define EM_ERROR_OUT_OF_MEMORY 5
#define EM_ERROR_INTERNAL 6         /* any other exception caught at the boundary */

/** em_frame_info.flags bits (the C++ runtime::DriverFlag values). */
#define EM_FLAG_INPUT_HELD 1u      /* some upper-body rotations were held (see held_inputs) */
#define EM_FLAG_ROOT_HELD 2u       /* root_x / root_z / heading not finite: the last good root was used */
#define EM_FLAG_OUTPUT_HELD 4u     /* the network output was not finite: last pose held, network reset */
#define EM_FLAG_SENSOR_ON 8u       /* at least one sensor cell is on */
#define EM_FLAG_GROUND_ADJUSTED 16u /* ground contact moved the body vertically */
#define EM_FLAG_SMOOTHED 256u            /* the output smoothing ran (EM_FEATURE_SMOOTHING) */
#define EM_FLAG_FOOT_LOCKED_LEFT 512u     /* the left foot was locked where it landed (EM_FEATURE_FOOT_LOCK) */
#define EM_FLAG_FOOT_LOCKED_RIGHT 1024u   /* the right foot was locked */
#define EM_FLAG_FOOT_LOCK_RELEASED 2048u  /* a lock was released early (over-stretched leg / root too far) */
#define EM_FLAG_CLEARANCE_ACTIVE 4096u    /* the ceiling safety net lowered the body (EM_FEATURE_CLEARANCE) */
#define EM_FLAG_CLEARANCE_LIMITED 8192u   /* the safety net reached its limits: still > 1 mm inside a box */

/** Number of upper-body input joints (Kinect v2 upper body) and of Kinect v2 joints. */
#define EM_UPPER_JOINT_COUNT 17
#define EM_KINECT_JOINT_COUNT 25

/** Kinect v2 tracking states (the SDK's TrackingState values) for em_driver_step_kinect. */
#define EM_KINECT_NOT_TRACKED 0
#define EM_KINECT_INFERRED 1
#define EM_KINECT_TRACKED 2

/** What one step produced besides the pose. Layout (40 bytes, no packing pragmas): offsets
 *  0, 8, 12, 16, 20, 24, 28, 32; mirrored by the C# struct in docs/c_api.md. */
typedef struct em_frame_info {
    uint64_t frame;              /* frames stepped since create / reset, this one included */
    uint32_t flags;              /* EM_FLAG_* bits */
    uint32_t held_inputs;        /* bit j: upper joint j was held (bad or missing) this frame */
    float head_height;           /* head joint above the floor, metres */
    float network_root_height;   /* the network's root-height channel, metres above the floor */
    float ground_offset;         /* vertical shift applied by ground contact, metres */
    int32_t crouched;            /* 1 when the head is well below its standing height */
    int32_t sensor_on_count;     /* sensor cells that are on (0..50) */
    int32_t reserved;            /* 0 */
} em_frame_info;

/** A loaded model (weights, skeleton, normalisation): immutable, shared by drivers. */
typedef struct em_model em_model;
/** One avatar: recurrent state, held values, scene, output buffers. */
typedef struct em_driver em_driver;

/* ---- Library ------------------------------------------------------------------------------- */

/** "MAJOR.MINOR.PATCH" of the library the code was built from. Static storage. */
EM_API const char* em_version(void) EM_NOEXCEPT;

/** The SIMD level the network kernels run at: "sse2", "avx2", "avx512" (x86-64), chosen from the
 *  CPU on first use, or the one the environment variable ENVMOTION_SIMD names; "neon" / the build's
 *  own level elsewhere. Static storage. NULL (see em_last_error) when ENVMOTION_SIMD names a level
 *  this build or CPU does not have; em_model_load then fails with the same message. */
EM_API const char* em_simd_level(void) EM_NOEXCEPT;

/** Message of the last failed call on this thread, "" when the last call succeeded. Thread-local;
 *  valid until the next em_ call on the same thread. Never NULL. */
EM_API const char* em_last_error(void) EM_NOEXCEPT;
/** Status of the last call on this thread (EM_OK when it succeeded). */
EM_API em_status em_last_status(void) EM_NOEXCEPT;

/** Name of upper-body input joint i (0..16, Kinect v2 names: SpineBase, SpineMid, ...), NULL
 *  when out of range. Static storage. */
EM_API const char* em_upper_joint_name(size_t i) EM_NOEXCEPT;

/* ---- Models -------------------------------------------------------------------------------- */

/** Loads a model file written by `envmotion train` (.emw). NULL on error (the message names the
 *  file). Release with em_model_destroy. */
EM_API em_model* em_model_load(const char* model_path) EM_NOEXCEPT;
/** Releases the caller's reference. Drivers created from the model keep it alive. NULL is a no-op. */
EM_API void em_model_destroy(em_model* model) EM_NOEXCEPT;
/** Number of output joints (0 on error). */
EM_API size_t em_model_joint_count(const em_model* model) EM_NOEXCEPT;

/* ---- Drivers ------------------------------------------------------------------------------- */

/** Loads a model and creates a driver with its own reference to it. NULL on error. */
EM_API em_driver* em_driver_create(const char* model_path) EM_NOEXCEPT;
/** Creates a driver on a loaded model (shared weights; reference counted). NULL on error. */
EM_API em_driver* em_driver_create_shared(const em_model* model) EM_NOEXCEPT;
/** Destroys the driver (and the model, if it held the last reference). NULL is a no-op. */
EM_API void em_driver_destroy(em_driver* driver) EM_NOEXCEPT;

/** Number of output joints J; 0 on error. */
EM_API size_t em_driver_joint_count(const em_driver* driver) EM_NOEXCEPT;
/** Name of output joint i ("Hips" first for the shipped models); NULL on error. The pointer is
 *  valid for the driver's lifetime. */
EM_API const char* em_driver_joint_name(const em_driver* driver, size_t i) EM_NOEXCEPT;
/** Parent of output joint i: -1 for the root, else an index < i; -2 on error. */
EM_API int em_driver_joint_parent(const em_driver* driver, size_t i) EM_NOEXCEPT;
/** Rest offset of output joint i from its parent (x, y, z metres, envmotion frame; the root's is
 *  its rest position) into out_xyz[3]: with the world rotations, world_position(i) =
 *  world_position(parent) + R(world_rotation(parent)) * offset(i). For building a matching rig. */
EM_API em_status em_driver_joint_offset(const em_driver* driver, size_t i, float* out_xyz) EM_NOEXCEPT;
/** Network input size: 101 (17 x 3 rotation values + 50 sensor cells) or 51 (no sensor); 0 on error. */
EM_API size_t em_driver_input_size(const em_driver* driver) EM_NOEXCEPT;

/** Replaces the scene the sensor sees by count axis-aligned boxes (min_xyz, max_xyz: count x 3
 *  floats, metres, envmotion world frame) and the floor height. Copies the data and builds the
 *  index (allocates: call between frames, not every frame). count 0 = empty scene (the pointers
 *  may then be NULL). Every box needs finite min < max on each axis; on error the previous scene
 *  stays. */
EM_API em_status em_driver_set_scene_boxes(em_driver* driver, const float* min_xyz, const float* max_xyz, size_t count,
                                           float floor_height) EM_NOEXCEPT;

/** One frame. upper_quats: 17 x (w, x, y, z) in em_upper_joint_name order (index 0 the pelvis
 *  frame in avatar space, the others local bone rotations); upper_confidence: 17 values in [0, 1]
 *  (below 0.25 = missing) or NULL = all 1. Bad joints (non-finite, not unit, missing) are held at
 *  their last good value and flagged. root_x, root_z: the avatar's floor position (metres);
 *  heading_rad: about +Y, 0 = facing +Z, pi/2 = facing +X.
 *  Outputs (each may be NULL): out_local_quats J x (w, x, y, z) local joint rotations (the root's in
 *  world space), out_world_positions J x (x, y, z) metres, info. Allocation-free. */
EM_API em_status em_driver_step(em_driver* driver, const float* upper_quats, const float* upper_confidence, float root_x, float root_z,
                                float heading_rad, float* out_local_quats, float* out_world_positions, em_frame_info* info) EM_NOEXCEPT;

/** One frame from live Kinect v2 joints: positions 25 x (x, y, z) in avatar space (metres, the
 *  SDK's JointType order; see docs/kinect.md for the camera-to-avatar transform), states 25
 *  EM_KINECT_* values or NULL = all tracked. Otherwise as em_driver_step. Allocation-free. */
EM_API em_status em_driver_step_kinect(em_driver* driver, const float* positions, const uint8_t* states, float root_x, float root_z,
                                       float heading_rad, float* out_local_quats, float* out_world_positions,
                                       em_frame_info* info) EM_NOEXCEPT;

/** em_root_motion.fields bits: which optional values of the struct are set. */
#define EM_ROOT_VELOCITY 1u  /* velocity_x, velocity_z */
#define EM_ROOT_TURN_RATE 2u /* turn_rate */
#define EM_ROOT_AHEAD 4u     /* ahead_xz */

/** The avatar's root for em_driver_step_ex. Layout (52 bytes, no packing pragmas): offsets 0, 4,
 *  8, 12, 16, 20, 24, 28. Values not named in `fields` (or not finite) are ignored: the driver
 *  then derives the velocity and turn rate from the stream of roots (finite differences over
 *  0.2 s, as the training data) and extrapolates the look-ahead along a circular arc. Only
 *  models with locomotion inputs (em_driver_locomotion_input_count > 0) read them. */
typedef struct em_root_motion {
    float x, z;                   /* floor position, metres, world frame */
    float heading;                /* radians about +Y, 0 = facing +Z, pi/2 = facing +X */
    uint32_t fields;              /* EM_ROOT_* bits */
    float velocity_x, velocity_z; /* root velocity, world frame, m/s */
    float turn_rate;              /* heading rate, rad/s (positive turns toward +X) */
    float ahead_xz[6];            /* the path's floor points 0.25, 0.5 and 1 s ahead: (x, z) each, world frame, metres */
} em_root_motion;

/** em_driver_step with the full root motion (explicit velocity, turn rate, path look-ahead).
 *  root must not be NULL; unknown bits in root->fields are an error. Allocation-free. */
EM_API em_status em_driver_step_ex(em_driver* driver, const float* upper_quats, const float* upper_confidence, const em_root_motion* root,
                                   float* out_local_quats, float* out_world_positions, em_frame_info* info) EM_NOEXCEPT;

/** Number of locomotion inputs the driver's model takes (0 for the paper's models; 12 for
 *  models trained with `dataset build --locomotion`, 15 with `--ceiling-behind` too, 16 with
 *  `--ceiling-drop` (the shipped default.emw), 19 with both); 0 on error. */
EM_API size_t em_driver_locomotion_input_count(const em_driver* driver) EM_NOEXCEPT;

/** The model's foot contacts of the last step (left, right; in [0, 1]) into out_lr[2]. Returns
 *  1 when the model predicts contacts, 0 when it has none (out_lr then gets 0, 0), -2 on error. */
EM_API int em_driver_foot_contacts(const em_driver* driver, float* out_lr) EM_NOEXCEPT;

/** World rotations J x (w, x, y, z) of the last step (identity before the first). */
EM_API em_status em_driver_world_rotations(const em_driver* driver, float* out_world_quats) EM_NOEXCEPT;

/** Start of a new sequence: clears the network state, held values and the frame counter. */
EM_API em_status em_driver_reset(em_driver* driver) EM_NOEXCEPT;

/** enable != 0: every sensor cell reads value (finite; 0 = "nothing around", the counterfactual);
 *  enable == 0: back to the scene. */
EM_API em_status em_driver_force_sensor(em_driver* driver, int enable, float value) EM_NOEXCEPT;

/** Post-network stages for em_driver_set_feature (docs/runtime.md); each is on by default. */
#define EM_FEATURE_SMOOTHING 1 /* One-Euro smoothing of the network's rotations and root height (0 frames latency; the filter the model file declares, metadata extra.smoothing, else the library's) */
#define EM_FEATURE_FOOT_LOCK 2 /* planted feet locked where they landed, legs re-solved by two-bone IK */
#define EM_FEATURE_CLEARANCE 3 /* ceiling safety net: pelvis lowered and spine flexed just enough */

/** Switches one post-network stage on (enable != 0) or off; a stage switched off forgets its
 *  state (locks, drop, filter history). An unknown feature is EM_ERROR_INVALID_ARGUMENT. */
EM_API em_status em_driver_set_feature(em_driver* driver, int feature, int enable) EM_NOEXCEPT;

/** Runs the driver's network step on `threads` threads from now on (1 = the caller's thread
 *  only, the default; 2 splits the LSTM's hidden units over the caller and one thread the driver
 *  owns, with the same results bit for bit: worth it for the paper-size LSTM, not for the shipped
 *  256-unit models; shapes without a compiled kernel stay on one thread). Allocates, starts or
 *  stops threads and starts a new sequence (as em_driver_reset): call between frames, not every
 *  frame. threads 0 is EM_ERROR_INVALID_ARGUMENT. */
EM_API em_status em_driver_set_network_threads(em_driver* driver, size_t threads) EM_NOEXCEPT;
/** Threads the driver's network step runs on (1 unless set above); 0 on error. */
EM_API size_t em_driver_network_threads(const em_driver* driver) EM_NOEXCEPT;

/* ---- Crowds -------------------------------------------------------------------------------- */

/** N avatars on one model stepped together (runtime::Crowd): one batched pass over the network's
 *  weights per frame for all of them, each avatar with its own input, root, scene, features and
 *  state; avatar i's results equal those of its own em_driver bit for bit. */
typedef struct em_crowd em_crowd;

/** Selects every avatar of a crowd in em_crowd_set_scene_boxes / em_crowd_reset / em_crowd_set_feature. */
#define EM_CROWD_ALL ((size_t)-1)

/** A crowd of `avatars` (>= 1) on a loaded model, stepped on `threads` threads (>= 1; the
 *  caller's and threads - 1 the crowd owns, each taking a contiguous range of avatars). NULL on
 *  error. Destroy with em_crowd_destroy; the crowd keeps its own reference to the model. */
EM_API em_crowd* em_crowd_create(const em_model* model, size_t avatars, size_t threads) EM_NOEXCEPT;
/** Stops the crowd's threads and releases it. NULL is a no-op. */
EM_API void em_crowd_destroy(em_crowd* crowd) EM_NOEXCEPT;
/** Number of avatars; 0 on error. */
EM_API size_t em_crowd_size(const em_crowd* crowd) EM_NOEXCEPT;
/** Number of output joints J per avatar; 0 on error. */
EM_API size_t em_crowd_joint_count(const em_crowd* crowd) EM_NOEXCEPT;

/** Avatar `avatar`'s scene (or every avatar's, one shared index, with EM_CROWD_ALL), as
 *  em_driver_set_scene_boxes. May be called from any thread, also while another thread is inside
 *  em_crowd_step: each avatar's step sees one whole scene, the old or the new (the new from the
 *  avatar's next step on at the latest). Allocates (builds the index). */
EM_API em_status em_crowd_set_scene_boxes(em_crowd* crowd, size_t avatar, const float* min_xyz, const float* max_xyz, size_t count,
                                          float floor_height) EM_NOEXCEPT;

/** One frame of every avatar (N = em_crowd_size). upper_quats: N x 17 x (w, x, y, z), avatar-major,
 *  each avatar's 17 as in em_driver_step; upper_confidence: N x 17 or NULL = all 1; roots: N
 *  em_root_motion (as em_driver_step_ex). Outputs (each may be NULL): out_local_quats N x J x 4,
 *  out_world_positions N x J x 3, infos N. Allocation-free. Not concurrently with another
 *  em_crowd_step / reset / set_feature on the same crowd. */
EM_API em_status em_crowd_step(em_crowd* crowd, const float* upper_quats, const float* upper_confidence, const em_root_motion* roots,
                               float* out_local_quats, float* out_world_positions, em_frame_info* infos) EM_NOEXCEPT;

/** New sequence for one avatar (or all, EM_CROWD_ALL), as em_driver_reset. */
EM_API em_status em_crowd_reset(em_crowd* crowd, size_t avatar) EM_NOEXCEPT;
/** em_driver_set_feature for one avatar (or all, EM_CROWD_ALL). */
EM_API em_status em_crowd_set_feature(em_crowd* crowd, size_t avatar, int feature, int enable) EM_NOEXCEPT;

#if defined(__cplusplus)
} /* extern "C" */
#endif

#endif /* ENVMOTION_C_API_H */
