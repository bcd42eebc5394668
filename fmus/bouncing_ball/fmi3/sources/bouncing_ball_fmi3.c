/* bouncing_ball, FMI 3.0 model exchange and co-simulation: a conformance FMU with state events and discrete inputs.
 *
 *   dh/dt = v,   dv/dt = -g + push            (resting: both 0)
 *   when h <= 0 with v < 0:  bounces += 1, h = 0, v = -e v (sticky: v = 0, the ball rests)
 *   terminate when bounces >= max_bounces
 *
 * Discrete inputs (settable only in event mode in model exchange): e (Float64), max_bounces (Int32), sticky
 * (Boolean), label (String, its length is the output label_length); push is a continuous input. */
#include <string.h>
#include "fmi3_model.h"

#define INSTANTIATION_TOKEN "{b0c1a7e2-3f55-4d1e-9a0b-5c2f6e8d9a11}"
#define NX 2
#define NZ 1
#define CS_STEP 1e-3

typedef struct {
    double h, der_h, v, der_v, g, e, h0, push;
    int32_t max_bounces, bounces, label_length;
    fmi3Boolean sticky;
    Str label;
    int resting;
} ModelData;

static const Var VARS[] = {
    VAR("time", T_F64, h, 1, C_INDEPENDENT, V_CONTINUOUS),
    VAR("h", T_F64, h, 1, C_OUTPUT, V_CONTINUOUS),
    VAR("der(h)", T_F64, der_h, 1, C_LOCAL, V_CONTINUOUS),
    VAR("v", T_F64, v, 1, C_OUTPUT, V_CONTINUOUS),
    VAR("der(v)", T_F64, der_v, 1, C_LOCAL, V_CONTINUOUS),
    VAR("g", T_F64, g, 1, C_PARAM, V_FIXED),
    VAR("e", T_F64, e, 1, C_INPUT, V_DISCRETE),
    VAR("h0", T_F64, h0, 1, C_PARAM, V_FIXED),
    VAR("push", T_F64, push, 1, C_INPUT, V_CONTINUOUS),
    VAR("max_bounces", T_I32, max_bounces, 1, C_INPUT, V_DISCRETE),
    VAR("sticky", T_BOOL, sticky, 1, C_INPUT, V_DISCRETE),
    VAR("label", T_STR, label, 1, C_INPUT, V_DISCRETE),
    VAR("bounces", T_I32, bounces, 1, C_OUTPUT, V_DISCRETE),
    VAR("label_length", T_I32, label_length, 1, C_OUTPUT, V_DISCRETE),
};

static void model_reset(ModelData *d) {
    memset(d, 0, sizeof *d);
    d->g = 9.81;
    d->e = 0.7;
    d->h0 = 1.0;
    d->max_bounces = 1000;
    strcpy(d->label, "ball");
}

static const char *model_init(ModelData *d) {
    if (!(d->g > 0)) return "g must be > 0";
    if (!(d->h0 >= 0)) return "h0 must be >= 0";
    d->h = d->h0;
    d->v = 0.0;
    return NULL;
}

static void model_calc(ModelData *d, double t) {
    (void)t;
    d->der_h = d->resting ? 0.0 : d->v;
    d->der_v = d->resting ? 0.0 : -d->g + d->push;
    d->label_length = (int32_t)strlen(d->label);
}

static void model_get_x(const ModelData *d, double x[]) { x[0] = d->h; x[1] = d->v; }
static void model_set_x(ModelData *d, const double x[]) { d->h = x[0]; d->v = x[1]; }

static void model_derivatives(const ModelData *d, double t, double dx[]) {
    (void)t;
    dx[0] = d->resting ? 0.0 : d->v;
    dx[1] = d->resting ? 0.0 : -d->g + d->push;
}

static void model_indicators(const ModelData *d, double t, double z[]) {
    (void)t;
    z[0] = d->resting ? 1.0 : d->h;
}

static void model_event(ModelData *d, double t, Event *e) {
    (void)t;
    if (!d->resting && d->h <= 0.0 && d->v < 0.0) {
        d->bounces += 1;
        d->h = 0.0;
        d->v = d->sticky ? 0.0 : -d->e * d->v;
        if (d->v < 0.5) {  /* too slow to bounce again: it rests (no Zeno chattering) */
            d->v = 0.0;
            d->resting = 1;
        }
        e->states_changed = 1;
    }
    if (d->bounces >= d->max_bounces) e->terminate = 1;
}

#include "fmi3_frame.h"
