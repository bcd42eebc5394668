"""The emulated CAN bus as a medium (drivers/can/medium.py) through CanPorts on python-can's virtual bus:
arbitration and queueing on a saturated wire, ISO fault confinement (error-passive at TEC 128, bus-off at
TEC > 255, recovery after 128 x 11 bit times), seeded bit errors identical run after run, a babbling node,
FD frames (BRS, ESI), and the bus load."""

import json

import can
import pytest

from hil.drivers.can import errors
from hil.drivers.can.port import CanPort
from hil.drivers.can.wire import BUS_OFF_RECOVERY_BITS, message_bits, wire_ns
from hil.testing import emulated_devices

MS = 1_000_000


def frame(can_id, data=bytes(8), **kw):
    return can.Message(arbitration_id=can_id, is_extended_id=False, data=data, **kw)


@pytest.fixture
def bus():
    made = []

    def make(names, **device):
        dev = emulated_devices({"can0": {"can": "emulated", "bitrate": 1_000_000, **device}})["can0"].settings
        ports = [CanPort("can0", dev, owner=n, seed=3).open() for n in names]
        made.extend(ports)
        return ports

    yield make
    for p in made:
        p.close()


def step(ports, t_ns):
    """Every port syncs to step ``t_ns`` (each holds what the others sent before it) and receives."""
    out = []
    for p in ports:
        p.sync(sum(q.sent for q in ports if q is not p), 2.0, t_ns)
        out.append(p.receive())
    return out


def test_a_saturated_bus_queues_frames_by_id_and_delays_them_by_their_wire_time(bus):
    a, b, rx = bus(["a", "b", "rx"])
    for k in range(5):  # 10 frames at t = 0: 1.25 ms of wire at 1 Mbit/s, more than a 1 ms step
        a.send(frame(0x300 + k), 0)
        b.send(frame(0x100 + k), 0)
    got = step([a, b, rx], 1 * MS)[2] + step([a, b, rx], 2 * MS)[2]
    ids = [m.arbitration_id for m in got]
    assert ids == sorted(ids)  # lowest ID first, b's frames before all of a's
    ends, t = [], 0
    for m in got:  # back to back, each stamped when its last bit left the wire
        t += wire_ns(message_bits(m), 1_000_000)
        ends.append(t)
    assert [round(m.timestamp * 1e9) for m in got] == ends
    assert ends[-1] > 1 * MS  # ... so the last ones arrived a step later
    assert len(step([a, b, rx], 1 * MS + 1)[2]) == 0
    assert rx.busy_ns(2 * MS) == ends[-1]


def test_bus_off_after_32_transmit_errors_and_back_after_128_x_11_bits(bus):
    """Every frame of a corrupted: TEC 8 per error, error-passive at the 16th (TEC 128), bus-off at the 32nd
    (TEC 256), frames refused while bus-off, error-active with both counters 0 after 1408 bit times."""
    a, rx = bus(["a", "rx"], faults=[{"kind": "bit_errors", "rate": 1.0, "node": "a", "until": "1ms"}])
    assert a.send(frame(0x100), 0)
    got_a, got_rx = step([a, rx], 1 * MS)
    bus_errors = [m for m in got_a if m.is_error_frame and m.arbitration_id & errors.CAN_ERR_BUSERROR]
    assert [m.data[6] for m in bus_errors] == [min(8 * k, 255) for k in range(1, 33)]  # TEC (a byte) after each
    assert all(m.data[2] & errors.CAN_ERR_PROT_TX for m in bus_errors)  # as the transmitter
    (t_passive, s1, tec1, _), (t_off, s2, tec2, _) = a.state_changes
    assert (s1, tec1, s2, tec2) == ("error_passive", 128, "bus_off", 256)
    assert got_a[-1].arbitration_id & errors.CAN_ERR_BUSOFF and got_a[-1].timestamp == t_off / 1e9
    # the receiver saw 32 errors as a receiver (REC 32: still error-active) and no frame
    assert [m.data[7] for m in got_rx if m.is_error_frame] == list(range(1, 33))
    assert rx.medium.state == "error_active"
    assert not a.send(frame(0x100), 1 * MS) and a.stats["send_errors"] == 1  # bus-off: refused
    recover_at = t_off + BUS_OFF_RECOVERY_BITS * 1000
    step([a, rx], recover_at)
    assert a.state_changes[-1] == (recover_at, "error_active", 0, 0)
    assert a.send(frame(0x100), recover_at)  # the fault is over: this one goes through
    assert [m.arbitration_id for m in step([a, rx], recover_at + MS)[1]] == [0x100]
    assert a.bus_stats()["bus_off"] == 1 and a.bus_stats()["recovered"] == 1 and a.bus_stats()["tec"] == 0


def _noisy_run(bus, seed_names):
    a, b, rx = bus(seed_names, faults=[{"kind": "bit_errors", "rate": 2e-3}])
    seen = []
    for k in range(40):
        a.send(frame(0x200, bytes([k] * 8)), k * MS)
        b.send(frame(0x100, bytes([k] * 8), is_fd=True, bitrate_switch=True), k * MS)
        seen += [(round(m.timestamp * 1e9), m.arbitration_id, m.is_error_frame, bytes(m.data), m.is_fd,
                  m.error_state_indicator) for m in step([a, b, rx], (k + 1) * MS)[2]]
    return seen, rx.bus_stats()


def test_seeded_bit_errors_are_the_same_run_after_run(bus):
    first, stats = _noisy_run(bus, ["a", "b", "rx"])
    again, _ = _noisy_run(bus, ["a", "b", "rx"])
    assert first == again
    assert stats["bus_errors"] > 5 and stats["error_frames"] == stats["bus_errors"]
    data = [f for f in first if not f[2]]
    assert len(data) == 80  # every frame got through in the end (retransmitted)
    assert [f[3][0] for f in data if f[1] == 0x100] == list(range(40))  # FD frames, in order
    assert all(f[4] for f in data if f[1] == 0x100)


def test_an_error_passive_fd_sender_sets_esi(bus):
    """16 errors (18 us each at 1 Mbit/s, error at the first bit) make a error-passive (TEC 128): its next FD
    frame carries ESI; that success brings TEC to 127, error-active, and the frames after it have no ESI."""
    a, rx = bus(["a", "rx"], data_bitrate=4_000_000,
                faults=[{"kind": "bit_errors", "rate": 1.0, "node": "a", "until": "280us"}])
    for k in range(3):
        a.send(frame(0x100, bytes([k]) * 64, is_fd=True, bitrate_switch=True), 0)
    got = step([a, rx], 1 * MS)[1]
    assert [s for _, s, _, _ in a.state_changes] == ["error_passive", "error_active"]
    frames = [m for m in got if not m.is_error_frame]
    assert [m.data[0] for m in frames] == [0, 1, 2] and all(m.is_fd and m.bitrate_switch for m in frames)
    assert [m.error_state_indicator for m in frames] == [True, False, False]


def test_a_babbling_node_holds_the_bus_and_lower_ids_wait(bus):
    a, rx = bus(["a", "rx"], faults=[{"kind": "babbling", "id": 0x001, "at": "1ms", "until": "3ms"}])
    got = []
    for k in range(5):
        a.send(frame(0x100, bytes([k])), k * MS)
        got += step([a, rx], (k + 1) * MS)[1]
    mine = [m for m in got if m.arbitration_id == 0x100]
    babble = [m for m in got if m.arbitration_id == 0x001]
    assert len(babble) >= 15 and [m.data[0] for m in mine] == [0, 1, 2, 3, 4]
    delayed = [m for m in mine if 1 <= m.data[0] <= 2]
    assert all(m.timestamp >= 0.003 for m in delayed)  # frames of 1 and 2 ms only went after the babbling
    assert (rx.busy_ns(3 * MS) - rx.busy_ns(1 * MS)) == pytest.approx(2 * MS, abs=200_000)


def test_a_fault_naming_a_node_that_never_sends_is_reported(tmp_path):
    dev = emulated_devices({"can0": {"can": "emulated", "bitrate": 500_000,
                                     "faults": [{"kind": "bit_errors", "rate": 0.5, "node": "motr"}]}})["can0"].settings
    a = CanPort("can0", dev, owner="motor", counters_path=str(tmp_path / "a.json")).open()
    a.send(frame(0x181), 0)
    a.sync(0, 1.0, MS)
    a.close()
    warnings = json.loads((tmp_path / "a.json").read_text())["warnings"]
    assert warnings == ["CAN device 'can0': a fault names node 'motr', which sent nothing on this bus (a typo?)"]
    assert a.stats["bus_errors"] == 0


def _replay(step_ns):
    """One observer's replica fed as ``sync`` feeds it (at each step, the frames sent before it), stepping
    every ``step_ns``: an error-passive sender (its suspend time), a babbler and a second sender."""
    from hil.drivers.can.medium import Medium

    m = Medium("hil:z", bitrate=1_000_000, seed=9, device="can0",
               faults=[{"kind": "bit_errors", "rate": 1.0, "node": "hil:x", "at": 0, "until": 300_000},
                       {"kind": "bit_errors", "rate": 3e-3, "node": None, "at": 0, "until": 1 << 62},
                       {"kind": "babbling", "id": 0x050, "data": b"\x01" * 8, "at": 2_000_000, "until": 2_300_000}])
    sends = [(0, "hil:x", 0x300 + k) for k in range(30)] + [(k * 37_000 + 1, "hil:y", 0x100) for k in range(100)]
    sends.sort()
    out, i, t = [], 0, 0
    while t < 6_000_000:
        t += step_ns
        while i < len(sends) and sends[i][0] < t:
            at, who, aid = sends[i]
            m.add(frame(aid, bytes([i & 0xFF]) * 8, channel=who), who, at)
            i += 1
        out += [(round(f.timestamp * 1e9), f.arbitration_id, f.is_error_frame, bytes(f.data)) for f in m.advance(t)]
    return [f for f in out if f[0] < 5_500_000], m.stats  # (the last step differs)


def test_the_wire_is_the_same_whatever_steps_a_replica_takes():
    """Each node's replica syncs at its own steps (1 ms, 10 ms, an offset): they must decide the same wire."""
    fine, stats = _replay(50_000)
    assert stats["bus_errors"] > 16 and fine
    assert _replay(1_000_000)[0] == fine
    assert _replay(3_100_000)[0] == fine


def test_a_replica_that_steps_inside_an_error_passive_gap_decides_the_same_wire():
    """An error-passive sender waits 8 bits after each frame; a frame another node sends inside that gap
    starts at once. A replica whose step falls inside the gap does not know that frame yet and must not
    decide the idle bus past its step (regression: it started the frame at the gap's end)."""
    from hil.drivers.can.medium import Medium

    def medium():
        return Medium("hil:z", bitrate=1_000_000, faults=[
            {"kind": "bit_errors", "rate": 1.0, "node": "hil:x", "at": 0, "until": 330_000}])

    def run(steps, y_at):
        m, out = medium(), []
        sends = sorted([(0, "hil:x", 0x300)] * 12 + [(t, "hil:y", 0x100) for t in y_at])
        i = 0
        for t in steps:
            while i < len(sends) and sends[i][0] < t:
                m.add(frame(sends[i][2], channel=sends[i][1]), sends[i][1], sends[i][0])
                i += 1
            out += [(round(f.timestamp * 1e9), f.arbitration_id) for f in m.advance(t) if not f.is_error_frame]
        return out

    probe = run(range(1000, 3_000_000, 1000), [])
    gaps = [end + 3000 for end, _ in probe[:3]]  # inside the 8 us after each of x's first frames
    fine = run(range(1000, 3_000_000, 1000), gaps)
    coarse = run(gaps + [3_000_000], gaps)
    first_y = next(end for end, aid in fine if aid == 0x100)
    assert first_y - gaps[0] == wire_ns(message_bits(frame(0x100)), 1_000_000)  # it went at once, inside the gap
    assert coarse == fine


def test_a_real_adapters_error_frames_report_its_state_changes():
    """In real time (no medium) SocketCAN-style error frames from the adapter -- error-passive, bus-off,
    restarted -- become the port's state changes (the bridge publishes them), a bus error alone does not."""
    dev = emulated_devices({"can0": {"can": "emulated"}})["can0"].settings
    port = CanPort("can0", dev, clock="realtime", owner="bridge").open()
    adapter = can.Bus(interface="virtual", channel=dev["channel"], preserve_timestamps=True)
    try:
        counters = errors.FaultConfinement()
        counters.tec, counters.rec = 136, 0
        reports = [errors.bus_error_frame(1_000, counters, transmitting=True),
                   errors.state_frame(2_000, "error_passive", counters)]
        counters.tec = 256
        reports.append(errors.state_frame(3_000, "bus_off", counters))
        counters.tec = 0
        reports.append(errors.state_frame(4_000, "error_active", counters, recovered=True))
        for r in reports:
            adapter.send(r)
        got = port.receive()
        assert len(got) == 4 and all(m.is_error_frame for m in got)
        assert port.state_changes == [(2_000, "error_passive", 136, 0), (3_000, "bus_off", 255, 0),  # (a byte)
                                      (4_000, "error_active", 0, 0)]
        assert "went bus-off at t=0.000003 s (TEC 255, REC 0)" in " ".join(port.warnings)
    finally:
        adapter.shutdown()
        port.close()


def test_a_bus_without_faults_decides_the_wire_as_the_general_path_does():
    """A medium without faults takes a shorter path (nothing can fail there); random traffic from three
    senders, a saturated stretch included, must come out of it exactly as out of the general one."""
    import random

    from hil.drivers.can.medium import Medium

    def run(general):
        m, rng, out = Medium("hil:me", bitrate=500_000), random.Random(7), []
        advance = (lambda t: Medium._advance_faults(m, t)) if general else m.advance
        for k in range(400):
            t = k * 100_000
            for who in ("hil:me", "hil:a", "hil:b"):
                for _ in range(rng.choice((0, 1, 1, 2, 6 if 100 < k < 140 else 1))):
                    aid = rng.randrange(1 << 11)
                    m.add(frame(aid, bytes(rng.randrange(256) for _ in range(rng.randrange(9))), channel=who,
                                error_state_indicator=rng.random() < 0.1), who, t - rng.randrange(100_000))
            out += [(f.timestamp, f.arbitration_id, bytes(f.data), f.error_state_indicator) for f in advance(t + 1)]
        return out, m.busy_ns(40_000_000), m.stats

    assert Medium("hil:me", bitrate=500_000).advance.__func__ is Medium._advance_plain  # the short path is taken
    plain, general = run(False), run(True)
    assert plain == general
    assert plain[2]["queued_max"] > 5 and len(plain[0]) > 100  # (a saturated wire: frames queued, then sent)


# -- discard on loss (FMI-LS-BUS DISCARD_AND_NOTIFY) ----------------------------------------------------------
def test_a_discarding_frame_that_loses_arbitration_reaches_nobody_and_its_sender_hears_of_it(bus):
    """a (discarding) and b (retransmitting) send in the same bit time twice: b's 0x200 beats a's 0x300,
    which every replica drops; then a's 0x100 beats b's 0x400, which waits and goes next. a's loss is
    stamped at the end of the bit it lost at: 0x200 = 010 0000 0000, 0x300 = 011..., the third ID bit."""
    a, b, rx = bus(["a", "b", "rx"])
    a.confirmations(0)  # (tracked from now on)
    assert a.send_discarding(frame(0x300), 0) and b.send(frame(0x200), 0)
    got = step([a, b, rx], 1 * MS)
    assert a.send_discarding(frame(0x100), 1 * MS) and b.send(frame(0x400), 1 * MS)
    got += step([a, b, rx], 2 * MS) + step([a, b, rx], 3 * MS)
    seen = [[m.arbitration_id for m in batch] for batch in got]
    assert seen[2] + seen[5] + seen[8] == [0x200, 0x100, 0x400]  # rx: a's 0x300 never
    assert 0x300 not in seen[1] + seen[4] + seen[7]  # nor b
    lost = a.losses(3 * MS)
    assert [(t, m.arbitration_id) for t, m in lost] == [((1 + 3) * 1000, 0x300)]  # SOF + 3 bits at 1 Mbit/s
    assert a.losses(3 * MS) == [] and b.losses(3 * MS) == []  # once each; b's 0x400 lost nothing: it waited
    assert [m.arbitration_id for _, m in a.confirmations(3 * MS)] == [0x100]


def test_a_discarding_sender_contends_with_its_first_frame_only(bus):
    """a's three discarding frames meet b's 0x100: only a's first (0x200) was on the bus and is dropped; its
    0x300 and 0x400 waited in its queue, so they go after b's, as a retransmitting sender's would."""
    a, b, rx = bus(["a", "b", "rx"])
    for cid in (0x400, 0x200, 0x300):
        a.send_discarding(frame(cid), 0)
    b.send(frame(0x100), 0)
    ids = [m.arbitration_id for m in step([a, b, rx], 1 * MS)[2]]
    assert ids == [0x100, 0x300, 0x400]
    assert [m.arbitration_id for _, m in a.losses(1 * MS)] == [0x200]


def test_a_babbler_beats_discarding_frames_too(bus):
    a, rx = bus(["a", "rx"], faults=[{"kind": "babbling", "id": 0x001, "at": "1ms", "until": "2ms"}])
    a.send_discarding(frame(0x100, b"\x00"), 0)  # before the babbling: on the wire
    got = step([a, rx], 1 * MS)[1]
    a.send_discarding(frame(0x100, b"\x01"), 1 * MS)  # meets the babbler's frame: dropped
    got += step([a, rx], 2 * MS)[1] + step([a, rx], 3 * MS)[1]
    assert [bytes(m.data) for m in got if m.arbitration_id == 0x100] == [b"\x00"]
    assert [bytes(m.data) for _, m in a.losses(3 * MS)] == [b"\x01"]


def test_discard_on_loss_is_the_same_on_the_short_path_and_the_general_one():
    """Random traffic of three senders, some frames discarding: the wire and the losses out of the medium's
    short path (no faults) must equal the general path's, and a receiver's replica drops the same frames."""
    import random

    from hil.drivers.can.medium import Medium

    def run(general, me="hil:me"):
        m, rng, out = Medium(me, bitrate=500_000), random.Random(11), []
        advance = (lambda t: Medium._advance_faults(m, t)) if general else m.advance
        for k in range(300):
            t = k * 100_000
            for who in ("hil:me", "hil:a", "hil:b"):
                for _ in range(rng.choice((0, 1, 1, 2, 5 if 100 < k < 140 else 1))):
                    aid = rng.randrange(1 << 11)
                    m.add(frame(aid, bytes([k & 255, rng.randrange(256)]), channel=who), who,
                          t - rng.randrange(100_000), discard=rng.random() < 0.4)
            out += [(f.timestamp, f.arbitration_id, bytes(f.data)) for f in advance(t + 1)]
        return out, [(t, f.arbitration_id, bytes(f.data)) for t, f in m.lost], m.busy_ns(30_000_000)

    plain, general = run(False), run(True)
    assert plain == general and len(plain[1]) > 10  # (many of me's frames lost, and dropped)
    rx = run(False, me="hil:rx")  # the same traffic seen from a receiver: me's frames too
    mine = {(i, d) for _, i, d in rx[0]} - {(i, d) for _, i, d in plain[0]}  # (each frame's data is unique)
    assert len(mine) > 50 and not mine & {(i, d) for _, i, d in plain[1]}  # none that me lost reached it
    assert rx[2] == plain[2]  # the same wire
