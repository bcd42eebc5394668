"""CAN fault confinement (ISO 11898-1:2015, 12.1.4): one node's error counters and error state, and the
error frames a controller reports (SocketCAN's layout, ``linux/can/error.h``).

* A transmitter that signals an error: TEC + 8. A receiver that detects one: REC + 1.
* A frame sent without error: TEC - 1 (down to 0). One received without error: REC - 1, or back to 127
  from above 127 (the standard allows any value from 119 to 127; 127 is the one chosen here).
* **Error-active** while TEC and REC are at most 127; **error-passive** when either exceeds 127 (it then
  signals errors with a recessive flag, waits 8 bits more before sending again and sets ESI in FD frames);
  **bus-off** when TEC exceeds 255 (32 transmit errors in a row from 0): the node leaves the bus and may
  come back, with both counters at 0, after 128 occurrences of 11 recessive bits.

The error frames are python-can error frames (``is_error_frame``) with SocketCAN's class bits in
``arbitration_id`` and the counters in ``data[6]`` (TEC) and ``data[7]`` (REC), so a reader of a log sees what
a SocketCAN adapter would have reported.
"""

from __future__ import annotations

import can

ERROR_ACTIVE, ERROR_PASSIVE, BUS_OFF = "error_active", "error_passive", "bus_off"
#: python-can's name of each state (``can.BusState``).
BUS_STATES = {ERROR_ACTIVE: can.BusState.ACTIVE, ERROR_PASSIVE: can.BusState.PASSIVE, BUS_OFF: can.BusState.ERROR}

# linux/can/error.h
CAN_ERR_CRTL = 0x004
CAN_ERR_PROT = 0x008
CAN_ERR_BUSOFF = 0x040
CAN_ERR_BUSERROR = 0x080
CAN_ERR_RESTARTED = 0x100
CAN_ERR_CNT = 0x200
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20
CAN_ERR_CRTL_ACTIVE = 0x40
CAN_ERR_PROT_BIT = 0x01
CAN_ERR_PROT_FORM = 0x02
CAN_ERR_PROT_TX = 0x80

PASSIVE_LIMIT = 127  # error-passive above this
BUS_OFF_LIMIT = 255  # bus-off above this


class FaultConfinement:
    """One node's TEC, REC and state; each method returns the new state when it changed, else None."""

    __slots__ = ("tec", "rec", "state")

    def __init__(self) -> None:
        self.tec = 0
        self.rec = 0
        self.state = ERROR_ACTIVE

    def _update(self) -> str | None:
        if self.state == BUS_OFF:
            return None
        if self.tec > BUS_OFF_LIMIT:
            new = BUS_OFF
        elif self.tec > PASSIVE_LIMIT or self.rec > PASSIVE_LIMIT:
            new = ERROR_PASSIVE
        else:
            new = ERROR_ACTIVE
        if new == self.state:
            return None
        self.state = new
        return new

    def transmit_error(self) -> str | None:
        self.tec += 8
        return self._update()

    def transmitted(self) -> str | None:
        if self.tec:
            self.tec -= 1
        return self._update()

    def receive_error(self) -> str | None:
        self.rec += 1
        return self._update()

    def received(self) -> str | None:
        if self.rec > PASSIVE_LIMIT:
            self.rec = PASSIVE_LIMIT
        elif self.rec:
            self.rec -= 1
        return self._update()

    def recover(self) -> str:
        """Back from bus-off: both counters 0, error-active."""
        self.tec = self.rec = 0
        self.state = ERROR_ACTIVE
        return ERROR_ACTIVE

    @property
    def passive(self) -> bool:
        return self.state != ERROR_ACTIVE


def reported_state(msg: can.Message) -> tuple[str, int | None, int | None] | None:
    """The controller state a SocketCAN-style error frame reports (``state``, TEC, REC; the counters None
    when the frame carries none), or None when it reports no state (a bus error alone): how a real
    adapter's state changes reach the bridge."""
    if not msg.is_error_frame:
        return None
    cls = msg.arbitration_id
    data = bytes(msg.data) + bytes(8 - min(len(msg.data), 8))
    tec, rec = (data[6], data[7]) if cls & CAN_ERR_CNT else (None, None)
    if cls & CAN_ERR_BUSOFF:
        return BUS_OFF, tec, rec
    if cls & CAN_ERR_RESTARTED:
        return ERROR_ACTIVE, tec, rec
    if cls & CAN_ERR_CRTL:
        if data[1] & (CAN_ERR_CRTL_TX_PASSIVE | CAN_ERR_CRTL_RX_PASSIVE):
            return ERROR_PASSIVE, tec, rec
        if data[1] & CAN_ERR_CRTL_ACTIVE:
            return ERROR_ACTIVE, tec, rec
    return None


def _frame(t_ns: int, class_bits: int, counters: FaultConfinement, crtl: int = 0, prot: int = 0,
           channel: str | None = None) -> can.Message:
    data = bytearray(8)
    data[1], data[2] = crtl, prot
    data[6], data[7] = min(counters.tec, 255), min(counters.rec, 255)
    return can.Message(timestamp=t_ns / 1e9, arbitration_id=class_bits | CAN_ERR_CNT, is_error_frame=True,
                       is_extended_id=False, dlc=8, data=bytes(data), channel=channel, check=False)


def bus_error_frame(t_ns: int, counters: FaultConfinement, *, transmitting: bool,
                    channel: str | None = None) -> can.Message:
    """The error frame a controller reports for a bus error it saw: a bit error as transmitter, a form
    error as receiver."""
    prot = (CAN_ERR_PROT_BIT | CAN_ERR_PROT_TX) if transmitting else CAN_ERR_PROT_FORM
    return _frame(t_ns, CAN_ERR_PROT | CAN_ERR_BUSERROR, counters, prot=prot, channel=channel)


def state_frame(t_ns: int, state: str, counters: FaultConfinement, *, recovered: bool = False,
                channel: str | None = None) -> can.Message:
    """The error frame a controller reports when its state changes."""
    if state == BUS_OFF:
        return _frame(t_ns, CAN_ERR_BUSOFF, counters, channel=channel)
    if recovered:
        return _frame(t_ns, CAN_ERR_RESTARTED, counters, channel=channel)
    if state == ERROR_PASSIVE:
        crtl = (CAN_ERR_CRTL_TX_PASSIVE if counters.tec > PASSIVE_LIMIT else 0) | (
            CAN_ERR_CRTL_RX_PASSIVE if counters.rec > PASSIVE_LIMIT else 0)
    else:
        crtl = CAN_ERR_CRTL_ACTIVE
    return _frame(t_ns, CAN_ERR_CRTL, counters, crtl=crtl, channel=channel)
