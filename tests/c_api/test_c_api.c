/* The C ABI from C99: joint names, the corridor run against the C++ driver's reference output,
 * the sensor counterfactual, every error path, NaN input, and the Unity coordinate conversion
 * (docs/c_api.md) checked numerically.
 * Usage: test_c_api_c99 [MODEL.emw REFERENCE.txt]   (defaults from compile definitions)
 * SPDX-License-Identifier: MIT */
#include <envmotion/c_api.h>

#include "c_api_pattern.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef EMT_DEFAULT_MODEL
#define EMT_DEFAULT_MODEL "fast.emw"
#endif
#ifndef EMT_DEFAULT_REFERENCE
#define EMT_DEFAULT_REFERENCE "reference.txt"
#endif

#define MAXJ 64

static const char* g_model_path = EMT_DEFAULT_MODEL;
static int g_checks = 0;
static int g_failures = 0;

#define CHECK(cond)                                                                  \
    do {                                                                             \
        ++g_checks;                                                                  \
        if (!(cond)) {                                                               \
            ++g_failures;                                                            \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                            \
    } while (0)
#define CHECK_ERROR(status_expr, want_status, substring)                                                                  \
    do {                                                                                                                  \
        const int s_ = (status_expr);                                                                                     \
        ++g_checks;                                                                                                       \
        if (s_ != (want_status) || em_last_status() != (want_status) || !strstr(em_last_error(), (substring))) {          \
            ++g_failures;                                                                                                 \
            fprintf(stderr, "%s:%d: expected status %d with '%s', got %d / %d '%s'\n", __FILE__, __LINE__, (want_status), \
                    (substring), s_, em_last_status(), em_last_error());                                                  \
        }                                                                                                                 \
    } while (0)

static int all_finite(const float* v, size_t n) {
    size_t i;
    for (i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* ---- quaternion helpers (w, x, y, z), double ---- */
static void quat_mul(const double* a, const double* b, double* r) {
    r[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    r[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    r[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    r[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}
/* v' = R(q) v with the rotation matrix of a unit quaternion (the formula Unity's Quaternion * Vector3 uses too). */
static void quat_rotate(const double* q, const double* v, double* r) {
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    r[0] = (1 - 2 * (y * y + z * z)) * v[0] + 2 * (x * y - w * z) * v[1] + 2 * (x * z + w * y) * v[2];
    r[1] = 2 * (x * y + w * z) * v[0] + (1 - 2 * (x * x + z * z)) * v[1] + 2 * (y * z - w * x) * v[2];
    r[2] = 2 * (x * z - w * y) * v[0] + 2 * (y * z + w * x) * v[1] + (1 - 2 * (x * x + y * y)) * v[2];
}
/* The documented envmotion -> Unity conversion. */
static void pos_to_unity(const double* p, double* u) {
    u[0] = -p[0];
    u[1] = p[1];
    u[2] = p[2];
}
static void quat_to_unity(const double* q, double* u) {
    u[0] = q[0];
    u[1] = q[1];
    u[2] = -q[2];
    u[3] = -q[3];
}
static double quat_distance(const double* a, const double* b) { /* accepts q and -q */
    double dp = 0, dm = 0;
    int k;
    for (k = 0; k < 4; ++k) {
        dp = fmax(dp, fabs(a[k] - b[k]));
        dm = fmax(dm, fabs(a[k] + b[k]));
    }
    return fmin(dp, dm);
}

/* world_position(j) = world_position(parent) + R(world_rotation(parent)) * offset(j), from the API alone;
 * and the same after the Unity conversion of positions, rotations and offsets. */
static void test_offsets(em_driver* d, const float* wp, size_t J) {
    float wq[MAXJ * 4], o[3];
    double worst = 0, worst_u = 0;
    size_t j;
    int k;
    CHECK(em_driver_world_rotations(d, wq) == EM_OK);
    for (j = 1; j < J; ++j) {
        const size_t p = (size_t)em_driver_joint_parent(d, j);
        double qp[4], off[3], r[3], qpu[4], offu[3], ru[3], pu[3], ju[3], pe[3], je[3];
        CHECK(em_driver_joint_offset(d, j, o) == EM_OK);
        for (k = 0; k < 4; ++k) qp[k] = wq[4 * p + (size_t)k];
        for (k = 0; k < 3; ++k) {
            off[k] = o[k];
            pe[k] = wp[3 * p + (size_t)k];
            je[k] = wp[3 * j + (size_t)k];
        }
        quat_rotate(qp, off, r);
        for (k = 0; k < 3; ++k) worst = fmax(worst, fabs(pe[k] + r[k] - je[k]));
        quat_to_unity(qp, qpu);
        pos_to_unity(off, offu);
        pos_to_unity(pe, pu);
        pos_to_unity(je, ju);
        quat_rotate(qpu, offu, ru);
        for (k = 0; k < 3; ++k) worst_u = fmax(worst_u, fabs(pu[k] + ru[k] - ju[k]));
    }
    printf("forward kinematics from the API's offsets and world rotations: worst %.3g m (envmotion), %.3g m (Unity)\n", worst, worst_u);
    CHECK(worst < 1e-5 && worst_u < 1e-5);
    CHECK_ERROR(em_driver_joint_offset(d, J, o), EM_ERROR_INVALID_ARGUMENT, "out of range");
    CHECK_ERROR(em_driver_joint_offset(d, 0, NULL), EM_ERROR_INVALID_ARGUMENT, "out_xyz is NULL");
    CHECK_ERROR(em_driver_joint_offset(NULL, 0, o), EM_ERROR_INVALID_ARGUMENT, "driver is NULL");
}

/* A Unity box (Bounds min/max) converts to envmotion min = (-max.x, min.y, min.z), max = (-min.x, max.y, max.z):
 * a point is inside the Unity box iff its converted point is inside the converted box; the sensor sees it. */
static void test_unity_box(em_driver* d) {
    const double umin[3] = {-2.0, 1.3, 3.0}, umax[3] = {-0.5, 2.0, 4.0};
    float emin[3], emax[3];
    int i, k, agree = 1;
    em_frame_info info;
    float q[17 * 4], rx, rz, h;
    emin[0] = (float)-umax[0];
    emax[0] = (float)-umin[0];
    for (k = 1; k < 3; ++k) {
        emin[k] = (float)umin[k];
        emax[k] = (float)umax[k];
    }
    for (i = 0; i < 1000; ++i) {
        const double pu[3] = {-3.0 + 0.0037 * i * 1.7, 1.0 + 0.0013 * i, 2.5 + 0.0021 * i};
        double pe[3];
        int in_u = 1, in_e = 1;
        pos_to_unity(pu, pe); /* the map is its own inverse */
        for (k = 0; k < 3; ++k) {
            in_u = in_u && pu[k] >= umin[k] && pu[k] <= umax[k];
            in_e = in_e && pe[k] >= emin[k] && pe[k] <= emax[k];
        }
        agree = agree && in_u == in_e;
    }
    CHECK(agree);
    /* The box is at Unity x < 0: the avatar's left in Unity (+X right); envmotion has the left at +X. */
    CHECK(emin[0] > 0.0f);
    CHECK(em_driver_set_scene_boxes(d, emin, emax, 1, 0) == EM_OK);
    emt_frame(0, q, &rx, &rz, &h);
    CHECK(em_driver_step(d, q, NULL, 0.0f, 3.5f, 0.0f, NULL, NULL, &info) == EM_OK);
    CHECK(info.sensor_on_count > 0);
}

static void test_unity_conversion(em_driver* d, const float* lq, size_t J) {
    /* 1. For rotations about many axes and vectors: R(to_unity(q)) to_unity(v) == to_unity(R(q) v). */
    double worst = 0, worst_wrong = 0;
    int i, k;
    for (i = 0; i < 200; ++i) {
        const double ax = sin(1.3 * i + 0.1), ay = cos(0.7 * i + 0.4), az = sin(0.37 * i + 2.0);
        const double n = sqrt(ax * ax + ay * ay + az * az), angle = 0.05 * i - 3.0;
        const double q[4] = {cos(0.5 * angle), ax / n * sin(0.5 * angle), ay / n * sin(0.5 * angle), az / n * sin(0.5 * angle)};
        const double v[3] = {cos(0.11 * i), 0.5 - 0.01 * i, sin(0.23 * i) * 2.0};
        double qu[4], vu[3], rv[3], rvu[3], want[3];
        quat_to_unity(q, qu);
        pos_to_unity(v, vu);
        quat_rotate(q, v, rv);
        pos_to_unity(rv, want);
        quat_rotate(qu, vu, rvu);
        for (k = 0; k < 3; ++k) worst = fmax(worst, fabs(rvu[k] - want[k]));
        /* Negative control: the conjugate (w, -x, -y, -z), a common wrong guess, does not do it. */
        qu[1] = -q[1];
        qu[2] = -q[2];
        qu[3] = -q[3];
        quat_rotate(qu, vu, rvu);
        for (k = 0; k < 3; ++k) worst_wrong = fmax(worst_wrong, fabs(rvu[k] - want[k]));
    }
    printf("unity conversion: rotate-then-convert vs convert-then-rotate, worst %.3g over 200 cases (conjugate instead: %.3g)\n",
           worst, worst_wrong);
    CHECK(worst < 1e-12);
    CHECK(worst_wrong > 0.5);

    /* 2. On the driver's output: world(j) = world(parent) * local(j) holds before and after conversion
     *    (the map is a homomorphism), and a world rotation applied to the converted forward axis
     *    matches the converted envmotion result. */
    {
        float wq[MAXJ * 4];
        double worst_e = 0, worst_u = 0;
        size_t j;
        CHECK(em_driver_world_rotations(d, wq) == EM_OK);
        for (j = 1; j < J; ++j) {
            const int p = em_driver_joint_parent(d, j);
            double wp[4], l[4], w[4], r[4], wpu[4], lu[4], wu[4], ru[4];
            for (k = 0; k < 4; ++k) {
                wp[k] = wq[4 * (size_t)p + (size_t)k];
                l[k] = lq[4 * j + (size_t)k];
                w[k] = wq[4 * j + (size_t)k];
            }
            quat_mul(wp, l, r);
            worst_e = fmax(worst_e, quat_distance(r, w));
            quat_to_unity(wp, wpu);
            quat_to_unity(l, lu);
            quat_to_unity(w, wu);
            quat_mul(wpu, lu, ru);
            worst_u = fmax(worst_u, quat_distance(ru, wu));
        }
        printf("unity conversion: world = parent world * local, worst %.3g (envmotion) %.3g (Unity)\n", worst_e, worst_u);
        CHECK(worst_e < 1e-5);
        CHECK(worst_u < 1e-5);
    }

    /* 3. Heading: envmotion heading h faces (sin h, 0, cos h); Unity yaw psi = -h faces (sin psi, 0, cos psi)
     *    = the converted direction, and the converted yaw quaternion is Unity's yaw(-h). */
    {
        double worst_h = 0;
        for (i = 0; i < 64; ++i) {
            const double h = -3.1 + 0.1 * i, psi = -h;
            const double fe[3] = {sin(h), 0, cos(h)}, yaw_e[4] = {cos(0.5 * h), 0, sin(0.5 * h), 0};
            const double yaw_u_want[4] = {cos(0.5 * psi), 0, sin(0.5 * psi), 0}, z[3] = {0, 0, 1};
            double fu[3], fe_conv[3], yaw_u[4], fz[3];
            pos_to_unity(fe, fe_conv);
            fu[0] = sin(psi);
            fu[1] = 0;
            fu[2] = cos(psi);
            quat_to_unity(yaw_e, yaw_u);
            quat_rotate(yaw_e, z, fz); /* envmotion: yaw(h) turns +Z into the facing direction */
            for (k = 0; k < 3; ++k) worst_h = fmax(worst_h, fmax(fabs(fu[k] - fe_conv[k]), fabs(fz[k] - fe[k])));
            worst_h = fmax(worst_h, quat_distance(yaw_u, yaw_u_want));
        }
        CHECK(worst_h < 1e-12);
    }
}

/* ---- the reference file written by the C++ driver (c_api_reference --write) ---- */
typedef struct {
    size_t joints;
    int frames;
    double* rows; /* frames x (8 + 7 J) */
} reference;

static int read_reference(const char* path, reference* r) {
    FILE* f = fopen(path, "r");
    size_t n, i;
    if (!f) return 0;
    if (fscanf(f, "envmotion-c-api-reference 1 joints %lu frames %d", (unsigned long*)&r->joints, &r->frames) != 2) {
        fclose(f);
        return 0;
    }
    n = (size_t)r->frames * (8 + 7 * r->joints);
    r->rows = (double*)malloc(n * sizeof(double));
    for (i = 0; i < n; ++i)
        if (fscanf(f, "%lf", &r->rows[i]) != 1) {
            fclose(f);
            return 0;
        }
    fclose(f);
    return 1;
}

static void test_errors(const char* model_path) {
    float q[17 * 4], out[MAXJ * 4];
    em_frame_info info;
    const float bmin[6] = {0, 0, 0, 0, 0, 0}, bmax[6] = {1, 1, 1, 1, -1, 1};
    em_driver* d;
    em_model* m;
    int k;
    for (k = 0; k < 17; ++k) {
        q[4 * k] = 1;
        q[4 * k + 1] = q[4 * k + 2] = q[4 * k + 3] = 0;
    }
    /* Missing model file: NULL, the message names the file. */
    CHECK(em_driver_create("/nonexistent/dir/missing_model.emw") == NULL);
    CHECK(strstr(em_last_error(), "missing_model.emw") != NULL);
    CHECK(em_last_status() == EM_ERROR_IO);
    printf("missing model: %s\n", em_last_error());
    CHECK(em_model_load("/nonexistent/other_missing.emw") == NULL);
    CHECK(strstr(em_last_error(), "other_missing.emw") != NULL);
    /* A file that is not a model: parse error naming it. */
    CHECK(em_driver_create(__FILE__) == NULL);
    CHECK(em_last_status() == EM_ERROR_PARSE || em_last_status() == EM_ERROR_IO);
    CHECK(strstr(em_last_error(), "test_c_api.c") != NULL);
    /* NULL everywhere. */
    CHECK(em_driver_create(NULL) == NULL);
    CHECK(em_last_status() == EM_ERROR_INVALID_ARGUMENT);
    CHECK(em_driver_create_shared(NULL) == NULL);
    CHECK(strstr(em_last_error(), "em_driver_create_shared: model is NULL") != NULL);
    CHECK(em_model_load(NULL) == NULL);
    CHECK_ERROR(em_driver_step(NULL, q, NULL, 0, 0, 0, out, NULL, &info), EM_ERROR_INVALID_ARGUMENT, "em_driver_step: driver is NULL");
    CHECK_ERROR(em_driver_step_kinect(NULL, q, NULL, 0, 0, 0, NULL, NULL, NULL), EM_ERROR_INVALID_ARGUMENT, "driver is NULL");
    CHECK_ERROR(em_driver_set_scene_boxes(NULL, bmin, bmax, 1, 0), EM_ERROR_INVALID_ARGUMENT, "driver is NULL");
    CHECK_ERROR(em_driver_reset(NULL), EM_ERROR_INVALID_ARGUMENT, "em_driver_reset: driver is NULL");
    CHECK_ERROR(em_driver_force_sensor(NULL, 1, 0), EM_ERROR_INVALID_ARGUMENT, "driver is NULL");
    CHECK_ERROR(em_driver_world_rotations(NULL, out), EM_ERROR_INVALID_ARGUMENT, "driver is NULL");
    CHECK(em_driver_joint_count(NULL) == 0 && em_last_status() == EM_ERROR_INVALID_ARGUMENT);
    CHECK(em_driver_joint_name(NULL, 0) == NULL && em_last_status() == EM_ERROR_INVALID_ARGUMENT);
    CHECK(em_driver_joint_parent(NULL, 0) == -2 && em_last_status() == EM_ERROR_INVALID_ARGUMENT);
    CHECK(em_driver_input_size(NULL) == 0 && em_last_status() == EM_ERROR_INVALID_ARGUMENT);
    CHECK(em_model_joint_count(NULL) == 0 && em_last_status() == EM_ERROR_INVALID_ARGUMENT);
    em_driver_destroy(NULL); /* no-ops */
    em_model_destroy(NULL);
    CHECK(em_last_status() == EM_OK && em_last_error()[0] == '\0');
    CHECK(em_upper_joint_name(17) == NULL && em_last_status() == EM_ERROR_INVALID_ARGUMENT);

    m = em_model_load(model_path);
    CHECK(m != NULL);
    if (!m) return;
    /* A model handle passed as a driver is recognised. */
    CHECK_ERROR(em_driver_reset((em_driver*)(void*)m), EM_ERROR_INVALID_ARGUMENT, "not a live em_driver handle");
    d = em_driver_create_shared(m);
    CHECK(d != NULL);
    if (!d) return;
    em_model_destroy(m); /* the driver keeps the model alive */
    CHECK(em_driver_joint_count(d) == 31);
    CHECK(em_driver_joint_name(d, 31) == NULL && strstr(em_last_error(), "joint index out of range"));
    CHECK(em_driver_joint_parent(d, 1000) == -2);
    /* Null outputs/inputs. */
    CHECK_ERROR(em_driver_step(d, NULL, NULL, 0, 0, 0, NULL, NULL, NULL), EM_ERROR_INVALID_ARGUMENT, "upper_quats is NULL");
    CHECK_ERROR(em_driver_step_kinect(d, NULL, NULL, 0, 0, 0, NULL, NULL, NULL), EM_ERROR_INVALID_ARGUMENT, "positions is NULL");
    CHECK_ERROR(em_driver_world_rotations(d, NULL), EM_ERROR_INVALID_ARGUMENT, "out_world_quats is NULL");
    CHECK(em_driver_step(d, q, NULL, 0, 0, 0, NULL, NULL, NULL) == EM_OK); /* every output optional */
    CHECK(em_last_status() == EM_OK && em_last_error()[0] == '\0');        /* success clears the error */
    /* Bad boxes: min > max on y of box 1; NULL arrays; non-finite floor. The old scene stays. */
    {
        const float good_min[3] = {-1, 1.2f, -1}, good_max[3] = {1, 2.5f, 1};
        const float nan = (float)NAN;
        em_frame_info before, after;
        CHECK(em_driver_set_scene_boxes(d, good_min, good_max, 1, 0) == EM_OK);
        CHECK(em_driver_step(d, q, NULL, 0, 0, 0, NULL, NULL, &before) == EM_OK);
        CHECK(before.sensor_on_count > 0);
        CHECK_ERROR(em_driver_set_scene_boxes(d, bmin, bmax, 2, 0), EM_ERROR_INVALID_ARGUMENT, "box 1");
        printf("bad box: %s\n", em_last_error());
        CHECK_ERROR(em_driver_set_scene_boxes(d, NULL, bmax, 2, 0), EM_ERROR_INVALID_ARGUMENT, "NULL with count > 0");
        CHECK_ERROR(em_driver_set_scene_boxes(d, good_min, good_max, 1, nan), EM_ERROR_INVALID_ARGUMENT, "floor_height");
        CHECK(em_driver_step(d, q, NULL, 0, 0, 0, NULL, NULL, &after) == EM_OK);
        CHECK(after.sensor_on_count == before.sensor_on_count);
        CHECK(em_driver_set_scene_boxes(d, NULL, NULL, 0, 0) == EM_OK); /* empty scene */
        CHECK(em_driver_step(d, q, NULL, 0, 0, 0, NULL, NULL, &after) == EM_OK);
        CHECK(after.sensor_on_count == 0 && (after.flags & EM_FLAG_SENSOR_ON) == 0);
        CHECK_ERROR(em_driver_force_sensor(d, 1, nan), EM_ERROR_INVALID_ARGUMENT, "finite");
        /* Post-network stages: smoothing on by default (flag), switched off and on again. */
        CHECK((after.flags & EM_FLAG_SMOOTHED) != 0);
        CHECK_ERROR(em_driver_set_feature(d, 99, 1), EM_ERROR_INVALID_ARGUMENT, "EM_FEATURE_SMOOTHING (1)");
        CHECK_ERROR(em_driver_set_feature(NULL, EM_FEATURE_SMOOTHING, 1), EM_ERROR_INVALID_ARGUMENT, "driver is NULL");
        CHECK(em_driver_set_feature(d, EM_FEATURE_SMOOTHING, 0) == EM_OK && em_driver_set_feature(d, EM_FEATURE_FOOT_LOCK, 0) == EM_OK &&
              em_driver_set_feature(d, EM_FEATURE_CLEARANCE, 0) == EM_OK);
        CHECK(em_driver_step(d, q, NULL, 0, 0, 0, NULL, NULL, &after) == EM_OK);
        CHECK((after.flags & (EM_FLAG_SMOOTHED | EM_FLAG_FOOT_LOCKED_LEFT | EM_FLAG_FOOT_LOCKED_RIGHT | EM_FLAG_CLEARANCE_ACTIVE)) == 0);
        CHECK(em_driver_set_feature(d, EM_FEATURE_SMOOTHING, 1) == EM_OK && em_driver_set_feature(d, EM_FEATURE_FOOT_LOCK, 1) == EM_OK &&
              em_driver_set_feature(d, EM_FEATURE_CLEARANCE, 1) == EM_OK);
        CHECK(em_driver_step(d, q, NULL, 0, 0, 0, NULL, NULL, &after) == EM_OK);
        CHECK((after.flags & EM_FLAG_SMOOTHED) != 0);
    }
    /* Kinect: a bad tracking state; NULL states = all tracked. */
    {
        float pos[25 * 3];
        unsigned char st[25];
        for (k = 0; k < 25; ++k) {
            pos[3 * k] = 0.01f * (float)k;
            pos[3 * k + 1] = 0.8f + 0.03f * (float)k;
            pos[3 * k + 2] = 0;
            st[k] = EM_KINECT_TRACKED;
        }
        st[4] = 7;
        CHECK_ERROR(em_driver_step_kinect(d, pos, st, 0, 0, 0, NULL, NULL, NULL), EM_ERROR_INVALID_ARGUMENT, "states");
        CHECK(em_driver_step_kinect(d, pos, NULL, 0, 0, 0, out, NULL, &info) == EM_OK);
        CHECK(all_finite(out, 31 * 4));
    }
    em_driver_destroy(d);
}

/* em_driver_step_ex: without optional fields it equals em_driver_step; an explicit velocity
 * changes the pose only for models with locomotion inputs; bad arguments are named. */
static void test_step_ex(const char* model_path) {
    em_model* m = em_model_load(model_path);
    em_driver *a, *b, *c;
    float q[17 * 4], pa[MAXJ * 3], pb[MAXJ * 3], pc[MAXJ * 3], contact[2] = {-1, -1};
    em_root_motion r;
    em_frame_info ia, ib;
    size_t J, k, loco;
    int f, same_ab = 1, same_ac = 1;
    CHECK(m != NULL);
    if (!m) return;
    a = em_driver_create_shared(m);
    b = em_driver_create_shared(m);
    c = em_driver_create_shared(m);
    em_model_destroy(m);
    CHECK(a && b && c);
    if (!a || !b || !c) return;
    J = em_driver_joint_count(a);
    loco = em_driver_locomotion_input_count(a);
    /* 12 with --locomotion; + 3 ceiling-behind and / or + 4 ceiling-drop inputs (default.emw: 16) */
    CHECK(loco == 0 || loco == 12 || loco == 15 || loco == 16 || loco == 19);
    CHECK(em_driver_input_size(a) == 101 + loco || em_driver_input_size(a) == 51 + loco);
    for (k = 0; k < 17; ++k) {
        q[4 * k] = 1;
        q[4 * k + 1] = q[4 * k + 2] = q[4 * k + 3] = 0;
    }
    memset(&r, 0, sizeof r);
    for (f = 0; f < 20; ++f) {
        const float z = (float)f / 30.0f; /* 1 m/s along +Z */
        r.x = 0;
        r.z = z;
        r.heading = 0;
        r.fields = 0;
        CHECK(em_driver_step(a, q, NULL, 0, z, 0, NULL, pa, &ia) == EM_OK);
        CHECK(em_driver_step_ex(b, q, NULL, &r, NULL, pb, &ib) == EM_OK);
        r.fields = EM_ROOT_VELOCITY | EM_ROOT_TURN_RATE | EM_ROOT_AHEAD;
        r.velocity_x = 0;
        r.velocity_z = 2.0f; /* not the stream's 1 m/s */
        r.turn_rate = 0;
        r.ahead_xz[0] = 0, r.ahead_xz[1] = z + 0.5f, r.ahead_xz[2] = 0, r.ahead_xz[3] = z + 1.0f, r.ahead_xz[4] = 0, r.ahead_xz[5] = z + 2.0f;
        CHECK(em_driver_step_ex(c, q, NULL, &r, NULL, pc, NULL) == EM_OK);
        for (k = 0; k < 3 * J; ++k) {
            same_ab = same_ab && pa[k] == pb[k];
            same_ac = same_ac && pa[k] == pc[k];
        }
        CHECK(ia.frame == ib.frame && ia.flags == ib.flags);
    }
    CHECK(same_ab);
    CHECK(same_ac == (loco == 0)); /* only a locomotion model reads the explicit values */
    k = (size_t)em_driver_foot_contacts(a, contact);
    CHECK(k == 0 || k == 1);
    CHECK(contact[0] >= 0 && contact[0] <= 1 && contact[1] >= 0 && contact[1] <= 1);
    CHECK_ERROR(em_driver_step_ex(a, q, NULL, NULL, NULL, NULL, NULL), EM_ERROR_INVALID_ARGUMENT, "root is NULL");
    r.fields = 8;
    CHECK_ERROR(em_driver_step_ex(a, q, NULL, &r, NULL, NULL, NULL), EM_ERROR_INVALID_ARGUMENT, "root->fields");
    CHECK_ERROR(em_driver_step_ex(NULL, q, NULL, &r, NULL, NULL, NULL), EM_ERROR_INVALID_ARGUMENT, "driver is NULL");
    CHECK(em_driver_foot_contacts(a, NULL) == -2);
    CHECK(em_driver_locomotion_input_count(NULL) == 0 && em_last_status() == EM_ERROR_INVALID_ARGUMENT);
    em_driver_destroy(a);
    em_driver_destroy(b);
    em_driver_destroy(c);
}

static void test_nan_inputs(em_driver* d) {
    float q[17 * 4], conf[17], lq[MAXJ * 4], wp[MAXJ * 3], lq_ref[MAXJ * 4], wp_ref[MAXJ * 3], rx, rz, h;
    em_frame_info info;
    em_driver* ref;
    em_model* m;
    size_t J = em_driver_joint_count(d), i;
    int t;
    /* A second driver on the same model sees the good value where d sees NaN: the held value must be it. */
    CHECK(em_driver_reset(d) == EM_OK);
    CHECK(em_driver_set_scene_boxes(d, emt_box_min, emt_box_max, EMT_BOXES, 0) == EM_OK);
    m = em_model_load(g_model_path);
    ref = em_driver_create_shared(m);
    em_model_destroy(m);
    CHECK(ref != NULL);
    if (!ref) return;
    CHECK(em_driver_set_scene_boxes(ref, emt_box_min, emt_box_max, EMT_BOXES, 0) == EM_OK);
    for (i = 0; i < 17; ++i) conf[i] = 1.0f;
    for (t = 0; t < 10; ++t) {
        emt_frame(t, q, &rx, &rz, &h);
        em_driver_step(d, q, conf, rx, rz, h, lq, wp, &info);
        em_driver_step(ref, q, conf, rx, rz, h, lq_ref, wp_ref, NULL);
    }
    /* Frame 10: ElbowLeft NaN, WristLeft Inf, Neck missing (confidence 0) in d; ref gets frame 9's values
     * for those joints (which is what d holds). */
    {
        float q9[17 * 4], qref[17 * 4];
        emt_frame(9, q9, &rx, &rz, &h);
        emt_frame(10, q, &rx, &rz, &h);
        memcpy(qref, q, sizeof q);
        for (i = 0; i < 4; ++i) {
            qref[4 * 5 + i] = q9[4 * 5 + i];
            qref[4 * 6 + i] = q9[4 * 6 + i];
            qref[4 * 2 + i] = q9[4 * 2 + i];
        }
        q[4 * 5 + 1] = (float)NAN;
        q[4 * 6 + 0] = (float)INFINITY;
        conf[2] = 0.0f;
        CHECK(em_driver_step(d, q, conf, rx, rz, h, lq, wp, &info) == EM_OK);
        CHECK((info.flags & EM_FLAG_INPUT_HELD) != 0);
        CHECK(info.held_inputs == ((1u << 5) | (1u << 6) | (1u << 2)));
        CHECK(all_finite(lq, J * 4) && all_finite(wp, J * 3));
        CHECK(em_driver_step(ref, qref, NULL, rx, rz, h, lq_ref, wp_ref, NULL) == EM_OK);
        CHECK(memcmp(wp, wp_ref, J * 3 * sizeof(float)) == 0);
        CHECK(memcmp(lq, lq_ref, J * 4 * sizeof(float)) == 0);
        conf[2] = 1.0f;
    }
    /* NaN root and NaN heading: held, flagged, finite. */
    emt_frame(11, q, &rx, &rz, &h);
    CHECK(em_driver_step(d, q, conf, (float)NAN, rz, h, lq, wp, &info) == EM_OK);
    CHECK((info.flags & EM_FLAG_ROOT_HELD) != 0 && all_finite(wp, J * 3));
    CHECK(fabs(wp[2] - 0.04f * 10) < 1e-5); /* the root stays at frame 10's z */
    CHECK(em_driver_step(d, q, conf, rx, rz, (float)NAN, lq, wp, &info) == EM_OK);
    CHECK((info.flags & EM_FLAG_ROOT_HELD) != 0 && all_finite(lq, J * 4));
    /* All-NaN input and NaN confidences. */
    for (i = 0; i < 17 * 4; ++i) q[i] = (float)NAN;
    for (i = 0; i < 17; ++i) conf[i] = (float)NAN;
    CHECK(em_driver_step(d, q, conf, rx, rz, h, lq, wp, &info) == EM_OK);
    CHECK(info.held_inputs == 0x1ffffu && all_finite(lq, J * 4) && all_finite(wp, J * 3) && isfinite(info.head_height));
    em_driver_destroy(ref);
}

/* path = the directory of g_model_path + file (the other shipped models lie beside the default).
 * 0 when it does not fit. */
static int emt_sibling_model(char* path, size_t size, const char* file) {
    const char* slash = strrchr(g_model_path, '/');
    const size_t dir = slash ? (size_t)(slash - g_model_path) + 1 : 0;
    if (dir + strlen(file) + 1 > size) return 0;
    memcpy(path, g_model_path, dir);
    strcpy(path + dir, file);
    return 1;
}

/* The sensor reaches the network through the C API (paper.emw beside the default model: the paper's
 * 101 inputs, the sensor its only view of the scene; safety net off so only the network acts): the head
 * is lower under the ceiling than with the sensor forced off by at least 5 cm, and forced off the head
 * under the ceiling is where it is in the open. */
static void test_sensor_counterfactual_paper(void) {
    char path[4096];
    em_driver *on, *off;
    em_frame_info info, info_off;
    float q[17 * 4], lq[MAXJ * 4], wp[MAXJ * 3];
    float rx, rz, h;
    double head_open = 0, head_ceil = 0, head_ceil_off = 0;
    int n_open = 0, n_ceil = 0, t, have_path;
    have_path = emt_sibling_model(path, sizeof path, "paper.emw");
    CHECK(have_path);
    if (!have_path) return;
    on = em_driver_create(path);
    off = em_driver_create(path);
    CHECK(on != NULL && off != NULL);
    if (!on || !off) return;
    CHECK(em_driver_input_size(on) == 101 && em_driver_locomotion_input_count(on) == 0);
    CHECK(em_driver_set_feature(on, EM_FEATURE_CLEARANCE, 0) == EM_OK && em_driver_set_feature(off, EM_FEATURE_CLEARANCE, 0) == EM_OK);
    CHECK(em_driver_set_scene_boxes(on, emt_box_min, emt_box_max, EMT_BOXES, 0.0f) == EM_OK);
    CHECK(em_driver_set_scene_boxes(off, emt_box_min, emt_box_max, EMT_BOXES, 0.0f) == EM_OK);
    CHECK(em_driver_force_sensor(off, 1, 0.0f) == EM_OK);
    for (t = 0; t < EMT_FRAMES; ++t) {
        emt_frame(t, q, &rx, &rz, &h);
        CHECK(em_driver_step(on, q, NULL, rx, rz, h, lq, wp, &info) == EM_OK);
        CHECK(em_driver_step(off, q, NULL, rx, rz, h, lq, wp, &info_off) == EM_OK);
        if (rz > 1.0f && rz < 2.5f) {
            head_open += info.head_height;
            ++n_open;
        } else if (rz > EMT_CEIL_Z0 + 0.5 && rz < EMT_CEIL_Z1) {
            head_ceil += info.head_height;
            head_ceil_off += info_off.head_height;
            ++n_ceil;
        }
    }
    CHECK(n_open > 20 && n_ceil > 20);
    if (n_open && n_ceil) {
        head_open /= n_open;
        head_ceil /= n_ceil;
        head_ceil_off /= n_ceil;
    }
    printf("paper.emw sensor counterfactual: head open %.3f m, under the ceiling %.3f m with the sensor, %.3f m forced off\n", head_open,
           head_ceil, head_ceil_off);
    CHECK(head_ceil < head_ceil_off - 0.05);
    CHECK(fabs(head_ceil_off - head_open) < 0.02);
    em_driver_destroy(on);
    em_driver_destroy(off);
}

int main(int argc, char** argv) {
    const char* ref_path = EMT_DEFAULT_REFERENCE;
    reference ref;
    em_model* model;
    em_driver *d, *off;
    size_t J, j;
    int t, k, have_head = 0;
    float q[17 * 4], lq[MAXJ * 4], wp[MAXJ * 3], lq_off[MAXJ * 4], wp_off[MAXJ * 3], rx, rz, h;
    double worst_q = 0, worst_p = 0, worst_info = 0;
    double head_open = 0, head_ceil = 0, head_ceil_off = 0;
    int n_open = 0, n_ceil = 0, flags_mismatch = 0, sensor_frames = 0;
    em_frame_info info, info_off;

    if (argc == 3) {
        g_model_path = argv[1];
        ref_path = argv[2];
    }
    printf("envmotion C API %s, model %s\n", em_version(), g_model_path);
    CHECK(strcmp(em_version(), "0.1.0") == 0 || strchr(em_version(), '.') != NULL);
    {
        /* The kernels' SIMD level: one of the names nn/dispatch.hpp documents, also under ENVMOTION_SIMD. */
        const char* level = em_simd_level();
        CHECK(level != NULL);
        if (level) {
            printf("SIMD level %s\n", level);
            CHECK(strcmp(level, "sse2") == 0 || strcmp(level, "avx2") == 0 || strcmp(level, "avx512") == 0 ||
                  strcmp(level, "neon") == 0 || strcmp(level, "scalar") == 0 || strcmp(level, "generic") == 0);
            CHECK(em_last_status() == EM_OK);
        }
    }
    CHECK(em_upper_joint_name(0) && strcmp(em_upper_joint_name(0), "SpineBase") == 0);
    CHECK(em_upper_joint_name(3) && strcmp(em_upper_joint_name(3), "Head") == 0);
    CHECK(em_upper_joint_name(16) && strcmp(em_upper_joint_name(16), "ThumbRight") == 0);

    test_errors(g_model_path);
    test_step_ex(g_model_path);

    if (!read_reference(ref_path, &ref)) {
        fprintf(stderr, "cannot read the reference %s (written by c_api_reference --write)\n", ref_path);
        return 1;
    }
    model = em_model_load(g_model_path);
    if (!model) {
        fprintf(stderr, "%s\n", em_last_error());
        return 1;
    }
    d = em_driver_create_shared(model);
    off = em_driver_create_shared(model);
    em_model_destroy(model);
    if (!d || !off) return 1;
    J = em_driver_joint_count(d);
    CHECK(J == ref.joints && J <= MAXJ);
    CHECK(em_driver_input_size(d) == 101 + em_driver_locomotion_input_count(d));
    CHECK(strcmp(em_driver_joint_name(d, 0), "Hips") == 0);
    CHECK(em_driver_joint_parent(d, 0) == -1);
    for (j = 0; j < J; ++j) {
        const char* name = em_driver_joint_name(d, j);
        CHECK(name != NULL && name[0] != '\0');
        if (name && strcmp(name, "Head") == 0) have_head = 1;
        if (j > 0) CHECK(em_driver_joint_parent(d, j) >= 0 && (size_t)em_driver_joint_parent(d, j) < j);
    }
    CHECK(have_head);
    CHECK(strcmp(em_driver_joint_name(d, 4), "LeftFoot") == 0);
    CHECK(em_driver_joint_name(d, 0) == em_driver_joint_name(d, 0)); /* stable pointer */

    CHECK(em_driver_set_scene_boxes(d, emt_box_min, emt_box_max, EMT_BOXES, 0.0f) == EM_OK);
    CHECK(em_driver_set_scene_boxes(off, emt_box_min, emt_box_max, EMT_BOXES, 0.0f) == EM_OK);
    CHECK(em_driver_force_sensor(off, 1, 0.0f) == EM_OK);
    for (t = 0; t < EMT_FRAMES; ++t) {
        const double* row = ref.rows + (size_t)t * (8 + 7 * J);
        emt_frame(t, q, &rx, &rz, &h);
        CHECK(em_driver_step(d, q, NULL, rx, rz, h, lq, wp, &info) == EM_OK);
        CHECK(em_driver_step(off, q, NULL, rx, rz, h, lq_off, wp_off, &info_off) == EM_OK);
        CHECK(all_finite(lq, J * 4) && all_finite(wp, J * 3));
        /* Against the C++ driver. */
        if ((double)info.frame != row[0] || (double)info.flags != row[1] || (double)info.held_inputs != row[2] ||
            (double)info.crouched != row[3] || (double)info.sensor_on_count != row[4])
            ++flags_mismatch;
        worst_info = fmax(worst_info, fabs(info.head_height - (float)row[5]));
        worst_info = fmax(worst_info, fabs(info.network_root_height - (float)row[6]));
        worst_info = fmax(worst_info, fabs(info.ground_offset - (float)row[7]));
        for (k = 0; k < (int)(4 * J); ++k) worst_q = fmax(worst_q, fabs(lq[k] - (float)row[8 + k]));
        for (k = 0; k < (int)(3 * J); ++k) worst_p = fmax(worst_p, fabs(wp[k] - (float)row[8 + 4 * J + (size_t)k]));
        /* Posture: the head joint height, open part (z < 2.5 or z > 7) vs under the ceiling (after 0.5 m in). */
        sensor_frames += (info.flags & EM_FLAG_SENSOR_ON) != 0;
        CHECK((info_off.flags & EM_FLAG_SENSOR_ON) == 0 && info_off.sensor_on_count == 0);
        if (rz > 1.0f && rz < 2.5f) {
            head_open += info.head_height;
            ++n_open;
        } else if (rz > EMT_CEIL_Z0 + 0.5 && rz < EMT_CEIL_Z1) {
            head_ceil += info.head_height;
            head_ceil_off += info_off.head_height;
            ++n_ceil;
        }
    }
    printf("C API vs C++ driver over %d frames: worst |dq| %.3g, |dp| %.3g m, info %.3g, flag mismatches %d\n", EMT_FRAMES, worst_q,
           worst_p, worst_info, flags_mismatch);
    CHECK(flags_mismatch == 0);
    CHECK(worst_q <= 1e-6);
    CHECK(worst_p <= 1e-6);
    CHECK(worst_info <= 1e-6);
    head_open /= n_open;
    head_ceil /= n_ceil;
    head_ceil_off /= n_ceil;
    printf("head height: open %.3f m (%d frames), under the 1.25 m ceiling %.3f m with the sensor, %.3f m forced off (%d frames); "
           "sensor on in %d frames\n",
           head_open, n_open, head_ceil, head_ceil_off, n_ceil, sensor_frames);
    CHECK(n_open > 20 && n_ceil > 20);
    CHECK(sensor_frames > n_ceil && sensor_frames < EMT_FRAMES);
    /* The default model (everything on) is lower under the ceiling than in the open by at least 5 cm
     * (the crouch data's ceiling margin). It also sees the ceiling through its look-ahead inputs and has
     * the safety net, so forcing the sensor off does not take the crouch away: the sensor counterfactual
     * is checked on paper.emw below, whose only view of the scene is the sensor. */
    CHECK(head_ceil < head_open - 0.05);
    test_sensor_counterfactual_paper();

    test_unity_conversion(d, lq, J);
    test_offsets(d, wp, J);
    test_unity_box(d);
    test_nan_inputs(d);

    em_driver_destroy(d);
    em_driver_destroy(off);
    free(ref.rows);

    /* The no-sensor model: 51 inputs; boxes are accepted and change nothing. */
    {
        char path[4096];
        em_driver* ns;
        if (emt_sibling_model(path, sizeof path, "nosensor.emw")) {
            ns = em_driver_create(path);
            CHECK(ns != NULL);
            if (ns) {
                float a[MAXJ * 3], b[MAXJ * 3];
                CHECK(em_driver_input_size(ns) == 51);
                /* The network ignores boxes; the safety net would not (it lowers the body under them). */
                CHECK(em_driver_set_feature(ns, EM_FEATURE_CLEARANCE, 0) == EM_OK);
                emt_frame(0, q, &rx, &rz, &h);
                CHECK(em_driver_step(ns, q, NULL, 0.0f, 4.5f, 0.0f, NULL, a, &info) == EM_OK);
                CHECK(info.sensor_on_count == 0);
                CHECK(em_driver_reset(ns) == EM_OK);
                CHECK(em_driver_set_scene_boxes(ns, emt_box_min, emt_box_max, EMT_BOXES, 0.0f) == EM_OK);
                CHECK(em_driver_step(ns, q, NULL, 0.0f, 4.5f, 0.0f, NULL, b, &info) == EM_OK);
                CHECK(info.frame == 1 && info.sensor_on_count == 0 && (info.flags & EM_FLAG_SENSOR_ON) == 0);
                CHECK(memcmp(a, b, sizeof(float) * 3 * em_driver_joint_count(ns)) == 0);
                em_driver_destroy(ns);
            }
        }
    }
    printf("%d checks, %d failures\n", g_checks, g_failures);
    return g_failures ? 1 : 0;
}
