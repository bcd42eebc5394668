"""``CanTerminalLink``: an FMU's FMI-LS-BUS CAN terminal on a hil CAN device -- hil is the Bus Simulation.

The ``fmu`` node with ``bus: {CanChannel: can0}`` links the terminal ``CanChannel`` to the rig's CAN device
``can0`` (emulated -- with its medium's arbitration, bit timing and error states when it has a bitrate --
or a real python-can interface: changing the device line is all it takes). Per step of the node:

* **FMU -> bus.** When the terminal's ``Tx_Clock`` ticks (at an event: after a ``doStep`` that asks for
  it, or in the event that delivered operations to the FMU), its ``Tx_Data`` is read and its operations
  carried out: a CAN (FD) Transmit becomes a frame sent on the device at the node's step (the
  communication point that ends the interval it was made in); a Configuration is checked against the
  device (a baud rate other than the device's bit rate is a warning on the node's log) or applied: the
  arbitration lost behaviour holds for the Transmit operations after it. ``BUFFER_AND_RETRANSMIT`` (the
  default) leaves a frame that loses arbitration pending until it wins; ``DISCARD_AND_NOTIFY`` sends each
  frame with ``CanPort.send_discarding``: on an emulated bus with a bitrate a frame that loses arbitration
  to another node's is dropped by every copy of the medium (nobody receives it) and the FMU gets an
  Arbitration Lost operation with its id; without a medium (no arbitration of hil's: an ideal bus, a real
  adapter) it is a warning and frames go as the device sends them. An operation hil cannot read is
  answered with a Format Error holding its bytes, the operations before it still count.
* **Bus -> FMU.** What the device delivered by the step becomes operations, in order: CAN (FD) Transmit
  for each frame of another node, Confirm for each of the FMU's frames that has left the wire (on an
  emulated bus with a bitrate: its last bit sent without error; otherwise: accepted by the bus before
  the step), Arbitration Lost for each dropped as above (by the time it lost, among the confirmations),
  Bus Error for each error frame (as sender: a bit error, primary error flag, the id of its
  oldest unconfirmed frame; as receiver: a form error, secondary flag), Status when the node's error
  state changes (error active, error passive, bus off: the ``can`` device's ``state_changes``, read from
  its medium or from a real adapter's error frames, so this driver needs nothing of the CAN driver's), and
  the Format Errors above. When there are any,
  ``Rx_Clock`` ticks at the step with ``Rx_Data`` holding them (and the FMU may answer in that event:
  its Transmit operations are sent at the same step).

Counters (``stats``): frames sent and received, confirmations, arbitration losses, bus errors, status
changes, format errors, configurations.
"""

from __future__ import annotations

from typing import Any

import can

from . import lsbus

#: SocketCAN error-frame bits (linux/can/error.h, what python-can adapters and hil's emulated bus report).
CAN_ERR_BUSERROR, CAN_ERR_PROT_TX = 0x080, 0x80
#: The ``can`` device handle's error states (``CanPort.state_changes``) as LS-BUS Status values.
_STATUS = {"error_active": lsbus.ERROR_ACTIVE, "error_passive": lsbus.ERROR_PASSIVE, "bus_off": lsbus.BUS_OFF}


class CanTerminalLink:
    def __init__(self, node: Any, terminal: lsbus.CanTerminal, port: Any, device: str):
        self.node, self.terminal, self.port, self.device = node, terminal, port, device
        self.outbox: list[tuple[can.Message, bool]] = []  # (frame, dropped if it loses arbitration)
        self.discard = False  # the arbitration lost behaviour is DISCARD_AND_NOTIFY (a Configuration sets it)
        self._rx_extra: list[bytes] = []  # operations for the FMU besides the bus's (format errors)
        self._unconfirmed: list[can.Message] = []
        self.set_rx, _ = node.model.events.binary_io(terminal.rx_data)
        _, self._get_tx = node.model.events.binary_io(terminal.tx_data)
        self.stats = dict.fromkeys(("sent", "received", "confirmed", "arbitration_lost", "bus_errors", "status",
                                    "format_errors", "send_errors", "configurations"), 0)

    # -- FMU -> bus ---------------------------------------------------------------------------------------
    def on_tx(self, t_ns: int) -> None:
        """Tx_Clock ticked: read Tx_Data now (event mode) and carry its operations out."""
        data = self._get_tx()
        frames = lsbus.classic_transmits(data)
        if frames is not None:  # (the usual buffer: classic frames only)
            discard = self.discard
            for cid, ide, rtr, n, payload in frames:
                self.outbox.append((can.Message(arbitration_id=cid, is_extended_id=ide, is_remote_frame=rtr, dlc=n,
                                                data=payload, check=False), discard))
            return
        try:
            ops = lsbus.parse(data)
        except lsbus.FormatError as exc:
            ops = exc.ops  # type: ignore[attr-defined]
            self.stats["format_errors"] += 1
            self._rx_extra.append(lsbus.encode_format_error(exc.raw))
            self.node.log(f"CAN terminal {self.terminal.name}: an operation from the FMU cannot be read ({exc}); "
                          "it gets a Format Error", "warning")
        for op in ops:
            self._carry_out(op)

    def _carry_out(self, op: lsbus.Op) -> None:
        f = op.fields
        if op.code == lsbus.CAN_TRANSMIT:
            self.outbox.append((can.Message(arbitration_id=f["id"], is_extended_id=f["ide"], is_remote_frame=f["rtr"],
                                            dlc=f["dlc"], data=f["data"], check=False), self.discard))
        elif op.code == lsbus.CANFD_TRANSMIT:
            self.outbox.append((can.Message(arbitration_id=f["id"], is_extended_id=f["ide"], is_fd=True,
                                            bitrate_switch=f["brs"], error_state_indicator=f["esi"], data=f["data"],
                                            check=False), self.discard))
        elif op.code == lsbus.CONFIGURATION:
            self._configure(f["parameter"], f["value"])
        else:  # (an FMU sends no Confirm, Bus Error, Status...: the bus simulation does)
            self.node.log(f"CAN terminal {self.terminal.name}: ignored a {lsbus.NAMES.get(op.code, hex(op.code))} "
                          "operation from the FMU (only the bus simulation sends it)", "warning")

    def _configure(self, parameter: int, value: int) -> None:
        self.stats["configurations"] += 1
        name = self.terminal.name
        bitrate = getattr(self.port, "bitrate", None)
        if parameter == lsbus.CAN_BAUDRATE and bitrate is not None and value != bitrate:
            self.node.log(f"CAN terminal {name}: the FMU configures {value} bit/s, device {self.device!r} runs at "
                          f"{bitrate} bit/s (the device's rate applies)", "warning")
        elif parameter == lsbus.ARBITRATION_LOST_BEHAVIOR:
            if value not in (lsbus.BUFFER_AND_RETRANSMIT, lsbus.DISCARD_AND_NOTIFY):
                self.node.log(f"CAN terminal {name}: arbitration lost behaviour {value} is neither "
                              "BUFFER_AND_RETRANSMIT (1) nor DISCARD_AND_NOTIFY (2); the behaviour stays", "warning")
                return
            self.discard = value == lsbus.DISCARD_AND_NOTIFY
            if self.discard and getattr(self.port, "medium", None) is None:
                self.node.log(f"CAN terminal {name}: arbitration lost behaviour DISCARD_AND_NOTIFY needs an emulated "
                              f"bus with a bitrate (hil's arbitration); device {self.device!r} has none, so its "
                              "frames go as the device sends them and no Arbitration Lost comes back", "warning")

    def send(self, t_ns: int) -> None:
        """The frames the FMU transmitted since the last step, onto the device at ``t_ns``."""
        out, self.outbox = self.outbox, []
        port = self.port
        for msg, discard in out:
            if (port.send_discarding if discard else port.send)(msg, t_ns):
                self.stats["sent"] += 1
                self._unconfirmed.append(msg)
            else:
                self.stats["send_errors"] += 1

    # -- bus -> FMU ---------------------------------------------------------------------------------------
    def incoming(self, t_ns: int) -> bytes:
        """The operations for the FMU at this step (empty: no Rx tick)."""
        port = self.port
        confirmed, lost = port.confirmations(t_ns), port.losses(t_ns)
        frames = port.receive()
        if not (lost or frames or port.state_changes or self._rx_extra):  # (the usual step: confirmations at most)
            if not confirmed:
                return b""
            self.stats["confirmed"] += len(confirmed)
            pending, encode = self._unconfirmed, lsbus.encode_confirm
            ops = []
            for _, msg in confirmed:
                if pending and pending[0] is msg:  # (frames leave in the order they were sent, mostly)
                    del pending[0]
                else:
                    self._forget(msg)
                ops.append(encode(msg.arbitration_id))
            return ops[0] if len(ops) == 1 else b"".join(ops)
        ops = self._notifications(confirmed, lost)
        # The device's own reading of its controller's state (the medium's, or a real adapter's error frames):
        # a Status operation each change, placed among the frames by its time (after a bus error at that time).
        changes = [(at, _STATUS[state]) for at, state, _, _ in self.port.state_changes if state in _STATUS]
        self.port.state_changes.clear()
        for msg in frames:
            while changes and changes[0][0] < round(msg.timestamp * 1e9):
                ops.append(self._status(changes.pop(0)[1]))
            ops += self._from_bus(msg)
        ops += [self._status(code) for _, code in changes]
        if self._rx_extra:
            ops += self._rx_extra
            self._rx_extra = []
        return b"".join(ops)

    def _notifications(self, confirmed: list[tuple[int, can.Message]],
                       lost: list[tuple[int, can.Message]]) -> list[bytes]:
        """A Confirm for each of the FMU's frames that has left the wire (``port.confirmations``) and an
        Arbitration Lost for each dropped on losing arbitration (``port.losses``), by their times (a loss is
        known at its arbitration bit)."""
        done = [(at, lsbus.CONFIRM, msg) for at, msg in confirmed]
        if lost:
            done = sorted(done + [(at, lsbus.ARBITRATION_LOST, msg) for at, msg in lost], key=_time)
        ops: list[bytes] = []
        for _, code, msg in done:
            if code == lsbus.CONFIRM:
                ops.append(lsbus.encode_confirm(msg.arbitration_id))
                self.stats["confirmed"] += 1
            else:
                ops.append(lsbus.encode_arbitration_lost(msg.arbitration_id))
                self.stats["arbitration_lost"] += 1
            self._forget(msg)
        return ops

    def _forget(self, msg: can.Message) -> None:
        """``msg`` left the wire (or was dropped): no longer unconfirmed (the oldest of its id and data)."""
        pending = self._unconfirmed
        if pending and pending[0] is msg:
            del pending[0]
            return
        key = (msg.arbitration_id, bytes(msg.data))
        for k, m in enumerate(pending):
            if (m.arbitration_id, bytes(m.data)) == key:
                del pending[k]
                break

    def _status(self, code: int) -> bytes:
        self.stats["status"] += 1
        return lsbus.encode_status(code)

    def _from_bus(self, msg: can.Message) -> list[bytes]:
        """A frame of another node as a Transmit operation; a bus error as a Bus Error operation."""
        if msg.is_error_frame:  # (a state report is in the device's state_changes)
            if not msg.arbitration_id & CAN_ERR_BUSERROR:
                return []
            sender = bool(len(msg.data) > 2 and msg.data[2] & CAN_ERR_PROT_TX)
            cid = self._unconfirmed[0].arbitration_id if sender and self._unconfirmed else 0
            self.stats["bus_errors"] += 1
            return [lsbus.encode_bus_error(cid, lsbus.BIT_ERROR if sender else lsbus.FORM_ERROR,
                                           lsbus.PRIMARY_ERROR_FLAG if sender else lsbus.SECONDARY_ERROR_FLAG, sender)]
        self.stats["received"] += 1
        if msg.is_fd:
            return [lsbus.encode_fd_transmit(msg.arbitration_id, bytes(msg.data), ide=msg.is_extended_id,
                                             brs=msg.bitrate_switch, esi=msg.error_state_indicator)]
        return [lsbus.encode_transmit(msg.arbitration_id, bytes(msg.data), ide=msg.is_extended_id,
                                      rtr=msg.is_remote_frame, dlc=msg.dlc)]


def _time(item: tuple) -> int:
    return item[0]
