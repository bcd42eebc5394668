/* bouncing_ball, FMI 2.0 model exchange: the FMI 3.0 conformance ball (../fmi3) on the FMI 2.0 API, with
 * the FMI 2.0 types: Real e (discrete) and push (continuous), Integer max_bounces, Boolean sticky, String
 * label inputs; Integer outputs bounces and label_length.
 *
 *   dh/dt = v,  dv/dt = -g + push;  when h <= 0 with v < 0: bounces += 1, h = 0, v = -e v (sticky: v = 0)
 *   the ball rests below 0.5 m/s; the model asks to terminate when bounces >= max_bounces
 *
 * Strict, as an importer's test: a discrete input (Integer, Boolean, String, the discrete Real e) set in
 * continuous-time mode, a fixed parameter set after initialization, or a call in the wrong mode is an
 * fmi2Error with the reason in the log (FMI 2.0, 3.2.3 and the state machine of 3.2). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

#define GUID "{c7e2b1a0-5d4f-4a3e-9b8c-1f2e3d4c5b6a}"
enum { VR_H, VR_DER_H, VR_V, VR_DER_V, VR_G, VR_E, VR_PUSH, NREAL };
enum { VR_MAX_BOUNCES, VR_BOUNCES, VR_LABEL_LENGTH, NINT };
enum { VR_STICKY, NBOOL };
enum { VR_LABEL, NSTR };
enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CONT, M_TERMINATED, M_ERROR };
static const char *MODES[] = {"instantiated", "initialization", "event", "continuous-time", "terminated", "error"};

typedef struct {
    double r[NREAL];
    int i[NINT];
    int b[NBOOL];
    char label[64];
    int resting, mode;
    double time;
} State;

typedef struct {
    State s;
    fmi2CallbackFunctions cb;
    int logging;
} Inst;

static fmi2Status err(Inst *c, const char *fmt, ...) {
    char buf[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (c && c->cb.logger) c->cb.logger(c->cb.componentEnvironment, "ball", fmi2Error, "logStatusError", "%s", buf);
    return fmi2Error;
}

static void calc(State *s) {
    s->r[VR_DER_H] = s->resting ? 0.0 : s->r[VR_V];
    s->r[VR_DER_V] = s->resting ? 0.0 : -s->r[VR_G] + s->r[VR_PUSH];
    s->i[VR_LABEL_LENGTH] = (int)strlen(s->label);
}

static void reset(State *s) {
    memset(s, 0, sizeof *s);
    s->r[VR_H] = 1.0;
    s->r[VR_G] = 9.81;
    s->r[VR_E] = 0.7;
    s->i[VR_MAX_BOUNCES] = 1000;
    strcpy(s->label, "ball");
    s->mode = M_INSTANTIATED;
    calc(s);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    Inst *c;
    (void)name; (void)resources; (void)visible;
    if (!cb || !cb->logger) return NULL;
    if (type != fmi2ModelExchange || !guid || strcmp(guid, GUID)) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError", "wrong GUID or not model exchange");
        return NULL;
    }
    c = (Inst *)calloc(1, sizeof(Inst));
    if (!c) return NULL;
    c->cb = *cb;
    c->logging = loggingOn;
    reset(&c->s);
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)n; (void)cats;
    if (!c) return fmi2Error;
    ((Inst *)c)->logging = on;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start, fmi2Boolean stopDef,
                               fmi2Real stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    if (!c) return fmi2Error;
    ((Inst *)c)->s.time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Inst *x = (Inst *)c;
    if (!x || x->s.mode != M_INSTANTIATED) return err(x, "fmi2EnterInitializationMode: wrong mode");
    x->s.mode = M_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Inst *x = (Inst *)c;
    if (!x || x->s.mode != M_INIT) return err(x, "fmi2ExitInitializationMode: wrong mode");
    if (!(x->s.r[VR_G] > 0)) {
        x->s.mode = M_ERROR;
        return err(x, "g = %g: must be > 0", x->s.r[VR_G]);
    }
    x->s.mode = M_EVENT;
    calc(&x->s);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (!c) return fmi2Error;
    ((Inst *)c)->s.mode = M_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    if (!c) return fmi2Error;
    reset(&((Inst *)c)->s);
    return fmi2OK;
}

/* May a variable of this kind be set now? causality: 'p' fixed parameter, 'c' continuous input, 'd' discrete input */
static fmi2Status may_set(Inst *c, const char *fn, const char *name, char kind) {
    int m = c->s.mode;
    if (m == M_TERMINATED || m == M_ERROR) return err(c, "%s(%s): the instance is %s", fn, name, MODES[m]);
    if (kind == 'p' && m != M_INSTANTIATED && m != M_INIT)
        return err(c, "%s(%s): a fixed parameter, settable only before initialization ends (%s mode)", fn, name, MODES[m]);
    if (kind == 'd' && m == M_CONT)
        return err(c, "%s(%s): a discrete input, settable only in event or initialization mode, not in continuous-time mode", fn, name);
    return fmi2OK;
}

static const char *RNAMES[] = {"h", "der(h)", "v", "der(v)", "g", "e", "push"};
static const char *INAMES[] = {"max_bounces", "bounces", "label_length"};

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Inst *x = (Inst *)c;
    size_t k;
    if (!x) return fmi2Error;
    calc(&x->s);
    for (k = 0; k < n; k++) {
        if (vr[k] >= NREAL) return err(x, "fmi2GetReal: unknown value reference %u", vr[k]);
        v[k] = x->s.r[vr[k]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Inst *x = (Inst *)c;
    size_t k;
    if (!x) return fmi2Error;
    for (k = 0; k < n; k++) {
        char kind = vr[k] == VR_G ? 'p' : vr[k] == VR_E ? 'd' : vr[k] == VR_PUSH ? 'c' : 'o';
        if (vr[k] >= NREAL || kind == 'o') return err(x, "fmi2SetReal: value reference %u is not an input or a parameter", vr[k]);
        if (may_set(x, "fmi2SetReal", RNAMES[vr[k]], kind) != fmi2OK) return fmi2Error;
        x->s.r[vr[k]] = v[k];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Inst *x = (Inst *)c;
    size_t k;
    if (!x) return fmi2Error;
    calc(&x->s);
    for (k = 0; k < n; k++) {
        if (vr[k] >= NINT) return err(x, "fmi2GetInteger: unknown value reference %u", vr[k]);
        v[k] = x->s.i[vr[k]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Inst *x = (Inst *)c;
    size_t k;
    if (!x) return fmi2Error;
    for (k = 0; k < n; k++) {
        if (vr[k] != VR_MAX_BOUNCES) return err(x, "fmi2SetInteger: value reference %u is not an input", vr[k]);
        if (may_set(x, "fmi2SetInteger", INAMES[vr[k]], 'd') != fmi2OK) return fmi2Error;
        x->s.i[vr[k]] = v[k];
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Inst *x = (Inst *)c;
    size_t k;
    if (!x) return fmi2Error;
    for (k = 0; k < n; k++) {
        if (vr[k] >= NBOOL) return err(x, "fmi2GetBoolean: unknown value reference %u", vr[k]);
        v[k] = x->s.b[vr[k]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Inst *x = (Inst *)c;
    size_t k;
    if (!x) return fmi2Error;
    for (k = 0; k < n; k++) {
        if (vr[k] >= NBOOL) return err(x, "fmi2SetBoolean: unknown value reference %u", vr[k]);
        if (may_set(x, "fmi2SetBoolean", "sticky", 'd') != fmi2OK) return fmi2Error;
        x->s.b[vr[k]] = v[k] ? 1 : 0;
    }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Inst *x = (Inst *)c;
    size_t k;
    if (!x) return fmi2Error;
    for (k = 0; k < n; k++) {
        if (vr[k] >= NSTR) return err(x, "fmi2GetString: unknown value reference %u", vr[k]);
        v[k] = x->s.label;
    }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Inst *x = (Inst *)c;
    size_t k;
    if (!x) return fmi2Error;
    for (k = 0; k < n; k++) {
        if (vr[k] >= NSTR) return err(x, "fmi2SetString: unknown value reference %u", vr[k]);
        if (may_set(x, "fmi2SetString", "label", 'd') != fmi2OK) return fmi2Error;
        if (!v[k] || strlen(v[k]) >= sizeof x->s.label) return err(x, "fmi2SetString(label): NULL or longer than 63 bytes");
        strcpy(x->s.label, v[k]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) {
    if (!c) return fmi2Error;
    if (!*st) *st = malloc(sizeof(State));
    if (!*st) return fmi2Error;
    memcpy(*st, &((Inst *)c)->s, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) {
    if (!c || !st) return fmi2Error;
    memcpy(&((Inst *)c)->s, st, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) {
    (void)c;
    free(*st);
    *st = NULL;
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *size) {
    (void)c; (void)st;
    *size = sizeof(State);
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte out[], size_t size) {
    if (size != sizeof(State)) return err((Inst *)c, "fmi2SerializeFMUstate: wrong size");
    memcpy(out, st, size);
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte in[], size_t size, fmi2FMUstate *st) {
    if (size != sizeof(State)) return err((Inst *)c, "fmi2DeSerializeFMUstate: wrong size");
    if (!*st) *st = malloc(sizeof(State));
    if (!*st) return fmi2Error;
    memcpy(*st, in, size);
    return fmi2OK;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return err((Inst *)c, "fmi2GetDirectionalDerivative is not supported");
}

/* -- model exchange -------------------------------------------------------------------------------------- */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
    Inst *x = (Inst *)c;
    if (!x || (x->s.mode != M_CONT && x->s.mode != M_EVENT)) return err(x, "fmi2EnterEventMode: wrong mode");
    x->s.mode = M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Inst *x = (Inst *)c;
    State *s;
    if (!x || x->s.mode != M_EVENT) return err(x, "fmi2NewDiscreteStates: not in event mode");
    s = &x->s;
    memset(info, 0, sizeof *info);
    if (!s->resting && s->r[VR_H] <= 0.0 && s->r[VR_V] < 0.0) {
        s->i[VR_BOUNCES] += 1;
        s->r[VR_H] = 0.0;
        s->r[VR_V] = s->b[VR_STICKY] ? 0.0 : -s->r[VR_E] * s->r[VR_V];
        if (s->r[VR_V] < 0.5) {  /* too slow to bounce again: it rests (no Zeno chattering) */
            s->r[VR_V] = 0.0;
            s->resting = 1;
        }
        info->valuesOfContinuousStatesChanged = fmi2True;
    }
    info->terminateSimulation = s->i[VR_BOUNCES] >= s->i[VR_MAX_BOUNCES] ? fmi2True : fmi2False;
    calc(s);
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    Inst *x = (Inst *)c;
    if (!x || x->s.mode != M_EVENT) return err(x, "fmi2EnterContinuousTimeMode: not in event mode");
    x->s.mode = M_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior, fmi2Boolean *enterEvent,
                                       fmi2Boolean *terminate) {
    (void)c; (void)noSetPrior;
    *enterEvent = *terminate = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) {
    if (!c) return fmi2Error;
    ((Inst *)c)->s.time = t;
    return fmi2OK;
}
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Inst *i = (Inst *)c;
    if (!i || nx != 2) return err(i, "fmi2SetContinuousStates: 2 states");
    i->s.r[VR_H] = x[0];
    i->s.r[VR_V] = x[1];
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Inst *i = (Inst *)c;
    if (!i || nx != 2) return err(i, "fmi2GetContinuousStates: 2 states");
    x[0] = i->s.r[VR_H];
    x[1] = i->s.r[VR_V];
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Inst *i = (Inst *)c;
    if (!i || nx != 2) return err(i, "fmi2GetDerivatives: 2 states");
    calc(&i->s);
    dx[0] = i->s.r[VR_DER_H];
    dx[1] = i->s.r[VR_DER_V];
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    Inst *i = (Inst *)c;
    if (!i || nz != 1) return err(i, "fmi2GetEventIndicators: 1 indicator");
    z[0] = i->s.resting ? 1.0 : i->s.r[VR_H];
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominals[], size_t nx) {
    size_t k;
    (void)c;
    for (k = 0; k < nx; k++) nominals[k] = 1.0;
    return fmi2OK;
}
