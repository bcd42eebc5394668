/* tank: a draining tank (FMI 2.0 co-simulation) that ends its simulation when it runs dry.
 *
 *   A dh/dt = q_in - k sqrt(h)          (Torricelli outflow)
 *
 * RK4 in ceil(h / h_max) substeps. When the level falls to h_dry the model ends the simulation:
 * fmi2DoStep returns fmi2Discard and fmi2GetBooleanStatus(fmi2Terminated) is true (FMI 2.0, 4.2.3), the
 * termination request a co-simulation slave can make. With q_in = 0 it runs dry at
 * t = 2 A (sqrt(h_start) - sqrt(h_dry)) / k. */
#define MODEL_GUID "{5e1d2c3b-7a8f-4e60-9b1c-0d2e3f4a5b6c}"
#define NVARS 8
#define VR_Q_IN 0
#define VR_H 1
#define VR_Q_OUT 2
#define VR_A 3
#define VR_K 4
#define VR_H_START 5
#define VR_H_DRY 6
#define VR_H_MAX 7
#define NEXTRA 1
#define HAVE_TERMINATE

#include "fmi2_cs.h"

/* value reference == index, as in modelDescription.xml */
static const VarInfo VARS[NVARS] = {
    {"q_in", C_INPUT, 0.0},        /* 0 [m3/s] inflow */
    {"h", C_OUTPUT, 0.0},          /* 1 [m] level */
    {"q_out", C_OUTPUT, 0.0},      /* 2 [m3/s] outflow k sqrt(h) */
    {"A", C_PARAM_FIXED, 1.0},     /* 3 [m2] cross-section */
    {"k", C_PARAM_FIXED, 0.5},     /* 4 [m2.5/s] outflow coefficient */
    {"h_start", C_PARAM_FIXED, 0.01}, /* 5 [m] initial level */
    {"h_dry", C_PARAM_FIXED, 0.0}, /* 6 [m] the level at which the tank counts as dry: the simulation ends */
    {"h_max", C_PARAM_FIXED, 0.0001}, /* 7 [s] maximum internal RK4 step */
};

static int model_validate(Instance *c) {
    int bad = 0;
    bad |= require_positive(c, VR_A);
    bad |= require_nonnegative(c, VR_K);
    bad |= require_nonnegative(c, VR_H_START);
    bad |= require_nonnegative(c, VR_H_DRY);
    return bad ? -1 : 0;
}

static void model_init(Instance *c) { c->s.r[VR_H] = c->s.r[VR_H_START]; }

static double dhdt(const double *r, double h) { return (r[VR_Q_IN] - r[VR_K] * sqrt(h > 0 ? h : 0)) / r[VR_A]; }

static void model_substep(Instance *c, double dt) {
    double *r = c->s.r, h = r[VR_H];
    double k1 = dhdt(r, h), k2 = dhdt(r, h + 0.5 * dt * k1), k3 = dhdt(r, h + 0.5 * dt * k2), k4 = dhdt(r, h + dt * k3);
    r[VR_H] = h + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

static void model_calc(Instance *c) {
    double h = c->s.r[VR_H];
    c->s.r[VR_Q_OUT] = c->s.r[VR_K] * sqrt(h > 0 ? h : 0);
}

static int model_terminate(Instance *c) { return c->s.r[VR_H] <= c->s.r[VR_H_DRY]; }
