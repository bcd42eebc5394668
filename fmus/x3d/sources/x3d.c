/*
 * x3d.c -- X3D quadrotor plant as an FMI 2.0 co-simulation FMU (modelIdentifier "x3d").
 *
 * Frames (used everywhere in this file and in the FMU's variables):
 *   world: ENU, flat earth, z up; the ground is the plane z = 0.
 *   body : FLU (x forward, y left, z up), origin at the centre of gravity.
 *   attitude: unit quaternion q = [qw qx qy qz] (Hamilton, scalar first) rotating body vectors into the
 *   world frame (v_w = R(q) v_b); Euler angles are Z-Y-X (yaw psi about z_w, pitch theta about y, roll phi
 *   about x): R = Rz(psi) Ry(theta) Rx(phi). With z up and y left, a positive pitch tilts the nose DOWN
 *   and accelerates the vehicle towards +x; a positive roll tilts the left side up and accelerates it
 *   towards -y.
 *
 * Profiles (Integer parameter "profile"):
 *   0  rate-command model of Shakeel et al. 2022 (the X3D's onboard rate loop, digest "Level A"):
 *      inputs thrust_cmd [N] and p_cmd,q_cmd,r_cmd [rad/s]; omega = k_omega * sat(cmd), either ideal
 *      (tau_rate = 0, the paper's Eq. 9) or through a first-order lag tau_rate.
 *   1  rotor-level 6-DOF rigid body ("Level B", Bouabdallah's OS4, "+" layout): inputs w1_cmd..w4_cmd
 *      [rad/s], first-order rotor dynamics tau_motor, T_i = k_thrust w_i^2, Q_i = k_drag w_i^2,
 *      Euler's rigid-body equation with rotor gyroscopic and reaction torques.
 *
 * Integration: fixed-step RK4 with n = ceil(h / max_substep) equal substeps per fmi2DoStep.
 * Ground contact: at z <= 0 the vehicle is "landed" (held: v = 0, omega = 0, attitude frozen) until the
 * vertical component of thrust exceeds m g.  IMU outputs are sampled once per fmi2DoStep (and once at
 * fmi2ExitInitializationMode) with noise from an internal xorshift64* + Box-Muller generator seeded by
 * "seed", so runs are bit-reproducible.  Parameter sources: see ../README.md.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MODEL_GUID "{7d3a5c1e-9b2f-4e61-8a47-3f0c2d9e6b18}"

/* ---- value references (must match modelDescription.xml) ---------------------------------------- */
enum {
    /* inputs */
    VR_THRUST_CMD = 0, VR_P_CMD, VR_Q_CMD, VR_R_CMD, VR_W1_CMD, VR_W2_CMD, VR_W3_CMD, VR_W4_CMD,
    /* outputs */
    VR_X = 10, VR_Y, VR_Z, VR_VX, VR_VY, VR_VZ, VR_ROLL, VR_PITCH, VR_YAW,
    VR_QW, VR_QX, VR_QY, VR_QZ, VR_P, VR_Q, VR_R, VR_AX, VR_AY, VR_AZ, VR_GX, VR_GY, VR_GZ,
    VR_THRUST, VR_W1, VR_W2, VR_W3, VR_W4,
    /* fixed parameters */
    VR_MASS = 50, VR_G, VR_ARM, VR_IXX, VR_IYY, VR_IZZ, VR_KT, VR_KD, VR_JR, VR_TAU_MOTOR, VR_W_MAX,
    VR_DRAG_X, VR_DRAG_Y, VR_DRAG_Z, VR_K_OMEGA, VR_TAU_RATE, VR_RATE_MAX_PQ, VR_RATE_MAX_R, VR_THRUST_MAX,
    VR_X0, VR_Y0, VR_Z0, VR_VX0, VR_VY0, VR_VZ0, VR_ROLL0, VR_PITCH0, VR_YAW0, VR_MAX_SUBSTEP,
    /* tunable IMU parameters */
    VR_ACC_BX = 80, VR_ACC_BY, VR_ACC_BZ, VR_GYR_BX, VR_GYR_BY, VR_GYR_BZ, VR_ACC_STD, VR_GYR_STD,
    N_REAL
};
enum { VR_PROFILE = 100, VR_SEED = 101 };
enum { VR_ON_GROUND = 120 };

typedef enum { KIND_NONE = 0, KIND_INPUT, KIND_OUTPUT, KIND_FIXED, KIND_TUNABLE } Kind;

static Kind real_kind(fmi2ValueReference vr) {
    if (vr <= VR_W4_CMD) return KIND_INPUT;
    if (vr >= VR_X && vr <= VR_W4) return KIND_OUTPUT;
    if (vr >= VR_MASS && vr <= VR_MAX_SUBSTEP) return KIND_FIXED;
    if (vr >= VR_ACC_BX && vr <= VR_GYR_STD) return KIND_TUNABLE;
    return KIND_NONE;
}

/* ---- state -------------------------------------------------------------------------------------- */
/* Continuous state vector (RK4): position(3) velocity(3) quaternion(4) body rates(3) rotor speeds(4). */
enum { S_PX = 0, S_VX = 3, S_QW = 6, S_WB = 10, S_ROT = 13, NS = 17 };

typedef enum { MODE_INSTANTIATED = 0, MODE_INIT, MODE_STEP, MODE_TERMINATED, MODE_ERROR } Mode;

#define STATE_MAGIC 0x58334453u /* "X3DS" */
#define STATE_VERSION 1u

/* Everything that makes up the FMU state: plain old data, so get/set/serialize are memcpy. */
typedef struct {
    uint32_t magic, version;
    double r[N_REAL];      /* all Real variables (inputs, outputs, parameters) */
    int profile, seed;
    int landed;            /* ground contact (output on_ground) */
    int mode;
    double s[NS];          /* continuous state */
    double time;
    uint64_t rng;          /* xorshift64* state */
    int have_spare;
    double spare;          /* second Box-Muller sample */
} X3DState;

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    fmi2Boolean logging_on;
    X3DState st;
} X3D;

/* ---- logging ------------------------------------------------------------------------------------ */
static void logmsg(X3D *c, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    if (!c || !c->cb.logger) return;
    /* errors are always reported; other categories only when debug logging is on */
    if (status < fmi2Error && !c->logging_on) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", buf);
}
#define LOG_ERROR(c, ...) logmsg((c), fmi2Error, "logStatusError", __VA_ARGS__)
#define LOG_WARN(c, ...) logmsg((c), fmi2Warning, "logStatusWarning", __VA_ARGS__)
#define LOG_CALL(c, ...) logmsg((c), fmi2OK, "logCalls", __VA_ARGS__)

/* ---- deterministic PRNG: splitmix64 seeding, xorshift64*, Box-Muller ---------------------------- */
static uint64_t splitmix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}
static uint64_t xorshift64s(uint64_t *s) {
    uint64_t x = *s;
    x ^= x >> 12; x ^= x << 25; x ^= x >> 27;
    *s = x;
    return x * 0x2545F4914F6CDD1Dull;
}
static double uniform01(uint64_t *s) { /* in (0, 1), never 0 */
    return ((double)(xorshift64s(s) >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}
static double gauss(X3DState *st) {
    double u1, u2, rad;
    if (st->have_spare) { st->have_spare = 0; return st->spare; }
    u1 = uniform01(&st->rng);
    u2 = uniform01(&st->rng);
    rad = sqrt(-2.0 * log(u1));
    st->spare = rad * sin(2.0 * M_PI * u2);
    st->have_spare = 1;
    return rad * cos(2.0 * M_PI * u2);
}
static void seed_rng(X3DState *st) {
    st->rng = splitmix64((uint64_t)(uint32_t)st->seed);
    if (st->rng == 0) st->rng = 0x2545F4914F6CDD1Dull;
    st->have_spare = 0;
    st->spare = 0.0;
}

/* ---- defaults (sources in README.md) ------------------------------------------------------------ */
static void set_defaults(X3DState *st) {
    double *r = st->r;
    memset(st, 0, sizeof *st);
    st->magic = STATE_MAGIC;
    st->version = STATE_VERSION;
    r[VR_MASS] = 0.54;          /* Table 2 [P] */
    r[VR_G] = 9.807;            /* Table 2 [P] */
    r[VR_ARM] = 0.225;          /* Table 2 [P] */
    r[VR_IXX] = 6.228e-3;       /* OS4, Bouabdallah 2007 [L] ("consistent" set; Table 2: 0.022) */
    r[VR_IYY] = 6.228e-3;       /* OS4 [L] (Table 2: 0.022) */
    r[VR_IZZ] = 1.121e-2;       /* OS4 [L] (Table 2: 0.0018, implausible) */
    r[VR_KT] = 3.13e-5;         /* OS4 thrust coefficient b [L] */
    r[VR_KD] = 7.5e-7;          /* OS4 drag-torque coefficient d [L] */
    r[VR_JR] = 6e-5;            /* OS4 rotor inertia jp [L] */
    r[VR_TAU_MOTOR] = 0.02;     /* assumed [I] */
    r[VR_W_MAX] = 290.9;        /* thrust-to-weight 2 with m, g, b above [I] */
    r[VR_DRAG_X] = 0.0;         /* ideal, as the paper (Luukkonen: 0.25) */
    r[VR_DRAG_Y] = 0.0;
    r[VR_DRAG_Z] = 0.0;         /* = -I_f of Eq. 12 */
    r[VR_K_OMEGA] = 1.0;        /* Eq. 9 scale, commands in rad/s [I] */
    r[VR_TAU_RATE] = 0.0;       /* ideal onboard rate loop (Eq. 9) */
    r[VR_RATE_MAX_PQ] = 3.5;    /* Eq. 17 saturation [I] */
    r[VR_RATE_MAX_R] = 1.75;    /* Eq. 17 saturation [I] */
    r[VR_THRUST_MAX] = 10.59;   /* Eq. 18 saturation, about 2 m g [I] */
    r[VR_MAX_SUBSTEP] = 1e-3;   /* RK4 substep bound */
    r[VR_QW] = 1.0;
    st->profile = 0;
    st->seed = 1;
    st->mode = MODE_INSTANTIATED;
}

/* ---- math helpers ------------------------------------------------------------------------------- */
static double clampd(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* rotation matrix body->world from quaternion (need not be normalised exactly) */
static void quat_to_R(const double *q, double R[3][3]) {
    double w = q[0], x = q[1], y = q[2], z = q[3];
    R[0][0] = 1 - 2 * (y * y + z * z); R[0][1] = 2 * (x * y - w * z);     R[0][2] = 2 * (x * z + w * y);
    R[1][0] = 2 * (x * y + w * z);     R[1][1] = 1 - 2 * (x * x + z * z); R[1][2] = 2 * (y * z - w * x);
    R[2][0] = 2 * (x * z - w * y);     R[2][1] = 2 * (y * z + w * x);     R[2][2] = 1 - 2 * (x * x + y * y);
}

static void euler_to_quat(double phi, double th, double psi, double *q) {
    double cr = cos(phi / 2), sr = sin(phi / 2), cp = cos(th / 2), sp = sin(th / 2);
    double cy = cos(psi / 2), sy = sin(psi / 2);
    q[0] = cy * cp * cr + sy * sp * sr;
    q[1] = cy * cp * sr - sy * sp * cr;
    q[2] = cy * sp * cr + sy * cp * sr;
    q[3] = sy * cp * cr - cy * sp * sr;
}

static void quat_to_euler(const double *q, double *phi, double *th, double *psi) {
    double w = q[0], x = q[1], y = q[2], z = q[3];
    *phi = atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
    *th = asin(clampd(2 * (w * y - z * x), -1.0, 1.0));
    *psi = atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
}

static void quat_normalize(double *q) {
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (n > 0) { q[0] /= n; q[1] /= n; q[2] /= n; q[3] /= n; }
}

/* ---- model -------------------------------------------------------------------------------------- */
/* Commanded (saturated) quantities, held constant over one fmi2DoStep. */
typedef struct {
    double thrust;     /* profile 0: collective thrust [N] */
    double wb[3];      /* profile 0: commanded body rates [rad/s] (after k_omega and saturation) */
    double wr[4];      /* profile 1: commanded rotor speeds [rad/s] (clipped to [0, w_max]) */
} Cmd;

static void get_cmd(const X3DState *st, Cmd *u) {
    const double *r = st->r;
    int i;
    u->thrust = clampd(r[VR_THRUST_CMD], 0.0, r[VR_THRUST_MAX]);
    u->wb[0] = r[VR_K_OMEGA] * clampd(r[VR_P_CMD], -r[VR_RATE_MAX_PQ], r[VR_RATE_MAX_PQ]);
    u->wb[1] = r[VR_K_OMEGA] * clampd(r[VR_Q_CMD], -r[VR_RATE_MAX_PQ], r[VR_RATE_MAX_PQ]);
    u->wb[2] = r[VR_K_OMEGA] * clampd(r[VR_R_CMD], -r[VR_RATE_MAX_R], r[VR_RATE_MAX_R]);
    for (i = 0; i < 4; i++) u->wr[i] = clampd(r[VR_W1_CMD + i], 0.0, r[VR_W_MAX]);
}

static int rates_algebraic(const X3DState *st) { return st->profile == 0 && st->r[VR_TAU_RATE] <= 0.0; }
static int rotors_algebraic(const X3DState *st) { return st->profile == 1 && st->r[VR_TAU_MOTOR] <= 0.0; }

/* rotor spin directions about +z_B: rotors 1 and 3 +1 (counter-clockwise seen from above), 2 and 4 -1 */
static const double SPIN[4] = {+1.0, -1.0, +1.0, -1.0};

static double total_thrust(const X3DState *st, const double *s, const Cmd *u) {
    if (st->profile == 0) return u->thrust;
    {
        const double *w = s + S_ROT;
        return st->r[VR_KT] * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3]);
    }
}

/* ds/dt for the airborne vehicle, or only the rotor/rate-lag states when landed. */
static void deriv(const X3DState *st, const double *s, const Cmd *u, int landed, double *ds) {
    const double *r = st->r;
    const double m = r[VR_MASS], g = r[VR_G];
    const double *v = s + S_VX, *q = s + S_QW, *wb = s + S_WB, *w = s + S_ROT;
    double R[3][3], T;
    int i;

    memset(ds, 0, NS * sizeof(double));

    /* rotor dynamics (profile 1) */
    if (st->profile == 1 && !rotors_algebraic(st))
        for (i = 0; i < 4; i++) ds[S_ROT + i] = (u->wr[i] - w[i]) / r[VR_TAU_MOTOR];

    if (landed) return; /* held on the ground: pose, velocity and body rates are frozen */

    T = total_thrust(st, s, u);
    quat_to_R(q, R);

    /* translation, world ENU: m dv/dt = R [0 0 T] - m g e_z - D v */
    ds[S_PX + 0] = v[0];
    ds[S_PX + 1] = v[1];
    ds[S_PX + 2] = v[2];
    ds[S_VX + 0] = (R[0][2] * T - r[VR_DRAG_X] * v[0]) / m;
    ds[S_VX + 1] = (R[1][2] * T - r[VR_DRAG_Y] * v[1]) / m;
    ds[S_VX + 2] = (R[2][2] * T - r[VR_DRAG_Z] * v[2]) / m - g;

    /* attitude kinematics: dq/dt = 1/2 q (x) [0, omega] */
    ds[S_QW + 0] = 0.5 * (-q[1] * wb[0] - q[2] * wb[1] - q[3] * wb[2]);
    ds[S_QW + 1] = 0.5 * (q[0] * wb[0] + q[2] * wb[2] - q[3] * wb[1]);
    ds[S_QW + 2] = 0.5 * (q[0] * wb[1] + q[3] * wb[0] - q[1] * wb[2]);
    ds[S_QW + 3] = 0.5 * (q[0] * wb[2] + q[1] * wb[1] - q[2] * wb[0]);

    if (st->profile == 0) {
        if (!rates_algebraic(st))
            for (i = 0; i < 3; i++) ds[S_WB + i] = (u->wb[i] - wb[i]) / r[VR_TAU_RATE];
    } else {
        const double Ixx = r[VR_IXX], Iyy = r[VR_IYY], Izz = r[VR_IZZ], l = r[VR_ARM];
        const double b = r[VR_KT], d = r[VR_KD], Jr = r[VR_JR];
        double w2[4], hz = 0.0, dhz = 0.0, tau[3];
        for (i = 0; i < 4; i++) {
            w2[i] = w[i] * w[i];
            hz += SPIN[i] * Jr * w[i];          /* rotor angular momentum along z_B */
            dhz += SPIN[i] * Jr * ds[S_ROT + i];
        }
        /* "+" layout, FLU: rotor 1 at +x, 2 at +y, 3 at -x, 4 at -y */
        tau[0] = l * b * (w2[1] - w2[3]);                               /* roll  */
        tau[1] = l * b * (w2[2] - w2[0]);                               /* pitch */
        tau[2] = 0.0;
        for (i = 0; i < 4; i++) tau[2] -= SPIN[i] * d * w2[i];          /* drag reaction */
        tau[2] -= dhz;                                                  /* spin-up reaction */
        /* gyroscopic torque of the rotors: -omega x h, h = [0 0 hz] */
        tau[0] += -wb[1] * hz;
        tau[1] += wb[0] * hz;
        /* Euler: I domega/dt = tau - omega x (I omega) */
        ds[S_WB + 0] = (tau[0] + (Iyy - Izz) * wb[1] * wb[2]) / Ixx;
        ds[S_WB + 1] = (tau[1] + (Izz - Ixx) * wb[2] * wb[0]) / Iyy;
        ds[S_WB + 2] = (tau[2] + (Ixx - Iyy) * wb[0] * wb[1]) / Izz;
    }
}

/* Vertical component of thrust exceeds weight: a landed vehicle lifts off. */
static int lifts_off(const X3DState *st, const double *s, const Cmd *u) {
    double R[3][3];
    quat_to_R(s + S_QW, R);
    return R[2][2] * total_thrust(st, s, u) > st->r[VR_MASS] * st->r[VR_G];
}

static void set_algebraic(X3DState *st, const Cmd *u) {
    int i;
    if (rates_algebraic(st))
        for (i = 0; i < 3; i++) st->s[S_WB + i] = st->landed ? 0.0 : u->wb[i];
    if (rotors_algebraic(st))
        for (i = 0; i < 4; i++) st->s[S_ROT + i] = u->wr[i];
}

static void rk4_substep(X3DState *st, const Cmd *u, double dt) {
    double k1[NS], k2[NS], k3[NS], k4[NS], tmp[NS];
    double *s = st->s;
    int i, landed;

    if (st->landed && lifts_off(st, s, u)) {
        st->landed = 0;
        set_algebraic(st, u);
    }
    landed = st->landed;

    deriv(st, s, u, landed, k1);
    for (i = 0; i < NS; i++) tmp[i] = s[i] + 0.5 * dt * k1[i];
    deriv(st, tmp, u, landed, k2);
    for (i = 0; i < NS; i++) tmp[i] = s[i] + 0.5 * dt * k2[i];
    deriv(st, tmp, u, landed, k3);
    for (i = 0; i < NS; i++) tmp[i] = s[i] + dt * k3[i];
    deriv(st, tmp, u, landed, k4);
    for (i = 0; i < NS; i++) s[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    quat_normalize(s + S_QW);
    if (st->profile == 1)
        for (i = 0; i < 4; i++) s[S_ROT + i] = clampd(s[S_ROT + i], 0.0, st->r[VR_W_MAX]);

    /* ground contact: cannot go below z = 0; a downward touchdown is perfectly inelastic */
    if (!landed && s[S_PX + 2] <= 0.0) {
        s[S_PX + 2] = 0.0;
        if (s[S_VX + 2] <= 0.0) {
            st->landed = 1;
            for (i = 0; i < 3; i++) { s[S_VX + i] = 0.0; s[S_WB + i] = 0.0; }
        }
    }
}

/* Write the output variables from the state (IMU: one new noise sample per call). */
static void compute_outputs(X3DState *st) {
    double *r = st->r, *s = st->s;
    double R[3][3], ds[NS], f_w[3], n[6];
    Cmd u;
    int i;

    get_cmd(st, &u);
    for (i = 0; i < 3; i++) {
        r[VR_X + i] = s[S_PX + i];
        r[VR_VX + i] = s[S_VX + i];
        r[VR_P + i] = s[S_WB + i];
    }
    for (i = 0; i < 4; i++) r[VR_QW + i] = s[S_QW + i];
    quat_to_euler(s + S_QW, &r[VR_ROLL], &r[VR_PITCH], &r[VR_YAW]);
    for (i = 0; i < 4; i++) r[VR_W1 + i] = st->profile == 1 ? s[S_ROT + i] : 0.0;
    r[VR_THRUST] = total_thrust(st, s, &u);

    /* specific force f = a - g_vec (world), expressed in the body frame */
    deriv(st, s, &u, st->landed, ds);
    f_w[0] = ds[S_VX + 0];
    f_w[1] = ds[S_VX + 1];
    f_w[2] = ds[S_VX + 2] + r[VR_G];
    quat_to_R(s + S_QW, R);
    for (i = 0; i < 6; i++) n[i] = gauss(st); /* always 6 draws: the sequence does not depend on the stds */
    for (i = 0; i < 3; i++) {
        double fb = R[0][i] * f_w[0] + R[1][i] * f_w[1] + R[2][i] * f_w[2];
        r[VR_AX + i] = fb + r[VR_ACC_BX + i] + r[VR_ACC_STD] * n[i];
        r[VR_GX + i] = s[S_WB + i] + r[VR_GYR_BX + i] + r[VR_GYR_STD] * n[3 + i];
    }
}

static int check_parameters(X3D *c) {
    const double *r = c->st.r;
    int ok = 1, i;
#define REQ(cond, ...) do { if (!(cond)) { LOG_ERROR(c, __VA_ARGS__); ok = 0; } } while (0)
    for (i = 0; i < N_REAL; i++)
        if (real_kind((fmi2ValueReference)i) != KIND_NONE && !isfinite(r[i])) {
            LOG_ERROR(c, "variable with value reference %d is not finite (%g)", i, r[i]);
            ok = 0;
        }
    REQ(c->st.profile == 0 || c->st.profile == 1, "profile = %d: expected 0 (rate command) or 1 (rotor level)",
        c->st.profile);
    REQ(r[VR_MASS] > 0, "mass = %g kg: must be > 0", r[VR_MASS]);
    REQ(r[VR_G] >= 0, "g = %g m/s2: must be >= 0", r[VR_G]);
    REQ(r[VR_ARM] > 0, "arm_length = %g m: must be > 0", r[VR_ARM]);
    REQ(r[VR_IXX] > 0 && r[VR_IYY] > 0 && r[VR_IZZ] > 0, "Ixx, Iyy, Izz = %g, %g, %g kg.m2: must be > 0",
        r[VR_IXX], r[VR_IYY], r[VR_IZZ]);
    REQ(r[VR_KT] > 0, "k_thrust = %g N.s2: must be > 0", r[VR_KT]);
    REQ(r[VR_KD] >= 0, "k_drag = %g N.m.s2: must be >= 0", r[VR_KD]);
    REQ(r[VR_JR] >= 0, "J_rotor = %g kg.m2: must be >= 0", r[VR_JR]);
    REQ(r[VR_TAU_MOTOR] >= 0, "tau_motor = %g s: must be >= 0", r[VR_TAU_MOTOR]);
    REQ(r[VR_W_MAX] > 0, "w_max = %g rad/s: must be > 0", r[VR_W_MAX]);
    REQ(r[VR_DRAG_X] >= 0 && r[VR_DRAG_Y] >= 0 && r[VR_DRAG_Z] >= 0,
        "drag_x, drag_y, drag_z = %g, %g, %g kg/s: must be >= 0", r[VR_DRAG_X], r[VR_DRAG_Y], r[VR_DRAG_Z]);
    REQ(r[VR_TAU_RATE] >= 0, "tau_rate = %g s: must be >= 0", r[VR_TAU_RATE]);
    REQ(r[VR_RATE_MAX_PQ] > 0 && r[VR_RATE_MAX_R] > 0, "rate_max_pq, rate_max_r = %g, %g rad/s: must be > 0",
        r[VR_RATE_MAX_PQ], r[VR_RATE_MAX_R]);
    REQ(r[VR_THRUST_MAX] > 0, "thrust_max = %g N: must be > 0", r[VR_THRUST_MAX]);
    REQ(r[VR_Z0] >= 0, "z0 = %g m: the vehicle cannot start below the ground (z0 >= 0)", r[VR_Z0]);
    REQ(r[VR_MAX_SUBSTEP] > 0, "max_substep = %g s: must be > 0", r[VR_MAX_SUBSTEP]);
    REQ(r[VR_ACC_STD] >= 0 && r[VR_GYR_STD] >= 0, "accel_noise_std, gyro_noise_std = %g, %g: must be >= 0",
        r[VR_ACC_STD], r[VR_GYR_STD]);
    REQ(fabs(r[VR_PITCH0]) < M_PI / 2, "pitch0 = %g rad: must be within (-pi/2, pi/2)", r[VR_PITCH0]);
#undef REQ
    return ok;
}

static void initialize_state(X3DState *st) {
    double *s = st->s, *r = st->r;
    Cmd u;
    int i;
    memset(s, 0, sizeof st->s);
    s[S_PX + 0] = r[VR_X0]; s[S_PX + 1] = r[VR_Y0]; s[S_PX + 2] = r[VR_Z0];
    s[S_VX + 0] = r[VR_VX0]; s[S_VX + 1] = r[VR_VY0]; s[S_VX + 2] = r[VR_VZ0];
    euler_to_quat(r[VR_ROLL0], r[VR_PITCH0], r[VR_YAW0], s + S_QW);
    quat_normalize(s + S_QW);
    st->landed = (r[VR_Z0] <= 0.0 && r[VR_VZ0] <= 0.0);
    if (st->landed) for (i = 0; i < 3; i++) s[S_VX + i] = 0.0;
    get_cmd(st, &u);
    /* the lagged states start at their commands (a consistent initial condition, e.g. hovering) */
    for (i = 0; i < 3; i++) s[S_WB + i] = (st->profile == 0 && !st->landed) ? u.wb[i] : 0.0;
    for (i = 0; i < 4; i++) s[S_ROT + i] = st->profile == 1 ? u.wr[i] : 0.0;
    if (st->landed && lifts_off(st, s, &u)) st->landed = 0;
    if (!st->landed) set_algebraic(st, &u);
    seed_rng(st);
}

/* ---- FMI 2.0 API -------------------------------------------------------------------------------- */
#define CHECK_C(fn)                                                                    \
    X3D *c = (X3D *)comp;                                                              \
    if (!c) return fmi2Error;                                                          \
    if (c->st.mode == MODE_ERROR) { LOG_ERROR(c, "%s: the instance is in the error state", fn); return fmi2Error; }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    X3D *c = (X3D *)comp;
    (void)nCategories; (void)categories;
    if (!c) return fmi2Error;
    c->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    X3D *c;
    (void)fmuResourceLocation; (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    if (!instanceName) instanceName = "x3d";
    if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              fmuType != fmi2CoSimulation ? "x3d supports co-simulation only"
                                                          : "GUID mismatch: expected " MODEL_GUID);
        return NULL;
    }
    c = (X3D *)functions->allocateMemory(1, sizeof(X3D));
    if (!c) return NULL;
    c->cb = *functions;
    c->name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    if (c->name) strcpy(c->name, instanceName);
    c->logging_on = loggingOn;
    set_defaults(&c->st);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    X3D *c = (X3D *)comp;
    if (!c) return;
    if (c->name) c->cb.freeMemory(c->name);
    c->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    CHECK_C("fmi2SetupExperiment");
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (c->st.mode != MODE_INSTANTIATED) {
        LOG_ERROR(c, "fmi2SetupExperiment: only allowed after fmi2Instantiate");
        return fmi2Error;
    }
    c->st.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    CHECK_C("fmi2EnterInitializationMode");
    if (c->st.mode != MODE_INSTANTIATED) {
        LOG_ERROR(c, "fmi2EnterInitializationMode: only allowed after fmi2Instantiate/fmi2SetupExperiment");
        return fmi2Error;
    }
    c->st.mode = MODE_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    CHECK_C("fmi2ExitInitializationMode");
    if (c->st.mode != MODE_INIT) {
        LOG_ERROR(c, "fmi2ExitInitializationMode: not in initialization mode");
        return fmi2Error;
    }
    if (!check_parameters(c)) {
        LOG_ERROR(c, "invalid parameters: initialization failed");
        c->st.mode = MODE_ERROR;
        return fmi2Error;
    }
    initialize_state(&c->st);
    compute_outputs(&c->st);
    c->st.mode = MODE_STEP;
    LOG_CALL(c, "initialized: profile %d, z0 %g m, %s", c->st.profile, c->st.r[VR_Z0],
             c->st.landed ? "on the ground" : "airborne");
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    CHECK_C("fmi2Terminate");
    c->st.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    X3D *c = (X3D *)comp;
    if (!c) return fmi2Error;
    set_defaults(&c->st);
    return fmi2OK;
}

/* -- get/set -- */
fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    CHECK_C("fmi2GetReal");
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_REAL || real_kind(vr[i]) == KIND_NONE) {
            LOG_ERROR(c, "fmi2GetReal: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        value[i] = c->st.r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    size_t i;
    CHECK_C("fmi2SetReal");
    for (i = 0; i < nvr; i++) {
        Kind k = vr[i] < N_REAL ? real_kind(vr[i]) : KIND_NONE;
        if (k == KIND_NONE || k == KIND_OUTPUT) {
            LOG_ERROR(c, "fmi2SetReal: value reference %u is %s", (unsigned)vr[i],
                      k == KIND_OUTPUT ? "an output and cannot be set" : "unknown");
            return fmi2Error;
        }
        if (k == KIND_FIXED && c->st.mode != MODE_INSTANTIATED && c->st.mode != MODE_INIT) {
            LOG_ERROR(c, "fmi2SetReal: value reference %u is a fixed parameter; set it before "
                         "fmi2ExitInitializationMode", (unsigned)vr[i]);
            return fmi2Error;
        }
        if (k == KIND_INPUT && !isfinite(value[i])) {
            LOG_ERROR(c, "fmi2SetReal: input %u set to a non-finite value", (unsigned)vr[i]);
            return fmi2Error;
        }
        c->st.r[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    size_t i;
    CHECK_C("fmi2GetInteger");
    for (i = 0; i < nvr; i++) {
        if (vr[i] == VR_PROFILE) value[i] = c->st.profile;
        else if (vr[i] == VR_SEED) value[i] = c->st.seed;
        else { LOG_ERROR(c, "fmi2GetInteger: unknown value reference %u", (unsigned)vr[i]); return fmi2Error; }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    size_t i;
    CHECK_C("fmi2SetInteger");
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR_PROFILE && vr[i] != VR_SEED) {
            LOG_ERROR(c, "fmi2SetInteger: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        if (c->st.mode != MODE_INSTANTIATED && c->st.mode != MODE_INIT) {
            LOG_ERROR(c, "fmi2SetInteger: %s is a fixed parameter; set it before fmi2ExitInitializationMode",
                      vr[i] == VR_PROFILE ? "profile" : "seed");
            return fmi2Error;
        }
        if (vr[i] == VR_PROFILE) c->st.profile = value[i];
        else c->st.seed = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    size_t i;
    CHECK_C("fmi2GetBoolean");
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR_ON_GROUND) {
            LOG_ERROR(c, "fmi2GetBoolean: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        value[i] = c->st.landed ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    CHECK_C("fmi2SetBoolean");
    (void)value;
    if (nvr > 0) {
        LOG_ERROR(c, "fmi2SetBoolean: value reference %u cannot be set", (unsigned)vr[0]);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    CHECK_C("fmi2GetString");
    (void)value;
    if (nvr > 0) { LOG_ERROR(c, "fmi2GetString: unknown value reference %u", (unsigned)vr[0]); return fmi2Error; }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    CHECK_C("fmi2SetString");
    (void)value;
    if (nvr > 0) { LOG_ERROR(c, "fmi2SetString: unknown value reference %u", (unsigned)vr[0]); return fmi2Error; }
    return fmi2OK;
}

/* -- FMU state (rollback) -- */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    X3DState *s;
    CHECK_C("fmi2GetFMUstate");
    if (!FMUstate) return fmi2Error;
    s = (X3DState *)*FMUstate;
    if (!s) {
        s = (X3DState *)c->cb.allocateMemory(1, sizeof(X3DState));
        if (!s) { LOG_ERROR(c, "fmi2GetFMUstate: out of memory"); return fmi2Error; }
    }
    memcpy(s, &c->st, sizeof(X3DState));
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    const X3DState *s = (const X3DState *)FMUstate;
    CHECK_C("fmi2SetFMUstate");
    if (!s || s->magic != STATE_MAGIC || s->version != STATE_VERSION) {
        LOG_ERROR(c, "fmi2SetFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    memcpy(&c->st, s, sizeof(X3DState));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    X3D *c = (X3D *)comp;
    if (!c || !FMUstate) return fmi2Error;
    if (*FMUstate) c->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    CHECK_C("fmi2SerializedFMUstateSize");
    (void)FMUstate;
    *size = sizeof(X3DState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    CHECK_C("fmi2SerializeFMUstate");
    if (!FMUstate || size < sizeof(X3DState)) {
        LOG_ERROR(c, "fmi2SerializeFMUstate: buffer of %zu bytes, need %zu", size, sizeof(X3DState));
        return fmi2Error;
    }
    memcpy(serializedState, FMUstate, sizeof(X3DState));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    X3DState tmp;
    CHECK_C("fmi2DeSerializeFMUstate");
    if (size != sizeof(X3DState)) {
        LOG_ERROR(c, "fmi2DeSerializeFMUstate: %zu bytes, expected %zu", size, sizeof(X3DState));
        return fmi2Error;
    }
    memcpy(&tmp, serializedState, sizeof tmp);
    if (tmp.magic != STATE_MAGIC || tmp.version != STATE_VERSION) {
        LOG_ERROR(c, "fmi2DeSerializeFMUstate: not a serialized state of this FMU (or another version)");
        return fmi2Error;
    }
    if (!*FMUstate) {
        *FMUstate = c->cb.allocateMemory(1, sizeof(X3DState));
        if (!*FMUstate) { LOG_ERROR(c, "fmi2DeSerializeFMUstate: out of memory"); return fmi2Error; }
    }
    memcpy(*FMUstate, &tmp, sizeof tmp);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    CHECK_C("fmi2GetDirectionalDerivative");
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    LOG_ERROR(c, "fmi2GetDirectionalDerivative is not supported (providesDirectionalDerivative=false)");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    CHECK_C("fmi2SetRealInputDerivatives");
    (void)vr; (void)nvr; (void)order; (void)value;
    LOG_ERROR(c, "fmi2SetRealInputDerivatives is not supported (canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    CHECK_C("fmi2GetRealOutputDerivatives");
    (void)vr; (void)nvr; (void)order; (void)value;
    LOG_ERROR(c, "fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    X3DState *st;
    Cmd u;
    double h = communicationStepSize, dt;
    long n, k;
    int i;
    CHECK_C("fmi2DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    st = &c->st;
    if (st->mode != MODE_STEP) {
        LOG_ERROR(c, "fmi2DoStep: not initialized (call fmi2ExitInitializationMode first)");
        return fmi2Error;
    }
    if (!(h >= 0.0) || !isfinite(h)) {
        LOG_ERROR(c, "fmi2DoStep: invalid communication step size %g", h);
        return fmi2Error;
    }
    if (fabs(currentCommunicationPoint - st->time) > 1e-9 * (1.0 + fabs(st->time)))
        LOG_WARN(c, "fmi2DoStep: communication point %.17g differs from the FMU time %.17g",
                 currentCommunicationPoint, st->time);
    get_cmd(st, &u);
    set_algebraic(st, &u);
    n = h > 0.0 ? (long)ceil(h / st->r[VR_MAX_SUBSTEP] - 1e-9) : 0;
    if (h > 0.0 && n < 1) n = 1;
    dt = n > 0 ? h / (double)n : 0.0;
    for (k = 0; k < n; k++) rk4_substep(st, &u, dt);
    st->time = currentCommunicationPoint + h;
    for (i = 0; i < NS; i++)
        if (!isfinite(st->s[i])) {
            LOG_ERROR(c, "fmi2DoStep: the state became non-finite at t = %g s (state index %d)", st->time, i);
            st->mode = MODE_ERROR;
            return fmi2Error;
        }
    compute_outputs(st);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    CHECK_C("fmi2CancelStep");
    LOG_ERROR(c, "fmi2CancelStep: fmi2DoStep is synchronous; nothing to cancel");
    return fmi2Error;
}

static fmi2Status status_common(X3D *c, fmi2StatusKind s, const char *fn) {
    LOG_ERROR(c, "%s: status kind %d is not available (fmi2DoStep is synchronous)", fn, (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    CHECK_C("fmi2GetStatus");
    if (s == fmi2DoStepStatus) { *value = fmi2OK; return fmi2OK; }
    (void)value;
    return status_common(c, s, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    CHECK_C("fmi2GetRealStatus");
    if (s == fmi2LastSuccessfulTime) { *value = c->st.time; return fmi2OK; }
    return status_common(c, s, "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    CHECK_C("fmi2GetIntegerStatus");
    (void)value;
    return status_common(c, s, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK_C("fmi2GetBooleanStatus");
    if (s == fmi2Terminated) { *value = fmi2False; return fmi2OK; }
    return status_common(c, s, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    CHECK_C("fmi2GetStringStatus");
    (void)value;
    return status_common(c, s, "fmi2GetStringStatus");
}
