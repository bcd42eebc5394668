/* dc_motor.c -- FMI 2.0 co-simulation FMU: permanent-magnet DC motor driving a wheel/load.
 *
 *   L di/dt     = V - R i - Ke omega
 *   J domega/dt = Kt i - b omega - tau_load
 *   dtheta/dt   = omega
 *
 * All quantities are referred to the output (wheel) shaft, gearbox included. Integration: classical RK4
 * with inputs held over the communication step, internal step <= h_max (default 0.1 ms, i.e. 10 substeps
 * per 1 ms communication step; the electrical time constant L/R is 0.5 ms with the defaults, RK4 is
 * stable for h < 2.78 L/R).
 *
 * Defaults (chosen, a small 12 V geared motor): R = 2 ohm, L = 1 mH, Kt = Ke = 0.4 N.m/A,
 * J = 5e-3 kg.m2, b = 1e-3 N.m.s/rad  ->  no-load speed at 12 V = Kt V / (R b + Kt Ke) = 29.6 rad/s,
 * stall current 6 A, stall torque 2.4 N.m, mechanical time constant J R / (R b + Kt Ke) = 62 ms.
 *
 * Steady state at constant V (tau_load = 0): omega_ss = Kt V / (R b + Kt Ke).
 */
#define MODEL_GUID "{832aa5b6-0ec9-5514-8276-a013513e8212}"
#define NVARS 16
#define VR_V 0
#define VR_TAU_LOAD 1
#define VR_OMEGA 2
#define VR_THETA 3
#define VR_I 4
#define VR_TAU_M 5
#define VR_R 6
#define VR_L 7
#define VR_KT 8
#define VR_KE 9
#define VR_J 10
#define VR_B 11
#define VR_OMEGA_START 12
#define VR_THETA_START 13
#define VR_I_START 14
#define VR_H_MAX 15
#define NEXTRA 1

#include "fmi2_cs.h"

/* generated from the same spec as modelDescription.xml: value reference == index */
static const VarInfo VARS[NVARS] = {
    {"V", C_INPUT, 0.0}, /* 0 [V] armature voltage */
    {"tau_load", C_INPUT, 0.0}, /* 1 [N.m] external load torque at the shaft, opposing positive rotation */
    {"omega", C_OUTPUT, 0.0}, /* 2 [rad/s] shaft (wheel) angular speed */
    {"theta", C_OUTPUT, 0.0}, /* 3 [rad] shaft angle, unwrapped */
    {"i", C_OUTPUT, 0.0}, /* 4 [A] armature current */
    {"tau_m", C_OUTPUT, 0.0}, /* 5 [N.m] motor torque Kt*i */
    {"R", C_PARAM_TUNABLE, 2.0}, /* 6 [Ohm] armature resistance (chosen: small 12 V geared motor) */
    {"L", C_PARAM_FIXED, 0.001}, /* 7 [H] armature inductance (chosen) */
    {"Kt", C_PARAM_FIXED, 0.4}, /* 8 [N.m/A] torque constant at the output shaft, gearbox included (chosen) */
    {"Ke", C_PARAM_FIXED, 0.4}, /* 9 [V.s/rad] back-EMF constant at the output shaft (chosen; = Kt in SI for an ideal motor) */
    {"J", C_PARAM_FIXED, 0.005}, /* 10 [kg.m2] rotor + gearbox + wheel inertia at the output shaft (chosen) */
    {"b", C_PARAM_TUNABLE, 0.001}, /* 11 [N.m.s/rad] viscous friction at the output shaft (chosen) */
    {"omega_start", C_PARAM_FIXED, 0.0}, /* 12 [rad/s] initial shaft speed */
    {"theta_start", C_PARAM_FIXED, 0.0}, /* 13 [rad] initial shaft angle */
    {"i_start", C_PARAM_FIXED, 0.0}, /* 14 [A] initial armature current */
    {"h_max", C_PARAM_FIXED, 0.0001}, /* 15 [s] maximum internal RK4 step; a doStep of h takes ceil(h/h_max) substeps */
};

static int model_validate(Instance *c) {
    int bad = 0;
    bad |= require_positive(c, VR_R);
    bad |= require_positive(c, VR_L);
    bad |= require_positive(c, VR_KT);
    bad |= require_positive(c, VR_KE);
    bad |= require_positive(c, VR_J);
    bad |= require_nonnegative(c, VR_B);
    return bad ? -1 : 0;
}

static void model_init(Instance *c) {
    double *r = c->s.r;
    r[VR_OMEGA] = r[VR_OMEGA_START];
    r[VR_THETA] = r[VR_THETA_START];
    r[VR_I] = r[VR_I_START];
}

/* state q = (i, omega, theta) */
static void derivs(const double *r, const double *q, double *dq) {
    dq[0] = (r[VR_V] - r[VR_R] * q[0] - r[VR_KE] * q[1]) / r[VR_L];
    dq[1] = (r[VR_KT] * q[0] - r[VR_B] * q[1] - r[VR_TAU_LOAD]) / r[VR_J];
    dq[2] = q[1];
}

static void model_substep(Instance *c, double h) {
    double *r = c->s.r;
    double q[3] = {r[VR_I], r[VR_OMEGA], r[VR_THETA]}, k1[3], k2[3], k3[3], k4[3], t[3];
    int j;
    derivs(r, q, k1);
    for (j = 0; j < 3; j++) t[j] = q[j] + 0.5 * h * k1[j];
    derivs(r, t, k2);
    for (j = 0; j < 3; j++) t[j] = q[j] + 0.5 * h * k2[j];
    derivs(r, t, k3);
    for (j = 0; j < 3; j++) t[j] = q[j] + h * k3[j];
    derivs(r, t, k4);
    for (j = 0; j < 3; j++) q[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    r[VR_I] = q[0];
    r[VR_OMEGA] = q[1];
    r[VR_THETA] = q[2];
}

static void model_calc(Instance *c) { c->s.r[VR_TAU_M] = c->s.r[VR_KT] * c->s.r[VR_I]; }
