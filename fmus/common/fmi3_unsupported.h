/* fmi3_unsupported.h -- the FMI 3.0 functions a hand-written FMU of fmus/ does not offer: each one an
 * fmi3Error naming itself in the log (an instantiation an FMU does not offer: NULL, with the reason logged).
 *
 * Include it at the end of the FMU's C file, after its `Instance` type (the fmi3Instance it allocates) and its
 * `FAIL(...)` macro (log an error through the instance and return fmi3Error). Define, before including, what
 * the FMU implements itself:
 *
 *   HIL_FMI3_HAS_BINARY               fmi3GetBinary, fmi3SetBinary
 *   HIL_FMI3_HAS_CLOCK_INTERVALS      fmi3GetIntervalDecimal, fmi3GetShiftDecimal
 *   HIL_FMI3_HAS_SCHEDULED_EXECUTION  fmi3InstantiateScheduledExecution, fmi3ActivateModelPartition
 *   HIL_FMI3_HAS_MODEL_EXCHANGE       fmi3InstantiateModelExchange
 *   HIL_FMI3_HAS_RESET                fmi3Reset
 *
 * Everything else here is never offered: the types without variables (Float32, Int8 ... String), variable
 * dependencies, FMU state, derivatives, configuration mode, clock fractions and setters, the model exchange
 * functions beyond instantiation, output derivatives. (The model description declares none of it.)
 */
#ifndef HIL_FMI3_UNSUPPORTED_H
#define HIL_FMI3_UNSUPPORTED_H

#define NONE(fn) do { Instance *c = (Instance *)i; FAIL("%s is not supported by this FMU", fn); } while (0)
#define GET_SET_NONE(T, CT)                                                                                         \
    fmi3Status fmi3Get##T(fmi3Instance i, const fmi3ValueReference vr[], size_t n, CT v[], size_t nv) {             \
        (void)vr; (void)n; (void)v; (void)nv; NONE("fmi3Get" #T);                                                   \
    }                                                                                                               \
    fmi3Status fmi3Set##T(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const CT v[], size_t nv) {       \
        (void)vr; (void)n; (void)v; (void)nv; NONE("fmi3Set" #T);                                                   \
    }
GET_SET_NONE(Float32, fmi3Float32)
GET_SET_NONE(Int8, fmi3Int8)
GET_SET_NONE(UInt8, fmi3UInt8)
GET_SET_NONE(Int16, fmi3Int16)
GET_SET_NONE(UInt16, fmi3UInt16)
GET_SET_NONE(UInt32, fmi3UInt32)
GET_SET_NONE(Int64, fmi3Int64)
GET_SET_NONE(UInt64, fmi3UInt64)
GET_SET_NONE(Boolean, fmi3Boolean)
GET_SET_NONE(String, fmi3String)

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance i, fmi3ValueReference vr, size_t *n) {
    (void)vr; (void)n; NONE("fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance i, fmi3ValueReference dependent, size_t e1[],
                                       fmi3ValueReference independents[], size_t e2[], fmi3DependencyKind k[],
                                       size_t n) {
    (void)dependent; (void)e1; (void)independents; (void)e2; (void)k; (void)n; NONE("fmi3GetVariableDependencies");
}
fmi3Status fmi3GetFMUState(fmi3Instance i, fmi3FMUState *s) { (void)s; NONE("fmi3GetFMUState"); }
fmi3Status fmi3SetFMUState(fmi3Instance i, fmi3FMUState s) { (void)s; NONE("fmi3SetFMUState"); }
fmi3Status fmi3FreeFMUState(fmi3Instance i, fmi3FMUState *s) { (void)s; NONE("fmi3FreeFMUState"); }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance i, fmi3FMUState s, size_t *n) { (void)s; (void)n; NONE("fmi3SerializedFMUStateSize"); }
fmi3Status fmi3SerializeFMUState(fmi3Instance i, fmi3FMUState s, fmi3Byte b[], size_t n) {
    (void)s; (void)b; (void)n; NONE("fmi3SerializeFMUState");
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance i, const fmi3Byte b[], size_t n, fmi3FMUState *s) {
    (void)s; (void)b; (void)n; NONE("fmi3DeserializeFMUState");
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance i, const fmi3ValueReference u[], size_t nu,
                                        const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[],
                                        size_t ns, fmi3Float64 sens[], size_t nsens) {
    (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens; NONE("fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance i, const fmi3ValueReference u[], size_t nu,
                                    const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[], size_t ns,
                                    fmi3Float64 sens[], size_t nsens) {
    (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens; NONE("fmi3GetAdjointDerivative");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance i) { NONE("fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance i) { NONE("fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalFraction(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3UInt64 ct[],
                                   fmi3UInt64 r[], fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)ct; (void)r; (void)q; NONE("fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3UInt64 ct[],
                                fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)ct; (void)r; NONE("fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[]) {
    (void)vr; (void)n; (void)v; NONE("fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 ct[],
                                   const fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)ct; (void)r; NONE("fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[]) {
    (void)vr; (void)n; (void)v; NONE("fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 ct[],
                                const fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)ct; (void)r; NONE("fmi3SetShiftFraction");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance i) { NONE("fmi3EvaluateDiscreteStates"); }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance i) { NONE("fmi3EnterContinuousTimeMode"); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance i, fmi3Boolean noSetPrior, fmi3Boolean *ev, fmi3Boolean *term) {
    (void)noSetPrior; (void)ev; (void)term; NONE("fmi3CompletedIntegratorStep");
}
fmi3Status fmi3SetTime(fmi3Instance i, fmi3Float64 t) { (void)t; NONE("fmi3SetTime"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance i, const fmi3Float64 x[], size_t n) { (void)x; (void)n; NONE("fmi3SetContinuousStates"); }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance i, fmi3Float64 d[], size_t n) {
    (void)d; (void)n; NONE("fmi3GetContinuousStateDerivatives");
}
fmi3Status fmi3GetEventIndicators(fmi3Instance i, fmi3Float64 z[], size_t n) { (void)z; (void)n; NONE("fmi3GetEventIndicators"); }
fmi3Status fmi3GetContinuousStates(fmi3Instance i, fmi3Float64 x[], size_t n) { (void)x; (void)n; NONE("fmi3GetContinuousStates"); }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance i, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; NONE("fmi3GetNominalsOfContinuousStates");
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance i, size_t *n) { (void)n; NONE("fmi3GetNumberOfEventIndicators"); }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance i, size_t *n) { (void)n; NONE("fmi3GetNumberOfContinuousStates"); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Int32 o[],
                                    fmi3Float64 v[], size_t nv) {
    (void)vr; (void)n; (void)o; (void)v; (void)nv; NONE("fmi3GetOutputDerivatives");
}

#ifndef HIL_FMI3_HAS_BINARY
fmi3Status fmi3GetBinary(fmi3Instance i, const fmi3ValueReference vr[], size_t n, size_t sizes[], fmi3Binary v[],
                         size_t nv) {
    (void)vr; (void)n; (void)sizes; (void)v; (void)nv; NONE("fmi3GetBinary");
}
fmi3Status fmi3SetBinary(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const size_t sizes[],
                         const fmi3Binary v[], size_t nv) {
    (void)vr; (void)n; (void)sizes; (void)v; (void)nv; NONE("fmi3SetBinary");
}
#endif

#ifndef HIL_FMI3_HAS_CLOCK_INTERVALS
fmi3Status fmi3GetIntervalDecimal(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[],
                                  fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)v; (void)q; NONE("fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[]) {
    (void)vr; (void)n; (void)v; NONE("fmi3GetShiftDecimal");
}
#endif

#ifndef HIL_FMI3_HAS_SCHEDULED_EXECUTION
fmi3Status fmi3ActivateModelPartition(fmi3Instance i, fmi3ValueReference clock, fmi3Float64 t) {
    (void)clock; (void)t; NONE("fmi3ActivateModelPartition");
}
fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String res,
                                               fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)name; (void)token; (void)res; (void)visible; (void)loggingOn; (void)clockUpdate; (void)lockPreemption;
    (void)unlockPreemption;
    if (log) log(env, fmi3Error, "logStatusError", "scheduled execution is not offered");
    return NULL;
}
#endif

#ifndef HIL_FMI3_HAS_MODEL_EXCHANGE
fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    (void)name; (void)token; (void)res; (void)visible; (void)loggingOn;
    if (log) log(env, fmi3Error, "logStatusError", "model exchange is not offered");
    return NULL;
}
#endif

#ifndef HIL_FMI3_HAS_RESET
fmi3Status fmi3Reset(fmi3Instance i) { NONE("fmi3Reset"); }
#endif

#endif /* HIL_FMI3_UNSUPPORTED_H */
