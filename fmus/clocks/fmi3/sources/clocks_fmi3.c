/* clocks_fmi3.c -- an FMI 3.0 FMU with every clock kind, for hil's importer tests.
 *
 * Co-simulation with event mode (eventModeUsed must be true) and scheduled execution. What it refuses, each
 * an fmi3Error with the reason in the log, is what an importer must get right:
 *   - a doStep across a tick of the periodic clock `tick` (every 10 ms) or of a scheduled `countdown`;
 *   - ticking `tick` off its period or `countdown` at another time than the interval it gave;
 *   - setting the clocked input `sample_in` unless its clock `trigger` ticks (event mode, or before a
 *     partition in scheduled execution), setting a clock outside event mode;
 *   - a doStep in event mode, updateDiscreteStates in step mode.
 * See modelDescription.xml for what each clock does.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define TICK 1001
#define TRIGGER 1002
#define COUNTDOWN 1003
#define ALARM 1004
#define CROSSING 1005
#define PERIOD 0.01
#define EPS 1e-9

typedef enum { M_INSTANTIATED, M_INIT, M_EVENT, M_STEP, M_ACTIVATION, M_TERMINATED } Mode;

typedef struct {
    double r[8];  /* Float64 by value reference: time, u, x, level, delay, -, sample_in, held */
    int ticks, triggers, countdowns, alarms, crossings, alarm_every;
    int active[3];              /* tick, trigger, countdown ticking in this event */
    int alarm, crossing;        /* output clocks: ticked, not yet read */
    int cd_qualifier;           /* fmi3IntervalNotYetKnown / Unchanged / Changed */
    double cd_interval, cd_due; /* countdown: interval given, and when it is due (-1: not scheduled) */
    int crossing_pending;       /* a crossing found by doStep, handled in the next event */
    double time;
    Mode mode;
    int se, logging;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    fmi3ClockUpdateCallback clock_update;
} Instance;

static void say(Instance *c, fmi3Status st, const char *fmt, ...) {
    char buf[400];
    va_list ap;
    if (!c || !c->log || (st == fmi3OK && !c->logging)) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->log(c->env, st, st == fmi3OK ? "logEvents" : "logStatusError", buf);
}
#define FAIL(...) do { say(c, fmi3Error, __VA_ARGS__); return fmi3Error; } while (0)

static void reset_values(Instance *c) {
    memset(c->r, 0, sizeof c->r);
    c->r[3] = 1.0;    /* level */
    c->r[4] = 0.025;  /* delay */
    c->ticks = c->triggers = c->countdowns = c->alarms = c->crossings = 0;
    c->alarm_every = 5;
    memset(c->active, 0, sizeof c->active);
    c->alarm = c->crossing = c->crossing_pending = 0;
    c->cd_qualifier = fmi3IntervalNotYetKnown;
    c->cd_interval = 0;
    c->cd_due = -1;
    c->time = 0;
}

static Instance *create(fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback log, int se) {
    Instance *c = calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->env = env;
    c->log = log;
    c->logging = loggingOn;
    c->se = se;
    c->mode = M_INSTANTIATED;
    reset_values(c);
    return c;
}

/* -- the model: what each clock's tick does ---------------------------------------------------------------- */
static int on_period(double t) { return fabs(t / PERIOD - floor(t / PERIOD + 0.5)) < 1e-6; }

/* One input clock's partition at time t; returns whether an output clock or a countdown changed. */
static int partition(Instance *c, int clock, double t) {
    int changed = 0;
    if (clock == TICK) c->ticks++;
    if (clock == TRIGGER) {
        c->triggers++;
        c->r[7] = 2 * c->r[6];
        c->cd_interval = c->r[4];
        c->cd_qualifier = fmi3IntervalChanged;
        c->cd_due = t + c->r[4];
        changed = 1;
    }
    if (clock == COUNTDOWN) {
        c->countdowns++;
        c->cd_due = -1;
    }
    if (c->alarm_every > 0 && (c->ticks + c->triggers + c->countdowns) % c->alarm_every == 0) {
        c->alarm = 1;
        c->alarms++;
        changed = 1;
    }
    say(c, fmi3OK, "t = %g: clock %d ticked (ticks %d, triggers %d, countdowns %d, alarms %d)", t, clock, c->ticks,
        c->triggers, c->countdowns, c->alarms);
    return changed;
}

static fmi3Status check_tick(Instance *c, int clock, double t) {
    if (clock == TICK && !on_period(t)) FAIL("tick ticked at t = %.9g s, off its period (%g s)", t, PERIOD);
    if (clock == COUNTDOWN && (c->cd_due < 0 || fabs(t - c->cd_due) > EPS))
        FAIL("countdown ticked at t = %.9g s; it is due %s%.9g", t, c->cd_due < 0 ? "never (not scheduled) " : "at ",
             c->cd_due);
    return fmi3OK;
}

/* -- instantiation and life cycle --------------------------------------------------------------------------- */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String cats[]) {
    Instance *c = (Instance *)i;
    (void)n; (void)cats;
    c->logging = on;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    (void)name; (void)token; (void)res; (void)visible; (void)loggingOn;
    if (log) log(env, fmi3Error, "logStatusError", "model exchange is not offered");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference required[],
                                         size_t nRequired, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)name; (void)token; (void)res; (void)visible; (void)earlyReturnAllowed; (void)required; (void)nRequired;
    (void)intermediateUpdate;
    if (!eventModeUsed) {
        if (log) log(env, fmi3Error, "logStatusError", "this FMU has clocks: instantiate it with eventModeUsed = true");
        return NULL;
    }
    return create(loggingOn, env, log, 0);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String res,
                                               fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)name; (void)token; (void)res; (void)visible; (void)lockPreemption; (void)unlockPreemption;
    Instance *c = create(loggingOn, env, log, 1);
    if (c) c->clock_update = clockUpdate;
    return c;
}

void fmi3FreeInstance(fmi3Instance i) { free(i); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean tolDefined, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stopDefined, fmi3Float64 stop) {
    Instance *c = (Instance *)i;
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    if (c->mode != M_INSTANTIATED) FAIL("fmi3EnterInitializationMode: not in the instantiated state");
    c->time = c->r[0] = start;
    c->mode = M_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance i) {
    Instance *c = (Instance *)i;
    if (c->mode != M_INIT) FAIL("fmi3ExitInitializationMode: not in initialization mode");
    if (c->r[3] <= 0 || c->r[4] < 0) FAIL("level must be > 0 and delay >= 0 (level %g, delay %g)", c->r[3], c->r[4]);
    c->mode = c->se ? M_ACTIVATION : M_EVENT;  /* co-simulation with event mode: event mode first */
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance i) {
    Instance *c = (Instance *)i;
    if (c->mode != M_STEP) FAIL("fmi3EnterEventMode: not in step mode");
    c->mode = M_EVENT;
    memset(c->active, 0, sizeof c->active);
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance i) {
    Instance *c = (Instance *)i;
    if (c->mode != M_EVENT) FAIL("fmi3EnterStepMode: not in event mode");
    if (c->active[0] || c->active[1] || c->active[2] || c->crossing_pending)
        FAIL("fmi3EnterStepMode: the ticks of this event were not handled (call fmi3UpdateDiscreteStates)");
    c->mode = M_STEP;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance i, fmi3Boolean *needUpdate, fmi3Boolean *terminate,
                                    fmi3Boolean *nominalsChanged, fmi3Boolean *valuesChanged,
                                    fmi3Boolean *nextTimeDefined, fmi3Float64 *nextTime) {
    Instance *c = (Instance *)i;
    int k;
    static const int clocks[3] = {TICK, TRIGGER, COUNTDOWN};  /* by priority */
    if (c->mode != M_EVENT) FAIL("fmi3UpdateDiscreteStates: not in event mode");
    for (k = 0; k < 3; k++)
        if (c->active[k]) {
            partition(c, clocks[k], c->time);
            c->active[k] = 0;
        }
    if (c->crossing_pending) {
        c->crossing_pending = 0;
        c->crossing = 1;
        c->crossings++;
        say(c, fmi3OK, "t = %g: x crossed a multiple of level (crossings %d)", c->time, c->crossings);
    }
    *needUpdate = fmi3False;
    *terminate = fmi3False;
    *nominalsChanged = *valuesChanged = fmi3False;
    *nextTimeDefined = fmi3False;
    *nextTime = 0;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance i) {
    ((Instance *)i)->mode = M_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance i) {
    Instance *c = (Instance *)i;
    reset_values(c);
    c->mode = M_INSTANTIATED;
    return fmi3OK;
}

/* -- co-simulation ------------------------------------------------------------------------------------------- */
fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminate, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Instance *c = (Instance *)i;
    double t_end = t + h, next_tick = (floor(t / PERIOD + EPS) + 1) * PERIOD, x0 = c->r[2], x1;
    (void)noSetPrior;
    if (c->mode != M_STEP) FAIL("fmi3DoStep in %s mode (co-simulation steps in step mode)", c->mode == M_EVENT ? "event" : "another");
    if (fabs(t - c->time) > EPS) FAIL("fmi3DoStep from t = %.9g s, but the FMU is at %.9g s", t, c->time);
    if (next_tick < t_end - EPS) FAIL("fmi3DoStep from %.9g s to %.9g s steps over the tick of 'tick' at %.9g s", t, t_end, next_tick);
    if (c->cd_due >= 0 && c->cd_due < t_end - EPS && c->cd_due > t + EPS)
        FAIL("fmi3DoStep from %.9g s to %.9g s steps over the countdown due at %.9g s", t, t_end, c->cd_due);
    x1 = x0 + c->r[1] * h;
    c->r[2] = x1;
    c->time = c->r[0] = t_end;
    *eventHandlingNeeded = fmi3False;
    if (floor(x1 / c->r[3] + EPS) > floor(x0 / c->r[3] + EPS)) {  /* crossed a multiple of level: a state event */
        c->crossing_pending = 1;
        *eventHandlingNeeded = fmi3True;
    }
    *terminate = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = t_end;
    return fmi3OK;
}

/* -- scheduled execution -------------------------------------------------------------------------------------- */
fmi3Status fmi3ActivateModelPartition(fmi3Instance i, fmi3ValueReference clock, fmi3Float64 t) {
    Instance *c = (Instance *)i;
    if (!c->se || c->mode != M_ACTIVATION) FAIL("fmi3ActivateModelPartition: not in clock activation mode");
    if (clock != TICK && clock != TRIGGER && clock != COUNTDOWN) FAIL("fmi3ActivateModelPartition: %u is no input clock", clock);
    if (t < c->time - EPS) FAIL("fmi3ActivateModelPartition at t = %.9g s, before the last activation (%.9g s)", t, c->time);
    if (check_tick(c, (int)clock, t) != fmi3OK) return fmi3Error;
    c->time = c->r[0] = t;
    if (clock == TRIGGER) c->active[1] = 1;  /* sample_in may be set until the partition runs */
    if (partition(c, (int)clock, t) && c->clock_update) c->clock_update(c->env);
    c->active[1] = 0;
    return fmi3OK;
}

/* -- clocks ----------------------------------------------------------------------------------------------------- */
fmi3Status fmi3SetClock(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Clock v[]) {
    Instance *c = (Instance *)i;
    size_t k;
    if (c->mode != M_EVENT) FAIL("fmi3SetClock outside event mode");
    for (k = 0; k < n; k++) {
        if (vr[k] < TICK || vr[k] > COUNTDOWN) FAIL("fmi3SetClock: %u is no input clock", vr[k]);
        if (v[k] && check_tick(c, (int)vr[k], c->time) != fmi3OK) return fmi3Error;
        c->active[vr[k] - TICK] = v[k] ? 1 : 0;
    }
    return fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Clock v[]) {
    Instance *c = (Instance *)i;
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] == ALARM) { v[k] = c->alarm; c->alarm = 0; }           /* an output clock resets when read */
        else if (vr[k] == CROSSING) { v[k] = c->crossing; c->crossing = 0; }
        else if (vr[k] >= TICK && vr[k] <= COUNTDOWN) v[k] = c->active[vr[k] - TICK];
        else FAIL("fmi3GetClock: %u is no clock", vr[k]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[],
                                  fmi3IntervalQualifier q[]) {
    Instance *c = (Instance *)i;
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] == TICK) { v[k] = PERIOD; q[k] = fmi3IntervalUnchanged; }
        else if (vr[k] == COUNTDOWN) {
            q[k] = c->cd_qualifier;
            v[k] = c->cd_interval;
            if (c->cd_qualifier == fmi3IntervalChanged) c->cd_qualifier = fmi3IntervalUnchanged;
        } else FAIL("fmi3GetIntervalDecimal: %u has no interval to get", vr[k]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[]) {
    Instance *c = (Instance *)i;
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] != TICK) FAIL("fmi3GetShiftDecimal: %u has no shift", vr[k]);
        v[k] = 0;
    }
    return fmi3OK;
}

/* -- values ------------------------------------------------------------------------------------------------------ */
fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
    Instance *c = (Instance *)i;
    size_t k;
    if (nv != n) FAIL("fmi3GetFloat64: nValues %zu for %zu variables", nv, n);
    for (k = 0; k < n; k++) {
        if (vr[k] > 7 || vr[k] == 5) FAIL("fmi3GetFloat64: no Float64 variable %u", vr[k]);
        v[k] = c->r[vr[k]];
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[], size_t nv) {
    Instance *c = (Instance *)i;
    size_t k;
    int early = c->mode == M_INSTANTIATED || c->mode == M_INIT;
    if (nv != n) FAIL("fmi3SetFloat64: nValues %zu for %zu variables", nv, n);
    for (k = 0; k < n; k++) {
        switch (vr[k]) {
        case 1: break;  /* u: any time */
        case 3: case 4:
            if (!early) FAIL("fmi3SetFloat64: %s is a fixed parameter and initialization is over", vr[k] == 3 ? "level" : "delay");
            break;
        case 6:
            if (!early && !c->active[1])
                FAIL("fmi3SetFloat64: sample_in is clocked by trigger: set it only when trigger ticks (t = %.9g s)", c->time);
            break;
        default: FAIL("fmi3SetFloat64: %u is not settable", vr[k]);
        }
        if (!isfinite(v[k])) FAIL("fmi3SetFloat64: a value is not finite");
        c->r[vr[k]] = v[k];
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Int32 v[], size_t nv) {
    Instance *c = (Instance *)i;
    size_t k;
    if (nv != n) FAIL("fmi3GetInt32: nValues %zu for %zu variables", nv, n);
    for (k = 0; k < n; k++) {
        switch (vr[k]) {
        case 5: v[k] = c->alarm_every; break;
        case 8: v[k] = c->ticks; break;
        case 9: v[k] = c->triggers; break;
        case 10: v[k] = c->countdowns; break;
        case 11: v[k] = c->alarms; break;
        case 12: v[k] = c->crossings; break;
        default: FAIL("fmi3GetInt32: no Int32 variable %u", vr[k]);
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Int32 v[], size_t nv) {
    Instance *c = (Instance *)i;
    size_t k;
    if (nv != n) FAIL("fmi3SetInt32: nValues %zu for %zu variables", nv, n);
    for (k = 0; k < n; k++) {
        if (vr[k] != 5) FAIL("fmi3SetInt32: %u is not settable", vr[k]);
        if (c->mode != M_INSTANTIATED && c->mode != M_INIT) FAIL("fmi3SetInt32: alarm_every is a fixed parameter");
        c->alarm_every = v[k];
    }
    return fmi3OK;
}

/* -- the rest of the FMI 3.0 API: not offered (fmus/common/fmi3_unsupported.h) ------------------------------------ */
#define HIL_FMI3_HAS_CLOCK_INTERVALS
#define HIL_FMI3_HAS_SCHEDULED_EXECUTION
#define HIL_FMI3_HAS_MODEL_EXCHANGE
#define HIL_FMI3_HAS_RESET
#include "fmi3_unsupported.h"
