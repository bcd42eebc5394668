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
 * The deck's own motion (wave_* parameters, all 0 by default): roll, pitch, heave, x, y and yaw each add
 * a sum of three sinusoids (0.1-1 Hz class, digest A6 item 6; see wave()) to the inputs, seeded by
 * wave_seed. deck_x, deck_y, deck_z, deck_psi are the world pose of the deck origin, where the platform
 * tracker sits; deck_roll, deck_pitch its attitude (what the chassis IMU records as the "floating degree").
 *
 * Integration: inputs are held over a communication step; the deck-frame pose then moves linearly,
 * the chassis heading linearly, and the wheel increments are integrated in closed form (exact for any
 * step). Substeps <= h_max (1 ms) only bound the work per substep.
 */
#define MODEL_GUID "{2e3ee1e2-45c7-5c9f-80d0-6d58c341d7af}"
#define NVARS 62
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
#define VR_DECK_X 49
#define VR_DECK_Y 50
#define VR_DECK_Z 51
#define VR_DECK_PSI 52
#define VR_DECK_ROLL 53
#define VR_DECK_PITCH 54
#define VR_WAVE_TILT 55
#define VR_WAVE_HEAVE 56
#define VR_WAVE_SHIFT 57
#define VR_WAVE_YAW 58
#define VR_WAVE_FREQ 59
#define VR_WAVE_SEED 60
#define VR_WAVE_RAMP 61
#define NEXTRA 6 /* x[0] previous roll input, x[1] roll rate, x[2..4] deck world x, y, yaw (inputs
                    integrated), x[5] model time within the step (for the deck's own motion) */
#define HAVE_BEGIN_STEP /* model_begin_step() estimates the roll rate, starts the deck-motion clock */

#include "fmi2_cs.h"
#include <stdint.h>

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
    {"deck_x", C_OUTPUT, 0.0}, /* 49 [m] world x of the deck origin (where the platform tracker sits) */
    {"deck_y", C_OUTPUT, 0.0}, /* 50 [m] world y of the deck origin */
    {"deck_z", C_OUTPUT, 0.0}, /* 51 [m] world z of the deck origin (heave) */
    {"deck_psi", C_OUTPUT, 0.0}, /* 52 [rad] deck yaw in the world (heading of its x axis), inputs and waves */
    {"deck_roll", C_OUTPUT, 0.0}, /* 53 [rad] deck roll, inputs and waves (what the chassis IMU records) */
    {"deck_pitch", C_OUTPUT, 0.0}, /* 54 [rad] deck pitch, inputs and waves */
    {"wave_tilt", C_PARAM_FIXED, 0.0}, /* 55 [rad] the deck's own motion: peak roll and peak pitch */
    {"wave_heave", C_PARAM_FIXED, 0.0}, /* 56 [m] the deck's own motion: peak heave */
    {"wave_shift", C_PARAM_FIXED, 0.0}, /* 57 [m] the deck's own motion: peak horizontal displacement per axis */
    {"wave_yaw", C_PARAM_FIXED, 0.0}, /* 58 [rad] the deck's own motion: peak yaw */
    {"wave_freq", C_PARAM_FIXED, 0.2}, /* 59 [Hz] base frequency of the deck's motion (components 1x, 1.6x, 2.7x) */
    {"wave_seed", C_PARAM_FIXED, 0.0}, /* 60 [1] phases and frequency spread of the deck's motion (an integer) */
    {"wave_ramp", C_PARAM_FIXED, 2.0}, /* 61 [s] roll, pitch and heave grow from 0 over this time (smoothstep) */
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
    bad |= require_nonnegative(c, VR_WAVE_TILT);
    bad |= require_nonnegative(c, VR_WAVE_HEAVE);
    bad |= require_nonnegative(c, VR_WAVE_SHIFT);
    bad |= require_nonnegative(c, VR_WAVE_YAW);
    bad |= require_positive(c, VR_WAVE_FREQ);
    bad |= require_nonnegative(c, VR_WAVE_RAMP);
    return bad ? -1 : 0;
}

/* The deck's own motion (digest A6 item 6: two people drag, turn and shake it): each of roll, pitch, heave,
 * x, y and yaw is a sum of three sinusoids at incommensurate frequencies f (1, 1.6, 2.7) x wave_freq, each
 * spread by +-20 % and phased by a hash of (wave_seed, channel, component); weights 0.5, 0.3, 0.2 of the
 * channel's peak, so |roll|, |pitch| <= wave_tilt. The deck starts level and still: roll, pitch and heave
 * grow in over wave_ramp seconds (a smoothstep envelope), x, y and yaw start at 0 (sin(w t + p) - sin p:
 * their peak displacement is up to twice the amplitude). Analytic: exact at any time, the rates too. */
enum { W_ROLL, W_PITCH, W_HEAVE, W_X, W_Y, W_YAW, W_CHANNELS };

static double unit_hash(double seed, int channel, int k) { /* splitmix64 -> [0, 1) */
    uint64_t z = (uint64_t)(int64_t)seed * 0x9E3779B97F4A7C15ULL + (uint64_t)(channel * 3 + k + 1) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

static void wave(const double *r, int channel, double t, double *value, double *rate) {
    static const double MULT[3] = {1.0, 1.618033988749895, 2.718281828459045}, WEIGHT[3] = {0.5, 0.3, 0.2};
    static const int PEAK[W_CHANNELS] = {VR_WAVE_TILT, VR_WAVE_TILT, VR_WAVE_HEAVE, VR_WAVE_SHIFT, VR_WAVE_SHIFT, VR_WAVE_YAW};
    double amp = r[PEAK[channel]], v = 0.0, dv = 0.0;
    int k, from_zero = channel >= W_X;
    for (k = 0; k < 3 && amp > 0.0; k++) {
        double w = 2.0 * M_PI * r[VR_WAVE_FREQ] * MULT[k] * (0.8 + 0.4 * unit_hash(r[VR_WAVE_SEED], channel, k));
        double ph = 2.0 * M_PI * unit_hash(r[VR_WAVE_SEED], channel + W_CHANNELS, k), a = amp * WEIGHT[k];
        v += a * (sin(w * t + ph) - (from_zero ? sin(ph) : 0.0));
        dv += a * w * cos(w * t + ph);
    }
    if (!from_zero && r[VR_WAVE_RAMP] > 0.0 && t < r[VR_WAVE_RAMP]) {
        double u = t > 0.0 ? t / r[VR_WAVE_RAMP] : 0.0, e = u * u * (3.0 - 2.0 * u);
        dv = e * dv + 6.0 * u * (1.0 - u) / r[VR_WAVE_RAMP] * v;
        v *= e;
    }
    *value = v;
    if (rate) *rate = dv;
}

/* deck attitude now: the inputs plus the deck's own motion */
static double deck_roll(const Instance *c) { double v; wave(c->s.r, W_ROLL, c->s.x[5], &v, 0); return c->s.r[VR_ROLL] + v; }
static double deck_pitch(const Instance *c) { double v; wave(c->s.r, W_PITCH, c->s.x[5], &v, 0); return c->s.r[VR_PITCH] + v; }

static double slope_of(double roll, double pitch) {
    double cs = cos(roll) * cos(pitch);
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
    c->s.x[5] = c->s.time;
}

static void model_begin_step(Instance *c, double h) {
    c->s.x[5] = c->s.time; /* the substeps advance it: the deck's own motion at each substep's start */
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
    if (slope_of(deck_roll(c), deck_pitch(c)) <= r[VR_SLOPE_MAX]) {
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
    c->s.x[5] += h;
}

/* v_world = Rz(psi) Ry(pitch) Rx(roll) v_deck */
static void deck_to_world(double roll, double pitch, double psi, const double *v, double *w) {
    double cr = cos(roll), sr = sin(roll), cp = cos(pitch), sp = sin(pitch);
    double a0 = v[0], a1 = v[1] * cr - v[2] * sr, a2 = v[1] * sr + v[2] * cr; /* Rx */
    double b0 = a0 * cp + a2 * sp, b1 = a1, b2 = -a0 * sp + a2 * cp;         /* Ry */
    w[0] = b0 * cos(psi) - b1 * sin(psi);                                     /* Rz */
    w[1] = b0 * sin(psi) + b1 * cos(psi);
    w[2] = b2;
}

static void model_calc(Instance *c) {
    double *r = c->s.r, t = c->s.time;
    double wr, wr_rate, wp, wh, wx, wy, wyaw, wyaw_rate, roll, pitch, pd;
    double p[3] = {r[VR_X_REL], r[VR_Y_REL], 0.0}, pw[3];
    double hd[3] = {cos(r[VR_PSI_REL]), sin(r[VR_PSI_REL]), 0.0}, hw[3], dpsi;
    wave(r, W_ROLL, t, &wr, &wr_rate);
    wave(r, W_PITCH, t, &wp, 0);
    wave(r, W_HEAVE, t, &wh, 0);
    wave(r, W_X, t, &wx, 0);
    wave(r, W_Y, t, &wy, 0);
    wave(r, W_YAW, t, &wyaw, &wyaw_rate);
    roll = r[VR_ROLL] + wr;
    pitch = r[VR_PITCH] + wp;
    pd = c->s.x[4] + wyaw;
    r[VR_DECK_X] = c->s.x[2] + wx;
    r[VR_DECK_Y] = c->s.x[3] + wy;
    r[VR_DECK_Z] = r[VR_HEAVE] + wh;
    r[VR_DECK_PSI] = pd;
    r[VR_DECK_ROLL] = roll;
    r[VR_DECK_PITCH] = pitch;
    deck_to_world(roll, pitch, pd, p, pw);
    r[VR_X_W] = r[VR_DECK_X] + pw[0];
    r[VR_Y_W] = r[VR_DECK_Y] + pw[1];
    r[VR_Z_W] = r[VR_DECK_Z] + pw[2];
    /* unwrapped world heading: deck yaw + relative heading + the (small) tilt correction */
    deck_to_world(roll, pitch, 0.0, hd, hw);
    dpsi = atan2(hw[1], hw[0]) - r[VR_PSI_REL];
    dpsi = atan2(sin(dpsi), cos(dpsi));
    r[VR_PSI_W] = pd + r[VR_PSI_REL] + dpsi;
    r[VR_GYRO_Z] = r[VR_DECK_YAW_RATE] + wyaw_rate - sin(pitch) * (c->s.x[1] + wr_rate) +
                   cos(pitch) * cos(roll) * r[VR_WZ];
    r[VR_SLOPE] = slope_of(roll, pitch);
    r[VR_CONTACT] = r[VR_SLOPE] <= r[VR_SLOPE_MAX] ? 1.0 : 0.0;
}
