"""FMI-LS-BUS 1.0 CAN: Network FMUs (``can_ecu_fmi3``, fmus/can_ecu: a heartbeat and a request/response
ECU) on hil's CAN devices, hil as the Bus Simulation: their frames through the emulated medium
(arbitration, wire time, bit errors, error states) beside the emulated motor ECU, confirmations, bus
errors, status and format errors back to the FMU as operations, and the same FMU against an outside
python-can process. The FMU refuses operations it cannot read and terminal variables used out of turn."""

from __future__ import annotations

import io
import subprocess
import sys
import textwrap

import can
import msgspec
import pytest
from rich.console import Console

from hil.drivers.can.wire import message_bits, wire_ns
from hil.drivers.fmu import lsbus
from hil.drivers.plant.build import fmu_path
from hil.drivers.fmu.info import info
from hil.record import RecordingSignals
from hil.record.reader import read_samples
from hil.runner import run
from hil.scenario.errors import ScenarioError
from hil.scenario.loader import validate
from tests.conftest import real_time_run
from tests.test_can_outside_peer import where
from tests.test_can_udp import _loopback_ok

ECU = "can_ecu_fmi3"
COUNTS = ["sent", "received", "answered", "confirmed", "bus_errors", "format_errors", "status", "last_request"]
#: The tester is the same FMU configured as a client: its heartbeat (every 20 ms) is the ECU's request.
TESTER = {"name": "tester", "type": "fmu", "period": "1ms",
          "params": {"fmu": ECU, "bus": {"CanChannel": "can0"},
                     "parameters": {"heartbeat_id": 0x310, "heartbeat_period": 0.02, "request_id": 0x7FF, "response_id": 0x7FE}}}


def _doc(*, duration="0.1s", device=None, ecu_params=None, nodes=(TESTER,), motor=True, clock=None):
    ecu = {"name": "ecu", "type": "fmu", "period": "1ms",
           "params": {"fmu": ECU, "bus": {"CanChannel": "can0"}, **(ecu_params or {})}}
    rig_nodes = [ecu, *nodes]
    if motor:
        rig_nodes.append({"name": "motor", "type": "can.motor_encoder", "period": "1ms", "params": {"device": "can0"}})
    doc = {"name": "lsbus", "duration": duration, "rig": {"devices": {"can0": device or {"can": "emulated", "bitrate": 500000}},
                                                          "nodes": rig_nodes},
           "outputs": {"junit": False, "report": False}}
    if clock:
        doc["clock"] = clock
    if clock == "realtime":  # (about the frames, not the pacing: a busy machine may skip steps)
        doc["realtime"] = {"max_late_steps": "100%"}
    return doc


def _run(doc, tmp_path, sub="out", layout="inproc", **kw):
    res = run(validate(doc), layout=layout, out_dir=str(tmp_path / sub), console=Console(file=io.StringIO()), **kw)
    assert res.exit_code == 0, res.error
    return res


def _last(res, node):
    sig = RecordingSignals.from_file(res.recording)
    return {k: int(sig.series(f"{node}/{k}")[1][-1]) for k in COUNTS}


def _frames(res_dir, node):
    """(t s, id, data hex, T/R) of a node's candump log."""
    out = []
    for line in (res_dir / "can" / f"can0.{node}.log").read_text().splitlines():
        stamp, _, frame, direction = line.split()
        cid, data = frame.split("#")
        out.append((float(stamp[1:-1]) - 946684800, int(cid, 16), data, direction))
    return out


# -- the operations --------------------------------------------------------------------------------------
def test_operations_round_trip_and_a_malformed_one_is_a_format_error():
    buf = (lsbus.encode_transmit(0x123, b"\x01\x02") + lsbus.encode_fd_transmit(0x1ABCDE, bytes(12), ide=True, brs=True)
           + lsbus.encode_confirm(0x123) + lsbus.encode_bus_error(0x5, lsbus.BIT_ERROR, lsbus.PRIMARY_ERROR_FLAG, True)
           + lsbus.encode_status(lsbus.ERROR_PASSIVE) + lsbus.encode_configuration(lsbus.CAN_BAUDRATE, 500000)
           + lsbus.encode_configuration(lsbus.ARBITRATION_LOST_BEHAVIOR, lsbus.BUFFER_AND_RETRANSMIT)
           + lsbus.encode_format_error(b"\xff"))
    ops = lsbus.parse(buf)
    assert [o.code for o in ops] == [0x10, 0x11, 0x20, 0x31, 0x41, 0x40, 0x40, 0x01]
    assert ops[0].fields == {"id": 0x123, "ide": False, "rtr": False, "dlc": 2, "data": b"\x01\x02"}
    assert ops[1].fields["id"] == 0x1ABCDE and ops[1].fields["brs"] and len(ops[1].fields["data"]) == 12
    assert ops[3].fields == {"id": 5, "error": 1, "flag": 1, "sender": True}
    assert ops[5].fields == {"parameter": 1, "value": 500000} and ops[7].fields == {"data": b"\xff"}
    # the header layout: opCode u32, length u32 (the whole operation), little-endian
    assert lsbus.encode_confirm(0x123) == bytes.fromhex("20000000" "0c000000" "23010000")
    bad = lsbus.encode_transmit(0x1, b"") + bytes.fromhex("10000000" "19000000" "23010000" "0000" "0900") + bytes(9)
    with pytest.raises(lsbus.FormatError, match="at most 8 bytes") as exc:
        lsbus.parse(bad)
    assert len(exc.value.ops) == 1 and exc.value.raw == bad[16:]
    with pytest.raises(lsbus.FormatError, match="says it has 64 bytes"):
        lsbus.parse(bytes.fromhex("10000000" "40000000"))


def test_the_terminal_is_found_and_shown():
    assert lsbus.read_can_terminals(str(fmu_path(ECU))) == {"CanChannel": lsbus.CanTerminal(
        "CanChannel", "CanChannel.Rx_Data", "CanChannel.Tx_Data", "CanChannel.Rx_Clock", "CanChannel.Tx_Clock")}
    buf = io.StringIO()
    assert info(ECU, Console(file=buf, width=300)) == 0
    assert "CAN terminals" in buf.getvalue() and "CanChannel (FMI-LS-BUS CAN" in buf.getvalue()


@pytest.mark.parametrize("params, what", [
    ({"bus": {"Nope": "can0"}}, r"params\.bus\.Nope: .*no FMI-LS-BUS CAN terminal 'Nope' \(it has: CanChannel\)"),
    ({"bus": {"CanChannel": "can9"}}, "no device 'can9'"),
])
def test_terminal_parameters_are_validated(params, what):
    doc = _doc(ecu_params=params, nodes=(), motor=False)
    doc["rig"]["nodes"][0]["params"].update(params)
    with pytest.raises(ScenarioError, match=what):
        validate(doc)


# -- on the emulated bus ----------------------------------------------------------------------------------
def test_two_network_fmus_and_the_motor_ecu_share_one_arbitrated_bus(tmp_path):
    """At 20 ms the motor ECU (0x181), the ECU's heartbeat (0x300) and the tester's request (0x310) are sent
    at once: arbitration orders them by ID, each holds the wire for its bits at 500 kbit/s. The ECU gets
    the request when its last bit has left the wire (20.672 ms) and answers at its next step (21 ms)."""
    res = _run(_doc(), tmp_path)
    ecu, tester = _last(res, "ecu"), _last(res, "tester")
    assert tester["sent"] == 5 and ecu["answered"] == 4  # the request at 100 ms reaches the ECU after the run
    assert ecu["sent"] == 10 + 4 and ecu["last_request"] == 4
    assert ecu["received"] == 100 + 4  # the motor's feedback every ms (delivered by the next step) and 4 requests
    assert ecu["bus_errors"] == ecu["format_errors"] == 0 and ecu["status"] == 1
    # Confirm: every frame of the ECU but the last (sent at the run's last step, still on the wire)
    assert ecu["confirmed"] == ecu["sent"] - 1 and tester["confirmed"] == tester["sent"] - 1
    # each log stamps a received frame with the end of its last bit on the wire, a sent one with its send time
    wire = sorted({(round(t * 1e6), cid) for node in ("ecu", "tester") for t, cid, _, d in _frames(tmp_path / "out", node)
                   if d == "R" and 0.02 <= t < 0.021})
    assert wire == [(20172, 0x181), (20422, 0x300), (20672, 0x310)]
    response = [(round(t * 1e6), data) for t, cid, data, d in _frames(tmp_path / "out", "tester") if cid == 0x311]
    assert response[0] == (21412, "0201010101010101")  # sent at 21 ms: request [1, 0, ...] plus 1


def test_bus_errors_and_error_states_reach_the_fmu_as_operations(tmp_path):
    """Bit errors on the ECU's frames (every frame it sends is hit): each is a Bus Error operation for it
    (as sender) and for the tester (as receiver); its TEC climbs by 8 an error and it goes error passive,
    then bus off, and error active again after its recovery (128 x 11 bit times): Status operations 2, 3, 1,
    over and over while the errors last."""
    device = {"can": "emulated", "bitrate": 500000,
              "faults": [{"kind": "bit_errors", "rate": 0.5, "node": "ecu", "at": "5ms"}]}
    res = _run(_doc(device=device, duration="0.05s"), tmp_path)
    ecu, tester = _last(res, "ecu"), _last(res, "tester")
    assert ecu["bus_errors"] == tester["bus_errors"] > 100  # the same error frames, as sender and as receiver
    t, status = RecordingSignals.from_file(res.recording).series("ecu/status")
    changes = [int(s) for k, s in enumerate(status) if k == 0 or s != status[k - 1]]
    assert changes[:4] == [1, lsbus.ERROR_PASSIVE, lsbus.BUS_OFF, lsbus.ERROR_ACTIVE] and len(changes) > 6
    assert tester["status"] == lsbus.ERROR_ACTIVE  # (a receiver's REC climbs by 1 an error, less than it falls)
    assert ecu["confirmed"] == 0 and tester["confirmed"] == tester["sent"]  # every ECU frame hit, the tester's fine


def test_an_operation_the_bus_cannot_read_is_answered_with_a_format_error(tmp_path):
    res = _run(_doc(ecu_params={"parameters": {"malformed_at": 0.03}}, nodes=(), motor=False, duration="0.05s"),
               tmp_path)
    ecu = _last(res, "ecu")
    assert ecu["format_errors"] == 1 and ecu["sent"] == 5  # 5 heartbeats (the malformed operation is no frame)
    frames = _frames(tmp_path / "out", "ecu")
    assert [cid for _, cid, _, d in frames if d == "T"] == [0x300] * 5  # the malformed one never reached the bus
    lines = [p for _, _, p in read_samples(res.recording, keep=lambda t: t == "ecu/log")["ecu/log"]]
    assert any(b"cannot be read" in p and b"at most 8 bytes" in p for p in lines), lines  # the node's warning


def test_the_lsbus_run_is_identical_across_runs_and_layouts(tmp_path):
    doc = _doc(duration="0.06s")
    a = _run(doc, tmp_path, "a")
    b = _run(doc, tmp_path, "b")
    p = _run(doc, tmp_path, "p", layout="procs")
    data = open(a.recording, "rb").read()
    assert data == open(b.recording, "rb").read() == open(p.recording, "rb").read()


@pytest.mark.skipif(not _loopback_ok(), reason="IPv4 multicast on 127.0.0.1 is not available here")
def test_an_outside_python_can_process_gets_answers_in_real_time(tmp_path):
    """The same FMU against a plain python-can process on the bus (real time): it sends requests, the FMU
    answers each with every byte plus one."""
    peer = textwrap.dedent("""\
        import sys, time, can
        bus = can.Bus(interface="hil_udp_multicast", channel=sys.argv[1], port=int(sys.argv[2]))
        print("ready", flush=True)
        answers, k, t0, nxt = [], 0, time.monotonic(), time.monotonic() + 0.3
        while time.monotonic() - t0 < float(sys.argv[3]):
            if time.monotonic() >= nxt and k < 20:
                k += 1
                bus.send(can.Message(arbitration_id=0x310, data=[k, 7], is_extended_id=False))
                nxt += 0.05
            msg = bus.recv(0.005)
            if msg is not None and msg.arbitration_id == 0x311:
                answers.append(bytes(msg.data).hex())
        print(" ".join(answers), flush=True)
        bus.shutdown()
    """)
    (tmp_path / "peer.py").write_text(peer)

    def attempt(i):
        run_id = f"lsbus-peer{i}"
        group, port = where(run_id)
        doc = _doc(duration="1.6s", device={"can": "emulated", "outside_peers": True}, nodes=(), motor=False,
                   clock="realtime")
        proc = subprocess.Popen([sys.executable, str(tmp_path / "peer.py"), group, str(port), "2.2"],
                                stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "ready"
        try:
            res = run(validate(doc), run_id=run_id, out_dir=str(tmp_path / f"rt{i}"), console=Console(file=io.StringIO()))
            answers = proc.stdout.readline().split()
        finally:
            proc.kill()
            proc.wait()
        return res, answers

    res, answers = real_time_run(attempt, lambda r: r[0].exit_code == 0 and len(r[1]) >= 10)
    assert res.exit_code == 0, res.error
    # request [k, 7] -> answer [k + 1, 8], in order (requests sent before the run had started are not answered)
    firsts = [int(a[:2], 16) for a in answers]
    assert len(answers) >= 10 and all(a[2:] == "08" for a in answers) and firsts == list(range(firsts[0], firsts[0] + len(firsts)))


def test_a_network_fmu_talks_to_a_dbc_bridge(tmp_path):
    """The FMU plays the motor ECU's side of the motor DBC for a ``can.bridge`` (ControllerECU): its
    heartbeat is EncoderFeedback (0x181, 4 bytes: Count = its counter), decoded by the bridge; the
    bridge's MotorCommand (0x101, every step) is its request, each answered (with a frame of an ID no DBC
    knows, which the bridge counts as unknown)."""
    ecu = {"fmu": ECU, "bus": {"CanChannel": "can0"},
           "parameters": {"heartbeat_id": 0x181, "heartbeat_length": 4, "heartbeat_period": 0.005,
                          "request_id": 0x101, "response_id": 0x7F0}}
    bridge = {"name": "bridge", "type": "can.bridge", "period": "1ms",
              "params": {"device": "can0", "dbc": "motor", "node": "ControllerECU", "stats_period": "10ms"}}
    doc = _doc(ecu_params=ecu, nodes=(bridge,), motor=False, duration="0.05s")
    res = _run(doc, tmp_path)
    sig = RecordingSignals.from_file(res.recording)
    t, count = sig.series("bridge/EncoderFeedback.Count")
    assert list(count) == list(range(1, len(count) + 1)) and len(count) == 9  # every 5 ms; the 10th after the end
    last = _last(res, "ecu")
    assert last["received"] == last["answered"] == 50  # the bridge's MotorCommand at every step but the last
    stats = [msgspec.json.decode(p)["fields"] for _, _, p in read_samples(res.recording, keep=lambda t: t == "bridge/stats")["bridge/stats"]]
    assert stats[-1]["unknown_id"] > 0


# -- arbitration lost: discard and notify ------------------------------------------------------------------
def _contenders():
    """Three Network FMUs whose heartbeats meet on the bus (no requests): ``a`` (0x300 every 10 ms) discards
    a frame that loses arbitration, ``b`` (0x2F0 every 20 ms, the winner whenever they meet) and ``c`` (0x310
    every 10 ms, always beaten by ``a`` or ``b``) buffer and retransmit."""
    def node(name, hid, period, behaviour):
        return {"name": name, "type": "fmu", "period": "1ms",
                "params": {"fmu": ECU, "bus": {"CanChannel": "can0"},
                           "parameters": {"heartbeat_id": hid, "heartbeat_period": period, "request_id": 0x7FF,
                                          "response_id": 0x7FE, "arbitration_lost_behavior": behaviour}}}
    doc = _doc(duration="0.1s", nodes=(node("b", 0x2F0, 0.02, 1), node("c", 0x310, 0.01, 1)), motor=False)
    doc["rig"]["nodes"][0] = node("a", 0x300, 0.01, 2)
    return doc


def _counts(res, node, names=("sent", "received", "confirmed", "arbitration_lost", "last_lost_id")):
    sig = RecordingSignals.from_file(res.recording)
    return {k: int(sig.series(f"{node}/{k}")[1][-1]) for k in names}


def test_a_frame_that_loses_arbitration_is_discarded_and_its_fmu_notified(tmp_path):
    """At 20, 40, 60, 80 ms a's 0x300 meets b's 0x2F0 (and c's 0x310) in the same bit time: b wins, a's frame
    is dropped by every copy of the medium -- nobody receives it -- and a gets an Arbitration Lost for 0x300
    at its next step; c's frame, beaten too, is buffered and sent after b's. At 10, 30, 50, 70, 90 ms a wins
    over c and its frame goes through. (The frames sent at 100 ms, the last step, are still pending.)"""
    res = _run(_contenders(), tmp_path)
    a, b, c = (_counts(res, n) for n in "abc")
    assert a["sent"] == 10 and a["arbitration_lost"] == 4 and a["last_lost_id"] == 0x300
    assert a["confirmed"] == 5  # 10, 30, 50, 70, 90 ms
    assert b["arbitration_lost"] == c["arbitration_lost"] == 0 and b["last_lost_id"] == c["last_lost_id"] == -1
    assert b["confirmed"] == b["sent"] - 1 == 4 and c["confirmed"] == c["sent"] - 1 == 9  # nothing of theirs lost
    assert b["received"] == 5 + 9 and c["received"] == 5 + 4  # a's frames that won, and each other's
    out = tmp_path / "out"
    for rx in "bc":  # a's 0x300 reached nobody at the times it lost
        times = sorted(round(t * 1e3) for t, cid, _, d in _frames(out, rx) if cid == 0x300 and d == "R")
        assert times == [10, 30, 50, 70, 90], times
    at_20 = [(round(t * 1e6), cid) for t, cid, _, d in _frames(out, "a") if d == "R" and 0.02 <= t < 0.021]
    c2 = can.Message(arbitration_id=0x310, is_extended_id=False, data=bytes([2]) + bytes(7))  # c's 2nd heartbeat
    after_b = 20250 + wire_ns(message_bits(c2), 500_000) // 1000
    assert at_20 == [(20250, 0x2F0), (after_b, 0x310)]  # b's frame won; c's went right after it, a's never went
    # the notification: in a's Rx event at 21 ms, the step after it lost (in the arbitration field, 20.008 ms)
    t, lost = RecordingSignals.from_file(res.recording).series("a/arbitration_lost")
    firsts = [round(t[k] / 1e6) for k in range(1, len(lost)) if lost[k] != lost[k - 1]]  # (ns)
    assert firsts == [21, 41, 61, 81], firsts


def test_discard_and_notify_is_identical_across_runs_and_layouts(tmp_path):
    doc = _contenders()
    a = _run(doc, tmp_path, "a")
    b = _run(doc, tmp_path, "b")
    p = _run(doc, tmp_path, "p", layout="procs")
    data = open(a.recording, "rb").read()
    assert data == open(b.recording, "rb").read() == open(p.recording, "rb").read()
    assert _counts(p, "a")["arbitration_lost"] == 4


def test_discard_and_notify_without_a_medium_is_a_warning(tmp_path):
    """An ideal bus (no bitrate) has no arbitration of hil's: the FMU's frames go as on any ideal bus."""
    doc = _doc(device={"can": "emulated"}, ecu_params={"parameters": {"arbitration_lost_behavior": 2}}, nodes=(),
               motor=False, duration="0.03s")
    res = _run(doc, tmp_path)
    assert _counts(res, "ecu")["sent"] == 3 and _counts(res, "ecu")["arbitration_lost"] == 0
    lines = [p for _, _, p in read_samples(res.recording, keep=lambda t: t == "ecu/log")["ecu/log"]]
    assert any(b"DISCARD_AND_NOTIFY needs an emulated bus with a bitrate" in p for p in lines), lines
