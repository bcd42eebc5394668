/* fmi2_cs.h -- generic FMI 2.0 co-simulation slave for the hil plant FMUs.
 *
 * This file is identical in every fmus/<name>/sources/ folder (tests/test_fmu_plants.py checks that).
 * A plant's C file #defines, BEFORE including it:
 *
 *   MODEL_GUID            the guid of its modelDescription.xml
 *   NVARS                 number of Real variables; value reference == index into s.r[]
 *   NEXTRA                number of private doubles kept in the FMU state (s.x[]), >= 1
 *   VR_H_MAX              value reference of the "h_max" parameter (maximum internal step, s)
 *
 * and AFTER including it, defines:
 *
 *   static const VarInfo VARS[NVARS]     name, causality, start value of every variable
 *   static int  model_validate(Instance *c)      0 if parameters are valid, else logs and returns -1
 *   static void model_init(Instance *c)          initial states from the parameters
 *   static void model_substep(Instance *c, double dt)   advance the states by dt (inputs held)
 *   static void model_calc(Instance *c)          algebraic outputs from states and inputs
 *   static void model_begin_step(Instance *c, double h) (optional hook, see HAVE_BEGIN_STEP)
 *   static int  model_terminate(Instance *c)     (optional, with HAVE_TERMINATE) 1 when the model ends the
 *                simulation after a substep: fmi2DoStep then returns fmi2Discard, fmi2GetBooleanStatus
 *                (fmi2Terminated) says true and fmi2GetRealStatus(fmi2LastSuccessfulTime) gives the time reached
 *
 * All variables are fmi2Real. The whole model state (s) is one flat struct, so get/set/serialize
 * FMU state are plain copies. A doStep of size h is split into n = ceil(h / h_max) equal substeps.
 * Errors (invalid parameters, writes to outputs or fixed parameters, non-finite inputs or states) are
 * reported through the logger callback even when logging is off, as the FMI Reference FMUs do.
 */
#ifndef HIL_FMI2_CS_H
#define HIL_FMI2_CS_H

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

enum { C_PARAM_FIXED, C_PARAM_TUNABLE, C_INPUT, C_OUTPUT };
enum { PH_INSTANTIATED, PH_INIT, PH_STEP, PH_TERMINATED, PH_ERROR };

typedef struct {
    const char *name;
    int causality;
    double start;
} VarInfo;

typedef struct {
    double r[NVARS];  /* every variable, indexed by value reference */
    double x[NEXTRA]; /* private model data (e.g. the previous value of an input) */
    double time;
    int phase;
    int terminated; /* the model ended the simulation (HAVE_TERMINATE) */
} ModelState;

typedef struct {
    ModelState s;
    fmi2CallbackFunctions cb;
    char *instanceName;
    int loggingOn;
} Instance;

static const VarInfo VARS[NVARS];
static int model_validate(Instance *c);
static void model_init(Instance *c);
static void model_substep(Instance *c, double dt);
static void model_calc(Instance *c);

static void hil_log(Instance *c, fmi2Status st, const char *cat, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    if (!c || !c->cb.logger) return;
    if (st == fmi2OK && !c->loggingOn) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->instanceName ? c->instanceName : "", st, cat, "%s", buf);
}

#define LOG_ERR(c, ...) hil_log((c), fmi2Error, "logStatusError", __VA_ARGS__)

/* Validation helpers for model_validate(). */
static inline int require_positive(Instance *c, int vr) {
    double v = c->s.r[vr];
    if (!(v > 0.0) || !isfinite(v)) {
        LOG_ERR(c, "parameter %s = %g is invalid: it must be > 0", VARS[vr].name, v);
        return -1;
    }
    return 0;
}
static inline int require_nonnegative(Instance *c, int vr) {
    double v = c->s.r[vr];
    if (!(v >= 0.0) || !isfinite(v)) {
        LOG_ERR(c, "parameter %s = %g is invalid: it must be >= 0", VARS[vr].name, v);
        return -1;
    }
    return 0;
}
static inline int require_finite(Instance *c, int vr) {
    if (!isfinite(c->s.r[vr])) {
        LOG_ERR(c, "%s = %g is not finite", VARS[vr].name, c->s.r[vr]);
        return -1;
    }
    return 0;
}

static void set_defaults(Instance *c) {
    int i;
    memset(&c->s, 0, sizeof c->s);
    for (i = 0; i < NVARS; i++) c->s.r[i] = VARS[i].causality == C_OUTPUT ? 0.0 : VARS[i].start;
    c->s.phase = PH_INSTANTIATED;
}

static fmi2Status fail(Instance *c) {
    c->s.phase = PH_ERROR;
    return fmi2Error;
}

/* ---------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n, const fmi2String cats[]) {
    Instance *c = (Instance *)comp;
    (void)n;
    (void)cats;
    if (!c) return fmi2Error;
    c->loggingOn = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                              fmi2String resourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *c;
    (void)resourceLocation;
    (void)visible;
    if (!functions || !functions->logger) return NULL;
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *functions;
    c->instanceName = strdup(instanceName ? instanceName : "");
    c->loggingOn = loggingOn ? 1 : 0;
    if (fmuType != fmi2CoSimulation) {
        LOG_ERR(c, "this FMU supports co-simulation only");
        free(c->instanceName);
        free(c);
        return NULL;
    }
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        LOG_ERR(c, "GUID mismatch: got '%s', expected '%s'", guid ? guid : "(null)", MODEL_GUID);
        free(c->instanceName);
        free(c);
        return NULL;
    }
    set_defaults(c);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return;
    free(c->instanceName);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = (Instance *)comp;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!c) return fmi2Error;
    if (c->s.phase != PH_INSTANTIATED) {
        LOG_ERR(c, "fmi2SetupExperiment may only be called after fmi2Instantiate");
        return fmi2Error;
    }
    c->s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (c->s.phase != PH_INSTANTIATED) {
        LOG_ERR(c, "fmi2EnterInitializationMode called in the wrong state");
        return fmi2Error;
    }
    c->s.phase = PH_INIT;
    return fmi2OK;
}

static int check_h_max(Instance *c) { return require_positive(c, VR_H_MAX); }

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    int i;
    if (!c) return fmi2Error;
    if (c->s.phase != PH_INIT) {
        LOG_ERR(c, "fmi2ExitInitializationMode called outside initialization mode");
        return fmi2Error;
    }
    for (i = 0; i < NVARS; i++)
        if (VARS[i].causality != C_OUTPUT && require_finite(c, i)) return fail(c);
    if (check_h_max(c) || model_validate(c)) return fail(c);
    model_init(c);
    model_calc(c);
    c->s.phase = PH_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    c->s.phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    set_defaults(c);
    return fmi2OK;
}

/* ---------------------------------------------------------------- get / set */

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (!c) return fmi2Error;
    if (c->s.phase == PH_INIT) { /* outputs as they would be with the current parameters */
        ModelState keep = c->s;
        int ok = 1;
        for (k = 0; k < NVARS; k++)
            if (VARS[k].causality != C_OUTPUT && !isfinite(c->s.r[k])) ok = 0;
        if (ok && c->s.r[VR_H_MAX] > 0) {
            fmi2CallbackLogger lg = c->cb.logger;
            c->cb.logger = NULL; /* silent check */
            ok = model_validate(c) == 0;
            c->cb.logger = lg;
        }
        if (ok) {
            model_init(c);
            model_calc(c);
            memcpy(keep.r, c->s.r, sizeof keep.r);
        }
        c->s = keep;
    }
    for (k = 0; k < nvr; k++) {
        if (vr[k] >= NVARS) {
            LOG_ERR(c, "fmi2GetReal: unknown value reference %u", (unsigned)vr[k]);
            return fmi2Error;
        }
        value[k] = c->s.r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    int tunable_changed = 0;
    double backup[NVARS];
    if (!c) return fmi2Error;
    if (c->s.phase == PH_ERROR || c->s.phase == PH_TERMINATED) {
        LOG_ERR(c, "fmi2SetReal called after an error or after fmi2Terminate");
        return fmi2Error;
    }
    memcpy(backup, c->s.r, sizeof backup);
    for (k = 0; k < nvr; k++) {
        int cz;
        if (vr[k] >= NVARS) {
            LOG_ERR(c, "fmi2SetReal: unknown value reference %u", (unsigned)vr[k]);
            return fmi2Error;
        }
        cz = VARS[vr[k]].causality;
        if (cz == C_OUTPUT) {
            LOG_ERR(c, "fmi2SetReal: %s is an output and cannot be set", VARS[vr[k]].name);
            memcpy(c->s.r, backup, sizeof backup);
            return fmi2Error;
        }
        if (c->s.phase == PH_STEP && cz == C_PARAM_FIXED) {
            LOG_ERR(c, "fmi2SetReal: %s is a fixed parameter and cannot change after initialization",
                    VARS[vr[k]].name);
            memcpy(c->s.r, backup, sizeof backup);
            return fmi2Error;
        }
        if (!isfinite(value[k])) {
            LOG_ERR(c, "fmi2SetReal: %s = %g is not finite", VARS[vr[k]].name, value[k]);
            memcpy(c->s.r, backup, sizeof backup);
            return fmi2Error;
        }
        if (cz == C_PARAM_TUNABLE) tunable_changed = 1;
        c->s.r[vr[k]] = value[k];
    }
    if (c->s.phase == PH_STEP) {
        if (tunable_changed && model_validate(c)) { /* reject the whole call, keep running */
            memcpy(c->s.r, backup, sizeof backup);
            return fmi2Error;
        }
        model_calc(c);
    }
    return fmi2OK;
}

static fmi2Status no_vars(Instance *c, size_t nvr, const char *fn) {
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    LOG_ERR(c, "%s: this FMU has no variables of that type", fn);
    return fmi2Error;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer v[]) {
    (void)vr; (void)v; return no_vars((Instance *)c, nvr, "fmi2GetInteger");
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean v[]) {
    (void)vr; (void)v; return no_vars((Instance *)c, nvr, "fmi2GetBoolean");
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String v[]) {
    (void)vr; (void)v; return no_vars((Instance *)c, nvr, "fmi2GetString");
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer v[]) {
    (void)vr; (void)v; return no_vars((Instance *)c, nvr, "fmi2SetInteger");
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean v[]) {
    (void)vr; (void)v; return no_vars((Instance *)c, nvr, "fmi2SetBoolean");
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String v[]) {
    (void)vr; (void)v; return no_vars((Instance *)c, nvr, "fmi2SetString");
}

/* ---------------------------------------------------------------- FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    ModelState *s;
    if (!c || !state) return fmi2Error;
    s = *state ? (ModelState *)*state : (ModelState *)malloc(sizeof(ModelState));
    if (!s) {
        LOG_ERR(c, "fmi2GetFMUstate: out of memory");
        return fmi2Error;
    }
    *s = c->s;
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    Instance *c = (Instance *)comp;
    if (!c || !state) return fmi2Error;
    c->s = *(ModelState *)state;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    (void)comp;
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
    (void)comp;
    (void)state;
    *size = sizeof(ModelState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    Instance *c = (Instance *)comp;
    if (!c || !state || size < sizeof(ModelState)) {
        LOG_ERR(c, "fmi2SerializeFMUstate: buffer of %zu bytes is too small", size);
        return fmi2Error;
    }
    memcpy(bytes, state, sizeof(ModelState));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    ModelState *s;
    if (!c || size != sizeof(ModelState)) {
        LOG_ERR(c, "fmi2DeSerializeFMUstate: expected %zu bytes, got %zu", sizeof(ModelState), size);
        return fmi2Error;
    }
    s = (ModelState *)malloc(sizeof(ModelState));
    if (!s) return fmi2Error;
    memcpy(s, bytes, sizeof(ModelState));
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    LOG_ERR((Instance *)comp, "fmi2GetDirectionalDerivative is not supported");
    return fmi2Error;
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    LOG_ERR((Instance *)comp, "fmi2SetRealInputDerivatives is not supported (canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    LOG_ERR((Instance *)comp, "fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

#ifdef HAVE_BEGIN_STEP
static void model_begin_step(Instance *c, double h);
#endif
#ifdef HAVE_TERMINATE
static int model_terminate(Instance *c);
#endif

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = (Instance *)comp;
    long n, k;
    int i;
    double dt;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    if (c->s.phase != PH_STEP) {
        LOG_ERR(c, "fmi2DoStep called outside step mode (initialization not finished or an earlier error)");
        return fmi2Error;
    }
    if (!(h >= 0.0) || !isfinite(h)) {
        LOG_ERR(c, "fmi2DoStep: invalid communication step size %g", h);
        return fmi2Error;
    }
    for (i = 0; i < NVARS; i++)
        if (VARS[i].causality == C_INPUT && require_finite(c, i)) return fmi2Error;
    n = (long)ceil(h / c->s.r[VR_H_MAX] - 1e-9);
    if (n < 1) n = 1;
    dt = h / (double)n;
#ifdef HAVE_BEGIN_STEP
    model_begin_step(c, h);
#endif
    if (h > 0.0)
        for (k = 0; k < n; k++) {
            model_substep(c, dt);
#ifdef HAVE_TERMINATE
            if (model_terminate(c)) {
                c->s.time = t + (double)(k + 1) * dt;
                model_calc(c);
                c->s.terminated = 1;
                c->s.phase = PH_TERMINATED;
                hil_log(c, fmi2OK, "logEvents", "the model ends the simulation at t = %g", c->s.time);
                return fmi2Discard;
            }
#endif
        }
    c->s.time = t + h;
    model_calc(c);
    for (i = 0; i < NVARS; i++)
        if (VARS[i].causality == C_OUTPUT && !isfinite(c->s.r[i])) {
            LOG_ERR(c, "fmi2DoStep: output %s became non-finite at t = %g (diverged)", VARS[i].name, t + h);
            return fail(c);
        }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    LOG_ERR((Instance *)comp, "fmi2CancelStep: doStep is synchronous, nothing to cancel");
    return fmi2Error;
}

static fmi2Status no_status(fmi2Component comp) {
    LOG_ERR((Instance *)comp, "fmi2Get*Status: doStep is synchronous, no status to query");
    return fmi2Discard;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)s; (void)v; return no_status(c);
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    Instance *ci = (Instance *)c;
    if (ci && s == fmi2LastSuccessfulTime) {
        *v = ci->s.time;
        return fmi2OK;
    }
    return no_status(c);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    (void)s; (void)v; return no_status(c);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s == fmi2Terminated) {
        *v = c && ((Instance *)c)->s.terminated ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return no_status(c);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    (void)s; (void)v; return no_status(c);
}

#endif /* HIL_FMI2_CS_H */
