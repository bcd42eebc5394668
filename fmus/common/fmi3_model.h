/* fmi3_model.h -- the types of hil's generic FMI 3.0 frame (model exchange and co-simulation).
 *
 * A conformance FMU is one C file that includes this header first, then defines
 *
 *   INSTANTIATION_TOKEN, NX (continuous states), NZ (event indicators), CS_STEP (largest internal step of
 *   co-simulation, s) and HAS_FMU_STATE (0/1);
 *   typedef struct {...} ModelData;           every variable of the model (arrays as C arrays)
 *   static const Var VARS[] = {...};          value reference == index, VARS[0] is "time"
 *   static void model_reset(ModelData *d);   the start values
 *   static const char *model_init(ModelData *d);   at the end of initialization: initial states from the
 *                                                  parameters; NULL, or why the parameters are invalid
 *   static void model_calc(ModelData *d, double t);           outputs from states, inputs and parameters
 *   static void model_get_x(const ModelData *d, double x[]);  static void model_set_x(ModelData *d, const double x[]);
 *   static void model_derivatives(const ModelData *d, double t, double dx[]);
 *   static void model_indicators(const ModelData *d, double t, double z[]);
 *   static void model_event(ModelData *d, double t, Event *e); an event at t: update discrete states,
 *                                                               reinitialise states, ask for termination
 *
 * and finally includes "fmi3_frame.h", which implements the whole FMI 3.0 API on top of them. The frame
 * enforces the FMI rules an importer must follow (discrete inputs only in event or initialization mode in
 * model exchange, fixed parameters only before initialization ended, variable types and sizes), and
 * reports every violation through the logger (even with logging off) as an fmi3Error.
 */
#ifndef HIL_FMI3_MODEL_H
#define HIL_FMI3_MODEL_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include "fmi3Functions.h"

typedef enum { T_F32, T_F64, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_I64, T_U64, T_BOOL, T_STR, T_BIN } VarType;
enum { C_INDEPENDENT, C_PARAM, C_INPUT, C_OUTPUT, C_LOCAL };      /* causality */
enum { V_FIXED, V_TUNABLE, V_DISCRETE, V_CONTINUOUS };            /* variability */

typedef struct {
    const char *name;
    VarType type;
    size_t offset;  /* offsetof(ModelData, field) */
    size_t n;       /* number of elements (arrays: > 1) */
    int causality;
    int variability;
} Var;

/* A String or Binary value lives inside ModelData, so the FMU state is one flat copy. */
#define STR_MAX 64
#define BIN_MAX 64
typedef char Str[STR_MAX];
typedef struct {
    size_t size;
    unsigned char data[BIN_MAX];
} Bin;

/* What model_event may ask for. */
typedef struct {
    int terminate;         /* the model wants the simulation to end */
    int states_changed;    /* continuous states were reinitialised */
    double next_time;      /* the next time event (INFINITY: none) */
} Event;

#define VAR(name, type, field, n, causality, variability) \
    { name, type, offsetof(ModelData, field), n, causality, variability }

#endif /* HIL_FMI3_MODEL_H */
