/* can_ecu_fmi3.c -- a virtual ECU as an FMI-LS-BUS 1.0 CAN Network FMU (co-simulation, event mode), for hil.
 *
 * Terminal "CanChannel": Rx_Data / Tx_Data (Binary, the bus operations), Rx_Clock / Tx_Clock. What it does:
 * see modelDescription.xml. What it refuses (fmi3Error, the reason in the log): an instance without event
 * mode; setting Rx_Data unless Rx_Clock ticks in this event; reading Tx_Data unless Tx_Clock was read
 * active in this event; leaving event mode (fmi3EnterStepMode) with a Tx_Clock tick not read; an operation
 * in Rx_Data it cannot read. (Tx_Data left unread is dropped: a terminal may be left unconnected.)
 * The operations are written and read field by field, little-endian, as FMI-LS-BUS 1.0 lays them out.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define BUF 2048
enum { OP_FORMAT_ERROR = 0x1, OP_TRANSMIT = 0x10, OP_CONFIRM = 0x20, OP_ARB_LOST = 0x30, OP_BUS_ERROR = 0x31,
       OP_CONFIG = 0x40, OP_STATUS = 0x41 };
enum { VR_RX_DATA = 1, VR_TX_DATA = 2, VR_RX_CLOCK = 3, VR_TX_CLOCK = 4 };
typedef enum { M_INSTANTIATED, M_INIT, M_EVENT, M_STEP, M_TERMINATED } Mode;

typedef struct {
    double time, period, malformed_at;
    int heartbeat_id, request_id, response_id, baudrate, heartbeat_length, arbitration_lost_behavior;
    int sent, received, answered, confirmed, bus_errors, format_errors, status, last_request;
    int arbitration_lost, last_lost_id;
    long beats;                 /* heartbeats sent */
    int malformed_done;
    unsigned char rx[BUF], tx[BUF];
    size_t rx_len, tx_len;
    int rx_active, tx_active, tx_readable, tx_read;
    Mode mode;
    int logging;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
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

static void put_u32(unsigned char *p, unsigned v) { p[0] = v; p[1] = v >> 8; p[2] = v >> 16; p[3] = v >> 24; }
static void put_u16(unsigned char *p, unsigned v) { p[0] = v; p[1] = v >> 8; }
static unsigned get_u32(const unsigned char *p) { return p[0] | p[1] << 8 | p[2] << 16 | (unsigned)p[3] << 24; }
static unsigned get_u16(const unsigned char *p) { return p[0] | p[1] << 8; }

/* Append one operation (header + body) to the Tx buffer; a buffer already read starts over. */
static int tx_op(Instance *c, unsigned code, const unsigned char *body, size_t n) {
    if (c->tx_read) { c->tx_len = 0; c->tx_read = 0; }
    if (c->tx_len + 8 + n > BUF) { say(c, fmi3Warning, "Tx buffer full: operation 0x%X dropped", code); return 0; }
    put_u32(c->tx + c->tx_len, code);
    put_u32(c->tx + c->tx_len + 4, (unsigned)(8 + n));
    memcpy(c->tx + c->tx_len + 8, body, n);
    c->tx_len += 8 + n;
    c->tx_active = 1;
    return 1;
}

static void transmit(Instance *c, unsigned id, const unsigned char *data, unsigned n) {
    unsigned char body[8 + 64];
    put_u32(body, id);
    body[4] = 0;  /* ide: standard */
    body[5] = 0;  /* rtr */
    put_u16(body + 6, n);
    memcpy(body + 8, data, n);
    if (tx_op(c, OP_TRANSMIT, body, 8 + n)) c->sent++;
}

static void configure(Instance *c) {
    unsigned char body[5];
    body[0] = 1;  /* CAN baud rate */
    put_u32(body + 1, (unsigned)c->baudrate);
    tx_op(c, OP_CONFIG, body, 5);
    body[0] = 4;  /* arbitration lost behaviour: 1 buffer and retransmit, 2 discard and notify */
    body[1] = (unsigned char)c->arbitration_lost_behavior;
    tx_op(c, OP_CONFIG, body, 2);
}

/* The operations the bus simulation sent (Rx_Data of this event). */
static fmi3Status read_rx(Instance *c) {
    size_t at = 0;
    while (at < c->rx_len) {
        unsigned code, len;
        const unsigned char *op = c->rx + at, *b = op + 8;
        if (c->rx_len - at < 8) FAIL("Rx_Data: %zu byte(s) at offset %zu, short of an operation header", c->rx_len - at, at);
        code = get_u32(op);
        len = get_u32(op + 4);
        if (len < 8 || at + len > c->rx_len) FAIL("Rx_Data: operation 0x%X at offset %zu has length %u", code, at, len);
        switch (code) {
        case OP_TRANSMIT: {
            unsigned id = get_u32(b), n = get_u16(b + 6);
            if (len != 16 + n || n > 8) FAIL("Rx_Data: CAN Transmit of length %u with dataLength %u", len, n);
            c->received++;
            if ((int)id == c->request_id) {
                unsigned char out[8];
                unsigned k;
                for (k = 0; k < n; k++) out[k] = (unsigned char)(b[8 + k] + 1);
                c->last_request = n ? b[8] : 0;
                transmit(c, (unsigned)c->response_id, out, n);
                c->answered++;
                say(c, fmi3OK, "t = %g: request 0x%X answered", c->time, id);
            }
            break;
        }
        case OP_CONFIRM: c->confirmed++; break;
        case OP_BUS_ERROR: c->bus_errors++; break;
        case OP_FORMAT_ERROR: c->format_errors++; say(c, fmi3OK, "t = %g: the bus simulation could not read an operation", c->time); break;
        case OP_STATUS: c->status = b[0]; break;
        case OP_ARB_LOST:  /* (a real ECU might send the frame again; this one counts it) */
            if (len != 12) FAIL("Rx_Data: Arbitration Lost of length %u", len);
            c->arbitration_lost++;
            c->last_lost_id = (int)get_u32(b);
            say(c, fmi3OK, "t = %g: frame 0x%X lost arbitration and was discarded", c->time, get_u32(b));
            break;
        case OP_CONFIG: break;
        default: FAIL("Rx_Data: unknown operation 0x%X", code);
        }
        at += len;
    }
    c->rx_len = 0;
    return fmi3OK;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String cats[]) {
    (void)n; (void)cats;
    ((Instance *)i)->logging = on;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference required[],
                                         size_t nRequired, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *c;
    (void)name; (void)token; (void)res; (void)visible; (void)earlyReturnAllowed; (void)required; (void)nRequired;
    (void)intermediateUpdate;
    if (!eventModeUsed) {
        if (log) log(env, fmi3Error, "logStatusError", "a Network FMU needs event mode (eventModeUsed = true)");
        return NULL;
    }
    c = calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->env = env; c->log = log; c->logging = loggingOn;
    c->period = 0.01; c->malformed_at = -1;
    c->heartbeat_id = 0x300; c->request_id = 0x310; c->response_id = 0x311; c->baudrate = 500000;
    c->heartbeat_length = 8; c->arbitration_lost_behavior = 1; c->last_lost_id = -1;
    c->status = 1; c->last_request = -1;
    c->mode = M_INSTANTIATED;
    return c;
}

void fmi3FreeInstance(fmi3Instance i) { free(i); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean tolDefined, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stopDefined, fmi3Float64 stop) {
    Instance *c = (Instance *)i;
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    c->time = start;
    c->mode = M_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance i) {
    Instance *c = (Instance *)i;
    if (c->mode != M_INIT) FAIL("fmi3ExitInitializationMode: not in initialization mode");
    configure(c);  /* the bus configuration goes out in the first event */
    c->mode = M_EVENT;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance i) {
    Instance *c = (Instance *)i;
    if (c->mode != M_STEP) FAIL("fmi3EnterEventMode: not in step mode");
    c->mode = M_EVENT;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance i) {
    Instance *c = (Instance *)i;
    if (c->mode != M_EVENT) FAIL("fmi3EnterStepMode: not in event mode");
    if (c->tx_active) FAIL("fmi3EnterStepMode: Tx_Clock ticked at t = %g s but was not read (fmi3GetClock)", c->time);
    if (c->tx_readable && !c->tx_read) {  /* an importer may leave a terminal unconnected: its operations are lost */
        say(c, fmi3OK, "t = %g: Tx_Data was not read; %zu bytes of operations dropped", c->time, c->tx_len);
        c->tx_read = 1;
    }
    if (c->rx_active) FAIL("fmi3EnterStepMode: Rx_Clock ticked but fmi3UpdateDiscreteStates was not called");
    c->tx_readable = 0;
    c->mode = M_STEP;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance i, fmi3Boolean *needUpdate, fmi3Boolean *terminate,
                                    fmi3Boolean *nominalsChanged, fmi3Boolean *valuesChanged,
                                    fmi3Boolean *nextTimeDefined, fmi3Float64 *nextTime) {
    Instance *c = (Instance *)i;
    if (c->mode != M_EVENT) FAIL("fmi3UpdateDiscreteStates: not in event mode");
    if (c->rx_active) {
        c->rx_active = 0;
        if (read_rx(c) != fmi3OK) return fmi3Error;
    }
    *needUpdate = *terminate = *nominalsChanged = *valuesChanged = *nextTimeDefined = fmi3False;
    *nextTime = 0;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance i) { ((Instance *)i)->mode = M_TERMINATED; return fmi3OK; }

fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminate, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Instance *c = (Instance *)i;
    double t_end = t + h;
    (void)noSetPrior;
    if (c->mode != M_STEP) FAIL("fmi3DoStep outside step mode");
    if (c->period > 0)
        while ((c->beats + 1) * c->period <= t_end + 1e-9) {
            unsigned char d[8] = {0};
            c->beats++;
            d[0] = c->beats & 0xFF; d[1] = (c->beats >> 8) & 0xFF;
            transmit(c, (unsigned)c->heartbeat_id, d, (unsigned)c->heartbeat_length);
        }
    if (c->malformed_at >= 0 && !c->malformed_done && c->malformed_at <= t_end + 1e-9) {
        unsigned char body[8 + 9] = {0};  /* a CAN Transmit of 9 bytes: no classic CAN frame */
        put_u32(body, 0x123);
        put_u16(body + 6, 9);
        tx_op(c, OP_TRANSMIT, body, sizeof body);
        c->malformed_done = 1;
    }
    c->time = t_end;
    *eventHandlingNeeded = c->tx_active ? fmi3True : fmi3False;
    *terminate = *earlyReturn = fmi3False;
    *lastSuccessfulTime = t_end;
    return fmi3OK;
}

fmi3Status fmi3SetClock(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Clock v[]) {
    Instance *c = (Instance *)i;
    size_t k;
    if (c->mode != M_EVENT) FAIL("fmi3SetClock outside event mode");
    for (k = 0; k < n; k++) {
        if (vr[k] != VR_RX_CLOCK) FAIL("fmi3SetClock: %u is no input clock", vr[k]);
        c->rx_active = v[k] ? 1 : 0;
    }
    return fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Clock v[]) {
    Instance *c = (Instance *)i;
    size_t k;
    if (c->mode != M_EVENT) FAIL("fmi3GetClock outside event mode");
    for (k = 0; k < n; k++) {
        if (vr[k] == VR_TX_CLOCK) {
            v[k] = c->tx_active;
            if (c->tx_active) { c->tx_readable = 1; c->tx_read = 0; }
            c->tx_active = 0;  /* active once per tick */
        } else if (vr[k] == VR_RX_CLOCK) v[k] = c->rx_active;
        else FAIL("fmi3GetClock: %u is no clock", vr[k]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance i, const fmi3ValueReference vr[], size_t n, size_t sizes[], fmi3Binary v[],
                         size_t nv) {
    Instance *c = (Instance *)i;
    size_t k;
    if (nv != n) FAIL("fmi3GetBinary: nValues %zu for %zu variables", nv, n);
    for (k = 0; k < n; k++) {
        if (vr[k] == VR_TX_DATA) {
            if (c->mode != M_EVENT || !c->tx_readable)
                FAIL("fmi3GetBinary: Tx_Data is clocked by Tx_Clock: read it in the event where Tx_Clock is active");
            v[k] = c->tx; sizes[k] = c->tx_len;
            c->tx_read = 1;
        } else if (vr[k] == VR_RX_DATA) { v[k] = c->rx; sizes[k] = c->rx_len; }
        else FAIL("fmi3GetBinary: no Binary variable %u", vr[k]);
    }
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const size_t sizes[],
                         const fmi3Binary v[], size_t nv) {
    Instance *c = (Instance *)i;
    size_t k;
    if (nv != n) FAIL("fmi3SetBinary: nValues %zu for %zu variables", nv, n);
    for (k = 0; k < n; k++) {
        if (vr[k] != VR_RX_DATA) FAIL("fmi3SetBinary: %u is not settable", vr[k]);
        if (c->mode == M_INSTANTIATED || c->mode == M_INIT) { if (sizes[k] == 0) continue; }
        if (c->mode != M_EVENT || !c->rx_active)
            FAIL("fmi3SetBinary: Rx_Data is clocked by Rx_Clock: set it only when Rx_Clock ticks (t = %g s)", c->time);
        if (c->rx_len + sizes[k] > BUF) FAIL("fmi3SetBinary: Rx_Data of %zu bytes overflows the buffer", sizes[k]);
        memcpy(c->rx + c->rx_len, v[k], sizes[k]);
        c->rx_len += sizes[k];
    }
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
    Instance *c = (Instance *)i;
    size_t k;
    if (nv != n) FAIL("fmi3GetFloat64: nValues %zu for %zu variables", nv, n);
    for (k = 0; k < n; k++) {
        if (vr[k] == 0) v[k] = c->time;
        else if (vr[k] == 11) v[k] = c->period;
        else if (vr[k] == 14) v[k] = c->malformed_at;
        else FAIL("fmi3GetFloat64: no Float64 variable %u", vr[k]);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[], size_t nv) {
    Instance *c = (Instance *)i;
    size_t k;
    if (nv != n) FAIL("fmi3SetFloat64: nValues %zu for %zu variables", nv, n);
    if (c->mode != M_INSTANTIATED && c->mode != M_INIT) FAIL("fmi3SetFloat64: the parameters are fixed");
    for (k = 0; k < n; k++) {
        if (vr[k] == 11) c->period = v[k];
        else if (vr[k] == 14) c->malformed_at = v[k];
        else FAIL("fmi3SetFloat64: %u is not settable", vr[k]);
    }
    return fmi3OK;
}

static int *int_var(Instance *c, fmi3ValueReference vr) {
    switch (vr) {
    case 10: return &c->heartbeat_id; case 12: return &c->request_id; case 13: return &c->response_id;
    case 15: return &c->baudrate; case 16: return &c->heartbeat_length; case 20: return &c->sent; case 21: return &c->received;
    case 22: return &c->answered; case 23: return &c->confirmed; case 24: return &c->bus_errors;
    case 25: return &c->format_errors; case 26: return &c->status; case 27: return &c->last_request;
    case 17: return &c->arbitration_lost_behavior; case 28: return &c->arbitration_lost; case 29: return &c->last_lost_id;
    default: return NULL;
    }
}

fmi3Status fmi3GetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t n, fmi3Int32 v[], size_t nv) {
    Instance *c = (Instance *)i;
    size_t k;
    if (nv != n) FAIL("fmi3GetInt32: nValues %zu for %zu variables", nv, n);
    for (k = 0; k < n; k++) {
        int *p = int_var(c, vr[k]);
        if (!p) FAIL("fmi3GetInt32: no Int32 variable %u", vr[k]);
        v[k] = *p;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const fmi3Int32 v[], size_t nv) {
    Instance *c = (Instance *)i;
    size_t k;
    if (nv != n) FAIL("fmi3SetInt32: nValues %zu for %zu variables", nv, n);
    if (c->mode != M_INSTANTIATED && c->mode != M_INIT) FAIL("fmi3SetInt32: the parameters are fixed");
    for (k = 0; k < n; k++) {
        if (vr[k] != 10 && vr[k] != 12 && vr[k] != 13 && vr[k] != 15 && vr[k] != 16 && vr[k] != 17)
            FAIL("fmi3SetInt32: %u is not settable", vr[k]);
        if (vr[k] == 16 && (v[k] < 1 || v[k] > 8)) FAIL("fmi3SetInt32: heartbeat_length %d is not 1..8", v[k]);
        if (vr[k] == 17 && v[k] != 1 && v[k] != 2)
            FAIL("fmi3SetInt32: arbitration_lost_behavior %d is neither 1 (buffer and retransmit) nor 2 (discard and notify)", v[k]);
        *int_var(c, vr[k]) = v[k];
    }
    return fmi3OK;
}

/* -- the rest of the FMI 3.0 API: not offered (fmus/common/fmi3_unsupported.h) ------------------------------------ */
#define HIL_FMI3_HAS_BINARY
#include "fmi3_unsupported.h"
