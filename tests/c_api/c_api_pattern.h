/* The deterministic input of the C API tests, shared by the C test, the C++ reference writer and
 * (re-typed) the C# test: an upper-body swing along a straight path through the corridor scene.
 * All arithmetic in double, one rounding to float at the end, so every language gets the same bits.
 * SPDX-License-Identifier: MIT */
#ifndef ENVMOTION_TEST_C_API_PATTERN_H
#define ENVMOTION_TEST_C_API_PATTERN_H

#include <math.h>
#include <stddef.h>

#define EMT_FRAMES 200
#define EMT_BOXES 3
#define EMT_SPEED 0.04       /* metres per frame along +Z (1.2 m/s at 30 fps) */
#define EMT_CEIL_Z0 3.6      /* the low ceiling spans z in [3.6, 5.6] at y in [1.25, 2.6] */
#define EMT_CEIL_Z1 5.6

/* The corridor: two walls and one low ceiling, floor at 0. */
static const float emt_box_min[EMT_BOXES * 3] = {1.05f, 0.0f, -1.0f, -1.25f, 0.0f, -1.0f, -1.05f, 1.25f, 3.6f};
static const float emt_box_max[EMT_BOXES * 3] = {1.25f, 2.6f, 12.0f, -1.05f, 2.6f, 12.0f, 1.05f, 2.6f, 5.6f};

/* q (w, x, y, z) = rotation by angle about the unit axis (ax, ay, az). */
static void emt_axis_angle(double ax, double ay, double az, double angle, float* q) {
    const double s = sin(0.5 * angle);
    q[0] = (float)cos(0.5 * angle);
    q[1] = (float)(ax * s);
    q[2] = (float)(ay * s);
    q[3] = (float)(az * s);
}

/* Frame t: 17 x (w, x, y, z) upper-body rotations and the root on the floor. */
static void emt_frame(int t, float* quats, float* root_x, float* root_z, float* heading) {
    const double ph = 0.2 * (double)t;
    int j;
    for (j = 0; j < 17; ++j) {
        quats[4 * j + 0] = 1.0f;
        quats[4 * j + 1] = 0.0f;
        quats[4 * j + 2] = 0.0f;
        quats[4 * j + 3] = 0.0f;
    }
    emt_axis_angle(1.0, 0.0, 0.0, 0.05 * sin(ph), quats + 4 * 1);   /* SpineMid: small bend */
    emt_axis_angle(1.0, 0.0, 0.0, 0.5 * sin(ph), quats + 4 * 5);    /* ElbowLeft swing */
    emt_axis_angle(1.0, 0.0, 0.0, 0.5 * cos(ph), quats + 4 * 9);    /* ElbowRight swing */
    emt_axis_angle(0.0, 0.0, 1.0, -1.2, quats + 4 * 4);             /* ShoulderLeft: arm down */
    emt_axis_angle(0.0, 0.0, 1.0, 1.2, quats + 4 * 8);              /* ShoulderRight: arm down */
    *root_x = 0.0f;
    *root_z = (float)(EMT_SPEED * (double)t);
    *heading = 0.0f;
}

#endif
