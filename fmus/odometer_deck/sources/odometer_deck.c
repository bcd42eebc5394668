/* odometer_deck.c -- FMI 2.0 co-simulation FMU: orthogonal-wheel odometer on a floating deck.
 *
 * Source: Lu et al., "An Orthogonal Wheel Odometer for Positioning in a Relative Coordinate System on a
 * Floating Ground", Appl. Sci. 2021, 11, 11340; digest shared/papers/odometry.md part A (A2.2, A6).
 *
 * Geometry (digest A2.2, generic model): wheel n sits at p_n = (cx, cy) + L_n (cos beta_n, sin beta_n)
 * in the chassis frame and rolls along the CCW tangent u_n = (-sin beta_n, cos beta_n). Its rolling
 * increment is
 *     dl_n = s_n * u_n . (v_b + wz * z x p_n)          phi_n = l_n / r_n
 * with v_b the chassis velocity relative to the deck in chassis axes. Defaults: wheel 1 front
 * (beta = 0), 2 right (-90 deg), 3 rear (180 deg), 4 left (90 deg), clockwise numbering as in the paper;
 * s_n = +1 is the digest's convention A (dl1 = vy + L wz, dl2 = vx + L wz, dl3 = -vy + L wz,
 * dl4 = -vx + L wz); convention B is s_3 = s_4 = -1. r_n = 25.4 mm (paper). L_n = 0.15 m is chosen: the
 * paper gives no value.
 *
 * Floating deck (digest A6): the wheels roll on the deck surface, so they see only deck-relative
 * motion. The inputs vx, vy, wz are that motion (deck axes, about the deck normal). The deck pose in the
 * world is deck_x, deck_y (integrated from deck_vx, deck_vy), yaw psi_d (from deck_yaw_rate), roll,
 * pitch (ZYX Euler) and heave. Outputs x_w, y_w, z_w, psi_w are what a world tracker sees: at tilt a
 * the horizontal distance is cos(a) times the distance rolled on the deck (digest A6 item 7). Above
 * slope_max (about 15 deg, paper) the wheels lose traction and stop counting (digest A6 item 5),
 * contact = 0. gyro_z is the world-vertical angular rate of the chassis:
 *     gyro_z = deck_yaw_rate - sin(pitch) * droll/dt + cos(pitch) cos(roll) * wz
 * with droll/dt the finite difference of the roll input over the last communication step.
 *
 * Integration: inputs are held over a communication step; the deck-frame pose then moves linearly,
 * the chassis heading linearly, and the wheel increments are integrated in closed form (exact for any
 * step). Substeps <= h_max (1 ms) only bound the work per substep.
 */
#define MODEL_GUID "{2e3ee1e2-45c7-5c9f-80d0-6d58c341d7af}"
#define NVARS 49
#define VR_VX 0
#define VR_VY 1
#define VR_WZ 2
#define VR_HEAVE 3
#define VR_ROLL 4
#define VR_PITCH 5
#define VR_DECK_VX 6
#define VR_DECK_VY 7
#define VR_DECK_YAW_RATE 8
#define VR_PHI_1 9
#define VR_PHI_2 10
#define VR_PHI_3 11
#define VR_PHI_4 12
#define VR_X_REL 13
#define VR_Y_REL 14
#define VR_PSI_REL 15
#define VR_X_W 16
#define VR_Y_W 17
#define VR_Z_W 18
#define VR_PSI_W 19
#define VR_GYRO_Z 20
#define VR_SLOPE 21
#define VR_CONTACT 22
#define VR_R_1 23
#define VR_R_2 24
#define VR_R_3 25
#define VR_R_4 26
#define VR_L_1 27
#define VR_L_2 28
#define VR_L_3 29
#define VR_L_4 30
#define VR_BETA_1 31
#define VR_BETA_2 32
#define VR_BETA_3 33
#define VR_BETA_4 34
#define VR_S_1 35
#define VR_S_2 36
#define VR_S_3 37
#define VR_S_4 38
#define VR_CX 39
#define VR_CY 40
#define VR_SLOPE_MAX 41
#define VR_X_START 42
#define VR_Y_START 43
#define VR_PSI_START 44
#define VR_DECK_X_START 45
#define VR_DECK_Y_START 46
#define VR_DECK_PSI_START 47
#define VR_H_MAX 48
#define NEXTRA 5 /* x[0] previous roll input, x[1] roll rate, x[2..4] deck world x, y, yaw */
#define HAVE_BEGIN_STEP /* model_begin_step() estimates the roll rate */

#include "fmi2_cs.h"

/* generated from the same spec as modelDescription.xml: value reference == index */
static const VarInfo VARS[NVARS] = {
    {"vx", C_INPUT, 0.0}, /* 0 [m/s] chassis velocity relative to the deck, along the deck x axis (deck frame) */
    {"vy", C_INPUT, 0.0}, /* 1 [m/s] chassis velocity relative to the deck, along the deck y axis (deck frame) */
    {"wz", C_INPUT, 0.0}, /* 2 [rad/s] chassis yaw rate relative to the deck (about the deck normal) */
    {"heave", C_INPUT, 0.0}, /* 3 [m] deck heave: vertical position of the deck origin in the world */
    {"roll", C_INPUT, 0.0}, /* 4 [rad] deck roll (ZYX Euler, about the deck x axis) */
    {"pitch", C_INPUT, 0.0}, /* 5 [rad] deck pitch (ZYX Euler, about the deck y axis) */
    {"deck_vx", C_INPUT, 0.0}, /* 6 [m/s] horizontal deck velocity, world x */
    {"deck_vy", C_INPUT, 0.0}, /* 7 [m/s] horizontal deck velocity, world y */
    {"deck_yaw_rate", C_INPUT, 0.0}, /* 8 [rad/s] deck yaw rate (ZYX Euler yaw rate) */
    {"phi_1", C_OUTPUT, 0.0}, /* 9 [rad] rotation angle of passive wheel 1 (encoder angle, unwrapped) */
    {"phi_2", C_OUTPUT, 0.0}, /* 10 [rad] rotation angle of passive wheel 2 (encoder angle, unwrapped) */
    {"phi_3", C_OUTPUT, 0.0}, /* 11 [rad] rotation angle of passive wheel 3 (encoder angle, unwrapped) */
    {"phi_4", C_OUTPUT, 0.0}, /* 12 [rad] rotation angle of passive wheel 4 (encoder angle, unwrapped) */
    {"x_rel", C_OUTPUT, 0.0}, /* 13 [m] chassis centre x in the deck frame (paper's ground truth, relative to the deck) */
    {"y_rel", C_OUTPUT, 0.0}, /* 14 [m] chassis centre y in the deck frame */
    {"psi_rel", C_OUTPUT, 0.0}, /* 15 [rad] chassis heading relative to the deck, CCW positive */
    {"x_w", C_OUTPUT, 0.0}, /* 16 [m] chassis centre x in the world (what a VIVE tracker sees) */
    {"y_w", C_OUTPUT, 0.0}, /* 17 [m] chassis centre y in the world */
    {"z_w", C_OUTPUT, 0.0}, /* 18 [m] chassis centre z in the world */
    {"psi_w", C_OUTPUT, 0.0}, /* 19 [rad] chassis heading in the world (horizontal projection of its x axis) */
    {"gyro_z", C_OUTPUT, 0.0}, /* 20 [rad/s] world-vertical angular rate of the chassis (an ideal yaw gyro) */
    {"slope", C_OUTPUT, 0.0}, /* 21 [rad] deck inclination acos(cos(roll)*cos(pitch)) */
    {"contact", C_OUTPUT, 0.0}, /* 22 [1] 1 when the wheels roll on the deck, 0 when slope > slope_max (wheels slip, stop counting) */
    {"r_1", C_PARAM_FIXED, 0.0254}, /* 23 [m] radius of wheel 1 (front); paper: R = 25.4 mm */
    {"r_2", C_PARAM_FIXED, 0.0254}, /* 24 [m] radius of wheel 2 (right); paper: R = 25.4 mm */
    {"r_3", C_PARAM_FIXED, 0.0254}, /* 25 [m] radius of wheel 3 (rear); paper: R = 25.4 mm */
    {"r_4", C_PARAM_FIXED, 0.0254}, /* 26 [m] radius of wheel 4 (left); paper: R = 25.4 mm */
    {"L_1", C_PARAM_FIXED, 0.15}, /* 27 [m] distance wheel-system centre -> wheel 1 (paper gives no value; chosen) */
    {"L_2", C_PARAM_FIXED, 0.15}, /* 28 [m] distance wheel-system centre -> wheel 2 (paper gives no value; chosen) */
    {"L_3", C_PARAM_FIXED, 0.15}, /* 29 [m] distance wheel-system centre -> wheel 3 (paper gives no value; chosen) */
    {"L_4", C_PARAM_FIXED, 0.15}, /* 30 [m] distance wheel-system centre -> wheel 4 (paper gives no value; chosen) */
    {"beta_1", C_PARAM_FIXED, 0.0}, /* 31 [rad] angular position of wheel 1 in the chassis frame (wheel 1 front, 2-4 clockwise) */
    {"beta_2", C_PARAM_FIXED, -1.5707963267948966}, /* 32 [rad] angular position of wheel 2 in the chassis frame (wheel 1 front, 2-4 clockwise) */
    {"beta_3", C_PARAM_FIXED, 3.141592653589793}, /* 33 [rad] angular position of wheel 3 in the chassis frame (wheel 1 front, 2-4 clockwise) */
    {"beta_4", C_PARAM_FIXED, 1.5707963267948966}, /* 34 [rad] angular position of wheel 4 in the chassis frame (wheel 1 front, 2-4 clockwise) */
    {"s_1", C_PARAM_FIXED, 1.0}, /* 35 [1] encoder sign of wheel 1 (+1: positive for CCW-tangential rolling, convention A) */
    {"s_2", C_PARAM_FIXED, 1.0}, /* 36 [1] encoder sign of wheel 2 (+1: positive for CCW-tangential rolling, convention A) */
    {"s_3", C_PARAM_FIXED, 1.0}, /* 37 [1] encoder sign of wheel 3 (+1: positive for CCW-tangential rolling, convention A) */
    {"s_4", C_PARAM_FIXED, 1.0}, /* 38 [1] encoder sign of wheel 4 (+1: positive for CCW-tangential rolling, convention A) */
    {"cx", C_PARAM_FIXED, 0.0}, /* 39 [m] x offset of the wheel-system centre from the chassis centre (chassis frame) */
    {"cy", C_PARAM_FIXED, 0.0}, /* 40 [m] y offset of the wheel-system centre from the chassis centre (chassis frame) */
    {"slope_max", C_PARAM_FIXED, 0.2617993877991494}, /* 41 [rad] deck slope above which the wheels lose traction (paper: about 15 deg) */
    {"x_start", C_PARAM_FIXED, 0.0}, /* 42 [m] initial x_rel */
    {"y_start", C_PARAM_FIXED, 0.0}, /* 43 [m] initial y_rel */
    {"psi_start", C_PARAM_FIXED, 0.0}, /* 44 [rad] initial psi_rel */
    {"deck_x_start", C_PARAM_FIXED, 0.0}, /* 45 [m] initial world x of the deck origin */
    {"deck_y_start", C_PARAM_FIXED, 0.0}, /* 46 [m] initial world y of the deck origin */
    {"deck_psi_start", C_PARAM_FIXED, 0.0}, /* 47 [rad] initial deck yaw */
    {"h_max", C_PARAM_FIXED, 0.001}, /* 48 [s] maximum internal step (exact arc per substep) */
};

static const int VR_PHI[4] = {VR_PHI_1, VR_PHI_2, VR_PHI_3, VR_PHI_4};
static const int VR_RW[4] = {VR_R_1, VR_R_2, VR_R_3, VR_R_4};
static const int VR_LW[4] = {VR_L_1, VR_L_2, VR_L_3, VR_L_4};
static const int VR_BW[4] = {VR_BETA_1, VR_BETA_2, VR_BETA_3, VR_BETA_4};
static const int VR_SW[4] = {VR_S_1, VR_S_2, VR_S_3, VR_S_4};

static int model_validate(Instance *c) {
    int bad = 0, n;
    for (n = 0; n < 4; n++) {
        double s = c->s.r[VR_SW[n]];
        bad |= require_positive(c, VR_RW[n]);
        bad |= require_nonnegative(c, VR_LW[n]);
        if (s != 1.0 && s != -1.0) {
            LOG_ERR(c, "parameter %s = %g is invalid: an encoder sign must be +1 or -1", VARS[VR_SW[n]].name, s);
            bad = 1;
        }
    }
    bad |= require_positive(c, VR_SLOPE_MAX);
    return bad ? -1 : 0;
}

static double slope_of(const double *r) {
    double cs = cos(r[VR_ROLL]) * cos(r[VR_PITCH]);
    return acos(cs > 1.0 ? 1.0 : (cs < -1.0 ? -1.0 : cs));
}

static void model_init(Instance *c) {
    double *r = c->s.r;
    int n;
    r[VR_X_REL] = r[VR_X_START];
    r[VR_Y_REL] = r[VR_Y_START];
    r[VR_PSI_REL] = r[VR_PSI_START];
    for (n = 0; n < 4; n++) r[VR_PHI[n]] = 0.0;
    c->s.x[0] = r[VR_ROLL];
    c->s.x[1] = 0.0;
    c->s.x[2] = r[VR_DECK_X_START];
    c->s.x[3] = r[VR_DECK_Y_START];
    c->s.x[4] = r[VR_DECK_PSI_START];
}

static void model_begin_step(Instance *c, double h) {
    c->s.x[1] = h > 0.0 ? (c->s.r[VR_ROLL] - c->s.x[0]) / h : c->s.x[1];
    c->s.x[0] = c->s.r[VR_ROLL];
}

static double sinc(double a) { return fabs(a) < 1e-4 ? 1.0 - a * a / 6.0 : sin(a) / a; }

static void model_substep(Instance *c, double h) {
    double *r = c->s.r;
    double wz = r[VR_WZ], vx = r[VR_VX], vy = r[VR_VY], psi0 = r[VR_PSI_REL];
    double a = wz * h, S = h * sinc(a), C = h * 0.5 * a * sinc(0.5 * a) * sinc(0.5 * a);
    /* D = integral over the substep of the chassis-axes velocity R(-psi(t)) (vx, vy) */
    double ex = S * vx + C * vy, ey = -C * vx + S * vy;
    double Dx = cos(psi0) * ex + sin(psi0) * ey, Dy = -sin(psi0) * ex + cos(psi0) * ey;
    int n;
    if (slope_of(r) <= r[VR_SLOPE_MAX]) {
        for (n = 0; n < 4; n++) {
            double b = r[VR_BW[n]], cb = cos(b), sb = sin(b);
            double arm = r[VR_LW[n]] + r[VR_CX] * cb + r[VR_CY] * sb; /* (z x p_n) . u_n */
            double dl = r[VR_SW[n]] * (-sb * Dx + cb * Dy + arm * a);
            r[VR_PHI[n]] += dl / r[VR_RW[n]];
        }
    }
    r[VR_X_REL] += vx * h;
    r[VR_Y_REL] += vy * h;
    r[VR_PSI_REL] += a;
    c->s.x[2] += r[VR_DECK_VX] * h;
    c->s.x[3] += r[VR_DECK_VY] * h;
    c->s.x[4] += r[VR_DECK_YAW_RATE] * h;
}

/* v_world = Rz(psi) Ry(pitch) Rx(roll) v_deck */
static void deck_to_world(const double *r, double psi, const double *v, double *w) {
    double cr = cos(r[VR_ROLL]), sr = sin(r[VR_ROLL]), cp = cos(r[VR_PITCH]), sp = sin(r[VR_PITCH]);
    double a0 = v[0], a1 = v[1] * cr - v[2] * sr, a2 = v[1] * sr + v[2] * cr; /* Rx */
    double b0 = a0 * cp + a2 * sp, b1 = a1, b2 = -a0 * sp + a2 * cp;         /* Ry */
    w[0] = b0 * cos(psi) - b1 * sin(psi);                                     /* Rz */
    w[1] = b0 * sin(psi) + b1 * cos(psi);
    w[2] = b2;
}

static void model_calc(Instance *c) {
    double *r = c->s.r, pd = c->s.x[4];
    double p[3] = {r[VR_X_REL], r[VR_Y_REL], 0.0}, pw[3];
    double hd[3] = {cos(r[VR_PSI_REL]), sin(r[VR_PSI_REL]), 0.0}, hw[3], dpsi;
    deck_to_world(r, pd, p, pw);
    r[VR_X_W] = c->s.x[2] + pw[0];
    r[VR_Y_W] = c->s.x[3] + pw[1];
    r[VR_Z_W] = r[VR_HEAVE] + pw[2];
    /* unwrapped world heading: deck yaw + relative heading + the (small) tilt correction */
    deck_to_world(r, 0.0, hd, hw);
    dpsi = atan2(hw[1], hw[0]) - r[VR_PSI_REL];
    dpsi = atan2(sin(dpsi), cos(dpsi));
    r[VR_PSI_W] = pd + r[VR_PSI_REL] + dpsi;
    r[VR_GYRO_Z] = r[VR_DECK_YAW_RATE] - sin(r[VR_PITCH]) * c->s.x[1] +
                   cos(r[VR_PITCH]) * cos(r[VR_ROLL]) * r[VR_WZ];
    r[VR_SLOPE] = slope_of(r);
    r[VR_CONTACT] = r[VR_SLOPE] <= r[VR_SLOPE_MAX] ? 1.0 : 0.0;
}
