/* fmi3_frame.h -- hil's generic FMI 3.0 frame: the whole API over a model written against fmi3_model.h.
 *
 * Included at the end of a model's C file (see fmi3_model.h for what the model defines). Model exchange
 * hands the equations to the importer's solver; co-simulation integrates them itself with RK4 substeps of
 * at most CS_STEP, stops at time events, and handles a state event at the end of the substep in which an
 * event indicator changed sign. Scheduled execution is not offered.
 */
#ifndef HIL_FMI3_FRAME_H
#define HIL_FMI3_FRAME_H

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NVARS (sizeof VARS / sizeof VARS[0])
#define NXA (NX > 0 ? NX : 1)
#define NZA (NZ > 0 ? NZ : 1)

typedef enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CONT, M_STEP, M_TERMINATED, M_ERROR } Mode;
static const char *MODE_NAMES[] = {"instantiated", "initialization", "event", "continuous-time", "step",
                                   "terminated", "error"};

typedef struct {
    ModelData d;
    double time;
    double next_time;
    Mode mode;
} State;

typedef struct {
    State s;
    int cs;  /* instantiated as co-simulation */
    int logging;
    char name[64];
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Instance;

static void frame_log(Instance *c, fmi3Status st, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    if (!c || !c->log || (st == fmi3OK && !c->logging)) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->log(c->env, st, st == fmi3OK ? "logEvents" : "logStatusError", buf);
}

static fmi3Status frame_error(Instance *c, const char *fmt, const char *a, const char *b) {
    char buf[256];
    snprintf(buf, sizeof buf, fmt, a, b);
    frame_log(c, fmi3Error, "%s", buf);
    return fmi3Error;
}

static const size_t TYPE_SIZE[] = {sizeof(fmi3Float32), sizeof(fmi3Float64), 1, 1, 2, 2, 4, 4, 8, 8,
                                   sizeof(fmi3Boolean), sizeof(Str), sizeof(Bin)};
static const char *TYPE_NAMES[] = {"Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                                   "Int64", "UInt64", "Boolean", "String", "Binary"};

static void *field_of(Instance *c, const Var *v) { return (char *)&c->s.d + v->offset; }

/* May variable v be set now? NULL when it may, else the reason. */
static const char *settable(const Instance *c, const Var *v) {
    Mode m = c->s.mode;
    if (v->causality == C_OUTPUT || v->causality == C_LOCAL || v->causality == C_INDEPENDENT)
        return "it is not an input or a parameter";
    if (m == M_TERMINATED || m == M_ERROR) return "the instance is terminated or failed";
    if (v->causality == C_PARAM && v->variability == V_FIXED && m != M_INSTANTIATED && m != M_INIT)
        return "it is a fixed parameter and initialization is over";
    if (v->causality == C_PARAM && v->variability == V_TUNABLE && m == M_CONT)
        return "it is a tunable parameter, settable only in event mode";
    if (v->causality == C_INPUT && v->variability != V_CONTINUOUS && m == M_CONT)
        return "it is a discrete input, settable only in event mode (FMI 3.0, 3.2.3)";
    return NULL;
}

/* Look up the variables of a get/set call: the type must match and nValues must be the elements' sum. */
static fmi3Status check_refs(Instance *c, const char *fn, VarType t, const fmi3ValueReference vr[], size_t nvr,
                             size_t nValues, int set) {
    size_t total = 0, k;
    if (!c) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        const Var *v;
        const char *why;
        if (vr[k] >= NVARS) {
            char num[32];
            snprintf(num, sizeof num, "%u", (unsigned)vr[k]);
            return frame_error(c, "%s: unknown value reference %s", fn, num);
        }
        v = &VARS[vr[k]];
        if (v->type != t) {
            char msg[128];
            snprintf(msg, sizeof msg, "%s is %s", v->name, TYPE_NAMES[v->type]);
            return frame_error(c, "%s: variable %s", fn, msg);
        }
        if (set && (why = settable(c, v)) != NULL) {
            char msg[200];
            snprintf(msg, sizeof msg, "cannot set %s in %s mode: %s", v->name, MODE_NAMES[c->s.mode], why);
            return frame_error(c, "%s: %s", fn, msg);
        }
        total += v->n;
    }
    if (total != nValues) {
        char msg[96];
        snprintf(msg, sizeof msg, "expected nValues = %zu, got %zu", total, nValues);
        return frame_error(c, "%s: %s", fn, msg);
    }
    return fmi3OK;
}

static fmi3Status get_values(Instance *c, const char *fn, VarType t, const fmi3ValueReference vr[], size_t nvr,
                             void *values, size_t nValues) {
    size_t k, at = 0;
    fmi3Status st = check_refs(c, fn, t, vr, nvr, nValues, 0);
    if (st != fmi3OK) return st;
    model_calc(&c->s.d, c->s.time);
    for (k = 0; k < nvr; k++) {
        const Var *v = &VARS[vr[k]];
        if (vr[k] == 0)
            ((fmi3Float64 *)values)[at] = c->s.time;
        else
            memcpy((char *)values + at * TYPE_SIZE[t], field_of(c, v), v->n * TYPE_SIZE[t]);
        at += v->n;
    }
    return fmi3OK;
}

static fmi3Status set_values(Instance *c, const char *fn, VarType t, const fmi3ValueReference vr[], size_t nvr,
                             const void *values, size_t nValues) {
    size_t k, at = 0;
    fmi3Status st = check_refs(c, fn, t, vr, nvr, nValues, 1);
    if (st != fmi3OK) return st;
    for (k = 0; k < nvr; k++) {
        const Var *v = &VARS[vr[k]];
        memcpy(field_of(c, v), (const char *)values + at * TYPE_SIZE[t], v->n * TYPE_SIZE[t]);
        at += v->n;
    }
    return fmi3OK;
}

#define GET_SET(TYPE, CT, T)                                                                                    \
    fmi3Status fmi3Get##TYPE(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, CT values[],           \
                             size_t nValues) {                                                                  \
        return get_values((Instance *)i, "fmi3Get" #TYPE, T, vr, nvr, values, nValues);                         \
    }                                                                                                           \
    fmi3Status fmi3Set##TYPE(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, const CT values[],     \
                             size_t nValues) {                                                                  \
        return set_values((Instance *)i, "fmi3Set" #TYPE, T, vr, nvr, values, nValues);                         \
    }

GET_SET(Float32, fmi3Float32, T_F32)
GET_SET(Int8, fmi3Int8, T_I8)
GET_SET(UInt8, fmi3UInt8, T_U8)
GET_SET(Int16, fmi3Int16, T_I16)
GET_SET(UInt16, fmi3UInt16, T_U16)
GET_SET(Int32, fmi3Int32, T_I32)
GET_SET(UInt32, fmi3UInt32, T_U32)
GET_SET(Int64, fmi3Int64, T_I64)
GET_SET(UInt64, fmi3UInt64, T_U64)
GET_SET(Boolean, fmi3Boolean, T_BOOL)

/* Float64 also serves "time" (value reference 0, the independent variable). */
fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    return get_values((Instance *)i, "fmi3GetFloat64", T_F64, vr, nvr, values, nValues);
}
fmi3Status fmi3SetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    size_t k;
    for (k = 0; k < nValues; k++)
        if (!isfinite(values[k])) return frame_error((Instance *)i, "%s: %s", "fmi3SetFloat64", "a value is not finite");
    return set_values((Instance *)i, "fmi3SetFloat64", T_F64, vr, nvr, values, nValues);
}

/* Strings and binaries are copied into the model's storage (at most STR_MAX - 1 / BIN_MAX bytes). */
fmi3Status fmi3GetString(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues) {
    Instance *c = (Instance *)i;
    size_t k, j, at = 0;
    fmi3Status st = check_refs(c, "fmi3GetString", T_STR, vr, nvr, nValues, 0);
    if (st != fmi3OK) return st;
    for (k = 0; k < nvr; k++)
        for (j = 0; j < VARS[vr[k]].n; j++) values[at++] = ((Str *)field_of(c, &VARS[vr[k]]))[j];
    return fmi3OK;
}
fmi3Status fmi3SetString(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues) {
    Instance *c = (Instance *)i;
    size_t k, j, at = 0;
    fmi3Status st = check_refs(c, "fmi3SetString", T_STR, vr, nvr, nValues, 1);
    if (st != fmi3OK) return st;
    for (k = 0; k < nvr; k++)
        for (j = 0; j < VARS[vr[k]].n; j++, at++) {
            Str *s = &((Str *)field_of(c, &VARS[vr[k]]))[j];
            if (!values[at] || strlen(values[at]) >= STR_MAX)
                return frame_error(c, "fmi3SetString: %s: %s", VARS[vr[k]].name, "NULL or longer than 63 bytes");
            strcpy(*s, values[at]);
        }
    return fmi3OK;
}
fmi3Status fmi3GetBinary(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, size_t sizes[],
                         fmi3Binary values[], size_t nValues) {
    Instance *c = (Instance *)i;
    size_t k, j, at = 0;
    fmi3Status st = check_refs(c, "fmi3GetBinary", T_BIN, vr, nvr, nValues, 0);
    if (st != fmi3OK) return st;
    model_calc(&c->s.d, c->s.time);
    for (k = 0; k < nvr; k++)
        for (j = 0; j < VARS[vr[k]].n; j++, at++) {
            Bin *b = &((Bin *)field_of(c, &VARS[vr[k]]))[j];
            sizes[at] = b->size;
            values[at] = b->data;
        }
    return fmi3OK;
}
fmi3Status fmi3SetBinary(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
                         const fmi3Binary values[], size_t nValues) {
    Instance *c = (Instance *)i;
    size_t k, j, at = 0;
    fmi3Status st = check_refs(c, "fmi3SetBinary", T_BIN, vr, nvr, nValues, 1);
    if (st != fmi3OK) return st;
    for (k = 0; k < nvr; k++)
        for (j = 0; j < VARS[vr[k]].n; j++, at++) {
            Bin *b = &((Bin *)field_of(c, &VARS[vr[k]]))[j];
            if (sizes[at] > BIN_MAX || (sizes[at] && !values[at]))
                return frame_error(c, "fmi3SetBinary: %s: %s", VARS[vr[k]].name, "longer than 64 bytes or NULL");
            b->size = sizes[at];
            if (sizes[at]) memcpy(b->data, values[at], sizes[at]);
        }
    return fmi3OK;
}

/* -- instances ------------------------------------------------------------------------------------------ */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    Instance *c = (Instance *)i;
    size_t k;
    if (!c) return fmi3Error;
    for (k = 0; k < n; k++)
        if (strcmp(categories[k], "logEvents") && strcmp(categories[k], "logStatusError"))
            return frame_error(c, "fmi3SetDebugLogging: unknown log category %s%s", categories[k], "");
    c->logging = on;
    frame_log(c, fmi3OK, "debug logging %s", on ? "on" : "off");
    return fmi3OK;
}

static Instance *instantiate(fmi3String name, fmi3String token, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                             fmi3LogMessageCallback log, int cs) {
    Instance *c;
    if (!token || strcmp(token, INSTANTIATION_TOKEN)) {
        if (log) log(env, fmi3Error, "logStatusError", "wrong or missing instantiationToken");
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "");
    c->env = env;
    c->log = log;
    c->logging = loggingOn;
    c->cs = cs;
    model_reset(&c->s.d);
    c->s.next_time = INFINITY;
    c->s.mode = M_INSTANTIATED;
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    (void)resources; (void)visible;
    return instantiate(name, token, loggingOn, env, log, 0);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference required[],
                                         size_t nRequired, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resources; (void)visible; (void)earlyReturnAllowed; (void)required; (void)nRequired; (void)intermediateUpdate;
    if (eventModeUsed) {
        if (log) log(env, fmi3Error, "logStatusError", "event mode in co-simulation is not supported");
        return NULL;
    }
    return instantiate(name, token, loggingOn, env, log, 1);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resources,
                                               fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)name; (void)token; (void)resources; (void)visible; (void)loggingOn; (void)clockUpdate;
    (void)lockPreemption; (void)unlockPreemption;
    if (log) log(env, fmi3Error, "logStatusError", "scheduled execution is not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance i) { free(i); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *c = (Instance *)i;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi3Error;
    if (c->s.mode != M_INSTANTIATED)
        return frame_error(c, "fmi3EnterInitializationMode: called in %s mode%s", MODE_NAMES[c->s.mode], "");
    c->s.time = startTime;
    c->s.mode = M_INIT;
    return fmi3OK;
}

static fmi3Status event_update(Instance *c, Event *e) {
    e->terminate = e->states_changed = 0;
    e->next_time = INFINITY;
    model_calc(&c->s.d, c->s.time);
    model_event(&c->s.d, c->s.time, e);
    model_calc(&c->s.d, c->s.time);
    c->s.next_time = e->next_time;
    if (e->terminate) frame_log(c, fmi3OK, "the model requests termination at t = %g", c->s.time);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance i) {
    Instance *c = (Instance *)i;
    const char *bad;
    if (!c) return fmi3Error;
    if (c->s.mode != M_INIT)
        return frame_error(c, "fmi3ExitInitializationMode: called in %s mode%s", MODE_NAMES[c->s.mode], "");
    if ((bad = model_init(&c->s.d)) != NULL) {
        c->s.mode = M_ERROR;
        return frame_error(c, "invalid parameters: %s%s", bad, "");
    }
    if (c->cs) {
        Event e;
        event_update(c, &e);  /* the initial event: time events and discrete states at the start */
        c->s.mode = M_STEP;
    } else {
        c->s.mode = M_EVENT;
    }
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance i) {
    Instance *c = (Instance *)i;
    if (!c || c->cs) return c ? frame_error(c, "fmi3EnterEventMode: %s%s", "not in co-simulation", "") : fmi3Error;
    if (c->s.mode != M_CONT && c->s.mode != M_EVENT)
        return frame_error(c, "fmi3EnterEventMode: called in %s mode%s", MODE_NAMES[c->s.mode], "");
    c->s.mode = M_EVENT;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance i, fmi3Boolean *needUpdate, fmi3Boolean *terminate,
                                    fmi3Boolean *nominalsChanged, fmi3Boolean *statesChanged,
                                    fmi3Boolean *nextTimeDefined, fmi3Float64 *nextTime) {
    Instance *c = (Instance *)i;
    Event e;
    if (!c) return fmi3Error;
    if (c->s.mode != M_EVENT)
        return frame_error(c, "fmi3UpdateDiscreteStates: called in %s mode%s", MODE_NAMES[c->s.mode], "");
    event_update(c, &e);
    *needUpdate = fmi3False;
    *terminate = e.terminate ? fmi3True : fmi3False;
    *nominalsChanged = fmi3False;
    *statesChanged = e.states_changed ? fmi3True : fmi3False;
    *nextTimeDefined = isfinite(e.next_time) ? fmi3True : fmi3False;
    *nextTime = isfinite(e.next_time) ? e.next_time : 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance i) {
    Instance *c = (Instance *)i;
    if (!c) return fmi3Error;
    if (c->s.mode != M_EVENT)
        return frame_error(c, "fmi3EnterContinuousTimeMode: called in %s mode%s", MODE_NAMES[c->s.mode], "");
    c->s.mode = M_CONT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance i) {
    Instance *c = (Instance *)i;
    if (!c) return fmi3Error;
    c->s.mode = M_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance i) {
    Instance *c = (Instance *)i;
    if (!c) return fmi3Error;
    memset(&c->s, 0, sizeof c->s);
    model_reset(&c->s.d);
    c->s.next_time = INFINITY;
    c->s.mode = M_INSTANTIATED;
    return fmi3OK;
}

/* -- model exchange --------------------------------------------------------------------------------------- */
fmi3Status fmi3SetTime(fmi3Instance i, fmi3Float64 time) {
    Instance *c = (Instance *)i;
    if (!c) return fmi3Error;
    c->s.time = time;
    return fmi3OK;
}

static fmi3Status check_nx(Instance *c, const char *fn, size_t n, size_t want) {
    char msg[64];
    if (!c) return fmi3Error;
    if (n == want) return fmi3OK;
    snprintf(msg, sizeof msg, "expected %zu, got %zu", want, n);
    return frame_error(c, "%s: wrong size: %s", fn, msg);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance i, const fmi3Float64 x[], size_t nx) {
    Instance *c = (Instance *)i;
    if (check_nx(c, "fmi3SetContinuousStates", nx, NX)) return fmi3Error;
    model_set_x(&c->s.d, x);
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance i, fmi3Float64 x[], size_t nx) {
    Instance *c = (Instance *)i;
    if (check_nx(c, "fmi3GetContinuousStates", nx, NX)) return fmi3Error;
    model_get_x(&c->s.d, x);
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance i, fmi3Float64 dx[], size_t nx) {
    Instance *c = (Instance *)i;
    if (check_nx(c, "fmi3GetContinuousStateDerivatives", nx, NX)) return fmi3Error;
    model_derivatives(&c->s.d, c->s.time, dx);
    return fmi3OK;
}
fmi3Status fmi3GetEventIndicators(fmi3Instance i, fmi3Float64 z[], size_t nz) {
    Instance *c = (Instance *)i;
    if (check_nx(c, "fmi3GetEventIndicators", nz, NZ)) return fmi3Error;
    model_indicators(&c->s.d, c->s.time, z);
    return fmi3OK;
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance i, fmi3Float64 nominals[], size_t nx) {
    size_t k;
    if (check_nx((Instance *)i, "fmi3GetNominalsOfContinuousStates", nx, NX)) return fmi3Error;
    for (k = 0; k < nx; k++) nominals[k] = 1.0;
    return fmi3OK;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance i, size_t *nz) { (void)i; *nz = NZ; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance i, size_t *nx) { (void)i; *nx = NX; return fmi3OK; }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance i, fmi3Boolean noSetPrior, fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminate) {
    (void)i; (void)noSetPrior;
    *enterEventMode = fmi3False;
    *terminate = fmi3False;
    return fmi3OK;
}

/* -- co-simulation ---------------------------------------------------------------------------------------- */
static void rk4(Instance *c, double h) {
    double x[NXA], k1[NXA], k2[NXA], k3[NXA], k4[NXA], y[NXA], t = c->s.time;
    int j;
    if (NX == 0) return;
    model_get_x(&c->s.d, x);
    model_derivatives(&c->s.d, t, k1);
    for (j = 0; j < NX; j++) y[j] = x[j] + 0.5 * h * k1[j];
    model_set_x(&c->s.d, y);
    model_derivatives(&c->s.d, t + 0.5 * h, k2);
    for (j = 0; j < NX; j++) y[j] = x[j] + 0.5 * h * k2[j];
    model_set_x(&c->s.d, y);
    model_derivatives(&c->s.d, t + 0.5 * h, k3);
    for (j = 0; j < NX; j++) y[j] = x[j] + h * k3[j];
    model_set_x(&c->s.d, y);
    model_derivatives(&c->s.d, t + h, k4);
    for (j = 0; j < NX; j++) y[j] = x[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    model_set_x(&c->s.d, y);
}

fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminate, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Instance *c = (Instance *)i;
    double t_end = t + h, z0[NZA], z1[NZA];
    int j;
    (void)noSetPrior;
    if (!c) return fmi3Error;
    *eventHandlingNeeded = *terminate = *earlyReturn = fmi3False;
    if (c->s.mode != M_STEP)
        return frame_error(c, "fmi3DoStep: called in %s mode%s", MODE_NAMES[c->s.mode], "");
    if (!(h >= 0.0)) return frame_error(c, "fmi3DoStep: %s%s", "negative communication step", "");
    c->s.time = t;
    while (c->s.time < t_end - 1e-12 * (1.0 + fabs(t_end))) {
        double next = fmin(t_end, c->s.time + CS_STEP), dt;
        int event = 0;
        Event e;
        if (c->s.next_time < next) next = c->s.next_time;
        if (t_end - next < 1e-12 * (1.0 + fabs(t_end))) next = t_end;
        dt = next - c->s.time;
        if (NZ > 0) model_indicators(&c->s.d, c->s.time, z0);
        rk4(c, dt);
        c->s.time = next;
        if (NZ > 0) {
            model_indicators(&c->s.d, c->s.time, z1);
            for (j = 0; j < NZ; j++)
                if ((z0[j] > 0) != (z1[j] > 0)) event = 1;
        }
        if (fabs(c->s.time - c->s.next_time) <= 1e-12 * (1.0 + fabs(t_end))) event = 1;
        if (event) {
            event_update(c, &e);
            if (e.terminate) {
                *terminate = fmi3True;
                *lastSuccessfulTime = c->s.time;
                return fmi3OK;
            }
        }
    }
    c->s.time = t_end;
    *lastSuccessfulTime = t_end;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance i) {
    return frame_error((Instance *)i, "fmi3EnterStepMode: %s%s", "event mode is not supported", "");
}

/* -- FMU state (one flat copy) ---------------------------------------------------------------------------- */
fmi3Status fmi3GetFMUState(fmi3Instance i, fmi3FMUState *state) {
    Instance *c = (Instance *)i;
    if (!c) return fmi3Error;
    if (!*state) *state = malloc(sizeof(State));
    if (!*state) return fmi3Error;
    memcpy(*state, &c->s, sizeof(State));
    return fmi3OK;
}
fmi3Status fmi3SetFMUState(fmi3Instance i, fmi3FMUState state) {
    Instance *c = (Instance *)i;
    if (!c || !state) return fmi3Error;
    memcpy(&c->s, state, sizeof(State));
    return fmi3OK;
}
fmi3Status fmi3FreeFMUState(fmi3Instance i, fmi3FMUState *state) {
    (void)i;
    free(*state);
    *state = NULL;
    return fmi3OK;
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance i, fmi3FMUState state, size_t *size) {
    (void)i; (void)state;
    *size = sizeof(State);
    return fmi3OK;
}
fmi3Status fmi3SerializeFMUState(fmi3Instance i, fmi3FMUState state, fmi3Byte out[], size_t size) {
    if (size != sizeof(State)) return frame_error((Instance *)i, "fmi3SerializeFMUState: %s%s", "wrong size", "");
    memcpy(out, state, size);
    return fmi3OK;
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance i, const fmi3Byte in[], size_t size, fmi3FMUState *state) {
    if (size != sizeof(State)) return frame_error((Instance *)i, "fmi3DeserializeFMUState: %s%s", "wrong size", "");
    if (!*state) *state = malloc(sizeof(State));
    if (!*state) return fmi3Error;
    memcpy(*state, in, size);
    return fmi3OK;
}

/* -- what these FMUs do not offer (declared in no modelDescription, so an importer never calls them) ----- */
#define UNSUPPORTED(call) return frame_error((Instance *)i, "%s is not supported%s", call, "")
fmi3Status fmi3GetClock(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Clock v[]) {
    (void)vr; (void)n; (void)v; UNSUPPORTED("fmi3GetClock");
}
fmi3Status fmi3SetClock(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Clock v[]) {
    (void)vr; (void)n; (void)v; UNSUPPORTED("fmi3SetClock");
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance i, fmi3ValueReference vr, size_t *n) {
    (void)vr; (void)n; UNSUPPORTED("fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance i, fmi3ValueReference dependent, size_t e1[],
                                       fmi3ValueReference independents[], size_t e2[], fmi3DependencyKind k[],
                                       size_t n) {
    (void)dependent; (void)e1; (void)independents; (void)e2; (void)k; (void)n;
    UNSUPPORTED("fmi3GetVariableDependencies");
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance i, const fmi3ValueReference u[], size_t nu,
                                        const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[],
                                        size_t ns, fmi3Float64 sens[], size_t nsens) {
    (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens;
    UNSUPPORTED("fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance i, const fmi3ValueReference u[], size_t nu,
                                    const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[], size_t ns,
                                    fmi3Float64 sens[], size_t nsens) {
    (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens;
    UNSUPPORTED("fmi3GetAdjointDerivative");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance i) { UNSUPPORTED("fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance i) { UNSUPPORTED("fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[],
                                  fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)v; (void)q; UNSUPPORTED("fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3UInt64 c[],
                                   fmi3UInt64 r[], fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)c; (void)r; (void)q; UNSUPPORTED("fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[]) {
    (void)vr; (void)n; (void)v; UNSUPPORTED("fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3UInt64 c[],
                                fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)c; (void)r; UNSUPPORTED("fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[]) {
    (void)vr; (void)n; (void)v; UNSUPPORTED("fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 c[],
                                   const fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)c; (void)r; UNSUPPORTED("fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[]) {
    (void)vr; (void)n; (void)v; UNSUPPORTED("fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 c[],
                                const fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)c; (void)r; UNSUPPORTED("fmi3SetShiftFraction");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance i) { UNSUPPORTED("fmi3EvaluateDiscreteStates"); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Int32 o[],
                                    fmi3Float64 v[], size_t nv) {
    (void)vr; (void)n; (void)o; (void)v; (void)nv; UNSUPPORTED("fmi3GetOutputDerivatives");
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance i, fmi3ValueReference clock, fmi3Float64 t) {
    (void)clock; (void)t; UNSUPPORTED("fmi3ActivateModelPartition");
}

#endif /* HIL_FMI3_FRAME_H */
