/* van_der_pol, FMI 3.0 model exchange and co-simulation: a stiff-ish oscillator for the accuracy of an
 * importer's solver.   dx0/dt = x1,   dx1/dt = mu (1 - x0^2) x1 - x0,   x(0) = (x0_start, x1_start) */
#include <string.h>
#include "fmi3_model.h"

#define INSTANTIATION_TOKEN "{6a3f0c55-90d2-4b7e-8c1f-2d4e5a6b7c80}"
#define NX 2
#define NZ 0
#define CS_STEP 1e-3

typedef struct {
    double x0, der_x0, x1, der_x1, mu, x0_start, x1_start;
} ModelData;

static const Var VARS[] = {
    VAR("time", T_F64, x0, 1, C_INDEPENDENT, V_CONTINUOUS),
    VAR("x0", T_F64, x0, 1, C_OUTPUT, V_CONTINUOUS),
    VAR("der(x0)", T_F64, der_x0, 1, C_LOCAL, V_CONTINUOUS),
    VAR("x1", T_F64, x1, 1, C_OUTPUT, V_CONTINUOUS),
    VAR("der(x1)", T_F64, der_x1, 1, C_LOCAL, V_CONTINUOUS),
    VAR("mu", T_F64, mu, 1, C_PARAM, V_FIXED),
    VAR("x0_start", T_F64, x0_start, 1, C_PARAM, V_FIXED),
    VAR("x1_start", T_F64, x1_start, 1, C_PARAM, V_FIXED),
};

static void model_reset(ModelData *d) {
    memset(d, 0, sizeof *d);
    d->mu = 1.0;
    d->x0_start = 2.0;
}

static const char *model_init(ModelData *d) {
    if (!(d->mu >= 0)) return "mu must be >= 0";
    d->x0 = d->x0_start;
    d->x1 = d->x1_start;
    return NULL;
}

static void model_derivatives(const ModelData *d, double t, double dx[]) {
    (void)t;
    dx[0] = d->x1;
    dx[1] = d->mu * (1.0 - d->x0 * d->x0) * d->x1 - d->x0;
}

static void model_calc(ModelData *d, double t) {
    double dx[2];
    model_derivatives(d, t, dx);
    d->der_x0 = dx[0];
    d->der_x1 = dx[1];
}

static void model_get_x(const ModelData *d, double x[]) { x[0] = d->x0; x[1] = d->x1; }
static void model_set_x(ModelData *d, const double x[]) { d->x0 = x[0]; d->x1 = x[1]; }
static void model_indicators(const ModelData *d, double t, double z[]) { (void)d; (void)t; (void)z; }
static void model_event(ModelData *d, double t, Event *e) { (void)d; (void)t; (void)e; }

#include "fmi3_frame.h"
