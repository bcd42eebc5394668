/* dc_motor, FMI 3.0 co-simulation: the same motor as ../sources/dc_motor.c.
 *
 *   L di/dt = V - R i - Ke omega,   J domega/dt = Kt i - b omega - tau_load,   dtheta/dt = omega
 *
 * integrated with RK4 in ceil(h / h_max) equal substeps per fmi3DoStep (co-simulation), or by the importer's
 * solver through the model-exchange interface (states i, omega, theta and their derivatives). The skeleton of the FMI 3 API
 * was generated with fmpy.template; the model is the functions below marked "model". Original banner:
 * Generated with FMPy 0.3.32 */

#include <math.h>
#include <string.h>
#include "fmi3Functions.h"


#define INSTANTIATION_TOKEN "{8c4e810f-3df3-4a00-8276-176fa3c9f003}"

typedef enum {

    vr_time,
    vr_R,
    vr_L,
    vr_Kt,
    vr_Ke,
    vr_J,
    vr_b,
    vr_h_max,
    vr_V,
    vr_tau_load,
    vr_omega,
    vr_theta,
    vr_i,
    vr_der_i,
    vr_der_omega,
    vr_der_theta,

} ValueReference;

typedef struct {

    fmi3Float64 time;
    fmi3Float64 R;
    fmi3Float64 L;
    fmi3Float64 Kt;
    fmi3Float64 Ke;
    fmi3Float64 J;
    fmi3Float64 b;
    fmi3Float64 h_max;
    fmi3Float64 V;
    fmi3Float64 tau_load;
    fmi3Float64 omega;
    fmi3Float64 theta;
    fmi3Float64 i;

    fmi3InstanceEnvironment instanceEnvironment;
    fmi3LogMessageCallback logMessage;

} Model;

static void reset(Model* instance) {

    instance->time = 0;
    instance->R = 2;
    instance->L = 0.001;
    instance->Kt = 0.4;
    instance->Ke = 0.4;
    instance->J = 0.005;
    instance->b = 0.001;
    instance->h_max = 0.0001;
    instance->V = 0;
    instance->tau_load = 0;
    instance->omega = 0;
    instance->theta = 0;
    instance->i = 0;

}


/* model: derivatives of (i, omega, theta) */
static void deriv(const Model* m, double i, double w, double out[3]) {
    out[0] = (m->V - m->R * i - m->Ke * w) / m->L;
    out[1] = (m->Kt * i - m->b * w - m->tau_load) / m->J;
    out[2] = w;
}

/* model: one RK4 step of length dt */
static void rk4(Model* m, double dt) {
    double k1[3], k2[3], k3[3], k4[3];
    double i = m->i, w = m->omega;
    deriv(m, i, w, k1);
    deriv(m, i + 0.5 * dt * k1[0], w + 0.5 * dt * k1[1], k2);
    deriv(m, i + 0.5 * dt * k2[0], w + 0.5 * dt * k2[1], k3);
    deriv(m, i + dt * k3[0], w + dt * k3[1], k4);
    m->i = i + dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
    m->omega = w + dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
    m->theta += dt / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]);
}

/* model: parameters that make no physical sense are an error at initialisation */
static int invalid(Model* m) {
    const char* bad = NULL;
    if (!(m->R > 0)) bad = "R must be > 0 ohm";
    else if (!(m->L > 0)) bad = "L must be > 0 H";
    else if (!(m->J > 0)) bad = "J must be > 0 kg.m2";
    else if (!(m->b >= 0)) bad = "b must be >= 0 N.m.s/rad";
    else if (!(m->h_max > 0)) bad = "h_max must be > 0 s";
    if (bad && m->logMessage) m->logMessage(m->instanceEnvironment, fmi3Error, "logStatusError", bad);
    return bad != NULL;
}

#define BEGIN_FUNCTION() \
    fmi3Status status = fmi3OK; \
    Model* model = (Model*)instance; \
    if (!model) { \
        status = fmi3Error; \
        goto TERMINATE; \
    }

#define END_FUNCTION() \
TERMINATE: \
    return status;

#define LOG_CATEGORY_ERROR "logStatusError"

#define ERROR(message) \
    model->logMessage(model->instanceEnvironment, fmi3Error, "Error", #message); \
    status = fmi3Error; \
    goto TERMINATE;

#define UNUSED(variable) \
    (void)variable

#define NOT_IMPLEMENTED() \
    BEGIN_FUNCTION(); \
    ERROR("Function is not implemented."); \
    END_FUNCTION();

/***************************************************
Types for Common Functions
****************************************************/

/* Inquire version numbers and setting logging status */
const char* fmi3GetVersion(void) {
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance,
    fmi3Boolean loggingOn,
    size_t nCategories,
    const fmi3String categories[]) {
    UNUSED(loggingOn);
    UNUSED(nCategories);
    UNUSED(categories);
    NOT_IMPLEMENTED();
}

/* Creation and destruction of FMU instances and setting debug status */
fmi3Instance fmi3InstantiateModelExchange(
    fmi3String                 instanceName,
    fmi3String                 instantiationToken,
    fmi3String                 resourcePath,
    fmi3Boolean                visible,
    fmi3Boolean                loggingOn,
    fmi3InstanceEnvironment    instanceEnvironment,
    fmi3LogMessageCallback     logMessage) {

    UNUSED(instanceName);
    UNUSED(resourcePath);
    UNUSED(visible);
    UNUSED(loggingOn);

    /* model: the same instance serves model exchange; the solver is the importer's */
    if (!logMessage) {
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN)) {
        logMessage(instanceEnvironment, fmi3Error, LOG_CATEGORY_ERROR, "Wrong or missing instantiationToken.");
        return NULL;
    }
    Model* model = (Model*)calloc(1, sizeof(Model));
    if (!model) {
        return NULL;
    }
    model->instanceEnvironment = instanceEnvironment;
    model->logMessage = logMessage;
    reset(model);
    return model;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String                     instanceName,
    fmi3String                     instantiationToken,
    fmi3String                     resourcePath,
    fmi3Boolean                    visible,
    fmi3Boolean                    loggingOn,
    fmi3Boolean                    eventModeUsed,
    fmi3Boolean                    earlyReturnAllowed,
    const fmi3ValueReference       requiredIntermediateVariables[],
    size_t                         nRequiredIntermediateVariables,
    fmi3InstanceEnvironment        instanceEnvironment,
    fmi3LogMessageCallback         logMessage,
    fmi3IntermediateUpdateCallback intermediateUpdate) {

    UNUSED(instanceName);
    UNUSED(resourcePath);
    UNUSED(visible);
    UNUSED(loggingOn);
    UNUSED(eventModeUsed);
    UNUSED(earlyReturnAllowed);
    UNUSED(requiredIntermediateVariables);
    UNUSED(nRequiredIntermediateVariables);
    UNUSED(intermediateUpdate);

    if (!logMessage) {
        return NULL;
    }

    if (!instantiationToken) {
        logMessage(instanceEnvironment, fmi3Error, LOG_CATEGORY_ERROR, "Argument instantiationToken must not be NULL.");
        return NULL;
    } else if (strcmp(instantiationToken, INSTANTIATION_TOKEN)) {
        logMessage(instanceEnvironment, fmi3Error, LOG_CATEGORY_ERROR, "Wrong instantiationToken.");
        return NULL;
    }

    Model* model = (Model*)calloc(1, sizeof(Model));

    if (!model) {
        return NULL;
    }

    model->instanceEnvironment = instanceEnvironment;
    model->logMessage = logMessage;

    reset(model);

    return model;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String                     instanceName,
    fmi3String                     instantiationToken,
    fmi3String                     resourcePath,
    fmi3Boolean                    visible,
    fmi3Boolean                    loggingOn,
    fmi3InstanceEnvironment        instanceEnvironment,
    fmi3LogMessageCallback         logMessage,
    fmi3ClockUpdateCallback        clockUpdate,
    fmi3LockPreemptionCallback     lockPreemption,
    fmi3UnlockPreemptionCallback   unlockPreemption) {

    UNUSED(instanceName);
    UNUSED(instantiationToken);
    UNUSED(resourcePath);
    UNUSED(visible);
    UNUSED(loggingOn);
    UNUSED(instanceEnvironment);
    UNUSED(clockUpdate);
    UNUSED(lockPreemption);
    UNUSED(unlockPreemption);

    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "Error", "Interface type Scheduled Execution is not supported.");
    }

    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    free(instance);
}

/* Enter and exit initialization mode, enter event mode, terminate and reset */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance,
    fmi3Boolean toleranceDefined,
    fmi3Float64 tolerance,
    fmi3Float64 startTime,
    fmi3Boolean stopTimeDefined,
    fmi3Float64 stopTime) {

    UNUSED(instance);
    UNUSED(toleranceDefined);
    UNUSED(tolerance);
    UNUSED(startTime);
    UNUSED(stopTimeDefined);
    UNUSED(stopTime);

    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Model* model = (Model*)instance;
    if (!model) return fmi3Error;
    return invalid(model) ? fmi3Error : fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    UNUSED(instance);
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    UNUSED(instance);
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN_FUNCTION();
    reset((Model*)instance);
    END_FUNCTION();
}

/* Getting and setting variable values */

fmi3Status fmi3GetFloat32(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3Float32 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetFloat64(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3Float64 values[],
    size_t nValues) {

    BEGIN_FUNCTION();

    if (nValueReferences != nValues) {
        ERROR("Arguments nValueReferences and nValues must be equal.");
    }

    for (size_t i = 0; i < nValueReferences; i++) {
        const ValueReference valueReference = valueReferences[i];
        switch (valueReference) {
        case vr_time:
            values[i] = model->time;
            break;
        case vr_R:
            values[i] = model->R;
            break;
        case vr_L:
            values[i] = model->L;
            break;
        case vr_Kt:
            values[i] = model->Kt;
            break;
        case vr_Ke:
            values[i] = model->Ke;
            break;
        case vr_J:
            values[i] = model->J;
            break;
        case vr_b:
            values[i] = model->b;
            break;
        case vr_h_max:
            values[i] = model->h_max;
            break;
        case vr_V:
            values[i] = model->V;
            break;
        case vr_tau_load:
            values[i] = model->tau_load;
            break;
        case vr_der_i:
        case vr_der_omega:
        case vr_der_theta: {
            double d[3];
            deriv(model, model->i, model->omega, d);
            values[i] = d[valueReference - vr_der_i];
            break;
        }
        case vr_omega:
            values[i] = model->omega;
            break;
        case vr_theta:
            values[i] = model->theta;
            break;
        case vr_i:
            values[i] = model->i;
            break;
        default:
            ERROR("Unknown value reference for variable type Float64.");
        }
    }

    END_FUNCTION();
}

fmi3Status fmi3GetInt8(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3Int8 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetUInt8(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3UInt8 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetInt16(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3Int16 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetUInt16(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3UInt16 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetInt32(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3Int32 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetUInt32(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3UInt32 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetInt64(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3Int64 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetUInt64(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3UInt64 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetBoolean(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3Boolean values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetString(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3String values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetBinary(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    size_t valueSizes[],
    fmi3Binary values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(valueSizes);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetClock(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3Clock values[]) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetFloat32(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Float32 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetFloat64(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Float64 values[],
    size_t nValues) {

    BEGIN_FUNCTION();

    if (nValueReferences != nValues) {
        ERROR("Arguments nValueReferences and nValues must be equal.");
    }

    for (size_t i = 0; i < nValueReferences; i++) {
        const ValueReference valueReference = valueReferences[i];
        const fmi3Float64 value = values[i];
        switch (valueReference) {
        case vr_time:
            model->time = value;
            break;
        case vr_R:
            model->R = value;
            break;
        case vr_L:
            model->L = value;
            break;
        case vr_Kt:
            model->Kt = value;
            break;
        case vr_Ke:
            model->Ke = value;
            break;
        case vr_J:
            model->J = value;
            break;
        case vr_b:
            model->b = value;
            break;
        case vr_h_max:
            model->h_max = value;
            break;
        case vr_V:
            model->V = value;
            break;
        case vr_tau_load:
            model->tau_load = value;
            break;
        case vr_omega:
            model->omega = value;
            break;
        case vr_theta:
            model->theta = value;
            break;
        case vr_i:
            model->i = value;
            break;
        default:
            ERROR("Unknown value reference for variable type Float64.");
        }
    }

    END_FUNCTION();
}

fmi3Status fmi3SetInt8(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Int8 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetUInt8(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3UInt8 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetInt16(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Int16 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetUInt16(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3UInt16 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetInt32(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Int32 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetUInt32(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3UInt32 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetInt64(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Int64 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetUInt64(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3UInt64 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetBoolean(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Boolean values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetString(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3String values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetBinary(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const size_t valueSizes[],
    const fmi3Binary values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(valueSizes);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}


fmi3Status fmi3SetClock(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Clock values[]) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(values);

    NOT_IMPLEMENTED();
}

/* Getting Variable Dependency Information */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
    fmi3ValueReference valueReference,
    size_t* nDependencies) {

    UNUSED(valueReference);
    UNUSED(nDependencies);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance,
    fmi3ValueReference dependent,
    size_t elementIndicesOfDependent[],
    fmi3ValueReference independents[],
    size_t elementIndicesOfIndependents[],
    fmi3DependencyKind dependencyKinds[],
    size_t nDependencies) {

    UNUSED(dependent);
    UNUSED(elementIndicesOfDependent);
    UNUSED(independents);
    UNUSED(elementIndicesOfIndependents);
    UNUSED(dependencyKinds);
    UNUSED(nDependencies);

    NOT_IMPLEMENTED();
}

/* Getting and setting the internal FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* FMUState) {

    UNUSED(FMUState);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState  FMUState) {

    UNUSED(FMUState);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* FMUState) {

    UNUSED(FMUState);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance,
    fmi3FMUState FMUState,
    size_t* size) {

    UNUSED(FMUState);
    UNUSED(size);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance,
    fmi3FMUState FMUState,
    fmi3Byte serializedState[],
    size_t size) {

    UNUSED(FMUState);
    UNUSED(serializedState);
    UNUSED(size);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance,
    const fmi3Byte serializedState[],
    size_t size,
    fmi3FMUState* FMUState) {

    UNUSED(serializedState);
    UNUSED(size);
    UNUSED(FMUState);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance,
    const fmi3ValueReference unknowns[],
    size_t nUnknowns,
    const fmi3ValueReference knowns[],
    size_t nKnowns,
    const fmi3Float64 seed[],
    size_t nSeed,
    fmi3Float64 sensitivity[],
    size_t nSensitivity) {

    UNUSED(unknowns);
    UNUSED(nUnknowns);
    UNUSED(knowns);
    UNUSED(nKnowns);
    UNUSED(seed);
    UNUSED(nSeed);
    UNUSED(sensitivity);
    UNUSED(nSensitivity);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance,
    const fmi3ValueReference unknowns[],
    size_t nUnknowns,
    const fmi3ValueReference knowns[],
    size_t nKnowns,
    const fmi3Float64 seed[],
    size_t nSeed,
    fmi3Float64 sensitivity[],
    size_t nSensitivity) {

    UNUSED(unknowns);
    UNUSED(nUnknowns);
    UNUSED(knowns);
    UNUSED(nKnowns);
    UNUSED(seed);
    UNUSED(nSeed);
    UNUSED(sensitivity);
    UNUSED(nSensitivity);

    NOT_IMPLEMENTED();
}

/* Entering and exiting the Configuration or Reconfiguration Mode */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    NOT_IMPLEMENTED();
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3Float64 intervals[],
    fmi3IntervalQualifier qualifiers[]) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(intervals);
    UNUSED(qualifiers);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3UInt64 counters[],
    fmi3UInt64 resolutions[],
    fmi3IntervalQualifier qualifiers[]) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(counters);
    UNUSED(resolutions);
    UNUSED(qualifiers);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3Float64 shifts[]) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(shifts);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    fmi3UInt64 counters[],
    fmi3UInt64 resolutions[]) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(counters);
    UNUSED(resolutions);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Float64 intervals[]) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(intervals);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3UInt64 counters[],
    const fmi3UInt64 resolutions[]) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(counters);
    UNUSED(resolutions);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Float64 shifts[]) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(shifts);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3UInt64 counters[],
    const fmi3UInt64 resolutions[]) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(counters);
    UNUSED(resolutions);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    NOT_IMPLEMENTED();
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance,
    fmi3Boolean* discreteStatesNeedUpdate,
    fmi3Boolean* terminateSimulation,
    fmi3Boolean* nominalsOfContinuousStatesChanged,
    fmi3Boolean* valuesOfContinuousStatesChanged,
    fmi3Boolean* nextEventTimeDefined,
    fmi3Float64* nextEventTime) {
    UNUSED(instance);
    /* model: no discrete states, no events */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/***************************************************
Types for Functions for Model Exchange
****************************************************/

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    UNUSED(instance);
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
    fmi3Boolean  noSetFMUStatePriorToCurrentPoint,
    fmi3Boolean* enterEventMode,
    fmi3Boolean* terminateSimulation) {
    UNUSED(instance);
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    return fmi3OK;
}

/* Providing independent variables and re-initialization of caching */

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    Model* model = (Model*)instance;
    if (!model) return fmi3Error;
    model->time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance,
    const fmi3Float64 continuousStates[],
    size_t nContinuousStates) {
    Model* model = (Model*)instance;
    if (!model || nContinuousStates != 3) return fmi3Error;
    model->i = continuousStates[0];
    model->omega = continuousStates[1];
    model->theta = continuousStates[2];
    return fmi3OK;
}

/* Evaluation of the model equations */

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance,
    fmi3Float64 derivatives[],
    size_t nContinuousStates) {
    Model* model = (Model*)instance;
    if (!model || nContinuousStates != 3) return fmi3Error;
    deriv(model, model->i, model->omega, derivatives);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance,
    fmi3Float64 eventIndicators[],
    size_t nEventIndicators) {
    UNUSED(instance);
    UNUSED(eventIndicators);
    return nEventIndicators == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance,
    fmi3Float64 continuousStates[],
    size_t nContinuousStates) {
    Model* model = (Model*)instance;
    if (!model || nContinuousStates != 3) return fmi3Error;
    continuousStates[0] = model->i;
    continuousStates[1] = model->omega;
    continuousStates[2] = model->theta;
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance,
    fmi3Float64 nominals[],
    size_t nContinuousStates) {
    UNUSED(instance);
    for (size_t k = 0; k < nContinuousStates; k++) nominals[k] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance,
    size_t* nEventIndicators) {
    UNUSED(instance);
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance,
    size_t* nContinuousStates) {
    UNUSED(instance);
    *nContinuousStates = 3;
    return fmi3OK;
}

/***************************************************
Types for Functions for Co-Simulation
****************************************************/

/* Simulating the FMU */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    NOT_IMPLEMENTED();
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
    const fmi3ValueReference valueReferences[],
    size_t nValueReferences,
    const fmi3Int32 orders[],
    fmi3Float64 values[],
    size_t nValues) {

    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(orders);
    UNUSED(values);
    UNUSED(nValues);

    NOT_IMPLEMENTED();
}

fmi3Status fmi3DoStep(fmi3Instance instance,
    fmi3Float64 currentCommunicationPoint,
    fmi3Float64 communicationStepSize,
    fmi3Boolean noSetFMUStatePriorToCurrentPoint,
    fmi3Boolean* eventHandlingNeeded,
    fmi3Boolean* terminateSimulation,
    fmi3Boolean* earlyReturn,
    fmi3Float64* lastSuccessfulTime) {

    Model* model = (Model*)instance;
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    if (!model) return fmi3Error;
    if (!(communicationStepSize >= 0)) {
        if (model->logMessage)
            model->logMessage(model->instanceEnvironment, fmi3Error, "logStatusError", "communication step must be >= 0");
        return fmi3Error;
    }
    /* model: ceil(h / h_max) equal RK4 substeps */
    int n = (int)ceil(communicationStepSize / model->h_max - 1e-9);
    if (n < 1) n = 1;
    double dt = communicationStepSize / n;
    for (int k = 0; k < n; k++) rk4(model, dt);
    model->time = currentCommunicationPoint + communicationStepSize;
    if (!isfinite(model->i) || !isfinite(model->omega) || !isfinite(model->theta)) {
        if (model->logMessage)
            model->logMessage(model->instanceEnvironment, fmi3Error, "logStatusError", "the state is no longer finite");
        return fmi3Error;
    }
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = model->time;
    return fmi3OK;
}

/***************************************************
Types for Functions for Scheduled Execution
****************************************************/

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance,
    fmi3ValueReference clockReference,
    fmi3Float64 activationTime) {

    UNUSED(clockReference);
    UNUSED(activationTime);

    NOT_IMPLEMENTED();
}