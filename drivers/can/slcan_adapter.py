"""Node type ``can.slcan_adapter``: an emulated SLCAN (LAWICEL) USB-CAN adapter on a serial line.

The cheap USB-CAN adapters (CANable, CANUSB, USBtin and their clones) show up as a serial port and speak the
LAWICEL ASCII protocol, which python-can's ``slcan`` interface drives. This node is such an adapter: its
USB side is a tty (``serve``: one end of a pseudo-terminal pair, or a real serial port), its CAN side an
emulated hil bus (``device``) where the emulated ECUs live. A rig then reaches them exactly as it would
reach real hardware through a real adapter: ``can0: {can: slcan, channel: /dev/pts/N@115200, bitrate: 500000}``.

Commands (each ends with CR; the answer is CR, or BELL for an error; LF is ignored):

==========================  ===========================================================================
``Sn``                      bit rate n = 0..8: 10k 20k 50k 100k 125k 250k 500k 800k 1M (channel closed)
``sxxyy``                   bit rate from SJA1000 BTR0/BTR1 at 8 MHz (channel closed)
``O`` / ``L`` / ``C``       open the channel / open it listen-only / close it (again is OK, not a switch)
``tiiil<data>``             send a standard frame (3 hex ID digits, DLC 0..8, 2 hex digits a byte): ``z``
``Tiiiiiiiil<data>``        send an extended frame (8 hex ID digits): ``Z``
``riiil`` / ``Riiiiiiiil``  send a remote (RTR) frame: ``z`` / ``Z``
``F``                       status flags, 2 hex digits (then cleared): bit 3 data overrun, bit 7 bus error
``Zn``                      timestamps off / on (n = 0/1, channel closed): 4 hex digits of ms, 0..59999
``V`` / ``N``               hardware and firmware version (``Vhhss``) / serial number (``Nxxxx``)
==========================  ===========================================================================

Frames from the bus reach the tty as ``t``/``T``/``r``/``R`` lines while the channel is open (listen-only
too). A command the adapter does not know, a malformed one (wrong length, not hex, an ID or DLC out of
range, a line longer than any command) or a valid one in the wrong state (send while closed or listen-only,
a bit rate while open) is answered with BELL and counted (``unknown``, ``malformed``, ``refused``); the first
of each kind is logged. A bit rate other than the bus's (``bitrate`` of the device) opens, but nothing
gets through, as on a real bus, where the controller only sees errors: the status flags say bus error and
``bitrate_mismatch`` counts the frames lost. When the client does not read, frames wait in a 64-frame
buffer; beyond it they are dropped, counted (``overrun``) and flagged (data overrun).

Real time only (its client runs on the wall clock). Counters go on ``stats`` (a Record) with the CAN side's
bus counters, and at the end into ``devices/slcan.<node>.json`` (the report's device table); a tty that
hangs up (its other end closed) ends the run with an error naming the device.
"""

from __future__ import annotations

import errno
import fcntl
import os
import select
import termios
import tty
from typing import Any

import can

from hil.bus.schemas import Record
from hil.devices import counters_path, write_counters
from hil.drivers.can.frame import Frame
from hil.drivers.can.port import CanPort
from hil.node import Node, NodeError, Params
from hil.time import Duration
from hil.time.duration import to_ns

CR, BELL = b"\r", b"\a"
#: ``Sn`` -> bit/s (LAWICEL; some firmwares make S7 750 kbit/s).
BITRATES = {0: 10_000, 1: 20_000, 2: 50_000, 3: 100_000, 4: 125_000, 5: 250_000, 6: 500_000, 7: 800_000,
            8: 1_000_000}
#: Status flags (``F``).
FLAG_OVERRUN, FLAG_BUS_ERROR = 0x08, 0x80
#: The longest command: ``T`` + 8 ID + DLC + 16 data + 4 timestamp digits.
MAX_LINE = 30
#: Frames the adapter holds for a client that does not read.
TX_BUFFER_FRAMES = 64
_HEX = frozenset(b"0123456789abcdefABCDEF")
COUNTERS = ("commands", "frames_to_bus", "frames_to_host", "unknown", "malformed", "refused", "overrun",
            "dropped_closed", "bitrate_mismatch", "send_errors")


class Refused(Exception):
    """A command answered with BELL; the argument is the counter it goes to."""

    def __init__(self, counter: str, why: str):
        super().__init__(why)
        self.counter = counter


def sja1000_bitrate(btr0: int, btr1: int, clock_hz: int = 8_000_000) -> int:
    """The bit rate of SJA1000 bus timing registers (BRP in BTR0, TSEG1/TSEG2 in BTR1) at a CAN clock of
    ``clock_hz`` (8 MHz: the SJA1000's 16 MHz crystal halved, python-can's ``BitTiming(f_clock=8_000_000)``):
    ``00 1C`` is 500 kbit/s, ``01 1C`` 250 kbit/s, ``00 14`` 1 Mbit/s."""
    brp = (btr0 & 0x3F) + 1
    tseg1 = (btr1 & 0x0F) + 1
    tseg2 = ((btr1 >> 4) & 0x07) + 1
    return round(clock_hz / (brp * (1 + tseg1 + tseg2)))


class SerialLine:
    """The adapter's USB side: a tty in raw mode (no echo, no line discipline, 8N1), non-blocking, opened
    exclusively. Reads return what the line holds (a command may come in pieces); a hang-up is an error."""

    def __init__(self, path: str, baud: int):
        self.path = path
        try:
            self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise NodeError(f"cannot open the adapter's serial line {path}: {exc.strerror or exc}") from None
        try:
            fcntl.ioctl(self.fd, termios.TIOCEXCL)  # a second program on the line would take half its bytes
            tty.setraw(self.fd, termios.TCSANOW)  # (not TCSAFLUSH: keep what a client sent before we opened)
            attrs = termios.tcgetattr(self.fd)
            speed = getattr(termios, f"B{baud}", None)
            if speed is None:
                raise NodeError(f"serial line {path}: no standard baud rate {baud}")
            attrs[4] = attrs[5] = speed
            attrs[2] |= termios.CLOCAL | termios.CREAD
            attrs[6][termios.VMIN], attrs[6][termios.VTIME] = 0, 0
            termios.tcsetattr(self.fd, termios.TCSANOW, attrs)
        except (termios.error, OSError) as exc:  # (TIOCEXCL on a file: ENOTTY)
            os.close(self.fd)
            raise NodeError(f"serial line {path} is not a terminal: {exc}") from None
        except NodeError:
            os.close(self.fd)
            raise
        self.poll = select.poll()
        self.poll.register(self.fd, select.POLLIN | select.POLLHUP | select.POLLERR)

    def _gone(self, why: str) -> NodeError:
        return NodeError(f"the adapter's serial line {self.path} is gone ({why}: the other end closed)")

    def read(self) -> bytes:
        if not self.poll.poll(0):  # (a raw tty reads 0 bytes both when empty and when hung up)
            return b""
        try:
            data = os.read(self.fd, 4096)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as exc:
            raise self._gone(exc.strerror or str(exc)) from None
        if not data:
            raise self._gone("hung up")
        return data

    def write(self, data: bytes) -> int:
        """Write what the line takes now (never blocking); how many bytes it took."""
        try:
            return os.write(self.fd, data)
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError as exc:
            if exc.errno == errno.EAGAIN:
                return 0
            raise self._gone(exc.strerror or str(exc)) from None

    def close(self) -> None:
        try:
            os.close(self.fd)
        except OSError:
            pass


class SlcanAdapter(Node):
    """An emulated SLCAN adapter: LAWICEL on a tty (``serve``) <-> frames on an emulated CAN bus (``device``)."""

    class Params(Params):
        #: The emulated CAN bus the adapter is plugged into (``rig.devices``).
        device: str
        #: The tty of its USB side: a path (``/dev/pts/3``, or ``serial:/dev/pts/3`` as in MAVLink).
        serve: str
        #: Baud rate of that line (a pty ignores it; a real UART needs the client's).
        baud: int = 115200
        #: ``V`` answer: hardware and firmware version, two decimal digits each.
        hardware_version: int = 10
        firmware_version: int = 13
        #: ``N`` answer (4 characters).
        serial_number: str = "HIL0"
        stats_period: Duration = "100ms"

    period = "1ms"
    device_kind = "can"

    def setup(self) -> None:
        p = self.params
        if len(p.serial_number) != 4 or not p.serial_number.isascii() or not p.serial_number.isalnum():
            raise NodeError(f"{self.name}: serial_number must be 4 letters or digits, not {p.serial_number!r}",
                            where=["params", "serial_number"])
        if not (0 <= p.hardware_version <= 99 and 0 <= p.firmware_version <= 99):
            raise NodeError(f"{self.name}: versions are two decimal digits (0..99)", where=["params"])
        self.port: CanPort = self.device(p.device, "can")
        self.stats_out = self.output("stats", Record)
        self.stats = dict.fromkeys(COUNTERS, 0)
        self.line: SerialLine | None = None

    def open(self) -> None:
        if self.ctx.clock == "virtual":
            raise NodeError(f"{self.name}: an SLCAN adapter serves a client on the wall clock: run it with "
                            "--clock realtime")
        path = self.params.serve
        self.line = SerialLine(path[7:] if path.startswith("serial:") else path, self.params.baud)

    def start(self, t_ns: int) -> None:
        self.bitrate: int | None = None  # set by S/s
        self.mode = "closed"  # "closed", "open", "listen"
        self.timestamps = False
        self.flags = 0
        self.inbuf = bytearray()
        self.outbuf = bytearray()
        self.pending_frames = 0  # frames (to the host) in outbuf, for the buffer's limit
        self._logged: set[str] = set()
        self._stats_ns = to_ns(self.params.stats_period)
        self._next_stats = t_ns

    # -- the step ------------------------------------------------------------------------------------
    def step(self, t_ns: int) -> None:
        line = self.line
        data = line.read()
        if data:
            self._commands(data, t_ns)
        for frame in self.port.receive():
            self._to_host(frame, t_ns)
        if self.outbuf:
            n = line.write(bytes(self.outbuf))
            del self.outbuf[:n]
            if not self.outbuf:
                self.pending_frames = 0
        if self._stats_ns > 0 and t_ns >= self._next_stats:
            self._next_stats = t_ns + self._stats_ns
            self.stats_out.publish(fields={**self.stats, **self.port.bus_stats()})

    def stop(self) -> None:
        if self.line is not None:
            self.line.close()
            self.line = None
        path = counters_path(self, "slcan")  # the report's device table: the adapter's protocol counters
        if path is not None:
            write_counters(path, self.stats)

    # -- host -> adapter ---------------------------------------------------------------------------
    def _commands(self, data: bytes, t_ns: int) -> None:
        buf = self.inbuf
        buf.extend(data.replace(b"\n", b""))
        while True:
            end = buf.find(CR[0])
            if end < 0:
                if len(buf) > MAX_LINE:  # no command is this long: garbage, or a lost CR
                    buf.clear()
                    self._answer_error("malformed", f"a line of more than {MAX_LINE} characters without CR")
                return
            cmd = bytes(buf[:end])
            del buf[:end + 1]
            self.stats["commands"] += 1
            try:
                reply = self._command(cmd, t_ns)
            except Refused as exc:
                self._answer_error(exc.counter, f"{cmd.decode('ascii', 'replace')!r}: {exc}")
                continue
            self.outbuf += reply + CR

    def _command(self, cmd: bytes, t_ns: int) -> bytes:
        """One command (without its CR): the answer before CR, or :class:`Refused`."""
        if not cmd:
            return b""  # an empty line: LAWICEL answers CR (clients send it to flush)
        op, arg = chr(cmd[0]), cmd[1:]
        if op in "tTrR":
            return self._send(op, arg, t_ns)
        if op == "S":
            self._closed_only(op)
            if len(arg) != 1 or not chr(arg[0]).isdigit() or int(chr(arg[0])) not in BITRATES:
                raise Refused("malformed", "bit rate code must be S0..S8")
            self.bitrate = BITRATES[int(chr(arg[0]))]
            return b""
        if op == "s":
            self._closed_only(op)
            if len(arg) != 4 or not _is_hex(arg):
                raise Refused("malformed", "BTR registers are 4 hex digits (sxxyy)")
            self.bitrate = sja1000_bitrate(int(arg[:2], 16), int(arg[2:], 16))
            return b""
        if op in "OL" and not arg:
            if self.mode == ("open" if op == "O" else "listen"):
                return b""  # already so (python-can sends O twice; CANable's firmware says OK too)
            self._closed_only(op)
            if self.bitrate is None:
                raise Refused("refused", "set the bit rate (S or s) before opening the channel")
            self.mode = "open" if op == "O" else "listen"
            bus = self.port.bitrate
            if bus is not None and self.bitrate != bus:
                self.flags |= FLAG_BUS_ERROR
                self._note("bitrate", f"channel opened at {self.bitrate} bit/s on a {bus} bit/s bus: no frame "
                                      "gets through (a real controller would see only bus errors)")
            return b""
        if op == "C" and not arg:
            self.mode = "closed"
            return b""
        if op == "F" and not arg:
            if self.mode == "closed":
                raise Refused("refused", "status flags need an open channel")
            flags, self.flags = self.flags, (FLAG_BUS_ERROR if self._mismatch() else 0)
            return b"F%02X" % flags
        if op == "Z":
            self._closed_only(op)
            if arg not in (b"0", b"1"):
                raise Refused("malformed", "timestamps are Z0 (off) or Z1 (on)")
            self.timestamps = arg == b"1"
            return b""
        if op == "V" and not arg:
            return b"V%02d%02d" % (self.params.hardware_version, self.params.firmware_version)
        if op == "N" and not arg:
            return b"N" + self.params.serial_number.encode()
        if op in "OLCFVN":
            raise Refused("malformed", f"{op} takes no argument")
        raise Refused("unknown", "not a command of this adapter")

    def _closed_only(self, op: str) -> None:
        if self.mode != "closed":
            raise Refused("refused", f"{op} needs a closed channel (C first)")

    def _mismatch(self) -> bool:
        bus = self.port.bitrate
        return self.mode != "closed" and bus is not None and self.bitrate != bus

    def _send(self, op: str, arg: bytes, t_ns: int) -> bytes:
        extended = op in "TR"
        digits = 8 if extended else 3
        if len(arg) < digits + 1 or not _is_hex(arg[:digits]) or not chr(arg[digits]).isdigit():
            raise Refused("malformed", f"a frame is {op} + {digits} hex ID digits + a DLC digit")
        ident, dlc = int(arg[:digits], 16), int(chr(arg[digits]))
        data = arg[digits + 1:]
        if ident >= (1 << 29 if extended else 1 << 11):
            raise Refused("malformed", f"ID 0x{ident:X} does not fit in {29 if extended else 11} bits")
        if dlc > 8:
            raise Refused("malformed", "DLC must be 0..8")
        remote = op in "rR"
        if (len(data) != (0 if remote else 2 * dlc)) or not _is_hex(data):
            raise Refused("malformed", f"DLC {dlc} needs {0 if remote else 2 * dlc} hex data digits")
        if self.mode != "open":
            raise Refused("refused", "the channel is " + ("listen-only" if self.mode == "listen" else "closed"))
        ack = b"Z" if extended else b"z"
        if self._mismatch():
            self.stats["bitrate_mismatch"] += 1
            return ack  # the adapter took it; on the wire it never gets an ACK
        msg = can.Message(arbitration_id=ident, is_extended_id=extended, is_remote_frame=remote, dlc=dlc,
                          data=bytes.fromhex(data.decode()) if not remote else b"")
        if self.port.send(msg, t_ns):
            self.stats["frames_to_bus"] += 1
        else:
            self.stats["send_errors"] += 1
        return ack

    # -- adapter -> host ---------------------------------------------------------------------------
    def _to_host(self, frame: Frame, t_ns: int) -> None:
        if frame.is_error_frame or frame.is_fd:
            return  # (a classic LAWICEL adapter reports neither as a frame)
        if self.mode == "closed":
            self.stats["dropped_closed"] += 1
            return
        if self._mismatch():
            self.stats["bitrate_mismatch"] += 1
            return
        if self.pending_frames >= TX_BUFFER_FRAMES:
            self.stats["overrun"] += 1
            self.flags |= FLAG_OVERRUN
            self._note("overrun", f"the host does not read: frames beyond {TX_BUFFER_FRAMES} waiting are dropped")
            return
        ext, rtr = frame.is_extended_id, frame.is_remote_frame
        op = (b"R" if rtr else b"T") if ext else (b"r" if rtr else b"t")
        line = op + (b"%08X" if ext else b"%03X") % frame.arbitration_id + b"%d" % frame.dlc
        if not rtr:
            line += bytes(frame.data).hex().upper().encode()
        if self.timestamps:
            line += b"%04X" % ((t_ns // 1_000_000) % 60_000)
        self.outbuf += line + CR
        self.pending_frames += 1
        self.stats["frames_to_host"] += 1

    def _answer_error(self, counter: str, why: str) -> None:
        self.stats[counter] += 1
        self.outbuf += BELL
        self._note(counter, f"{counter} command answered with BELL: {why}")

    def _note(self, kind: str, text: str) -> None:
        """The first of each kind goes to the log (the counters keep the rest)."""
        if kind not in self._logged:
            self._logged.add(kind)
            self.log(f"SLCAN adapter on {self.params.serve}: {text}", "warning")


def _is_hex(b: bytes) -> bool:
    return all(c in _HEX for c in b)
