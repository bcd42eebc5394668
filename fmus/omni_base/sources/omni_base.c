/* omni_base.c -- FMI 2.0 co-simulation FMU: three-wheeled omnidirectional base (kinematic).
 *
 * Source: Palacin, Rubies, Clotet, Appl. Sci. 2022, 12, 2606 (APR-02 robot), digest
 * shared/papers/odometry.md part B, equations (1)-(7).
 *
 *   wheel speeds  w = M . [vx_b, vy_b, yaw_rate]        (inverse kinematics, eq. 1/3)
 *   M row i       = [ -sin(delta_i)/r_i,  cos(delta_i)/r_i,  L_i/r_i ]
 *   so            [vx_b, vy_b, yaw_rate] = M^-1 . [omega_a, omega_b, omega_c]
 *   world pose    d(x, y)/dt = Rot(psi) . (vx_b, vy_b),  dpsi/dt = yaw_rate
 *
 * L_i is the paper's R_i (centre -> wheel distance), r_i the wheel radius, delta_i the angular position
 * of wheel i in the robot frame (X_R to the front). Nominal values from the paper: L = 0.195 m,
 * r = 0.148 m, delta = 60, 180, 300 deg. Every parameter is per wheel so that off-nominal ("true")
 * kinematics can be set, as the calibration needs.
 *
 * Integration: with the wheel speeds held over a substep the body twist is constant, and the pose is
 * advanced by the exact circular arc (no discretisation error). Substeps are <= h_max (1 ms) only to
 * bound the work per substep; the result does not depend on h_max. (The paper's odometry is the
 * forward-Euler eq. 4 at T = 10 ms; that belongs to the odometry under test, not to this plant.)
 * The robot is assumed to roll without slip (as the paper assumes). The wheel angles phi_i (the
 * integrals of the inputs, exact for inputs held over a step) are what the wheel encoders measure.
 */
#define MODEL_GUID "{303786a9-512e-54a8-8d0c-9cb95f3fbb03}"
#define NVARS 27
#define VR_OMEGA_A 0
#define VR_OMEGA_B 1
#define VR_OMEGA_C 2
#define VR_X 3
#define VR_Y 4
#define VR_PSI 5
#define VR_VX_B 6
#define VR_VY_B 7
#define VR_YAW_RATE 8
#define VR_VX 9
#define VR_VY 10
#define VR_L_A 11
#define VR_L_B 12
#define VR_L_C 13
#define VR_R_A 14
#define VR_R_B 15
#define VR_R_C 16
#define VR_DELTA_A 17
#define VR_DELTA_B 18
#define VR_DELTA_C 19
#define VR_X_START 20
#define VR_Y_START 21
#define VR_PSI_START 22
#define VR_H_MAX 23
#define VR_PHI_A 24
#define VR_PHI_B 25
#define VR_PHI_C 26
#define NEXTRA 9 /* M^-1, row major */

#include "fmi2_cs.h"

/* generated from the same spec as modelDescription.xml: value reference == index */
static const VarInfo VARS[NVARS] = {
    {"omega_a", C_INPUT, 0.0}, /* 0 [rad/s] angular speed of wheel a (front-left, delta_a) */
    {"omega_b", C_INPUT, 0.0}, /* 1 [rad/s] angular speed of wheel b (rear, delta_b) */
    {"omega_c", C_INPUT, 0.0}, /* 2 [rad/s] angular speed of wheel c (front-right, delta_c) */
    {"x", C_OUTPUT, 0.0}, /* 3 [m] position x in the world frame */
    {"y", C_OUTPUT, 0.0}, /* 4 [m] position y in the world frame */
    {"psi", C_OUTPUT, 0.0}, /* 5 [rad] heading (yaw) in the world frame, CCW positive, unwrapped */
    {"vx_b", C_OUTPUT, 0.0}, /* 6 [m/s] body-frame velocity along X_R (front) */
    {"vy_b", C_OUTPUT, 0.0}, /* 7 [m/s] body-frame velocity along Y_R (left) */
    {"yaw_rate", C_OUTPUT, 0.0}, /* 8 [rad/s] yaw rate */
    {"vx", C_OUTPUT, 0.0}, /* 9 [m/s] world-frame velocity x */
    {"vy", C_OUTPUT, 0.0}, /* 10 [m/s] world-frame velocity y */
    {"L_a", C_PARAM_FIXED, 0.195}, /* 11 [m] distance centre->wheel a (paper R_a, nominal 0.195 m) */
    {"L_b", C_PARAM_FIXED, 0.195}, /* 12 [m] distance centre->wheel b (paper R_b, nominal 0.195 m) */
    {"L_c", C_PARAM_FIXED, 0.195}, /* 13 [m] distance centre->wheel c (paper R_c, nominal 0.195 m) */
    {"r_a", C_PARAM_FIXED, 0.148}, /* 14 [m] radius of wheel a (paper r_a, nominal 0.148 m) */
    {"r_b", C_PARAM_FIXED, 0.148}, /* 15 [m] radius of wheel b (paper r_b, nominal 0.148 m) */
    {"r_c", C_PARAM_FIXED, 0.148}, /* 16 [m] radius of wheel c (paper r_c, nominal 0.148 m) */
    {"delta_a", C_PARAM_FIXED, 1.0471975511965976}, /* 17 [rad] angular position of wheel a in the robot frame (paper 60 deg) */
    {"delta_b", C_PARAM_FIXED, 3.141592653589793}, /* 18 [rad] angular position of wheel b in the robot frame (paper 180 deg) */
    {"delta_c", C_PARAM_FIXED, 5.235987755982989}, /* 19 [rad] angular position of wheel c in the robot frame (paper 300 deg) */
    {"x_start", C_PARAM_FIXED, 0.0}, /* 20 [m] initial x */
    {"y_start", C_PARAM_FIXED, 0.0}, /* 21 [m] initial y */
    {"psi_start", C_PARAM_FIXED, 0.0}, /* 22 [rad] initial heading */
    {"h_max", C_PARAM_FIXED, 0.001}, /* 23 [s] maximum internal step (exact arc per substep, so only output timing depends on it) */
    {"phi_a", C_OUTPUT, 0.0}, /* 24 [rad] angle of wheel a (integral of omega_a; what its encoder measures) */
    {"phi_b", C_OUTPUT, 0.0}, /* 25 [rad] angle of wheel b */
    {"phi_c", C_OUTPUT, 0.0}, /* 26 [rad] angle of wheel c */
};

static const int VR_L3[3] = {VR_L_A, VR_L_B, VR_L_C};
static const int VR_R3[3] = {VR_R_A, VR_R_B, VR_R_C};
static const int VR_D3[3] = {VR_DELTA_A, VR_DELTA_B, VR_DELTA_C};

static double build_inverse(const double *r, double *inv) {
    double m[9], det;
    int i;
    for (i = 0; i < 3; i++) {
        double rr = r[VR_R3[i]], d = r[VR_D3[i]];
        m[3 * i + 0] = -sin(d) / rr;
        m[3 * i + 1] = cos(d) / rr;
        m[3 * i + 2] = r[VR_L3[i]] / rr;
    }
    det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
    if (inv && det != 0.0) {
        inv[0] = (m[4] * m[8] - m[5] * m[7]) / det;
        inv[1] = (m[2] * m[7] - m[1] * m[8]) / det;
        inv[2] = (m[1] * m[5] - m[2] * m[4]) / det;
        inv[3] = (m[5] * m[6] - m[3] * m[8]) / det;
        inv[4] = (m[0] * m[8] - m[2] * m[6]) / det;
        inv[5] = (m[2] * m[3] - m[0] * m[5]) / det;
        inv[6] = (m[3] * m[7] - m[4] * m[6]) / det;
        inv[7] = (m[1] * m[6] - m[0] * m[7]) / det;
        inv[8] = (m[0] * m[4] - m[1] * m[3]) / det;
    }
    return det;
}

static int model_validate(Instance *c) {
    int bad = 0, i;
    double det;
    for (i = 0; i < 3; i++) {
        bad |= require_positive(c, VR_R3[i]);
        bad |= require_positive(c, VR_L3[i]);
    }
    if (bad) return -1;
    det = build_inverse(c->s.r, NULL);
    /* scale-free check: |det| relative to the product of the row norms */
    if (!(fabs(det) > 1e-9 * (1.0 + c->s.r[VR_L_A]) * (1.0 + c->s.r[VR_L_B]) * (1.0 + c->s.r[VR_L_C]) /
                          (c->s.r[VR_R_A] * c->s.r[VR_R_B] * c->s.r[VR_R_C]))) {
        LOG_ERR(c, "wheel geometry is singular (det M = %g): check delta_a, delta_b, delta_c", det);
        return -1;
    }
    return 0;
}

static void model_init(Instance *c) {
    double *r = c->s.r;
    build_inverse(r, c->s.x);
    r[VR_X] = r[VR_X_START];
    r[VR_Y] = r[VR_Y_START];
    r[VR_PSI] = r[VR_PSI_START];
}

static void body_twist(const Instance *c, double *tw) {
    const double *r = c->s.r, *mi = c->s.x;
    double w[3] = {r[VR_OMEGA_A], r[VR_OMEGA_B], r[VR_OMEGA_C]};
    int i;
    for (i = 0; i < 3; i++) tw[i] = mi[3 * i] * w[0] + mi[3 * i + 1] * w[1] + mi[3 * i + 2] * w[2];
}

static double sinc(double a) { return fabs(a) < 1e-4 ? 1.0 - a * a / 6.0 : sin(a) / a; }

static void model_substep(Instance *c, double h) {
    double *r = c->s.r, tw[3], a, S, C, dxb, dyb, cp, sp;
    body_twist(c, tw);
    a = tw[2] * h;
    S = h * sinc(a);                                    /* sin(a)/w       */
    C = h * 0.5 * a * sinc(0.5 * a) * sinc(0.5 * a);    /* (1-cos(a))/w   */
    dxb = S * tw[0] - C * tw[1];
    dyb = C * tw[0] + S * tw[1];
    cp = cos(r[VR_PSI]);
    sp = sin(r[VR_PSI]);
    r[VR_X] += cp * dxb - sp * dyb;
    r[VR_Y] += sp * dxb + cp * dyb;
    r[VR_PSI] += a;
    r[VR_PHI_A] += h * r[VR_OMEGA_A];
    r[VR_PHI_B] += h * r[VR_OMEGA_B];
    r[VR_PHI_C] += h * r[VR_OMEGA_C];
}

static void model_calc(Instance *c) {
    double *r = c->s.r, tw[3], cp = cos(r[VR_PSI]), sp = sin(r[VR_PSI]);
    body_twist(c, tw);
    r[VR_VX_B] = tw[0];
    r[VR_VY_B] = tw[1];
    r[VR_YAW_RATE] = tw[2];
    r[VR_VX] = cp * tw[0] - sp * tw[1];
    r[VR_VY] = sp * tw[0] + cp * tw[1];
}
