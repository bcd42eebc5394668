/* all_types, FMI 3.0 model exchange and co-simulation: a conformance FMU with a variable of every FMI 3.0 type.
 *
 * Every <Type>_in input is fed through to <Type>_out (Float32, Float64, Int8 ... UInt64, Boolean, String, Binary,
 * Enumeration); vec_out = gains * vec_in (Float64 arrays of 3, gains an array parameter); shifted = offsets +
 * Int16_in (Int16 arrays of 2); integral = the integral of Float64_in (a continuous state); ticks counts time
 * events (every 0.25 s); at t = stop_at the FMU requests termination.
 * The value reference of a variable is its index in VARS, as in modelDescription.xml. */
#include <string.h>
#include "fmi3_model.h"

#define INSTANTIATION_TOKEN "{3d9b7e10-4c2a-4f6b-b8e1-7a5c9d0e2f34}"
#define NX 1
#define NZ 0
#define CS_STEP 1e-3
#define TICK 0.25

typedef struct {
    float Float32_in, Float32_out;
    double Float64_in, Float64_out;
    int8_t Int8_in, Int8_out;
    uint8_t UInt8_in, UInt8_out;
    int16_t Int16_in, Int16_out;
    uint16_t UInt16_in, UInt16_out;
    int32_t Int32_in, Int32_out;
    uint32_t UInt32_in, UInt32_out;
    int64_t Int64_in, Int64_out;
    uint64_t UInt64_in, UInt64_out;
    fmi3Boolean Boolean_in, Boolean_out;
    Str String_in, String_out;
    Bin Binary_in, Binary_out;
    int64_t Enumeration_in, Enumeration_out;
    double vec_in[3];
    double gains[3];
    double vec_out[3];
    int16_t offsets[2];
    int16_t shifted[2];
    double integral;
    double der_integral;
    double stop_at;
    uint16_t ticks;
} ModelData;

static const Var VARS[] = {
    VAR("time", T_F64, integral, 1, C_INDEPENDENT, V_CONTINUOUS),
    VAR("Float32_in", T_F32, Float32_in, 1, C_INPUT, V_CONTINUOUS),
    VAR("Float32_out", T_F32, Float32_out, 1, C_OUTPUT, V_CONTINUOUS),
    VAR("Float64_in", T_F64, Float64_in, 1, C_INPUT, V_CONTINUOUS),
    VAR("Float64_out", T_F64, Float64_out, 1, C_OUTPUT, V_CONTINUOUS),
    VAR("Int8_in", T_I8, Int8_in, 1, C_INPUT, V_DISCRETE),
    VAR("Int8_out", T_I8, Int8_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("UInt8_in", T_U8, UInt8_in, 1, C_INPUT, V_DISCRETE),
    VAR("UInt8_out", T_U8, UInt8_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("Int16_in", T_I16, Int16_in, 1, C_INPUT, V_DISCRETE),
    VAR("Int16_out", T_I16, Int16_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("UInt16_in", T_U16, UInt16_in, 1, C_INPUT, V_DISCRETE),
    VAR("UInt16_out", T_U16, UInt16_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("Int32_in", T_I32, Int32_in, 1, C_INPUT, V_DISCRETE),
    VAR("Int32_out", T_I32, Int32_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("UInt32_in", T_U32, UInt32_in, 1, C_INPUT, V_DISCRETE),
    VAR("UInt32_out", T_U32, UInt32_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("Int64_in", T_I64, Int64_in, 1, C_INPUT, V_DISCRETE),
    VAR("Int64_out", T_I64, Int64_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("UInt64_in", T_U64, UInt64_in, 1, C_INPUT, V_DISCRETE),
    VAR("UInt64_out", T_U64, UInt64_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("Boolean_in", T_BOOL, Boolean_in, 1, C_INPUT, V_DISCRETE),
    VAR("Boolean_out", T_BOOL, Boolean_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("String_in", T_STR, String_in, 1, C_INPUT, V_DISCRETE),
    VAR("String_out", T_STR, String_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("Binary_in", T_BIN, Binary_in, 1, C_INPUT, V_DISCRETE),
    VAR("Binary_out", T_BIN, Binary_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("Enumeration_in", T_I64, Enumeration_in, 1, C_INPUT, V_DISCRETE),
    VAR("Enumeration_out", T_I64, Enumeration_out, 1, C_OUTPUT, V_DISCRETE),
    VAR("vec_in", T_F64, vec_in, 3, C_INPUT, V_CONTINUOUS),
    VAR("gains", T_F64, gains, 3, C_PARAM, V_FIXED),
    VAR("vec_out", T_F64, vec_out, 3, C_OUTPUT, V_CONTINUOUS),
    VAR("offsets", T_I16, offsets, 2, C_PARAM, V_TUNABLE),
    VAR("shifted", T_I16, shifted, 2, C_OUTPUT, V_DISCRETE),
    VAR("integral", T_F64, integral, 1, C_OUTPUT, V_CONTINUOUS),
    VAR("der(integral)", T_F64, der_integral, 1, C_LOCAL, V_CONTINUOUS),
    VAR("stop_at", T_F64, stop_at, 1, C_PARAM, V_FIXED),
    VAR("ticks", T_U16, ticks, 1, C_OUTPUT, V_DISCRETE),
};

static void model_reset(ModelData *d) {
    memset(d, 0, sizeof *d);
    d->Float32_in = 1.5;
    d->Float64_in = 2.5;
    d->Int8_in = -8;
    d->UInt8_in = 200;
    d->Int16_in = -16000;
    d->UInt16_in = 60000;
    d->Int32_in = -2000000000;
    d->UInt32_in = 4000000000u;
    d->Int64_in = INT64_MAX;
    d->UInt64_in = UINT64_MAX;
    d->Boolean_in = fmi3True;
    strcpy(d->String_in, "hello");
    d->Binary_in.size = 2; d->Binary_in.data[0] = 0xff; d->Binary_in.data[1] = 0x00;
    d->Enumeration_in = 2;
    d->vec_in[0] = 1; d->vec_in[1] = 2; d->vec_in[2] = 3;
    d->gains[0] = 1; d->gains[1] = 10; d->gains[2] = 100;
    d->offsets[0] = 100; d->offsets[1] = -100;
    d->stop_at = 1000;
}

static const char *model_init(ModelData *d) {
    if (!(d->stop_at >= 0)) return "stop_at must be >= 0";
    d->integral = 0.0;
    d->ticks = 0;
    return NULL;
}

static void model_calc(ModelData *d, double t) {
    int k;
    (void)t;
    d->Float32_out = d->Float32_in;
    d->Float64_out = d->Float64_in;
    d->Int8_out = d->Int8_in;
    d->UInt8_out = d->UInt8_in;
    d->Int16_out = d->Int16_in;
    d->UInt16_out = d->UInt16_in;
    d->Int32_out = d->Int32_in;
    d->UInt32_out = d->UInt32_in;
    d->Int64_out = d->Int64_in;
    d->UInt64_out = d->UInt64_in;
    d->Boolean_out = d->Boolean_in;
    strcpy(d->String_out, d->String_in);
    d->Binary_out = d->Binary_in;
    d->Enumeration_out = d->Enumeration_in;
    for (k = 0; k < 3; k++) d->vec_out[k] = d->gains[k] * d->vec_in[k];
    for (k = 0; k < 2; k++) d->shifted[k] = (int16_t)(d->offsets[k] + d->Int16_in);
    d->der_integral = d->Float64_in;
}

static void model_get_x(const ModelData *d, double x[]) { x[0] = d->integral; }
static void model_set_x(ModelData *d, const double x[]) { d->integral = x[0]; }
static void model_derivatives(const ModelData *d, double t, double dx[]) { (void)t; dx[0] = d->Float64_in; }
static void model_indicators(const ModelData *d, double t, double z[]) { (void)d; (void)t; (void)z; }

/* Time events: a tick every TICK seconds, and the termination request at stop_at. */
static void model_event(ModelData *d, double t, Event *e) {
    double next_tick = TICK * (floor(t / TICK + 1e-9) + 1.0);
    if (t > 0 && fabs(t / TICK - floor(t / TICK + 0.5)) < 1e-9) d->ticks += 1;
    if (t >= d->stop_at - 1e-12) {
        e->terminate = 1;
        return;
    }
    e->next_time = fmin(next_tick, d->stop_at);
}

#include "fmi3_frame.h"
